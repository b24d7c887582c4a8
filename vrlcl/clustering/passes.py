"""One pass' clustering [§9–§12]: every slice refined (adaptive or fixed β), the fallback, and
the CSR lists the gather kernel reads. The arithmetic is in refine.py (compiled, float64)."""
import time
from dataclasses import dataclass, field

import numpy as np

from . import refine as rf
from ..hostrng import stream
from .model import FLOOR

FALLBACK_UNDERSAMPLING = 5    # fallback clustering target N/5 [§11, ALVRL fallBackUndersampling]
PATIENCE = 4                  # splits in a row without a better c before the refinement stops


def _seed(rng):
    return int(rng.integers(0, 2 ** 63 - 1))


@dataclass
class Refinement:
    """A refined clustering of one local matrix."""
    clusters: list                  # arrays of VRL indices
    U: np.ndarray                   # per cluster V_clust part
    I: np.ndarray                   # per cluster V_int part
    c_trace: list = field(default_factory=list)   # c(K) for K = K0, K0+1, … as evaluated
    K0: int = 0                     # clusters in the initial state

    @property
    def K(self):
        return len(self.clusters)


def _refine_local(local, zero_mask, rho, rng, mode, target, early_exit, patience=0, work=None):
    N = local.N
    work = np.arange(N + 2, dtype=np.float64) if work is None else np.asarray(work, np.float64)
    perm, bounds = np.empty(N, np.int64), np.empty(N + 2, np.int64)
    cost, I, trace = np.empty(N + 1), np.empty(N + 1), np.empty(N + 2)
    K, _, _, _, K0, nt = rf.refine(
        local.B, local.w, local.q, local.x, local.e, local.inv, local.Xi,
        np.asarray(zero_mask, bool), float(N * rho), work, float(local.v_trace), mode, int(target),
        bool(early_exit), int(patience), stream(_seed(rng), 0), perm, bounds, cost, I, trace)
    return Refinement(clusters=[perm[a:b].astype(np.int32) for a, b in zip(bounds[:K], bounds[1:K + 1])],
                      U=cost[:K] - I[:K], I=I[:K].copy(),
                      c_trace=trace[:nt].tolist() if mode == rf.ADAPTIVE else [], K0=int(K0))


def refine_adaptive(local, zero_mask, rho, rng, early_exit=True, patience=0, work=None):
    """Split until the minimum of c = (Nρ + work[K])(V_trace + Σ U+I) is found [§11] and
    return the best state (a LocalMatrix's clustering). `early_exit=False` splits to
    singletons; `patience` > 0 also stops after that many splits without a better c
    (cluster_pass uses PATIENCE); `work` (N + 2,): a pixel's gather cost per K
    (refine.gather_work; default K)."""
    return _refine_local(local, zero_mask, rho, rng, rf.ADAPTIVE, 0, early_exit, patience, work)


def refine_fixed(local, zero_mask, target, rng):
    """Pop and split until `target` clusters exist or none can be split [§11 fixed / fallback]."""
    return _refine_local(local, zero_mask, 0.0, rng, rf.FIXED, target, False)


@dataclass
class Clustering:
    """Result of cluster_pass: a CSR list per slice for the gather kernel, plus estimates.

    Entry s < S is slice s, entry S the fallback (pixels with slice -1). Per-entry arrays
    (clusters_per_slice … n_rend_per_pixel) have S+1 entries, the last for the fallback. The
    estimates are λ-weighted per-row means over the entry's representative rows; c is
    (Nρ + K)·V (paper Eq. (1) divided by P²). Slices without rows copy the fallback's list
    and draw (their estimates are 0: nothing was measured); slices whose rows saw nothing get
    one cluster of every VRL (see cluster_pass).
    """
    offsets: np.ndarray             # (S+2,) int32
    vrl: np.ndarray                 # (E,) int32 representative VRL per entry
    weight: np.ndarray              # (E,) float32 W_C / w_rep (1 for singletons)
    clusters_per_slice: np.ndarray  # (S+1,) int32
    c: np.ndarray                   # (S+1,) float64
    v_trace: np.ndarray
    v_clust: np.ndarray
    v_int: np.ndarray
    v_unc: np.ndarray               # V_trace + V_int^unc (the unclustered variance)
    n_prep: np.ndarray              # (S+1,) int64 pair evaluations in preprocessing, N·R_s
    n_rend_per_pixel: np.ndarray    # (S+1,) int32 pair evaluations per pixel = K
    used_fallback: np.ndarray       # (S,) bool: slices without rows, given the fallback
    zero_vrls: np.ndarray           # VRLs with Â = ξ̂² = 0 on every row (the zero cluster)
    perm: np.ndarray                # (S+1, N) per entry a permutation of the VRLs ...
    bounds: np.ndarray              # (S+1, N+2) ... whose ranges bounds[s, t:t+2] are the clusters
    method: str = "adaptive"
    n_nonfinite: int = 0            # non-finite matrix entries, set to 0 for the clustering only
    seconds: float = 0.0            # host time of cluster_pass
    weights: np.ndarray = None      # (S+1, N) per entry the column weights its draw used [§9]

    @property
    def num_slices(self):
        return len(self.offsets) - 2

    def entries(self, s):
        """(vrl, weight) of slice s (s = num_slices for the fallback)."""
        a, b = self.offsets[s], self.offsets[s + 1]
        return self.vrl[a:b], self.weight[a:b]

    @property
    def clusters(self):
        """Per entry the list of its clusters (int32 arrays of VRL indices); built on demand."""
        out = []
        for s, K in enumerate(self.clusters_per_slice.tolist()):
            b = self.bounds[s]
            out.append([self.perm[s, b[t]:b[t + 1]].astype(np.int32) for t in range(K)])
        return out


def cluster_pass(A, xi2, rows_slice, slice_sizes, num_vrls, method="adaptive", beta=None,
                 rng=None, debiased=False, floor=FLOOR, fallback_undersampling=FALLBACK_UNDERSAMPLING,
                 need_fallback=True, kappa=1.0, patience=PATIENCE, prep_cost=1.0, rho=None,
                 defensive=0.0, near_counts=None, lane_cost=0.0):
    """Cluster the VRLs of one pass, per slice, and draw the representatives [§9–§12].

    A, xi2: (R, N) Â and ξ̂² of the representative rows (any float dtype; converted to float64).
    rows_slice: (R,) slice per row (-1: a row used by the fallback only). slice_sizes: (S,) P_s.
    method: "adaptive" (§11), "fixed" (N/β clusters per slice), "unclustered" (identity).
    need_fallback=False (no pixel without a slice has gather work in this pass) builds the
    fallback only if a slice needs it; otherwise its list is left empty. kappa = K_matrix /
    K_gather: the gather's integration variance relative to the matrix entries' (§5, C.4).
    prep_cost: the cost of a matrix pair in gather pairs (K_matrix / K_gather samples), so that
    c = (N_prep·prep_cost + N_rend)·V counts what the passes spend [§11]. rho: (S,) the pixel
    undersampling ρ_s = n_s/P_s to cost the matrix with, where it differs from these rows'
    (the pilot that chooses the slicing costs each candidate at the rows it would use).
    defensive: ε of the representatives' defensive mixture, p_l = (1 − ε) w_l/W_C + ε/|C| [C.2],
    for every cluster of the pass (0: the paper's p_l = w_l/W_C).
    near_counts: (R,) the near-field pairs of each row (vrl/near.h; their A and ξ² already
    zero), which the gather evaluates beside the clusters' draws; lane_cost: what a batch of
    PAIR_LANES gather lanes costs beyond its pairs' own work, per PAIR_LANES pairs. Both enter
    the stopping rule's cost, c = (Nρ·prep_cost + work(K))·V, work from refine.gather_work
    [§11, counted as the gather spends it]; 0 and None give work(K) = K, the paper's.
    """
    t0 = time.perf_counter()
    if method not in ("adaptive", "fixed", "unclustered"):
        raise ValueError(f"cluster_pass: unknown method {method!r}")
    if method == "fixed" and (beta is None or beta <= 0):
        raise ValueError("cluster_pass: method 'fixed' needs beta > 0")
    eps = float(defensive)
    if not 0.0 <= eps <= 1.0:
        raise ValueError("cluster_pass: defensive must be in [0, 1]")
    rng = np.random.default_rng() if rng is None else rng
    N = int(num_vrls)
    A = np.array(A, dtype=np.float64).reshape(-1, N)
    xi2 = np.array(xi2, dtype=np.float64).reshape(-1, N)
    bad = ~(np.isfinite(A) & np.isfinite(xi2))
    n_bad = int(bad.sum())
    if n_bad:                           # only steers sampling: any finite w > 0 stays unbiased
        A[bad] = 0.0
        xi2[bad] = 0.0
    rows_slice = np.asarray(rows_slice).reshape(-1).astype(np.int64)
    sizes = np.asarray(slice_sizes).reshape(-1).astype(np.int64)
    S, R = sizes.size, A.shape[0]
    zero_mask = ~((A != 0).any(axis=0) | (xi2 != 0).any(axis=0))   # §9, over all rows
    order = np.argsort(rows_slice, kind="stable")
    starts = np.searchsorted(rows_slice[order], np.arange(S + 1))
    n_rows = np.diff(starts)
    # entry S is the fallback: all rows flattened, uniform λ [§11]
    order = np.concatenate([order[starts[0]:], np.arange(R)]).astype(np.int64)
    starts = np.append(starts - starts[0], starts[-1] - starts[0] + R)
    n_rows_all = np.append(n_rows, R)
    rho = np.append(np.where(sizes > 0, n_rows / np.maximum(sizes, 1), 0.0) if rho is None
                    else np.asarray(rho, np.float64), R / max(int(sizes.sum()), 1)) * float(prep_cost)

    E = S + 1
    perm = np.tile(np.arange(N, dtype=np.int64), (E, 1))
    bounds = np.zeros((E, N + 2), np.int64)
    K = np.zeros(E, np.int64)
    U, I, c = np.zeros(E), np.zeros(E), np.zeros(E)
    v_trace, v_unc = np.zeros(E), np.zeros(E)
    w_all = np.zeros((E, N))
    vrl, weight = np.zeros((E, N + 1), np.int64), np.zeros((E, N + 1))
    used_fb = np.zeros(S, dtype=bool)
    near = (np.zeros(R) if near_counts is None else
            np.asarray(near_counts, np.float64).reshape(-1))
    if near.size != R or not np.all(near >= 0):
        raise ValueError("cluster_pass: near_counts must be one count >= 0 per row")
    if not lane_cost >= 0:
        raise ValueError("cluster_pass: lane_cost must be >= 0")
    args = (A, xi2, order, starts, rho, zero_mask, float(kappa), bool(debiased), float(floor),
            near, float(lane_cost))
    outs = (perm, bounds, K, U, I, c, v_trace, v_unc, w_all, vrl, weight, eps)

    if method == "unclustered":
        todo = n_rows_all > 0
        # the tables' estimates only; the lists are the identity
        rf.refine_slices(*args, rf.FIXED, 0, 0, todo, _seed(rng), *outs)
        U[:], I[:] = 0.0, v_unc - v_trace
        K[:] = N
        c[:] = (N * rho + N) * v_unc
        bounds[:] = np.minimum(np.arange(N + 2), N)
        perm[:] = np.arange(N)
        vrl[:, :N], weight[:, :N] = np.arange(N), 1.0
    else:
        empty = n_rows == 0
        fallback = need_fallback or bool(empty.any())
        target = max(1, int(N / beta + 0.5)) if method == "fixed" else 0
        todo = np.append(~empty, False)
        rf.refine_slices(*args, rf.FIXED if method == "fixed" else rf.ADAPTIVE, target, int(patience),
                         todo, _seed(rng), *outs)
        if fallback and R > 0:          # the fallback is refined to the fixed target N/5
            todo = np.append(np.zeros(S, bool), True)
            rf.refine_slices(*args, rf.FIXED, max(1, int(N / fallback_undersampling + 0.5)), 0,
                             todo, _seed(rng), *outs)
            todo[:S] = ~empty
        # A slice whose rows saw no VRL at all (V_unc = 0) has V = 0 at every K, so the stopping
        # rule's c(K) = (Nρ + K)·V is smallest at K = 1: one cluster of all N VRLs, drawn ∝ the
        # fallback's column weights (all rows, with the safety floor, so every VRL stays
        # reachable and the estimate unbiased). ALVRL gives such slices the fallback (N/5
        # clusters), which on the paper's glass spent most of a pass' pairs on the dark wall.
        dark = np.flatnonzero(todo & (K == 0) & (v_unc == 0))
        if dark.size:
            if S in dark:               # the fallback itself saw nothing, or there are no rows
                fb_w = np.full(N, 1.0)
            else:
                fb_w = w_all[S] if todo[S] else _fallback_weights(A, xi2, kappa, debiased, floor)
            state = stream(_seed(rng), E)
            one = np.array([0, N], np.int64)
            for s in dark.tolist():
                perm[s] = np.arange(N)
                bounds[s, :2] = one
                K[s] = 1
                rf.draw_representatives(fb_w, perm[s], bounds[s], 1, state, vrl[s], weight[s], eps)
                w_all[s] = fb_w
                U[s] = I[s] = c[s] = 0.0
        if fallback and R == 0:
            # no rows at all: one uniform cluster (weight N), still unbiased
            perm[S], bounds[S, :2], K[S] = np.arange(N), (0, N), 1
            w_all[S] = 1.0
            rf.draw_representatives(np.ones(N), perm[S], bounds[S], 1, stream(_seed(rng), E + 1),
                                    vrl[S], weight[S])
        for s in np.flatnonzero(empty).tolist():     # copy the fallback's list and draw
            used_fb[s] = True
            perm[s], bounds[s], K[s], vrl[s], weight[s] = perm[S], bounds[S], K[S], vrl[S], weight[S]
            w_all[s] = w_all[S]
            U[s] = I[s] = c[s] = v_trace[s] = v_unc[s] = 0.0
    if method != "unclustered":
        # each entry's gather work at its K, refine.gather_work's mean over its rows (the
        # fallback's: all rows)
        lane, own = float(lane_cost), rows_slice >= 0
        per_row = rf.lane_work(K[rows_slice[own]] + near[own], lane, rf.PAIR_LANES)
        work = np.append(np.bincount(rows_slice[own], per_row, S) / np.maximum(n_rows, 1),
                         rf.lane_work(K[S] + near, lane, rf.PAIR_LANES).mean() if R else 0.0)
        c[:] = np.where(K > 0, (N * rho + work) * (v_trace + U + I), 0.0)
        c[:S][n_rows == 0] = 0.0
    take = np.arange(N + 1)[None, :] < K[:, None]
    counts = K.astype(np.int64)
    return Clustering(
        offsets=np.concatenate([[0], np.cumsum(counts)]).astype(np.int32),
        vrl=vrl[take].astype(np.int32), weight=weight[take].astype(np.float32),
        clusters_per_slice=counts.astype(np.int32),
        c=c, v_trace=v_trace, v_clust=U, v_int=I, v_unc=v_unc,
        n_prep=N * n_rows_all.astype(np.int64), n_rend_per_pixel=counts.astype(np.int32),
        used_fallback=used_fb, zero_vrls=np.flatnonzero(zero_mask).astype(np.int32),
        perm=perm, bounds=bounds, method=method, n_nonfinite=n_bad,
        seconds=time.perf_counter() - t0, weights=w_all)


def _fallback_weights(A, xi2, kappa, debiased, floor):
    """The fallback's column weights (all rows, uniform λ) without refining it."""
    R = A.shape[0]
    table = rf.local_table(A, xi2, np.arange(R, dtype=np.int64), np.full(R, 1.0 / R), float(kappa),
                           bool(debiased), float(floor))
    return table[1]
