"""Pixel slices and their representative rows (host side, numpy).

ALGORITHM.md §6 (slices) and §7 (representative pixels). Pure numpy, no OpenCL.

Slices [§6, ALVRL Preprocessor::getSlicesPQ]: every valid pixel gets the 6-D feature
q = (p, τ·n), τ = scene_diagonal/8 · curvature, from the first real surface hit of its
pixel-centre ray. A top-down kd partition pops the node whose 6-D bounding box has the largest
diagonal, splits it at the bbox midpoint of its largest-extent dimension (values > midpoint go
right, as in ALVRL) and pushes both halves, until there are `target` slices or the largest
diagonal is 0 (all remaining slices hold identical features). Every slice is non-empty.

Representatives [§7, ALVRL sampleRepresentativePixels]: per slice n_s = max(2, round(P_s/α)),
capped at P_s, drawn uniformly without replacement. Pixels without a slice (-1) need no rows:
the fallback clustering (§11) uses all representative rows flattened with uniform λ. Optionally
(`fallback_alpha`) they get rows of their own, marked with row slice -1, which only the fallback
uses.
"""
import heapq

import numpy as np

__all__ = ["build_slices", "slice_features", "pick_representatives", "fallback_rows"]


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


def pick_representatives(slice_id, alpha, rng, num_slices=None, fallback_alpha=None):
    """Representative rows per slice [§7].

    Returns (rows, row_slice, slice_sizes): rows (R,) int32 pixel indices, concatenated slice by
    slice (ascending pixel index inside a slice); row_slice (R,) int32 slice of each row;
    slice_sizes (S,) int64 pixel count P_s per slice. n_s = max(2, round(P_s/alpha)) capped at
    P_s, uniform without replacement. With `fallback_alpha`, pixels with slice -1 also get
    max(2, round(P_-1/fallback_alpha)) rows, appended last with row_slice -1 (used by the
    fallback clustering only).
    """
    if alpha <= 0:
        raise ValueError("pick_representatives: alpha must be > 0")
    sid = np.asarray(slice_id).reshape(-1).astype(np.int64)
    S = int(sid.max()) + 1 if num_slices is None and sid.size else int(num_slices or 0)
    sizes = np.bincount(sid[sid >= 0], minlength=S).astype(np.int64)
    n_rep = np.minimum(np.maximum(2, np.floor(sizes / alpha + 0.5).astype(np.int64)), sizes)

    groups = [(sid >= 0, sid, n_rep)]
    if fallback_alpha is not None and (sid < 0).any():
        p_fb = int((sid < 0).sum())
        groups.append((sid < 0, np.zeros_like(sid), np.array([min(p_fb, max(2, int(p_fb / fallback_alpha + 0.5)))])))

    rows, row_slice = [], []
    for mask, key, counts in groups:
        pix = np.flatnonzero(mask)
        k = key[pix]
        # a random key per pixel; within a slice the first n_s by key are a uniform subset
        order = np.lexsort((rng.random(pix.size), k))
        pix, k = pix[order], k[order]
        start = np.searchsorted(k, np.arange(counts.size))
        rank = np.arange(pix.size) - start[k]
        keep = rank < counts[k]
        pix, k = pix[keep], k[keep]
        order = np.lexsort((pix, k))
        rows.append(pix[order])
        row_slice.append(k[order] if len(rows) == 1 else np.full(order.size, -1))
    return (np.concatenate(rows).astype(np.int32), np.concatenate(row_slice).astype(np.int32), sizes)


def fallback_rows(row_slice):
    """Row positions (into the R rows) that the fallback clustering uses: all of them, flattened
    with uniform λ [§11]. Pixels with slice -1 need no rows of their own."""
    return np.arange(np.asarray(row_slice).size, dtype=np.int32)
