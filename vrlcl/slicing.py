"""Pixel slices and their representative rows (host side, numpy).

ALGORITHM.md §6 (slices) and §7 (representative pixels). numpy and numba, no OpenCL.

Slices [§6, ALVRL Preprocessor::getSlicesPQ]: every valid pixel gets the 6-D feature
q = (p, τ·n), τ = scene_diagonal/8 · curvature, from the first real surface hit of its
pixel-centre ray. A top-down kd partition pops the node whose 6-D bounding box has the largest
diagonal, splits it at the bbox midpoint of its largest-extent dimension (values > midpoint go
right, as in ALVRL) and pushes both halves, until there are `target` slices or the largest
diagonal is 0 (all remaining slices hold identical features). Every slice is non-empty.

Representatives [§7, ALVRL sampleRepresentativePixels]: per slice n_s = max(2, round(P_s/α)),
capped at P_s, drawn uniformly without replacement (compiled: a pass draws them for 65k pixels
in well under a millisecond). Pixels without a slice (-1) need no rows: the fallback clustering
(§11) uses all representative rows flattened with uniform λ.

α and the slice count are chosen by auto_alpha_slices (ALGORITHM.md C.3).
"""
import heapq

import numpy as np
from numba import njit

__all__ = ["build_slices", "slice_features", "RowSampler", "pick_representatives",
           "auto_alpha_slices"]


def slice_features(position, normal, scene_diagonal, curvature=0.5):
    """(P, 6) float64 features (p, τ·n) with τ = scene_diagonal/8 · curvature [§6.2]."""
    tau = float(scene_diagonal) / 8.0 * float(curvature)
    p = np.asarray(position, dtype=np.float64).reshape(-1, 3)
    n = np.asarray(normal, dtype=np.float64).reshape(-1, 3)
    return np.concatenate([p, tau * n], axis=1)


def build_slices(position, normal, valid, scene_diagonal, target=100, curvature=0.5):
    """Slice id per pixel: (P,) int32 in 0..S-1, -1 where `valid` is false (or the hit is not
    finite). S ≤ target; S < target only when fewer distinct features exist than `target`."""
    if int(target) < 1:
        raise ValueError("build_slices: target must be >= 1")
    q = slice_features(position, normal, scene_diagonal, curvature)
    ok = np.asarray(valid, dtype=bool).reshape(-1) & np.isfinite(q).all(axis=1)
    slice_id = np.full(q.shape[0], -1, dtype=np.int32)
    pix = np.flatnonzero(ok)
    if pix.size == 0:
        return slice_id
    q = q[pix]

    def node(idx):
        f = q[idx]
        lo, hi = f.min(axis=0), f.max(axis=0)
        ext = hi - lo
        return float(np.sqrt(ext @ ext)), idx, lo, hi

    # max-heap on the bbox diagonal; the counter keeps ties deterministic (first-made first)
    heap, count = [], 0
    diag, idx, lo, hi = node(np.arange(pix.size))
    heap.append((-diag, count, idx, lo, hi))
    while len(heap) < target and -heap[0][0] > 0:
        _, _, idx, lo, hi = heapq.heappop(heap)
        ext = hi - lo
        d = int(np.argmax(ext))
        mid = lo[d] + 0.5 * ext[d]
        right = q[idx, d] > mid
        if right.all():                      # mid rounded onto lo: only when hi is lo's next float
            right = q[idx, d] > lo[d]
        elif not right.any():                # mid rounded onto hi
            right = q[idx, d] >= hi[d]
        for part in (idx[~right], idx[right]):
            count += 1
            diag, sub, slo, shi = node(part)
            heapq.heappush(heap, (-diag, count, sub, slo, shi))

    # number the slices by their first pixel, so ids do not depend on heap order
    leaves = sorted((h[2] for h in heap), key=lambda ix: int(ix[0]))
    for s, ix in enumerate(leaves):
        slice_id[pix[ix]] = s
    return slice_id


@njit(cache=True)
def _sample_rows(pixels, starts, counts, seed):
    """counts[s] distinct pixels of every slice s (pixels[starts[s]:starts[s+1]]), uniform
    without replacement (a partial Fisher–Yates shuffle of a copy), ascending within a slice."""
    out = np.empty(counts.sum(), np.int32)
    pool = pixels.copy()
    state = np.uint64(seed)
    o = 0
    for s in range(counts.size):
        a, n = starts[s], starts[s + 1] - starts[s]
        for t in range(counts[s]):
            state += np.uint64(0x9E3779B97F4A7C15)          # splitmix64
            z = (state ^ (state >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
            z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
            z ^= z >> np.uint64(31)
            j = t + int((z >> np.uint64(11)) % np.uint64(n - t))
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

    def pick(self, alpha, rng):
        """(rows, row_slice, slice_sizes): rows (R,) int32 pixel indices, concatenated slice by
        slice (ascending pixel index inside a slice); row_slice (R,) int32 slice of each row;
        slice_sizes (S,) int64 P_s. n_s = max(2, round(P_s/alpha)) capped at P_s, uniform
        without replacement. Pixels with slice -1 get no rows: the fallback clustering (§11)
        uses all rows flattened with uniform λ."""
        if alpha <= 0:
            raise ValueError("pick_representatives: alpha must be > 0")
        n = np.minimum(np.maximum(2, np.floor(self.sizes / alpha + 0.5).astype(np.int64)), self.sizes)
        rows = _sample_rows(self.pixels, self.starts, n, int(rng.integers(0, 2 ** 63 - 1)))
        return rows, np.repeat(np.arange(n.size, dtype=np.int32), n), self.sizes


def pick_representatives(slice_id, alpha, rng, num_slices=None):
    """RowSampler(slice_id, num_slices).pick(alpha, rng) (a renderer keeps its RowSampler)."""
    return RowSampler(slice_id, num_slices).pick(alpha, rng)


# --- automatic α and slice count (ALGORITHM.md C.3) ----------------------------------------------
R_MIN = 8             # representative rows per slice: the cost estimate's variance falls like 1/R
PREP_BUDGET = 0.15    # matrix time at most this fraction of the gather's (with clustering and the
                      # representatives the preparation then stays under 20 % of a pass)
PILOT_SLICES = 100    # slices of the pilot pass that measures the clusters per pixel


def auto_alpha_slices(pixels, vrls, clusters, pair_cost_ratio, alpha=None, slices=None,
                      r_min=R_MIN, budget=PREP_BUDGET, max_slices=4096):
    """(α, S) by C.3's rule from the variance model's cost c = (N_prep + N_rend)·V [§11].

    N_prep = P·N/α pairs at ``pair_cost_ratio`` times the cost of a gather pair (K_matrix /
    K_gather samples), N_rend = P·k with k the ``clusters`` per pixel measured in a pilot pass.
    The matrix may cost ``budget`` of the gather: α ≥ N·ratio/(budget·k). Every slice needs
    ``r_min`` rows for its cost estimate, P_s/α ≥ r_min; within that, more slices are more
    local clusterings (lower V at the same pairs), so the budget goes to slices:
    S = P/(α·r_min). An explicit α or S is kept and the other follows: with an explicit S,
    α = min(α_budget, P/(S·r_min)), so that every slice still has r_min rows."""
    P, N = max(int(pixels), 1), max(int(vrls), 1)
    k = max(float(clusters), 1.0)
    if alpha is None:
        alpha = max(1.0, N * pair_cost_ratio / (budget * k))
        if slices is not None:
            alpha = max(1.0, min(alpha, P / (int(slices) * r_min)))
    if slices is None:
        slices = int(np.clip(round(P / (alpha * r_min)), 1, max_slices))
    return float(alpha), int(slices)
