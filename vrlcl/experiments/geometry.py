"""Geometry benchmarks: BVH build time and closest-hit / shadow ray rates with one incoherent ray
per work-item (kernels/tests/geometry_test.cl), for ``vrlcl bench``.

    from vrlcl.cl import DeviceContext
    from vrlcl.experiments.geometry import benchmark_rays, icosphere_triangles
    print(benchmark_rays(DeviceContext(), icosphere_triangles(5), 1 << 20))

Rays: origins uniform in the mesh's bounding box, directions uniform on the sphere (closest hit,
tmax = inf); shadow rays connect two uniform points of the box (tmax = 1 along d = p1 - p0).
"""
import time

import numpy as np
import pyopencl as cl

from ..bvh import build_bvh


def icosphere_triangles(subdivisions=5):
    """(T, 3, 3) triangles of a unit icosphere: 20·4^s triangles (s = 5: 20480)."""
    import trimesh
    m = trimesh.creation.icosphere(subdivisions=subdivisions)
    return np.asarray(m.vertices)[np.asarray(m.faces)]


def bumpy_sphere_triangles(subdivisions=5, amplitude=0.35, frequency=6.0):
    """A non-convex test mesh: an icosphere with radius 1 + a·sin(fx)·sin(fy)·sin(fz) (many
    overlapping layers along most rays, unlike the plain sphere)."""
    import trimesh
    m = trimesh.creation.icosphere(subdivisions=subdivisions)
    v = np.asarray(m.vertices)
    r = 1.0 + amplitude * np.sin(frequency * v[:, 0]) * np.sin(frequency * v[:, 1]) * np.sin(frequency * v[:, 2])
    return (v * r[:, None])[np.asarray(m.faces)]


def mesh_scene(triangles):
    """A model.Scene holding one diffuse mesh (for benchmarks and tests)."""
    from ..scene import model
    tri = np.asarray(triangles, dtype=np.float64).reshape(-1, 3, 3)
    verts = tri.reshape(-1, 3)
    faces = np.arange(len(verts)).reshape(-1, 3)
    cam = model.Camera(np.eye(4), 45.0)
    return model.Scene([model.Shape("mesh", model.Bsdf("diffuse"), vertices=verts, faces=faces)], cam)


def random_rays(lo, hi, n, seed=0):
    """(closest rays, shadow rays): float32 (n, 8) arrays in geometry_test.cl's ray layout."""
    rng = np.random.default_rng(seed)
    lo, hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
    o = lo + (hi - lo) * rng.random((n, 3))
    v = rng.normal(size=(n, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    rays = np.zeros((n, 8), np.float32)
    rays[:, 0:3] = o
    rays[:, 3] = np.inf
    rays[:, 4:7] = v
    p1 = lo + (hi - lo) * rng.random((n, 3))
    shadow = np.zeros((n, 8), np.float32)
    shadow[:, 0:3] = o
    shadow[:, 3] = 1.0
    shadow[:, 4:7] = p1 - o
    return rays, shadow


def _program(dctx):
    return dctx.program("tests/geometry_test.cl")


def _in(dctx, a):
    a = np.ascontiguousarray(a)
    return cl.Buffer(dctx.ctx, cl.mem_flags.READ_ONLY | cl.mem_flags.COPY_HOST_PTR, hostbuf=a)


def trace_closest(dctx, ds, rays):
    """Closest hits of ``rays`` (n, 8) on DeviceScene ``ds``: (t (-1 = miss), shape, prim slot,
    normal (n, 3))."""
    n = len(rays)
    q = dctx.queue
    out = [np.empty(n, np.float32), np.empty(n, np.int32), np.empty(n, np.int32),
           np.empty((n, 4), np.float32)]
    bufs = [cl.Buffer(dctx.ctx, cl.mem_flags.WRITE_ONLY, max(4, a.nbytes)) for a in out]
    _program(dctx).closest_hits(q, (max(1, n),), None, *ds.args(),
                                _in(dctx, np.asarray(rays, np.float32)), np.int32(n), *bufs)
    for a, b in zip(out, bufs):
        cl.enqueue_copy(q, a, b)
    return out[0], out[1], out[2], out[3][:, :3]


def trace_any(dctx, ds, rays):
    """Occlusion (0/1 per ray) of ``rays`` (n, 8) with t in (0, tmax)."""
    n = len(rays)
    out = np.empty(n, np.int32)
    b = cl.Buffer(dctx.ctx, cl.mem_flags.WRITE_ONLY, max(4, out.nbytes))
    _program(dctx).any_hits(dctx.queue, (max(1, n),), None, *ds.args(),
                            _in(dctx, np.asarray(rays, np.float32)), np.int32(n), b)
    cl.enqueue_copy(dctx.queue, out, b)
    return out


def transmittance(dctx, ds, p_from, p_to, medium):
    """shadow_transmittance for segments p_from[i] -> p_to[i] (n, 3) starting in medium[i]:
    (n, 3) RGB."""
    p_from, p_to = np.asarray(p_from), np.asarray(p_to)
    n = len(p_from)
    seg = np.zeros((n, 8), np.float32)
    seg[:, 0:3] = p_from
    seg[:, 4:7] = p_to
    med = np.broadcast_to(np.asarray(medium, np.int32), (n,)).copy()
    out = np.empty((n, 4), np.float32)
    b = cl.Buffer(dctx.ctx, cl.mem_flags.WRITE_ONLY, max(16, out.nbytes))
    _program(dctx).transmittances(dctx.queue, (max(1, n),), None, *ds.args(), _in(dctx, seg),
                                  _in(dctx, med), np.int32(n), b)
    cl.enqueue_copy(dctx.queue, out, b)
    return out[:, :3]


def mesh_rays(triangles, n_rays=1 << 20, seed=0):
    """:func:`random_rays` over the bounding box of ``triangles`` (as float32, as the device
    holds them): the rays of :func:`benchmark_rays`, to hand the same ones to another tracer."""
    v = np.asarray(triangles, np.float32).reshape(-1, 3)
    return random_rays(v.min(0), v.max(0), n_rays, seed)


def benchmark_rays(dctx, triangles, n_rays=1 << 20, seed=0, repeats=3, rays=None):
    """Build the BVH over ``triangles`` and time closest-hit and shadow rays: ``rays`` =
    (closest, shadow) arrays ((n, 8), :func:`random_rays` layout), else :func:`random_rays` over
    the mesh's bounding box. Returns a dict: ``build_seconds``, ``closest_rays_per_s``,
    ``shadow_rays_per_s`` (best of ``repeats`` launches, after a warm-up; ``seconds`` holds
    each launch's time), ``hit_fraction``, ``occluded_fraction``, sizes."""
    from ..scene.device import DeviceScene
    t0 = time.perf_counter()
    ds = DeviceScene(dctx, mesh_scene(triangles))
    build = ds.bvh.build_seconds
    prg = dctx.program("tests/geometry_test.cl")
    k_closest, k_any = prg.closest_hits, prg.any_hits
    tri = ds.triangles
    lo, hi = tri.reshape(-1, 3).min(0), tri.reshape(-1, 3).max(0)
    if rays is None:
        rays, shadow = random_rays(lo, hi, n_rays, seed)
    else:
        rays, shadow = (np.ascontiguousarray(a, np.float32) for a in rays)
        n_rays = len(rays)
        assert len(shadow) == n_rays, "as many shadow rays as closest-hit rays"
    mf = cl.mem_flags
    ctx, q = dctx.ctx, dctx.queue
    rb = cl.Buffer(ctx, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=rays)
    sb = cl.Buffer(ctx, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=shadow)
    ot = cl.Buffer(ctx, mf.WRITE_ONLY, 4 * n_rays)
    osh = cl.Buffer(ctx, mf.WRITE_ONLY, 4 * n_rays)
    op = cl.Buffer(ctx, mf.WRITE_ONLY, 4 * n_rays)
    on = cl.Buffer(ctx, mf.WRITE_ONLY, 16 * n_rays)
    oa = cl.Buffer(ctx, mf.WRITE_ONLY, 4 * n_rays)
    args = ds.args()
    n = np.int32(n_rays)

    def timed(fn):
        fn(); q.finish()
        ts = []
        for _ in range(repeats):
            t = time.perf_counter(); fn(); q.finish()
            ts.append(time.perf_counter() - t)
        return ts

    tsc = timed(lambda: k_closest(q, (n_rays,), None, *args, rb, n, ot, osh, op, on))
    tsa = timed(lambda: k_any(q, (n_rays,), None, *args, sb, n, oa))
    tc, ta = min(tsc), min(tsa)
    t_out = np.empty(n_rays, np.float32); cl.enqueue_copy(q, t_out, ot)
    a_out = np.empty(n_rays, np.int32); cl.enqueue_copy(q, a_out, oa)
    return {
        "triangles": int(len(tri)), "rays": int(n_rays), "device": dctx.description,
        "build_seconds": build, "setup_seconds": time.perf_counter() - t0,
        "nodes": ds.bvh.num_nodes, "blocks": ds.bvh.num_blocks, "sah": ds.bvh.stats.get("sah"),
        "closest_rays_per_s": n_rays / tc, "shadow_rays_per_s": n_rays / ta,
        "hit_fraction": float((t_out >= 0).mean()), "occluded_fraction": float(a_out.mean()),
        "seconds": {"closest": tsc, "shadow": tsa},
    }


def traversal_stats(dctx, triangles, n_rays=1 << 16, seed=0):
    """Mean node and block (4-triangle) tests per ray, closest-hit and shadow, on the rays of
    :func:`benchmark_rays` (a build-quality measure that does not depend on machine load)."""
    from ..scene.device import DeviceScene
    ds = DeviceScene(dctx, mesh_scene(triangles))
    k = dctx.program("tests/geometry_test.cl", options=("-DBVH_STATS",)).traversal_stats
    tri = ds.triangles
    rays, shadow = random_rays(tri.reshape(-1, 3).min(0), tri.reshape(-1, 3).max(0), n_rays, seed)
    st = np.empty(2 * n_rays, np.int32)
    sb = cl.Buffer(dctx.ctx, cl.mem_flags.WRITE_ONLY, st.nbytes)
    out = {}
    for name, r, any_ in (("closest", rays, 0), ("shadow", shadow, 1)):
        k(dctx.queue, (n_rays,), None, *ds.args(), _in(dctx, r), np.int32(n_rays), np.int32(any_), sb)
        cl.enqueue_copy(dctx.queue, st, sb)
        m = st.reshape(-1, 2).mean(axis=0)
        out[name + "_nodes_per_ray"], out[name + "_blocks_per_ray"] = float(m[0]), float(m[1])
    return out


def benchmark_build(n_triangles=1_000_000, seed=0):
    """Build time (s) of a BVH over ``n_triangles`` (a subdivided icosphere, cut to size)."""
    s = 0
    while 20 * 4 ** s < n_triangles:
        s += 1
    tri = icosphere_triangles(s)[:n_triangles]
    b = build_bvh(tri)
    return {"triangles": len(tri), "build_seconds": b.build_seconds, "nodes": b.num_nodes,
            "blocks": b.num_blocks, **b.stats}


if __name__ == "__main__":
    from ..cl import DeviceContext
    d = DeviceContext()
    print(benchmark_rays(d, icosphere_triangles(5), 1 << 20))
    print(benchmark_build())
