"""The analytic cylinder (Mitsuba 3's ``cylinder``: an open tube, no caps): the loader's geometry
(p0, p1, radius and to_world as Mitsuba composes them), the device's intersection and normals
against the host's brute-force intersector on random rays, the emitting tube's area, and the media
rules that must see cylinders. Against Mitsuba 3: tests/test_transport.py (tube-fog: an emitting
tube, a pillar, a ring with inward normals; its hits and normals were also compared with
Mitsuba's ray_intersect on 20000 random rays when it was made, with no difference)."""
import numpy as np
import pytest

from vrlcl.errors import VrlclError
from vrlcl.scene import shapes as shp
from small_scenes import load_body


def _load(tmp_path, body, extra=""):
    return load_body(tmp_path, body, extra, "c.xml")


def test_loader_reads_mitsubas_parameters(tmp_path):
    scene = _load(tmp_path, '<shape type="cylinder"/>'
                            '<shape type="cylinder"><point name="p0" x="1" y="0" z="0"/>'
                            '<point name="p1" x="1" y="2" z="0"/><float name="radius" value="0.5"/>'
                            '<transform name="to_world"><scale value="2"/><translate z="1"/></transform>'
                            '<boolean name="flip_normals" value="true"/></shape>')
    a, b = scene.shapes
    np.testing.assert_allclose(a.center, 0)
    np.testing.assert_allclose(a.axes[0], [0, 0, 1])
    assert a.radius == pytest.approx(1) and a.length == pytest.approx(1) and not a.flip_normals
    np.testing.assert_allclose(b.center, [2, 0, 1], atol=1e-12)
    np.testing.assert_allclose(b.axes[0], [0, 1, 0], atol=1e-12)
    assert b.radius == pytest.approx(1) and b.length == pytest.approx(4) and b.flip_normals
    np.testing.assert_allclose(np.abs(np.linalg.det(b.axes)), 1, atol=1e-12)   # orthonormal
    lo, hi = scene.bounds(shapes_only=True)
    np.testing.assert_allclose(lo, [-1, -1, 0], atol=1e-12)
    np.testing.assert_allclose(hi, [3, 4, 2], atol=1e-12)


@pytest.mark.parametrize("flip", [False, True])
def test_device_hits_and_normals_match_the_host_intersector(dctx, tmp_path, flip):
    from vrlcl.experiments.geometry import trace_closest
    from vrlcl.scene.device import DeviceScene
    f = "true" if flip else "false"
    scene = _load(tmp_path, '<shape type="cylinder"><point name="p0" x="0.1" y="-0.4" z="0.2"/>'
                            '<point name="p1" x="-0.2" y="0.5" z="-0.1"/><float name="radius" value="0.3"/>'
                            f'<boolean name="flip_normals" value="{f}"/></shape>')
    ds = DeviceScene(dctx, scene)
    s = scene.shapes[0]
    rng = np.random.default_rng(7)
    o = rng.uniform(-1.2, 1.2, (4000, 3))
    o[:2000] = s.center + 0.4 * s.length * s.axes[0] + rng.uniform(-0.1, 0.1, (2000, 3))  # inside
    tgt = s.center + rng.uniform(-0.2, 1.2, (4000, 1)) * s.length * s.axes[0] \
        + rng.uniform(-1.5, 1.5, (4000, 2)) * s.radius @ s.axes[1:]
    d = tgt - o
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    rays = np.zeros((len(o), 8), np.float32)
    rays[:, 0:3], rays[:, 3], rays[:, 4:7] = o, np.inf, d
    t, shape, prim, n = trace_closest(dctx, ds, rays)
    want, front = shp.ray_cylinder_hits(o, d, s.center, s.axes, s.radius, s.length, flip)
    hit = np.isfinite(want)
    assert 500 < hit.sum() < len(o) - 500
    # rays that graze the rim or the wall may go either way in float32: compare away from them
    p = o + np.where(hit, want, 0)[:, None] * d - s.center
    z = p @ s.axes[0]
    rad = p - z[:, None] * s.axes[0]
    grazing = np.abs(np.einsum("ij,ij->i", rad / s.radius, d)) < 1e-3
    rim = (np.abs(z) < 1e-4) | (np.abs(z - s.length) < 1e-4)
    ok = ~(rim | grazing)
    assert np.array_equal(shape[ok] >= 0, hit[ok])
    np.testing.assert_allclose(t[ok & hit], want[ok & hit], rtol=1e-4, atol=1e-5)
    radial = rad / np.linalg.norm(rad, axis=1, keepdims=True)
    want_n = -radial if flip else radial
    np.testing.assert_allclose(n[ok & hit], want_n[ok & hit], atol=1e-4)
    # the host's side rule: a ray meets the normal's side where it arrives against the normal
    assert np.array_equal(front[ok & hit], np.einsum("ij,ij->i", want_n, d)[ok & hit] < 0)


def test_an_emitting_cylinder_has_the_tubes_area(dctx, tmp_path):
    from vrlcl.scene.device import DeviceScene
    scene = _load(tmp_path, '<shape type="cylinder"><float name="radius" value="0.1"/>'
                            '<point name="p1" x="0" y="0" z="2"/><emitter type="area"/></shape>')
    ds = DeviceScene(dctx, scene)
    assert np.isclose(ds.emitters[0]["area"], 2 * np.pi * 0.1 * 2, rtol=1e-6)


def test_a_cylinder_inside_a_fog_ball_makes_its_connections_need_shadow_rays(tmp_path):
    from vrlcl.scene.convex import clear_media
    fog = ('<medium type="homogeneous" id="f"/><shape type="sphere"><bsdf type="null"/>'
           '<ref name="interior" id="f"/></shape>')
    inside = _load(tmp_path, '<shape type="cylinder"><float name="radius" value="0.2"/>'
                             '<point name="p1" x="0" y="0" z="0.5"/></shape>', fog)
    outside = _load(tmp_path, '<shape type="cylinder"><float name="radius" value="0.2"/>'
                              '<point name="p0" x="0" y="0" z="1.5"/><point name="p1" x="0" y="0" z="2"/>'
                              '</shape>', fog)
    assert clear_media(inside, inside.media) == []
    assert clear_media(outside, outside.media) == [0]


@pytest.mark.parametrize("body, match", [
    ('<shape type="cylinder"><float name="radius" value="0"/></shape>', "positive radius"),
    ('<shape type="cylinder"><point name="p1" x="0" y="0" z="0"/></shape>', "p0 ≠ p1"),
    ('<shape type="cylinder"><transform name="to_world"><scale x="2" y="1" z="1"/></transform></shape>',
     "scales unequally across the axis"),
    ('<shape type="cylinder"><transform name="to_world"><scale x="-1" y="1" z="1"/></transform></shape>',
     "mirrors"),
])
def test_bad_input_is_one_line_error(tmp_path, body, match):
    with pytest.raises(VrlclError, match=match):
        _load(tmp_path, body)
