"""DeviceScene: the flattened tables of a small hand-built model.Scene (no XML loader needed)."""
import numpy as np
import pytest

from vrlcl.cl import dtypes
from vrlcl.scene import model

E = dtypes.ENUMS


def _quad(z, size, flip=False):
    """A square in the plane z facing +z (or -z when flipped), 2 triangles."""
    s = size / 2
    v = np.array([[-s, -s, z], [s, -s, z], [s, s, z], [-s, s, z]], float)
    f = np.array([[0, 1, 2], [0, 2, 3]])
    return v, (f[:, ::-1] if flip else f)


@pytest.fixture(scope="module")
def scene():
    fog = model.Medium(np.array([1.0, 2.0, 3.0]), np.array([0.5, 0.25, 1.0]), "hg", g=0.3, id="fog")
    glass_med = model.Medium(np.array([0.5, 0.5, 0.5]), np.array([0.0, 0.0, 0.0]), id="inner")
    white = model.Bsdf("diffuse", reflectance=np.array([0.8, 0.7, 0.6]), twosided=True)
    black = model.Bsdf("diffuse", reflectance=np.zeros(3))
    glass = model.Bsdf("dielectric", int_ior=1.5, ext_ior=1.2)
    mirror = model.Bsdf("conductor", reflectance=np.array([0.9, 0.9, 0.9]))
    null = model.Bsdf("null")
    v0, f0 = _quad(0.0, 4.0)
    v1, f1 = _quad(3.0, 1.0, flip=True)                 # light facing down, area 1
    box = model.Shape("mesh", white, vertices=v0, faces=f0, interior=fog)
    light = model.Shape("mesh", black, vertices=v1, faces=f1,
                        emitter=model.AreaEmitter(np.array([10.0, 10.0, 10.0])))
    ball = model.Shape("sphere", glass, center=np.array([0.0, 0.0, 1.0]), radius=0.5,
                       interior=glass_med, exterior=fog)
    lamp = model.Shape("sphere", mirror, center=np.array([1.0, 1.0, 2.0]), radius=0.25,
                       flip_normals=True, emitter=model.AreaEmitter(np.array([1.0, 2.0, 3.0])))
    v2, f2 = _quad(1.5, 6.0)
    bound = model.Shape("mesh", null, vertices=v2, faces=f2, exterior=fog)
    # a second shape sharing the white BSDF (identity lookups: one Bsdf entry)
    v3, f3 = _quad(-1.0, 2.0)
    floor = model.Shape("mesh", white, vertices=v3, faces=f3, flip_normals=True)
    cam = model.Camera(np.eye(4), 40.0, width=64, height=32, medium=fog)
    pt = model.PointEmitter(np.array([0.0, 0.0, 2.0]), np.array([1.0, 1.0, 1.0]), medium=fog)
    return model.Scene([box, light, ball, lamp, bound, floor], cam, [pt], max_depth=7)


@pytest.fixture(scope="module")
def ds(dctx, scene):
    from vrlcl.scene.device import DeviceScene
    return DeviceScene(dctx, scene)


def test_indices_and_media(ds, scene):
    assert [ds.medium_index(m) for m in scene.media] == list(range(len(scene.media)))
    assert ds.medium_index(None) == E["NO_MEDIUM"]
    assert len(ds.media) == 2
    fog = ds.media[0]
    assert np.allclose(fog["sigma_t"], [1, 2, 3]) and np.allclose(fog["sigma_s"], [0.5, 0.5, 3.0])
    assert fog["phase"] == E["PHASE_HG"] and np.isclose(fog["g"], 0.3)
    inner = ds.media[1]
    assert inner["phase"] == E["PHASE_ISOTROPIC"] and inner["g"] == 0 and not inner["sigma_s"].any()


def test_bsdfs(ds, scene):
    b = ds.bsdfs
    assert len(b) == 5                      # white shared by two shapes
    assert list(b["type"]) == [E["BSDF_DIFFUSE"], E["BSDF_DIFFUSE"], E["BSDF_DIELECTRIC"],
                               E["BSDF_CONDUCTOR"], E["BSDF_NULL"]]
    assert b[0]["twosided"] == 1 and b[1]["twosided"] == 0
    assert np.allclose([b[0]["r"], b[0]["g"], b[0]["b"]], [0.8, 0.7, 0.6])
    assert np.isclose(b[2]["eta"], 1.5 / 1.2)
    assert np.isclose(b[3]["r"], 0.9)


def test_shapes(ds):
    s = ds.shapes
    assert list(s["kind"]) == [E["SHAPE_MESH"], E["SHAPE_MESH"], E["SHAPE_SPHERE"], E["SHAPE_SPHERE"],
                               E["SHAPE_MESH"], E["SHAPE_MESH"]]
    assert list(s["bsdf"]) == [0, 1, 2, 3, 4, 0]
    assert list(s["interior"]) == [0, -1, 1, -1, -1, -1]
    assert list(s["exterior"]) == [-1, -1, 0, -1, 0, -1]
    assert list(s["has_media"]) == [1, 0, 1, 0, 1, 0]
    assert list(s["emitter"]) == [-1, 0, -1, 1, -1, -1]


def test_geometry(ds):
    assert ds.info["num_tris"] == ds.bvh.num_slots and ds.bvh.num_slots >= 8
    ti = ds.tri_shape_input
    assert list(ti) == [0, 0, 1, 1, 4, 4, 5, 5]
    valid = ds.bvh.tri_index >= 0
    assert np.array_equal(ds.tri_shape[valid], ti[ds.bvh.tri_index[valid]])
    assert (ds.tri_shape[~valid] == -1).all()
    n = np.cross(ds.triangles[:, 1] - ds.triangles[:, 0], ds.triangles[:, 2] - ds.triangles[:, 0])
    assert (n[2:4, 2] < 0).all()            # the light faces down
    assert (n[6:8, 2] < 0).all()            # flip_normals on a mesh reverses its winding
    assert np.allclose(ds.spheres, [[0, 0, 1, 0.5], [1, 1, 2, -0.25]])
    assert list(ds.sphere_shape) == [2, 3]
    assert ds.info["num_spheres"] == 2 and ds.info["num_nodes"] == ds.bvh.num_nodes


def test_emitters(ds):
    em = ds.emitters
    assert len(em) == 3 and ds.info["num_emitters"] == 3
    area, sph, pt = em
    lum = lambda c: 0.212671 * c[0] + 0.715160 * c[1] + 0.072169 * c[2]
    assert area["type"] == E["EMITTER_AREA"] and area["shape"] == 1
    assert area["first_tri"] == 0 and area["num_tri"] == 2 and np.isclose(area["area"], 1.0)
    assert np.isclose(area["power"], lum([10, 10, 10]) * 1.0 * np.pi, rtol=1e-6)
    assert area["medium"] == -1
    assert sph["type"] == E["EMITTER_AREA"] and sph["shape"] == 3 and sph["num_tri"] == 0
    assert sph["first_tri"] == 1            # index in the sphere table
    assert np.isclose(sph["area"], 4 * np.pi * 0.25 ** 2)
    assert np.allclose([sph["px"], sph["py"], sph["pz"]], [1, 1, 2])
    assert np.isclose(sph["power"], lum([1, 2, 3]) * 4 * np.pi * 0.0625 * np.pi, rtol=1e-6)
    assert pt["type"] == E["EMITTER_POINT"] and pt["medium"] == 0 and pt["shape"] == -1
    assert np.isclose(pt["power"], 4 * np.pi * 1.0, rtol=1e-5)
    assert np.allclose([pt["px"], pt["py"], pt["pz"]], [0, 0, 2])
    p = em["power"].astype(float)
    assert np.allclose(ds.emitter_cdf, np.cumsum(p) / p.sum(), rtol=1e-6) and ds.emitter_cdf[-1] == 1
    et = ds.emit_tris
    assert len(et) == 2 and ds.info["num_emit_tris"] == 2
    assert np.allclose(et["cdf"], [0.5, 1.0]) and (et["emitter"] == 0).all()
    assert np.allclose(et["nz"], -1.0)
    e1 = np.stack([et["e1x"], et["e1y"], et["e1z"]], 1)
    e2 = np.stack([et["e2x"], et["e2y"], et["e2z"]], 1)
    assert np.allclose(0.5 * np.linalg.norm(np.cross(e1, e2), axis=1), 0.5)


def test_info_and_camera(ds, scene):
    info = ds.info
    assert info["max_depth"] == 7 and info["rr_depth"] == 5
    lo, hi = scene.bounds()
    c = np.array([info["bcx"], info["bcy"], info["bcz"]])
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    d = np.linalg.norm(corners - c, axis=1)
    assert (d < info["br"]).all() and info["br"] < 1.01 * d.max() + 0.01
    o, fwd, r, u = scene.camera.basis()
    cam = ds.camera
    assert np.allclose([cam["ox"], cam["oy"], cam["oz"]], o)
    assert np.allclose([cam["dx"], cam["dy"], cam["dz"]], fwd)
    assert np.allclose([cam["rx"], cam["ry"], cam["rz"]], r)
    assert np.allclose([cam["ux"], cam["uy"], cam["uz"]], u)
    assert cam["width"] == 64 and cam["height"] == 32 and cam["medium"] == 0


def test_args_order_and_kernel_view(dctx, ds):
    """args() follows SCENE_ARGS: a ray down onto the floor hits the box quad (shape 0) through
    the null plane, and the device reads the emitter / medium tables we wrote."""
    from vrlcl.experiments.geometry import trace_closest, transmittance
    args = ds.args()
    from vrlcl.scene.device import DeviceScene
    assert len(args) == len(DeviceScene.ARG_ORDER) == 22
    info = DeviceScene.ARG_ORDER.index("info")
    assert args[0].size == ds.bvh.nodes.nbytes and args[info].size == dtypes.SCENE_INFO.itemsize
    assert args[9].size == ds.media.nbytes and args[10].size == ds.emitters.nbytes
    rays = np.zeros((2, 8), np.float32)
    rays[:, 0:3] = [[1.5, -1.5, 2.0], [1.5, -1.5, 1.0]]
    rays[:, 3] = np.inf
    rays[:, 4:7] = [0, 0, -1]
    t, shape, prim, n = trace_closest(dctx, ds, rays)
    assert list(shape) == [4, 0] and np.allclose(t, [0.5, 1.0])
    assert np.allclose(n, [[0, 0, 1], [0, 0, 1]])
    # from fog (z = 1.2 below the null plane's... above the box) up through the null plane,
    # whose exterior (its normal side, +z) is fog: the medium stays fog
    tr = transmittance(dctx, ds, [[1.5, -1.5, 1.2]], [[1.5, -1.5, 1.8]], 0)
    assert np.allclose(tr[0], np.exp(-np.array([1.0, 2.0, 3.0]) * 0.6), rtol=1e-3)
    # downwards through it the medium becomes interior = vacuum
    tr = transmittance(dctx, ds, [[1.5, -1.5, 1.8]], [[1.5, -1.5, 1.2]], 0)
    assert np.allclose(tr[0], np.exp(-np.array([1.0, 2.0, 3.0]) * 0.3), rtol=1e-3)


def test_empty_tables(dctx):
    """No triangles, no spheres, no media, no emitters: dummy buffers, nothing hits."""
    from vrlcl.experiments.geometry import trace_closest, trace_any, transmittance
    from vrlcl.scene.device import DeviceScene
    sc = model.Scene([], model.Camera(np.eye(4), 45.0))
    ds = DeviceScene(dctx, sc)
    assert ds.info["num_tris"] == 0 and ds.info["num_spheres"] == 0 and ds.info["num_emitters"] == 0
    assert len(ds.emitters) == 0 and len(ds.emit_tris) == 0 and len(ds.media) == 0
    rays = np.zeros((3, 8), np.float32)
    rays[:, 3] = np.inf
    rays[:, 4:7] = [[1, 0, 0], [0, -1, 0], [0.3, 0.3, 0.3]]
    t, shape, _, _ = trace_closest(dctx, ds, rays)
    assert (t < 0).all() and (shape == -1).all()
    assert not trace_any(dctx, ds, rays).any()
    assert np.allclose(transmittance(dctx, ds, [[0, 0, 0]], [[1, 2, 3]], -1), 1.0)
