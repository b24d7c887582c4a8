"""BVH build (numpy) and the geometry kernels (closest hit, any hit, shadow transmittance through
null interfaces) against vectorised numpy brute force / analytic answers."""
import numpy as np
import pytest

from vrlcl import bvh as B
from vrlcl.scene import model


# --- numpy references -----------------------------------------------------------------------------
def brute_triangles(o, d, tri, tmax):
    """Closest t (inf = miss), triangle index, and the barycentric margin of that hit
    (how far inside its triangle), for rays (o, d) and triangles (T, 3, 3), float64."""
    p0 = tri[:, 0]
    e1, e2 = tri[:, 1] - p0, tri[:, 2] - p0
    n = len(o)
    best = np.full(n, np.inf)
    idx = np.full(n, -1)
    margin = np.full(n, np.inf)
    second = np.full(n, np.inf)
    for s in range(0, n, 1024):
        O, D = o[s:s + 1024, None], d[s:s + 1024, None]
        pv = np.cross(D, e2[None])
        det = (e1[None] * pv).sum(-1)
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / det
            tv = O - p0[None]
            u = (tv * pv).sum(-1) * inv
            qv = np.cross(tv, e1[None])
            v = (D * qv).sum(-1) * inv
            t = (e2[None] * qv).sum(-1) * inv
        ok = (det != 0) & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0) & (t < tmax[s:s + 1024, None])
        t = np.where(ok, t, np.inf)
        k = np.argmin(t, axis=1)
        r = np.arange(len(k))
        best[s:s + 1024] = t[r, k]
        idx[s:s + 1024] = np.where(np.isfinite(t[r, k]), k, -1)
        # ambiguity measures: the hit's distance to its triangle's edges, and the next hit
        m = np.minimum(np.minimum(u[r, k], v[r, k]), 1 - u[r, k] - v[r, k])
        margin[s:s + 1024] = np.where(np.isfinite(t[r, k]), m, np.inf)
        t2 = t.copy()
        t2[r, k] = np.inf
        second[s:s + 1024] = t2.min(axis=1)
    return best, idx, margin, second


def brute_spheres(o, d, sph, tmax):
    """Closest t and sphere index of rays against spheres (S, 4), float64."""
    c, r = sph[:, :3], np.abs(sph[:, 3])
    oc = o[:, None] - c[None]
    a = (d * d).sum(-1)[:, None]
    b = (oc * d[:, None]).sum(-1)
    cc = (oc * oc).sum(-1) - r[None] ** 2
    disc = b * b - a * cc
    sq = np.sqrt(np.maximum(disc, 0))
    t0, t1 = (-b - sq) / a, (-b + sq) / a
    t = np.where((t0 > 0) & (t0 < tmax[:, None]), t0, np.where((t1 > 0) & (t1 < tmax[:, None]), t1, np.inf))
    t = np.where(disc >= 0, t, np.inf)
    k = np.argmin(t, axis=1)
    tt = t[np.arange(len(o)), k]
    return tt, np.where(np.isfinite(tt), k, -1)


def soup(n, rng, size=0.15):
    """Random small triangles in [-1, 1]^3."""
    c = rng.uniform(-1, 1, (n, 1, 3))
    return c + rng.uniform(-size, size, (n, 3, 3))


# --- build (numpy only) ---------------------------------------------------------------------------
@pytest.mark.parametrize("n", [0, 1, 3, 5, 17, 1000, 5000])
def test_build_structure(n):
    rng = np.random.default_rng(n)
    tri = soup(n, rng)
    if n == 17:
        tri[:] = tri[0]            # coincident centroids: object-median splits
    b = B.build_bvh(tri)
    ti = b.tri_index
    assert ti.dtype == np.int32 and len(ti) == 4 * b.num_blocks
    assert np.array_equal(np.sort(ti[ti >= 0]), np.arange(n))
    assert b.max_stack + B.WIDTH <= B.STACK_SIZE
    assert b.nodes.dtype == np.float32 and len(b.nodes) == 64 * b.num_nodes
    # stored triangles keep their winding: p0, e1 = p1 - p0, e2 = p2 - p0
    blk = b.tris.reshape(-1, 9, 4).transpose(0, 2, 1).reshape(-1, 9)
    ok = ti >= 0
    src = tri[ti[ok]].astype(np.float32)
    assert np.allclose(blk[ok, 0:3], src[:, 0])
    assert np.allclose(blk[ok, 3:6], src[:, 1] - src[:, 0], atol=1e-6)
    assert np.allclose(blk[ok, 6:9], src[:, 2] - src[:, 0], atol=1e-6)
    assert not blk[~ok, 3:9].any()                     # padding never hits
    # every child box contains everything below it
    lo, hi, code = B.flatten_nodes_debug(b)

    def bounds_of(c):
        if c >= 0:
            occ = lo[c][:, 0] <= hi[c][:, 0]
            return lo[c][occ].min(0), hi[c][occ].max(0)
        first, nb = (~c) >> 3, ((~c) & 7) + 1
        s = ti[4 * first:4 * (first + nb)]
        assert (s >= 0).any() and 1 <= nb <= 4
        v = tri[s[s >= 0]].reshape(-1, 3).astype(np.float32)
        return v.min(0), v.max(0)

    seen = 0
    for w in range(b.num_nodes):
        for j in range(8):
            if lo[w, j, 0] > hi[w, j, 0]:
                continue
            clo, chi = bounds_of(int(code[w, j]))
            assert np.all(lo[w, j] <= clo) and np.all(hi[w, j] >= chi)
            seen += int(code[w, j]) < 0
    assert seen == (b.stats.get("leaves", 0) if n else 0)


@pytest.mark.parametrize("sample, sah", [(B.SAMPLE, 41.5436595660244), (None, 41.54211511694348)])
def test_build_deterministic_and_sah(sample, sah):
    """The same input gives the same tree, with every triangle once, and its SAH cost is no higher
    than that of the numpy builder the numba one replaced (pinned: that builder's exact cost;
    binning every element, sample=None, or large nodes from a strided sample)."""
    B.warm_up()
    tri = soup(20000, np.random.default_rng(11), 0.05)
    a, b = B.build_bvh(tri, sample=sample), B.build_bvh(tri.copy(), sample=sample)
    for f in ("nodes", "tris", "tri_index"):
        assert getattr(a, f).tobytes() == getattr(b, f).tobytes()
    assert np.array_equal(np.sort(a.tri_index[a.tri_index >= 0]), np.arange(len(tri)))
    assert a.stats["sah"] <= sah * (1 + 1e-9)


def test_build_50k_smoke():
    """A larger build (50k triangles) keeps every triangle exactly once and fits the device stack.
    Build time is measured by vrlcl.experiments.geometry, not tested here."""
    rng = np.random.default_rng(0)
    n = 50000
    b = B.build_bvh(soup(n, rng, 0.02))
    ti = b.tri_index
    assert np.array_equal(np.sort(ti[ti >= 0]), np.arange(n))
    assert b.max_stack + B.WIDTH <= B.STACK_SIZE
    assert len(b.nodes) == 64 * b.num_nodes


# --- kernels (the session fixture `dctx` is in conftest.py) -------------------------------------
def _camera():
    return model.Camera(np.eye(4), 45.0)


def _mesh(tri, bsdf, **kw):
    tri = np.asarray(tri, dtype=np.float64).reshape(-1, 3, 3)
    return model.Shape("mesh", bsdf, vertices=tri.reshape(-1, 3),
                       faces=np.arange(3 * len(tri)).reshape(-1, 3), **kw)


def _box(lo, hi, bsdf, **kw):
    """Closed axis-aligned box mesh with outward normals."""
    import trimesh
    m = trimesh.creation.box(bounds=np.array([lo, hi], dtype=np.float64))
    return model.Shape("mesh", bsdf, vertices=np.asarray(m.vertices), faces=np.asarray(m.faces), **kw)


def _rays(o, d, tmax):
    r = np.zeros((len(o), 8), np.float32)
    r[:, 0:3], r[:, 3], r[:, 4:7] = o, tmax, d
    return r


@pytest.fixture(scope="module")
def soup_scene(dctx):
    from vrlcl.scene.device import DeviceScene
    rng = np.random.default_rng(7)
    tri = soup(700, rng)
    diffuse = model.Bsdf("diffuse")
    shapes = [_mesh(tri[:300], diffuse), _mesh(tri[300:], diffuse)]
    sph = np.array([[0.3, 0.2, -0.1, 0.35], [-0.5, -0.4, 0.5, 0.25], [0.6, -0.6, 0.6, 0.2]])
    for k, s in enumerate(sph):
        shapes.append(model.Shape("sphere", diffuse, center=s[:3], radius=s[3], flip_normals=(k == 1)))
    sc = model.Scene(shapes, _camera())
    ds = DeviceScene(dctx, sc)
    assert ds.spheres[1, 3] < 0                    # flipped sphere: r < 0
    return ds, tri, ds.spheres


def _ray_set(rng, n, sph):
    o = rng.uniform(-1.3, 1.3, (n, 3))
    d = rng.normal(size=(n, 3))
    # a quarter axis-aligned (zero direction components), some from inside spheres,
    # some from outside the scene pointing away
    q = n // 4
    axis = rng.integers(0, 3, q)
    d[:q] = 0.0
    d[np.arange(q), axis] = rng.choice([-1.0, 1.0], q)
    k = rng.integers(0, len(sph), n // 8)
    o[q:q + n // 8] = sph[k, :3] + 0.5 * np.abs(sph[k, 3:4]) * rng.uniform(-0.5, 0.5, (n // 8, 3))
    m = slice(q + n // 8, q + n // 8 + n // 8)
    o[m] = rng.normal(size=(n // 8, 3))
    o[m] *= 3.0 / np.linalg.norm(o[m], axis=1, keepdims=True)
    d[m] = o[m] + rng.normal(scale=0.1, size=(n // 8, 3))
    d *= rng.uniform(0.5, 2.0, (n, 1))          # non-unit directions
    return o, d


def test_closest_hit_vs_brute_force(dctx, soup_scene):
    from vrlcl.experiments.geometry import trace_closest
    ds, tri, sph = soup_scene
    rng = np.random.default_rng(3)
    n = 4000
    o, d = _ray_set(rng, n, sph)
    tmax = np.where(rng.random(n) < 0.2, rng.uniform(0.1, 2.0, n), np.inf)
    o32, d32 = o.astype(np.float32).astype(np.float64), d.astype(np.float32).astype(np.float64)
    tt, ti, margin, second = brute_triangles(o32, d32, tri, tmax)
    ts, si = brute_spheres(o32, d32, ds.spheres, tmax)
    t_ref = np.minimum(tt, ts)
    t, shape, prim, nrm = trace_closest(dctx, ds, _rays(o, d, tmax))
    # rays whose answer float32 cannot settle: grazing an edge, two hits at nearly the same t
    with np.errstate(invalid="ignore"):
        tie = (np.abs(tt - ts) < 1e-4 * np.minimum(tt, ts)) | (np.abs(second - tt) < 1e-4 * tt)
    amb = (np.isfinite(tt) & (tt <= ts) & (margin < 1e-5)) | tie
    ok = ~amb
    assert ok.mean() > 0.97
    hit_ref = np.isfinite(t_ref)
    assert 0.2 < hit_ref.mean() < 0.95
    assert np.array_equal(t[ok] >= 0, hit_ref[ok])
    h = ok & hit_ref
    assert np.allclose(t[h], t_ref[h], rtol=2e-4, atol=1e-5)
    # shape, prim and normal
    is_sph = h & (ts < tt)
    is_tri = h & (tt <= ts)
    assert np.array_equal(shape[is_sph], 2 + si[is_sph])
    assert np.array_equal(prim[is_sph], si[is_sph])
    assert np.array_equal(ds.bvh.tri_index[prim[is_tri]], ti[is_tri])
    assert np.array_equal(shape[is_tri], np.where(ti[is_tri] < 300, 0, 1))
    e1 = tri[:, 1] - tri[:, 0]
    e2 = tri[:, 2] - tri[:, 0]
    n_ref = np.cross(e1, e2)
    n_ref /= np.linalg.norm(n_ref, axis=1, keepdims=True)
    assert np.allclose(nrm[is_tri], n_ref[ti[is_tri]], atol=1e-4)
    p = o32[is_sph] + t_ref[is_sph, None] * d32[is_sph]
    s = ds.spheres[si[is_sph]]
    n_s = (p - s[:, :3]) / s[:, 3:4]          # r < 0 for the flipped sphere: inward
    assert np.allclose(nrm[is_sph], n_s, atol=2e-3)
    assert np.allclose(np.linalg.norm(nrm[h], axis=1), 1.0, atol=1e-5)
    assert (shape[t < 0] == -1).all()


def test_occlusion_vs_brute_force(dctx, soup_scene):
    from vrlcl.experiments.geometry import trace_any
    ds, tri, sph = soup_scene
    rng = np.random.default_rng(4)
    n = 4000
    o, d = _ray_set(rng, n, sph)
    tmax = np.where(rng.random(n) < 0.5, rng.uniform(0.05, 1.5, n), np.inf)
    o32, d32 = o.astype(np.float32).astype(np.float64), d.astype(np.float32).astype(np.float64)
    tt, ti, margin, second = brute_triangles(o32, d32, tri, np.full(n, np.inf))
    ts, si = brute_spheres(o32, d32, ds.spheres, np.full(n, np.inf))
    t_ref = np.minimum(tt, ts)
    occ = trace_any(dctx, ds, _rays(o, d, tmax))
    ref = t_ref < tmax
    # exclude hits right at tmax and edge grazes
    with np.errstate(invalid="ignore"):
        amb = (np.abs(t_ref - tmax) < 1e-4 * (1 + t_ref)) | ((tt <= ts) & (margin < 1e-5))
    assert (~amb).mean() > 0.97
    assert np.array_equal(occ[~amb].astype(bool), ref[~amb])
    assert 0.2 < ref.mean() < 0.9


def test_axis_aligned_quad_edges_are_watertight(dctx):
    """Rays along an axis through a grid of quads sharing edges and vertices never leak."""
    from vrlcl.experiments.geometry import trace_any
    from vrlcl.scene.device import DeviceScene
    g = np.linspace(-1, 1, 9)
    x, y = np.meshgrid(g, g, indexing="ij")
    v = np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], axis=1)
    idx = np.arange(81).reshape(9, 9)
    a, b, c, e = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    faces = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, e], 1)])
    sc = model.Scene([model.Shape("mesh", model.Bsdf("diffuse"), vertices=v, faces=faces)], _camera())
    ds = DeviceScene(dctx, sc)
    # origins exactly over edges and vertices of the grid, straight down and slightly tilted
    gx, gy = np.meshgrid(np.linspace(-0.999, 0.999, 40), g[1:-1], indexing="ij")
    pts = np.concatenate([np.stack([gx.ravel(), gy.ravel()], 1), np.stack([gy.ravel(), gx.ravel()], 1)])
    o = np.concatenate([pts, np.ones((len(pts), 1))], axis=1)
    d = np.tile([0.0, 0.0, -1.0], (len(o), 1))
    d2 = d + np.array([1e-7, -1e-7, 0])
    occ = trace_any(dctx, ds, _rays(np.concatenate([o, o]), np.concatenate([d, d2]), np.inf))
    assert occ.all()


# --- shadow transmittance -------------------------------------------------------------------------
@pytest.fixture(scope="module")
def slab_scene(dctx):
    """Null slabs along x: box k spans x in [k, k + 0.5] with interior medium k and a vacuum
    exterior; a null quad at x = 2.75 that names no medium; a null sphere with medium 3 around
    (5.5, 0, 0); a diffuse wall at x = 7."""
    from vrlcl.scene.device import DeviceScene
    null = model.Bsdf("null")
    wall = model.Bsdf("diffuse")
    media = [model.Medium(np.array(s), np.full(3, 0.5)) for s in
             ([0.5, 1.0, 2.0], [3.0, 0.2, 0.0], [1.5, 1.5, 1.5], [0.7, 0.1, 0.4])]
    shapes = [_box([k, -5, -5], [k + 0.5, 5, 5], null, interior=media[k]) for k in range(3)]
    shapes.append(_mesh([[[2.75, -9, -9], [2.75, 9, -9], [2.75, 0, 9]]], null))
    shapes.append(model.Shape("sphere", null, center=np.array([5.5, 0, 0]), radius=1.0, interior=media[3]))
    shapes.append(_mesh([[[7, -9, -9], [7, 9, -9], [7, 0, 9]]], wall))
    sc = model.Scene(shapes, _camera())
    return DeviceScene(dctx, sc), media


def _slab_reference(a, b, media):
    """Analytic transmittance from a to b (x increasing or decreasing) for slab_scene."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    d = b - a
    L = np.linalg.norm(d)
    tau = np.zeros(3)
    xs = sorted([a[0], b[0]])
    for k in range(3):
        lo, hi = max(xs[0], k), min(xs[1], k + 0.5)
        if hi > lo:
            tau += media[k].sigma_t * (hi - lo) / abs(d[0]) * L
    # sphere chord
    c, r = np.array([5.5, 0, 0]), 1.0
    oc = a - c
    A, Bq, C = d @ d, oc @ d, oc @ oc - r * r
    disc = Bq * Bq - A * C
    if disc > 0:
        t0, t1 = (-Bq - np.sqrt(disc)) / A, (-Bq + np.sqrt(disc)) / A
        t0, t1 = max(t0, 0.0), min(t1, 1.0)
        if t1 > t0:
            tau += media[3].sigma_t * (t1 - t0) * L
    return np.exp(-tau)


def test_transmittance_through_null_slabs(dctx, slab_scene):
    from vrlcl.experiments.geometry import transmittance
    ds, media = slab_scene
    rng = np.random.default_rng(5)
    n = 200
    a = np.stack([rng.uniform(-1.0, -0.2, n), rng.uniform(-1, 1, n), rng.uniform(-1, 1, n)], 1)
    b = np.stack([rng.uniform(4.6, 6.9, n), rng.uniform(-1, 1, n), rng.uniform(-1, 1, n)], 1)
    ref = np.array([_slab_reference(a[i], b[i], media) for i in range(n)])
    # forwards from vacuum; backwards from wherever b is (inside the sphere or vacuum)
    inside = np.linalg.norm(b - [5.5, 0, 0], axis=1) < 1.0
    # lines that graze the sphere have float32-sensitive chords: looser there
    u = (b - a) / np.linalg.norm(b - a, axis=1, keepdims=True)
    w = np.array([5.5, 0, 0]) - a
    dist = np.linalg.norm(w - (w * u).sum(1, keepdims=True) * u, axis=1)
    rtol = np.where(np.abs(dist - 1.0) < 0.05, 2e-2, 2e-3)[:, None]
    got = transmittance(dctx, ds, a, b, -1)
    assert np.all(np.abs(got - ref) <= rtol * ref + 1e-6)
    back = transmittance(dctx, ds, b, a, np.where(inside, 3, -1))
    assert np.all(np.abs(back - ref) <= rtol * ref + 1e-6)
    assert ref.min() < 0.2 and ref.max() < 1.0


def test_transmittance_start_inside_and_fast_path(dctx, slab_scene):
    from vrlcl.experiments.geometry import transmittance
    ds, media = slab_scene
    idx = {id(m): i for i, m in enumerate(ds.scene.media)}
    k1 = idx[id(media[1])]
    # inside slab 1, no surface in between: exp(-sigma_t * length)
    a = np.array([[1.1, 0.0, 0.0], [1.2, 1.0, -1.0]])
    b = np.array([[1.4, 0.3, 0.2], [1.05, -2.0, 3.0]])
    got = transmittance(dctx, ds, a, b, k1)
    L = np.linalg.norm(b - a, axis=1)
    assert np.allclose(got, np.exp(-media[1].sigma_t[None] * L[:, None]), rtol=1e-4)
    # from inside slab 1 out through its far face (x = 1.5), through slab 2, to x = 2.6
    got = transmittance(dctx, ds, [[1.25, 0, 0]], [[2.6, 0.1, 0]], k1)
    L = np.linalg.norm([1.35, 0.1, 0])
    ref = np.exp(-(media[1].sigma_t * 0.25 + media[2].sigma_t * 0.5) * L / 1.35)
    assert np.allclose(got[0], ref, rtol=1e-3)
    # the medium-less null quad at x = 2.75 does not change the medium
    got = transmittance(dctx, ds, [[2.6, 0, 0]], [[2.9, 0, 0]], k1)
    assert np.allclose(got[0], np.exp(-media[1].sigma_t * 0.3), rtol=1e-3)
    # vacuum segment with nothing in the way
    assert np.allclose(transmittance(dctx, ds, [[-3, 0, 0]], [[-1, 2, 0]], -1), 1.0)


def test_transmittance_blocked_by_surface(dctx, slab_scene):
    from vrlcl.experiments.geometry import transmittance
    ds, _ = slab_scene
    a = np.array([[-1.0, 0.0, 0.0], [6.0, 0.0, 0.0], [7.5, 0.0, 0.0], [6.9, 0.0, 0.0]])
    b = np.array([[8.0, 0.0, 0.0], [7.5, 0.1, 0.0], [-0.5, 0.0, 0.0], [6.99, 0, 0]])
    got = transmittance(dctx, ds, a, b, -1)
    assert np.all(got[:3] == 0.0)
    assert np.all(got[3] == 1.0)           # stops short of the wall: clear vacuum, exactly 1
