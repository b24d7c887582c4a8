"""Shadow rays saved in the VRL gather (issue 10), each against the plain estimator:
- clear media (vrlcl/scene/convex.py): which media qualify, and that their shortcut gives the same
  image as tracing every connection, to float rounding, with no ray cast;
- the visibility roulette (kernels/vrl/pair.h VisBudget): a Z test and a tile χ² of its image
  against the image with every connection traced, on the same VRLs."""
import numpy as np
import pytest
from scipy import stats

from vrlcl.integrator import Renderer, Settings
from vrlcl.scene import load_scene, model
from vrlcl.scene import device as scene_device
from vrlcl.scene.convex import clear_media
from vrlcl.scene.shapes import CUBE_FACES, CUBE_VERTICES
from vrlcl.experiments.geometry import bumpy_sphere_triangles


# --- which media are clear ------------------------------------------------------------------------
def _fog():
    return model.Medium(np.full(3, 1.0), np.full(3, 0.8))


def _ball(fog, **kw):
    return model.Shape("sphere", model.Bsdf("null"), center=np.zeros(3), radius=1.0, interior=fog, **kw)


def _cube(scale, offset=(0, 0, 0), inward=False, **kw):
    f = CUBE_FACES[:, ::-1].copy() if inward else CUBE_FACES.copy()
    return model.Shape("mesh", model.Bsdf("diffuse"), vertices=scale * CUBE_VERTICES + np.asarray(offset),
                       faces=f, **kw)


def _scene(shapes, cam_medium=None, cam_at=(0, 0, 5)):
    m = np.eye(4)
    m[:3, 3] = cam_at
    return model.Scene(shapes, model.Camera(m, 45.0, medium=cam_medium))


def _clear(scene):
    return clear_media(scene, scene.media) == [0]


def test_a_ball_of_fog_alone_is_clear_and_geometry_inside_it_is_not():
    fog = _fog()
    assert _clear(_scene([_ball(fog)]))
    assert _clear(_scene([_ball(fog), _cube(0.5, (0, -1.5, 0))]))         # touching from outside
    assert not _clear(_scene([_ball(fog), _cube(0.2)]))                   # a box inside
    assert not _clear(_scene([_ball(fog), _cube(0.5, (0, -1.3, 0))]))     # a box cutting into it
    assert not _clear(_scene([_ball(fog, flip_normals=True)]))            # "interior" = outside


def test_points_named_in_the_medium_must_lie_inside_its_shape():
    fog = _fog()
    assert _clear(_scene([_ball(fog)], cam_medium=fog, cam_at=(0, 0, 0.5)))
    assert not _clear(_scene([_ball(fog)], cam_medium=fog, cam_at=(0, 0, 5)))


def test_convex_meshes_on_their_inside_only():
    fog = _fog()
    assert _clear(_scene([_cube(1.0, interior=fog)]))                    # outward normals
    assert _clear(_scene([_cube(1.0, inward=True, exterior=fog)]))       # a room facing in
    assert not _clear(_scene([_cube(1.0, exterior=fog)]))                # fog around the cube
    assert not _clear(_scene([_cube(1.0, interior=fog), _cube(1.0, (3, 0, 0), exterior=fog)]))
    tris = bumpy_sphere_triangles(subdivisions=2)
    bumpy = model.Shape("mesh", model.Bsdf("null"), vertices=tris.reshape(-1, 3),
                        faces=np.arange(3 * len(tris)).reshape(-1, 3), interior=fog)
    assert not _clear(_scene([bumpy]))                                    # not convex


def test_scene_files():
    glass = load_scene("scenes/grapefruit-glass.xml")
    assert clear_media(glass, glass.media) == [0]          # the juice: convex, 0.1 mm inside the glass
    for path in ("scenes/cornell-fog.xml", "scenes/brain-marble.xml"):
        sc = load_scene(path)
        assert clear_media(sc, sc.media) == []


# --- the image is unchanged ---------------------------------------------------------------------
def _vrl_renderer(path, size, **settings):
    sc = load_scene(path)
    sc.camera.width = sc.camera.height = size
    return Renderer(sc, Settings(method="unclustered", components=("vrl",), vrls=64, **settings))


def test_clear_medium_shortcut_equals_tracing(dctx, monkeypatch):
    fast = _vrl_renderer("scenes/tests/fog-ball.xml", 24, visibility_rr=0.0)
    monkeypatch.setattr(scene_device, "clear_media", lambda scene, media: [])
    plain = _vrl_renderer("scenes/tests/fog-ball.xml", 24, visibility_rr=0.0)
    assert fast.dscene.clear_media == [0] and plain.dscene.clear_media == []
    for _ in range(2):
        a, b = fast.render_pass(), plain.render_pass()
        assert a.n_rend == b.n_rend > 0
        assert a.rays_rend == 0 and b.rays_rend >= a.n_rend
        ia, ib = fast.last_pass_images["vrl"], plain.last_pass_images["vrl"]
        assert ia.max() > 0
        np.testing.assert_allclose(ia, ib, rtol=1e-4, atol=1e-6 * ib.max())


def test_visibility_roulette_is_unbiased(dctx):
    """Same scene, seed and VRLs per pass; the only difference is the roulette (tau = 4, far above
    the default, so that most connections are rouletted). D_p = image_rr − image_plain per pass:
    its mean must be 0 within its own noise, over the whole image and per tile."""
    passes, size, tiles = 24, 24, 4
    rr = _vrl_renderer("scenes/cornell-fog.xml", size, visibility_rr=4.0)
    plain = _vrl_renderer("scenes/cornell-fog.xml", size, visibility_rr=0.0)
    d, rays = [], np.zeros(2)
    for _ in range(passes):
        a, b = rr.render_pass(), plain.render_pass()
        rays += (a.rays_rend / a.n_rend, b.rays_rend / b.n_rend)
        d.append(rr.last_pass_images["vrl"].mean(2).astype(np.float64)
                 - plain.last_pass_images["vrl"].mean(2))
    d = np.array(d)
    assert rays[0] < 0.7 * rays[1]                  # the roulette saved rays
    assert np.abs(d).max() > 0                      # and changed the samples
    # whole image
    m = d.mean((1, 2))
    z = m.mean() / (m.std(ddof=1) / np.sqrt(passes))
    assert abs(z) < 4.0, z
    # tiles: t statistics of the tile means, mapped to normal scores, summed as a χ²
    t = size // tiles
    tm = d.reshape(passes, tiles, t, tiles, t).mean((2, 4)).reshape(passes, -1)
    tstat = tm.mean(0) / (tm.std(0, ddof=1) / np.sqrt(passes))
    zs = stats.norm.ppf(stats.t.cdf(tstat, passes - 1))
    p = stats.chi2.sf(np.sum(zs ** 2), len(zs))
    assert p > 1e-3, (p, zs)


def test_bench_roulette_reports_fewer_rays_with_the_roulette(dctx):
    from vrlcl.experiments.pairs import roulette

    def scene():
        sc = load_scene("scenes/cornell-fog.xml")
        sc.camera.width = sc.camera.height = 16
        return sc
    rows = roulette(scene, [0.0, 2.0], passes=2, method="unclustered")
    assert [r["tau"] for r in rows] == [0.0, 2.0]
    assert rows[0]["wall_x_var"] == rows[0]["gather_x_var"] == 1.0
    assert 0 < rows[1]["rays_per_pair"] < rows[0]["rays_per_pair"]
    assert all(r["var"] > 0 and r["wall_seconds"] > 0 for r in rows)


@pytest.mark.parametrize("tau", [-1.0, float("nan"), float("inf")])
def test_a_bad_roulette_threshold_is_refused(tau):
    from vrlcl.errors import VrlclError
    with pytest.raises(VrlclError, match="visibility-rr"):
        Settings(visibility_rr=tau).validate()
