"""The analytic disk (Mitsuba 3's ``disk``): the loader's geometry against Mitsuba's own rules (the
normals below were read from Mitsuba 3.9.1's ray_intersect for the same transforms), the device's
intersection against the host's brute-force one on random rays, the emitting disk's area, and the
media rules that must see disks. Against a Mitsuba 3 render of a whole scene (an elliptical disk
lamp, a small one facing up, a flipped elliptical floor, a gold disk): tests/test_transport.py
(disk-fog)."""
import numpy as np
import pytest

from vrlcl.errors import VrlclError
from vrlcl.scene import shapes as shp
from vrlcl.scene import transform as tf
from small_scenes import load_body


def _load(tmp_path, body, extra=""):
    return load_body(tmp_path, body, extra, "d.xml")


@pytest.mark.parametrize("to_world, flip, normal, area", [
    (tf.scale([-1.0, 1.0, 1.0]), False, [0, 0, 1], np.pi),      # mirrored in x: still +Z
    (tf.scale([1.0, 1.0, -1.0]), False, [0, 0, -1], np.pi),
    (tf.rotate([1, 0, 0], 90), True, [0, 1, 0], np.pi),
    (tf.scale([2.0, 0.3, 1.0]), False, [0, 0, 1], 0.6 * np.pi),
])
def test_normal_and_area_follow_mitsubas_rules(to_world, flip, normal, area):
    c, axes, n = shp.disk_params(to_world, flip)
    np.testing.assert_allclose(n, normal, atol=1e-7)
    assert np.isclose(np.pi * np.linalg.norm(axes[0]) * np.linalg.norm(axes[1]), area)


def test_loader_reads_the_unit_disk_and_its_transform(tmp_path):
    scene = _load(tmp_path, '<shape type="disk"/><shape type="disk"><transform name="to_world">'
                            '<scale x="2" y="0.5"/><rotate y="1" angle="90"/><translate z="1"/>'
                            '</transform></shape>')
    a, b = scene.shapes
    np.testing.assert_allclose(a.center, 0)
    np.testing.assert_allclose(a.axes, [[1, 0, 0], [0, 1, 0]])
    np.testing.assert_allclose(a.normal, [0, 0, 1])
    np.testing.assert_allclose(b.center, [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(b.axes, [[0, 0, -2], [0, 0.5, 0]], atol=1e-12)
    np.testing.assert_allclose(b.normal, [1, 0, 0], atol=1e-12)
    lo, hi = scene.bounds(shapes_only=True)
    np.testing.assert_allclose(lo, [-1, -1, -1], atol=1e-12)
    np.testing.assert_allclose(hi, [1, 1, 3], atol=1e-12)


def test_device_hits_match_the_host_intersector(dctx, tmp_path):
    from vrlcl.experiments.geometry import trace_closest
    from vrlcl.scene.device import DeviceScene
    scene = _load(tmp_path, '<shape type="disk"><transform name="to_world"><scale x="0.8" y="0.3"/>'
                            '<rotate x="0.6" y="0.8" angle="40"/><translate x="0.1" y="-0.2"/>'
                            '</transform></shape>')
    ds = DeviceScene(dctx, scene)
    s = scene.shapes[0]
    rng = np.random.default_rng(5)
    o = rng.uniform(-1.5, 1.5, (4000, 3))
    ab = rng.uniform(-1.3, 1.3, (4000, 2))          # aimed at the disk's plane around it
    d = s.center + ab @ s.axes - o
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    rays = np.zeros((len(o), 8), np.float32)
    rays[:, 0:3], rays[:, 3], rays[:, 4:7] = o, np.inf, d
    t, shape, prim, n = trace_closest(dctx, ds, rays)
    want = np.array([shp.ray_disk_hits(oi, di[None], s.center, s.axes, s.normal)[0][0]
                     for oi, di in zip(o, d)])
    hit = np.isfinite(want)
    assert 200 < hit.sum() < len(o) - 200
    # rays that graze the rim may go either way in float32: compare away from it
    q = o + np.where(hit, want, 0)[:, None] * d - s.center
    rim = np.abs(np.hypot(q @ s.axes[0] / (s.axes[0] @ s.axes[0]),
                          q @ s.axes[1] / (s.axes[1] @ s.axes[1])) - 1) < 1e-4
    ok = ~rim
    assert np.array_equal(shape[ok] >= 0, hit[ok])
    np.testing.assert_allclose(t[ok & hit], want[ok & hit], rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(n[hit & ok], np.tile(s.normal, (int((hit & ok).sum()), 1)), atol=1e-6)


def test_an_emitting_disk_has_the_ellipses_area(dctx, tmp_path):
    from vrlcl.scene.device import DeviceScene
    scene = _load(tmp_path, '<shape type="disk"><transform name="to_world"><scale x="0.5" y="0.2"/>'
                            '</transform><emitter type="area"/></shape>')
    ds = DeviceScene(dctx, scene)
    assert np.isclose(ds.emitters[0]["area"], np.pi * 0.1, rtol=1e-6)
    assert ds.emitters[0]["num_tri"] == 0 and ds.emitters[0]["first_tri"] == 0


def test_a_disk_inside_a_fog_ball_makes_its_connections_need_shadow_rays(tmp_path):
    from vrlcl.scene.convex import clear_media
    fog = ('<medium type="homogeneous" id="f"/><shape type="sphere"><bsdf type="null"/>'
           '<ref name="interior" id="f"/></shape>')
    inside = _load(tmp_path, '<shape type="disk"><transform name="to_world"><scale value="0.3"/>'
                             '</transform></shape>', fog)
    outside = _load(tmp_path, '<shape type="disk"><transform name="to_world"><scale value="0.3"/>'
                              '<translate z="2"/></transform></shape>', fog)
    assert clear_media(inside, inside.media) == []
    assert clear_media(outside, outside.media) == [0]


def test_shear_is_an_error(tmp_path):
    m = np.eye(4)
    m[0, 1] = 0.5
    vals = ", ".join(f"{x:g}" for x in m.reshape(-1))
    with pytest.raises(VrlclError, match=r"d.xml:\d+: disk 'to_world' contains shear"):
        _load(tmp_path, f'<shape type="disk"><transform name="to_world"><matrix value="{vals}"/>'
                        '</transform></shape>')
