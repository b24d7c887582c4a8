"""The representatives' draw variance, computed rather than sampled (``vrlcl bench variance``).

A clustered pixel i sums, over the clusters C of its slice, one representative r ~ p_l with
weight 1/p_r times a fresh estimate F̂_ir [§9, C.2]. Given the pass' VRLs and clusters, the
variance that this draw adds is, exactly,

    V_draw,i(ε) = Σ_C [ Σ_{l∈C} (A_il² + κξ²_il) / p_l(ε) − (Σ_{l∈C} A_il)² ],
    p_l(ε) = (1 − ε) w_l / W_C + ε / |C|                       (the defensive mixture),

with κξ² the gather's per-pair integration variance. Rare draws of a VRL that a pixel sees
brightly but its slice's rows did not (tiny w_l, weight W_C/w_l) make a pass' images
heavy-tailed, so the variance of a few passes' images cannot compare two ε: most renders never
draw the VRL that carries the variance. This measures it instead. Per pass, a second sample
matrix of *every* pixel against the pass' VRLs (its own random numbers, K = k_vv + k_vs) gives
unbiased estimates of the terms: E[Â² + (κ−1)ξ̂²] = A² + κξ² and E[(ΣÂ)² − Σξ̂²] = (ΣA)². The
same clusters and the same Â serve every ε, so the comparison is paired. V_trace, the variance
of the unclustered sum over the VRLs themselves (model (4), per pixel), is added to give the
pass' variance; the draw does not change the gather's cost, so the ratio of pass variances is
the ratio of wall × variance. With a near field (vrl/near.h) the near pairs are outside the
clusters: they add only their own integration variance κξ².
"""
import numpy as np

FULL_MATRIX_PASS = 0x40000000       # pass-index offset of the full matrices' random numbers


def _entry_variance(A, xi2, kappa, perm, bounds, K, w, eps_list):
    """V_draw per pixel (rows of A) and ε, for one entry's clusters. Returns (len(eps), rows)."""
    N = A.shape[1]
    cid = np.empty(N, np.int64)
    size = np.diff(bounds[:K + 1])
    for t in range(K):
        cid[perm[bounds[t]:bounds[t + 1]]] = t
    W = np.bincount(cid, weights=w, minlength=K)
    m2 = A * A + (kappa - 1.0) * xi2                 # estimates A² + κξ²
    S = np.zeros((A.shape[0], K))
    X = np.zeros((A.shape[0], K))
    np.add.at(S.T, cid, A.T)
    np.add.at(X.T, cid, xi2.T)
    s2 = (S * S - X).sum(axis=1)                     # estimates Σ_C (Σ_{l∈C} A)²
    out = np.empty((len(eps_list), A.shape[0]))
    single = size[cid] == 1
    for j, eps in enumerate(eps_list):
        p = np.where(single, 1.0, (1.0 - eps) * w / W[cid] + eps / size[cid])
        out[j] = m2 @ (1.0 / p) - s2
    return out


def pixel_trace_variance(A, xi2):
    """V_trace per pixel (model (4) with one row): the unclustered sum's variance over VRLs."""
    N = A.shape[1]
    dev = A - A.mean(axis=1, keepdims=True)
    return N / (N - 1.0) * (dev * dev).sum(axis=1) - xi2.sum(axis=1)


def draw_variance(renderer, eps_list, passes=4):
    """Render ``passes`` passes with ``renderer`` (adaptive or fixed, VRL layer), after one
    uncounted warm-up pass, and measure, per pass, the image-mean V_draw(ε) for every ε in
    ``eps_list`` and V_trace on that pass' clusters.
    Returns {"eps", "v_draw" (passes × ε), "v_trace" (passes,), "v_int_unclustered" (passes,),
    "peak_share" (passes × ε: the largest pixel's share of the image's V_draw), "work" (passes,:
    the pass' pairs, a matrix pair counted as prep_cost gather pairs), "wall" (passes,: its
    seconds), "unclustered_work" (passes,: N × the pixels with work)}. The full matrices are not
    part of a pass and are in neither."""
    r = renderer
    s = r.settings
    P = r.width * r.height
    pixels = np.arange(P, dtype=np.int32)
    entry = np.where(r.slice_id.reshape(-1) >= 0, r.slice_id.reshape(-1), r.num_slices)
    r.render_pass()                 # warm-up, not measured: a first launch may compile kernels
    v_draw, v_trace, v_unc, peak, work, wall, work_unc = [], [], [], [], [], [], []
    for _ in range(passes):
        k = r.film.passes
        st = r.render_pass()
        c = r.last_clustering
        if c is None or st.vrls < 2:
            continue
        N = st.vrls
        A, xi2, nearness = r.matrix.evaluate(r._vrl_buf, N, pixels, s.seed, FULL_MATRIX_PASS + k,
                                             s.k_vv, s.k_vs, r.near.geometry)
        A, xi2 = A.astype(np.float64), xi2.astype(np.float64)
        bad = ~(np.isfinite(A) & np.isfinite(xi2))
        A[bad], xi2[bad] = 0.0, 0.0
        near = nearness < r.near_field ** 2     # evaluated exactly: only their own noise
        A_far, xi2_far = np.where(near, 0.0, A), np.where(near, 0.0, xi2)
        per_pixel = np.zeros((len(eps_list), P))
        for e in np.unique(entry).tolist():
            idx = np.flatnonzero(entry == e)
            Kc = int(c.clusters_per_slice[e])
            if Kc == 0:
                continue
            per_pixel[:, idx] = _entry_variance(A_far[idx], xi2_far[idx], r.kappa, c.perm[e],
                                                c.bounds[e], Kc, c.weights[e], eps_list)
        per_pixel += r.kappa * np.where(near, xi2, 0.0).sum(axis=1)
        v_draw.append(per_pixel.mean(axis=1))
        work.append(st.n_prep * r.prep_cost + st.n_rend)
        wall.append(st.wall)
        work_unc.append(N * int(r.eye.gather_mask().sum()))
        peak.append(per_pixel.max(axis=1) / np.maximum(per_pixel.sum(axis=1), 1e-300))
        v_trace.append(float(np.maximum(pixel_trace_variance(A, xi2), 0.0).mean()))
        v_unc.append(float(r.kappa * xi2.sum(axis=1).mean()))
    return {"eps": list(map(float, eps_list)), "v_draw": np.array(v_draw), "v_trace": np.array(v_trace),
            "v_int_unclustered": np.array(v_unc), "peak_share": np.array(peak),
            "work": np.array(work), "wall": np.array(wall), "unclustered_work": np.array(work_unc)}


def expected_efficiency(scene_factory, eps_list, passes=3, seeds=2, device=None, **settings):
    """Per ε, the expected per-pass variance V_pass = V_draw + V_trace (image mean, from
    :func:`draw_variance`, ``seeds`` renders × ``passes`` passes, default settings otherwise)
    and the expected convergence constants c = pairs × V_pass and wall × V_pass, beside an
    unclustered render's (V_trace + κΣξ², N pairs per pixel with work, its pass seconds timed
    in the same run): ``vrlcl bench variance``. ``scene_factory()`` makes a fresh scene. Returns
    {"rows": [{eps, v_draw, v_pass, c_pairs, c_wall, speedup_pairs, speedup_wall}], "unclustered":
    {...}, "runs": [draw_variance results], "slicing": [each render's slicing_info]}."""
    from ..integrator import Renderer, Settings
    runs, slicings = [], []
    for k in range(seeds):
        r = Renderer(scene_factory(), Settings(seed=k, components=("vrl",), **settings), device=device)
        runs.append(draw_variance(r, eps_list, passes=passes))
        slicings.append(r.slicing_info)
    cat = {key: np.concatenate([x[key] for x in runs]) for key in
           ("v_draw", "v_trace", "v_int_unclustered", "work", "wall", "unclustered_work")}
    u = Renderer(scene_factory(), Settings(seed=0, method="unclustered", components=("vrl",),
                                           gather_k=settings.get("gather_k", 1)), device=device)
    u.render_pass()                                     # warm-up: first-launch compiles
    u_wall = float(np.median([u.render_pass().wall for _ in range(2)]))
    v_u = cat["v_trace"] + cat["v_int_unclustered"]
    c_u_pairs = float(np.mean(cat["unclustered_work"] * v_u))
    c_u_wall = float(u_wall * np.mean(v_u))
    rows = []
    for j, e in enumerate(eps_list):
        v = cat["v_draw"][:, j] + cat["v_trace"]
        c_pairs, c_wall = float(np.mean(cat["work"] * v)), float(np.mean(cat["wall"] * v))
        rows.append({"eps": float(e), "v_draw": float(cat["v_draw"][:, j].mean()),
                     "v_pass": float(v.mean()), "c_pairs": c_pairs, "c_wall": c_wall,
                     "speedup_pairs": c_u_pairs / c_pairs, "speedup_wall": c_u_wall / c_wall,
                     "per_pass_gain": (cat["v_draw"][:, 0] + cat["v_trace"]) / v})
    return {"rows": rows, "runs": runs, "slicing": slicings,
            "unclustered": {"v_pass": float(v_u.mean()), "c_pairs": c_u_pairs, "c_wall": c_u_wall,
                            "wall": u_wall, "work": float(cat["unclustered_work"].mean())},
            "v_trace": float(cat["v_trace"].mean())}
