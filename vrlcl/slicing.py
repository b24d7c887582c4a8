"""Pixel slices and their representative rows (host side, numpy).

ALGORITHM.md §6 (slices) and §7 (representative pixels). numpy and numba, no OpenCL.

Slices [§6, ALVRL Preprocessor::getSlicesPQ]: every valid pixel gets the 6-D feature
q = (p, τ·n), τ = scene_diagonal/8 · curvature, from the first real surface hit of its
pixel-centre ray (in a view that meets no surface, Renderer._choose_slices gives the first eye
segment's origin and direction instead). A top-down kd partition pops the node whose 6-D
bounding box has the largest diagonal, splits it at the bbox midpoint of its largest-extent
dimension (values > midpoint go right, as in ALVRL) and pushes both halves, until there are
`target` slices or the largest diagonal is 0 (all remaining slices hold identical features).
Every slice is non-empty.

Representatives [§7, ALVRL sampleRepresentativePixels]: per slice n_s = max(2, round(P_s/α)),
capped at P_s, drawn uniformly without replacement (compiled: a pass draws them for 65k pixels
in well under a millisecond). Pixels without a slice (-1) need no rows: the fallback clustering
(§11) uses all representative rows flattened with uniform λ.

α and the slice count are chosen with slicing_cost (ALGORITHM.md C.3): the variance model's
convergence constant of each candidate slicing, from one pilot matrix.
"""
import heapq

import numpy as np
from numba import njit

from .hostrng import next_u64

__all__ = ["build_slices", "build_slice_levels", "slice_features", "RowSampler",
           "pick_representatives", "slicing_candidates", "slicing_cost"]


def slice_features(position, normal, scene_diagonal, curvature=0.5):
    """(P, 6) float64 features (p, τ·n) with τ = scene_diagonal/8 · curvature [§6.2]."""
    tau = float(scene_diagonal) / 8.0 * float(curvature)
    p = np.asarray(position, dtype=np.float64).reshape(-1, 3)
    n = np.asarray(normal, dtype=np.float64).reshape(-1, 3)
    return np.concatenate([p, tau * n], axis=1)


def build_slices(position, normal, valid, scene_diagonal, target=100, curvature=0.5):
    """Slice id per pixel: (P,) int32 in 0..S-1, -1 where `valid` is false (or the hit is not
    finite). S ≤ target; S < target only when fewer distinct features exist than `target`."""
    return build_slice_levels(position, normal, valid, scene_diagonal, [target], curvature)[int(target)]


def build_slice_levels(position, normal, valid, scene_diagonal, targets, curvature=0.5):
    """build_slices for several targets in one partition: {target: slice id per pixel}. The
    kd partition is top-down, so the slices for a smaller target are unions of the slices for
    a larger one (each level is a prefix of the same split sequence)."""
    targets = sorted({int(t) for t in targets})
    if not targets or targets[0] < 1:
        raise ValueError("build_slices: target must be >= 1")
    q = slice_features(position, normal, scene_diagonal, curvature)
    ok = np.asarray(valid, dtype=bool).reshape(-1) & np.isfinite(q).all(axis=1)
    pix = np.flatnonzero(ok)
    out = {}

    def labels(heap):
        # number the slices by their first pixel, so ids do not depend on heap order
        slice_id = np.full(q.shape[0], -1, dtype=np.int32)
        for sl, ix in enumerate(sorted((h[2] for h in heap), key=lambda ix: int(ix[0]))):
            slice_id[pix[ix]] = sl
        return slice_id

    if pix.size == 0:
        return {t: np.full(q.shape[0], -1, dtype=np.int32) for t in targets}
    f = q[pix]

    def node(idx):
        lo, hi = f[idx].min(axis=0), f[idx].max(axis=0)
        ext = hi - lo
        return float(np.sqrt(ext @ ext)), idx, lo, hi

    # max-heap on the bbox diagonal; the counter keeps ties deterministic (first-made first)
    heap, count = [], 0
    diag, idx, lo, hi = node(np.arange(pix.size))
    heap.append((-diag, count, idx, lo, hi))
    for target in targets:
        while len(heap) < target and -heap[0][0] > 0:
            _, _, idx, lo, hi = heapq.heappop(heap)
            ext = hi - lo
            d = int(np.argmax(ext))
            mid = lo[d] + 0.5 * ext[d]
            right = f[idx, d] > mid
            if right.all():                  # mid rounded onto lo: only when hi is lo's next float
                right = f[idx, d] > lo[d]
            elif not right.any():            # mid rounded onto hi
                right = f[idx, d] >= hi[d]
            for part in (idx[~right], idx[right]):
                count += 1
                diag, sub, slo, shi = node(part)
                heapq.heappush(heap, (-diag, count, sub, slo, shi))
        out[target] = labels(heap)
    return out


@njit(cache=True)
def _sample_rows(pixels, starts, counts, seed):
    """counts[s] distinct pixels of every slice s (pixels[starts[s]:starts[s+1]]), uniform
    without replacement (a partial Fisher–Yates shuffle of a copy), ascending within a slice."""
    out = np.empty(counts.sum(), np.int32)
    pool = pixels.copy()
    state = np.empty(1, np.uint64)
    state[0] = np.uint64(seed)
    o = 0
    for s in range(counts.size):
        a, n = starts[s], starts[s + 1] - starts[s]
        for t in range(counts[s]):
            j = t + int((next_u64(state) >> np.uint64(11)) % np.uint64(n - t))
            pool[a + t], pool[a + j] = pool[a + j], pool[a + t]
        out[o:o + counts[s]] = np.sort(pool[a:a + counts[s]])
        o += counts[s]
    return out


class RowSampler:
    """Representative rows per slice [§7] for the slice_id of a render, laid out once."""

    def __init__(self, slice_id, num_slices=None):
        sid = np.asarray(slice_id).reshape(-1).astype(np.int64)
        S = int(sid.max()) + 1 if num_slices is None and sid.size else int(num_slices or 0)
        self.sizes = np.bincount(sid[sid >= 0], minlength=S).astype(np.int64)
        self.pixels = np.flatnonzero(sid >= 0)
        self.pixels = self.pixels[np.argsort(sid[self.pixels], kind="stable")].astype(np.int32)
        self.starts = np.concatenate([[0], np.cumsum(self.sizes)]).astype(np.int64)

    def pick_counts(self, counts, rng):
        """Like pick, with counts[s] rows of slice s (capped at P_s)."""
        n = np.minimum(np.asarray(counts, np.int64), self.sizes)
        rows = _sample_rows(self.pixels, self.starts, n, int(rng.integers(0, 2 ** 63 - 1)))
        return rows, np.repeat(np.arange(n.size, dtype=np.int32), n), self.sizes

    def pick(self, alpha, rng):
        """(rows, row_slice, slice_sizes): rows (R,) int32 pixel indices, concatenated slice by
        slice (ascending pixel index inside a slice); row_slice (R,) int32 slice of each row;
        slice_sizes (S,) int64 P_s. n_s = max(2, round(P_s/alpha)) capped at P_s, uniform
        without replacement. Pixels with slice -1 get no rows: the fallback clustering (§11)
        uses all rows flattened with uniform λ."""
        if alpha <= 0:
            raise ValueError("pick_representatives: alpha must be > 0")
        return self.pick_counts(np.maximum(2, np.floor(self.sizes / alpha + 0.5).astype(np.int64)), rng)


def pick_representatives(slice_id, alpha, rng, num_slices=None):
    """RowSampler(slice_id, num_slices).pick(alpha, rng) (a renderer keeps its RowSampler)."""
    return RowSampler(slice_id, num_slices).pick(alpha, rng)


# --- automatic α and slice count (ALGORITHM.md C.3) ----------------------------------------------
R_MIN = 8             # representative rows per slice: the cost estimate's variance falls like 1/R
MAX_SLICES = 128      # the finest slicing the pilot considers (its rows: 2·R_MIN per slice)


def slicing_candidates(pixels, r_min=R_MIN, max_slices=MAX_SLICES):
    """Slice counts 1, 2, 4, … whose pilot rows (2·R_MIN per slice) stay within a quarter of the
    pixels."""
    out = [1]
    while out[-1] * 2 <= max_slices and out[-1] * 2 * 2 * r_min * 4 <= pixels:
        out.append(out[-1] * 2)
    return out


def slicing_cost(A, xi2, rows, slice_id, num_vrls, rng, alpha=None, r_min=R_MIN, prep_cost=1.0,
                 kappa=1.0, near=None, **cluster_kw):
    """The convergence constant c = (N_prep·prep_cost + N_rend)·MSE [paper Eq. (1), §11] that
    rendering with the slicing ``slice_id`` would have, predicted from a pilot matrix (A, xi2) of
    the pixels ``rows`` (drawn uniformly). Each slice is clustered as a render would cluster it,
    on as many of its pilot rows as a render gives it (r_min, or P_s/alpha), and that
    clustering's variance [§8] is then measured on the slice's other pilot rows, which it did
    not see, by the debiased form of (3): E[Â²] = A² + ξ² and E[(ΣÂ)²] = (ΣA)² + Σξ². So a
    coarse slicing is not credited with the many rows the pilot happens to have, nor a fine
    one with fitting its own rows. The clusters cost as the render draws from them, with the
    defensive mixture of ``defensive`` (a cluster_pass keyword). ``near`` (R, N) bool: the pairs
    of a near field (vrl/near.h), which the clusters leave out and the gather evaluates exactly:
    they add their integration variance κξ² and their count to the work, and stay in V_trace.
    Returns (c, clusters per pixel)."""
    from .clustering import cluster_pass
    from .clustering.refine import PAIR_LANES, lane_work
    from .clustering.model import weights_from_g2
    S, N = int(slice_id.max()) + 1, int(num_vrls)
    A_all, xi2_all = np.asarray(A, np.float64), np.asarray(xi2, np.float64)
    near_xi2 = near_count = None
    if near is not None and near.any():
        near_xi2 = kappa * np.where(near, xi2, 0.0).sum(axis=1)
        near_count = near.sum(axis=1).astype(np.float64)
        A, xi2 = np.where(near, 0.0, A), np.where(near, 0.0, xi2)
    sizes = np.bincount(slice_id[slice_id >= 0], minlength=S)
    n = (np.minimum(sizes, r_min) if alpha is None else
         np.minimum(np.maximum(2, np.floor(sizes / alpha + 0.5)), sizes)).astype(np.int64)
    rho = n / np.maximum(sizes, 1)
    rs = slice_id[rows]
    m = np.bincount(rs, minlength=S)
    n_fit = np.minimum(n, np.maximum(1, m // 2))          # hold out at least half where few
    order = np.lexsort((rng.random(rs.size), rs))
    rank = np.arange(rs.size) - np.searchsorted(rs[order], rs[order])
    fit = np.zeros(rs.size, bool)
    fit[order[rank < n_fit[rs[order]]]] = True
    c = cluster_pass(A[fit], xi2[fit], rs[fit], sizes, N, rng=rng, need_fallback=False,
                     prep_cost=prep_cost, rho=rho, kappa=kappa,
                     near_counts=None if near_count is None else near_count[fit], **cluster_kw)
    A, xi2 = np.asarray(A, np.float64), np.asarray(xi2, np.float64)
    debiased = cluster_kw.get("debiased", False)
    K = c.clusters_per_slice[:S].astype(np.int64)
    Km = max(int(K.max(initial=0)), 1)
    # the cluster of every (slice, VRL), from the clustering's ranges of its permutation
    label = np.zeros((S, N), np.int64)
    pos = np.arange(N)
    for s_ in np.flatnonzero(K > 0).tolist():
        label[s_, c.perm[s_]] = np.searchsorted(c.bounds[s_, 1:K[s_] + 1], pos, side="right")

    def per_slice(mask, values, width=N):   # Σ over the rows in `mask` of each slice: (S, width)
        out = np.zeros((S, width))
        if mask.any():
            r, v = rs[mask], values[mask]
            o = np.argsort(r, kind="stable")
            r, v = r[o], v[o]
            first = np.flatnonzero(np.r_[True, r[1:] != r[:-1]])
            out[r[first]] = np.add.reduceat(v, first, axis=0)
        return out

    # column weights as the render draws them: from the fit rows, λ = 1/n_fit [§9]
    lam_f = 1.0 / np.maximum(np.bincount(rs[fit], minlength=S), 1)[:, None]
    a2f, xf = per_slice(fit, A * A) * lam_f, per_slice(fit, xi2) * lam_f
    w = weights_from_g2(a2f + ((kappa - 1.0) if debiased else kappa) * xf)
    # held-out rows (the fit rows where a slice has no other)
    held = ~fit
    held |= fit & (np.bincount(rs[held], minlength=S) == 0)[rs]
    me = np.bincount(rs[held], minlength=S)
    lam = 1.0 / np.maximum(me, 1)[:, None]
    Ae, re = A[held], rs[held]
    g2 = (per_slice(held, A * A) + (kappa - 1.0) * per_slice(held, xi2)) * lam
    Xi = per_slice(held, xi2) * lam
    # ‖S_C‖²_λ per cluster: S_iC = Σ_{l∈C} Â_il for every held-out row i of the slice
    idx = (np.arange(re.size)[:, None] * Km + label[re]).ravel()
    Sc = np.bincount(idx, Ae.ravel(), re.size * Km).reshape(re.size, Km)
    Sc2 = np.zeros((A.shape[0], Km))
    Sc2[held] = Sc * Sc
    s2 = per_slice(held, Sc2, Km) * lam
    flat = (np.arange(S)[:, None] * Km + label).ravel()

    def per_cluster(v):
        return np.bincount(flat, v.ravel(), S * Km).reshape(S, Km)
    # each VRL's draw probability in its cluster, the defensive mixture as the render draws
    # [C.2]: p_l = (1 − ε) w_l/W_C + ε/|C| (1 for a singleton); a cluster costs Σ g²/p − ‖S‖²
    eps = float(cluster_kw.get("defensive", 0.0))
    W_c = np.take_along_axis(per_cluster(w), label, axis=1)
    n_c = np.take_along_axis(per_cluster(np.ones((S, N))), label, axis=1)
    p = np.where(n_c > 1, (1.0 - eps) * w / np.where(W_c > 0, W_c, 1.0) + eps / n_c, 1.0)
    cost = per_cluster(g2 / p) - s2 + per_cluster(Xi)
    # V_trace (4) on the held-out rows, of every VRL, near ones too
    Aa = A_all[held]
    dev = Aa - Aa.mean(axis=1, keepdims=True)
    row = ((N / (N - 1.0) * (dev * dev).sum(axis=1) - xi2_all[held].sum(axis=1)) if N >= 2
           else np.zeros(re.size))
    v_trace = np.maximum(np.bincount(re, row, S) * lam[:, 0], 0.0)
    V = np.where(me > 0, v_trace + cost.sum(axis=1), 0.0)
    # a pixel's gather work: its K draws and near pairs in lanes (refine.gather_work), the mean
    # over the slice's rows
    n_i = K[rs] + (np.zeros(rs.size) if near_count is None else near_count)
    gather = lane_work(n_i, float(cluster_kw.get("lane_cost", 0.0)), PAIR_LANES)
    per_pixel = N * rho * prep_cost + np.where(m > 0, np.bincount(rs, gather, S) / np.maximum(m, 1), K)
    if near_xi2 is not None:          # the near pairs: exact, every pass (mean over the slice's rows)
        V = V + np.where(me > 0, np.bincount(re, near_xi2[held], S) * lam[:, 0], 0.0)
    work = float(np.sum(sizes * per_pixel))
    mse = float(np.sum(sizes * V) / max(sizes.sum(), 1))
    return work * mse, float(np.sum(sizes * K) / max(sizes.sum(), 1))
