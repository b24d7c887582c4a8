"""Shadow rays between points inside the scene's hull box skip the triangles on the box's faces
(the walls of a closed room) by using the inner BVH: results must equal brute force."""
import numpy as np

from vrlcl.experiments.geometry import transmittance
from vrlcl.scene import model
from vrlcl.scene.device import DeviceScene
from vrlcl.scene.shapes import CUBE_FACES, CUBE_VERTICES


def cube_mesh():
    return CUBE_VERTICES.copy(), CUBE_FACES.copy()


def _room(with_blocker):
    fog = model.Medium(np.array([0.5, 1.0, 2.0]), np.full(3, 0.5))
    white = model.Bsdf("diffuse")
    v, f = cube_mesh()
    walls = model.Shape("mesh", white, vertices=v, faces=f[:, ::-1].copy(), exterior=fog)  # inward
    shapes = [walls]
    if with_blocker:
        bv, bf = cube_mesh()
        shapes.append(model.Shape("mesh", white, vertices=0.2 * bv, faces=bf, exterior=fog))
    cam = model.Camera(np.eye(4), 45.0, medium=fog)
    return model.Scene(shapes, cam)


def test_walls_are_hull_triangles_and_blockers_are_not(dctx):
    ds = DeviceScene(dctx, _room(True))
    assert ds.inner_bvh.num_slots >= 12 and int(ds.info["inner_num_tris"]) < int(ds.info["num_tris"])
    ds0 = DeviceScene(dctx, _room(False))
    assert int(ds0.info["inner_num_tris"]) == 0


def test_interior_connections_match_brute_force(dctx):
    rng = np.random.default_rng(5)
    a = rng.uniform(-0.95, 0.95, (4000, 3))
    b = rng.uniform(-0.95, 0.95, (4000, 3))
    sigma = np.array([0.5, 1.0, 2.0])
    free = np.exp(-np.linalg.norm(a - b, axis=1)[:, None] * sigma)
    # empty room: pure transmittance, no ray needed
    t0 = transmittance(dctx, DeviceScene(dctx, _room(False)), a, b, 0)
    assert np.allclose(t0, free, rtol=2e-4)
    # with a blocker [-0.2, 0.2]^3: blocked iff the segment meets the cube (slab test)
    t1 = transmittance(dctx, DeviceScene(dctx, _room(True)), a, b, 0)
    d = b - a
    with np.errstate(divide="ignore", invalid="ignore"):
        lo, hi = (-0.2 - a) / d, (0.2 - a) / d
    tn = np.minimum(lo, hi).max(1)
    tf = np.maximum(lo, hi).min(1)
    # the segment crosses the cube's surface (ends inside the cube do not count)
    hit = (tn <= tf) & (((tn > 0) & (tn < 1)) | ((tf > 0) & (tf < 1)))
    ok = (np.abs(tn) > 1e-3) & (np.abs(tf - 1) > 1e-3) & (np.abs(tn - tf) > 1e-3)
    assert hit.sum() > 200
    assert np.all(t1[hit & ok] == 0)
    assert np.allclose(t1[~hit & ok], free[~hit & ok], rtol=2e-4)
