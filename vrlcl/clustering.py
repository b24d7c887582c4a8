"""Per-slice VRL clustering with an adaptive number of clusters (host side, numpy float64).

ALGORITHM.md §8–§12 (the spec), the paper's §3 and Eq. (1). No OpenCL here: the device builds
the reduced matrices Â, ξ̂² (float32); everything below runs in float64 (§7, §15.7).

Derivation of the quantities this file computes
===============================================
Notation [§1]: rows i are the representative pixels of one slice, λ_i = 1/n_s (Σ λ_i = 1);
columns l = 1..N are the VRLs; Â_il is a K-sample mean contribution, ξ̂²_il the variance of that
mean [§5]. For a cluster C: w_l column weights, W_C = Σ_{l∈C} w_l, S_i = Σ_{l∈C} A_il,
Ξ_l = Σ_i λ_i ξ²_il, ‖v‖²_λ = Σ_i λ_i v_i².

(1) Clustered estimator [§8; paper §3: "sampling from Σ_l X̃_ij_l is replaced by X̃_ij_m / p_m"].
    Each cluster draws one representative r ~ p_l = w_l / W_C and the pixel sums
        Y_i = Σ_C (W_C / w_r) F̂_ir,        F̂ a fresh K-sample estimate.
    E[Y_i] = Σ_C Σ_{l∈C} p_l (W_C/w_l) A_il = Σ_l A_il: unbiased iff every w_l > 0, hence the
    1 % floor on w [§9, §15.11]. A singleton has p = 1 and weight 1.

(2) Variance of one cluster in one row [§8; the paper's V^und_i]. With E[F̂²] = A² + ξ²,
        Var = W_C Σ_{l∈C} (A_il² + ξ²_il)/w_l − S_i²
            = [W_C Σ A_il²/w_l − S_i²]   +   [W_C Σ ξ²_il/w_l]
            =      U_C,i  (V^clust)       +      I_C,i  (V^int).
    U ≥ 0 by Cauchy–Schwarz; I_C ≥ Σ_{l∈C} ξ²_il because W_C/w_l ≥ 1. A singleton: U = 0, I = ξ².

(3) The cost of a cluster, row-averaged [§8, §10]. With g_l² = Σ_i λ_i (A_il² + ξ²_il),
        U_C + I_C = W_C · Q_C − ‖S‖²_λ,      Q_C = Σ_{l∈C} g_l²/w_l,
        I_C = W_C · X_C,                     X_C = Σ_{l∈C} Ξ_l/w_l.
    The optimal weights (Lagrange / Cauchy–Schwarz, the paper's p_l ∝ sqrt(Σ_i A² + ξ²)) are
    w_l = g_l, and then U_C + I_C = W_C² − Σ_i λ_i S_i², the identity of §8. The floor makes
    w_l = g_l + f, so the code keeps the general form W·Q − ‖S‖²_λ (exact for any w > 0).
    Plug-in (default, ALVRL): Â, ξ̂² go straight into g², Q and S. Debiased (§8 AMBIG, flag):
    E[Â²] = A² + ξ² and E[(ΣÂ)²] = (ΣA)² + Σ ξ², so g² := Σ_i λ_i Â² and the cost gets + Σ_{l∈C} Ξ_l.
    Both forms keep U + I ≥ Σ_{l∈C} Ξ_l, which (7) needs.

(4) Tracing variance [§8; the paper's V^trace_i]. The N VRLs are iid draws, so the sample
    variance across l estimates Var(Â) = Var(C/N) + E ξ², and
        V_trace = Σ_i λ_i [ N/(N−1) Σ_l (Â_il − Ā_i)² − Σ_l ξ̂²_il ],   clamped ≥ 0 [§15.9].
    (N/(N−1) as in the paper; ALVRL's code omits it — see AMBIG in the report.)

(5) Total per-row variance, by the law of total variance conditioning on the VRL set [§8]:
        V = V_trace + Σ_C U_C + Σ_C I_C        [paper: V_i = V^trace_i + V^clust_i + V^int_i].
    Unclustered (all singletons): V_unc = V_trace + Σ_l Ξ_l.

(6) Convergence constant [paper Eq. (1); §11]:
        c = (N_prep + N_rend) (P/P_repr) Σ_{i∈repr} V_i,   N_prep = N·P_repr,  N_rend = K·P,
          = P² (N ρ + K) V̄,                               ρ = P_repr/P,  V̄ = Σ_i λ_i V_i.
    We report and minimise c_s = (N ρ_s + K) · V̄ (ALVRL's convergenceConstant; same arg-min).
    K counts every cluster the gather evaluates per pixel: singletons and the zero cluster too.

(7) Stopping rule [§11]. Splitting only increases K, and by (3) Σ_C (U_C + I_C) ≥ Σ_l Ξ_l, so
    every later state has c(K') ≥ (Nρ + K') V_unc ≥ (Nρ + K) V_unc. Pop the cluster with the
    largest U+I, split it, keep the best c; once (Nρ + K) V_unc ≥ best nothing later can win:
    stop and restore the best state (its splits are a prefix of the split sequence).

(8) Splitting by projection with prefix sums [§10]. Sort C by π_l = δ·Â_l/‖Â_l‖ and let W_k,
    Q_k, X_k, E_k, S_k be the sums over its first k members. Then for k = 1..n−1
        head(k) = W_k Q_k − ‖S_k‖²_λ + E_k,
        tail(k) = (W_n − W_k)(Q_n − Q_k) − (‖S_n‖²_λ − 2⟨S_n, S_k⟩_λ + ‖S_k‖²_λ) + (E_n − E_k),
    and k* = argmin head + tail: O(n log n + n·rows), vectorised as cumsum + einsum.
    (E is Σ Ξ in the debiased form and 0 in the plug-in form; it does not move k*.)

Implementation note: a local matrix is stored transposed and pre-scaled, B_l = sqrt(λ) ⊙ Â_·l
(N × rows, C order), so ‖S‖²_λ is a plain dot product and a cluster's column block is a
contiguous row gather. Clusters are ranges of a permutation (as in ALVRL), a split re-sorts its
range in place, so any prefix of the split sequence can be restored without snapshots.

API: cluster_pass(...) -> Clustering (the integrator's entry point). Pieces, testable alone:
column_weights, trace_variance, cluster_cost (direct formulas), LocalMatrix, split_costs /
best_split (prefix sums), refine_adaptive, refine_fixed, representative_table,
sample_representatives.
"""
import heapq
import time
from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "Clustering", "LocalMatrix", "column_weights", "trace_variance", "cluster_cost",
    "split_costs", "best_split", "refine_adaptive", "refine_fixed", "representative_table",
    "sample_representatives", "cluster_pass", "FLOOR", "FALLBACK_UNDERSAMPLING",
]

FLOOR = 0.01                  # safety floor: fraction of the mean column weight [§9]
FALLBACK_UNDERSAMPLING = 5    # fallback clustering target N/5 [§11, ALVRL fallBackUndersampling]


# --------------------------------------------------------------------------------------------
# Column statistics (§8, §9)
# --------------------------------------------------------------------------------------------

def _lam(lam, rows):
    return np.full(rows, 1.0 / max(rows, 1)) if lam is None else np.asarray(lam, dtype=np.float64)


def _g2(A, xi2, lam, debiased):
    """g_l² of (3): Σ_i λ_i (Â² + ξ̂²) plug-in, Σ_i λ_i Â² debiased; and Ξ_l = Σ_i λ_i ξ̂²."""
    a2 = lam @ (A * A)
    Xi = lam @ xi2
    return (a2 if debiased else a2 + Xi), Xi


def column_weights(A, xi2, lam=None, debiased=False, floor=FLOOR):
    """w_l = sqrt(g_l²) + floor·mean_l sqrt(g_l²)  (floor 0.01 if all are zero) [§9]."""
    A = np.asarray(A, dtype=np.float64)
    g2, _ = _g2(A, np.asarray(xi2, dtype=np.float64), _lam(lam, A.shape[0]), debiased)
    return _weights_from_g2(g2, floor)


def _weights_from_g2(g2, floor):
    g = np.sqrt(np.maximum(g2, 0.0))
    mean = g.mean() if g.size else 0.0
    return g + floor * (mean if mean > 0 else 1.0)


def trace_variance(A, xi2, lam=None, clamp=True):
    """V_trace of (4): Σ_i λ_i [N/(N−1) Σ_l (Â_il − Ā_i)² − Σ_l ξ̂²_il], clamped at 0
    (`clamp=False`: the raw, unbiased estimate)."""
    A = np.asarray(A, dtype=np.float64)
    N = A.shape[1]
    if N < 2 or A.shape[0] == 0:
        return 0.0
    lam = _lam(lam, A.shape[0])
    dev = A - A.mean(axis=1, keepdims=True)
    v = float(lam @ (N / (N - 1.0) * (dev * dev).sum(axis=1) - np.asarray(xi2, np.float64).sum(axis=1)))
    return max(v, 0.0) if clamp else v


def cluster_cost(A, xi2, w, members, lam=None, debiased=False):
    """(U_C, I_C) of one cluster by the direct formulas (2)–(3), no prefix sums."""
    A = np.asarray(A, dtype=np.float64)[:, members]
    xi2 = np.asarray(xi2, dtype=np.float64)[:, members]
    lam = _lam(lam, A.shape[0])
    w = np.asarray(w, dtype=np.float64)[members]
    W = w.sum()
    g2, Xi = _g2(A, xi2, lam, debiased)
    S = A.sum(axis=1)
    total = W * (g2 / w).sum() - lam @ (S * S) + (Xi.sum() if debiased else 0.0)
    I = W * (Xi / w).sum()
    return total - I, I


# --------------------------------------------------------------------------------------------
# The local matrix and splitting (§10)
# --------------------------------------------------------------------------------------------

def _split_objective(cs, r):
    """Split cost of (8) for k = 1..n−1 from the prefix sums cs of the sorted columns of
    M = [B | w, g²/w, Ξ/w, e] (r = rows). Returns (f, const) with head(k) + tail(k) = f + const:
      head + tail = W_k Q_k + (W_n − W_k)(Q_n − Q_k) − ‖S_n‖² + 2(⟨S_n, S_k⟩ − ‖S_k‖²) + E_n."""
    Sk, Sn = cs[:-1, :r], cs[-1, :r]
    Wk, Qk = cs[:-1, r], cs[:-1, r + 1]
    Wn, Qn, En = cs[-1, r], cs[-1, r + 1], cs[-1, r + 3]
    f = Wk * Qk + (Wn - Wk) * (Qn - Qk) + 2.0 * np.einsum("kr,kr->k", Sk, Sn - Sk)
    return f, En - Sn @ Sn


class LocalMatrix:
    """A slice's reduced matrix (rows × N) with everything the refinement needs [§7–§10].

    M = [B | w, g²/w, Ξ/w, e] (N × (rows+4), C order): B = sqrt(λ)·Â transposed, the column
    weights w [§9], and e = Ξ in the debiased form, else 0. Also the normalised columns Bn
    (0 for zero columns), Ξ_l, V_trace and V_int^unc.
    """

    def __init__(self, A, xi2, lam=None, debiased=False, floor=FLOOR):
        A = np.asarray(A, dtype=np.float64)
        xi2 = np.asarray(xi2, dtype=np.float64)
        self.n_rows, self.N = r, _ = A.shape
        self.debiased = bool(debiased)
        lam = _lam(lam, r)
        g2, Xi = _g2(A, xi2, lam, debiased)
        w = _weights_from_g2(g2, floor)
        self.M = np.empty((self.N, r + 4))
        self.M[:, :r] = (A * np.sqrt(lam)[:, None]).T
        self.M[:, r], self.M[:, r + 1], self.M[:, r + 2] = w, g2 / w, Xi / w
        self.M[:, r + 3] = Xi if debiased else 0.0
        self.B, self.w, self.Xi = self.M[:, :r], self.M[:, r], Xi
        norm = np.sqrt(np.einsum("lr,lr->l", self.B, self.B))
        self.nonzero_col = norm > 0
        self.nonzero_list, self.xi_list = self.nonzero_col.tolist(), Xi.tolist()
        self.Bn = self.B / np.where(self.nonzero_col, norm, 1.0)[:, None]   # 0 for zero columns
        self.v_trace = trace_variance(A, xi2, lam)
        self.v_int_unc = float(Xi.sum())

    @property
    def v_unc(self):
        return self.v_trace + self.v_int_unc

    def cost(self, members, w=None):
        """(U+I, I) of a cluster from its column sums (3); `w` overrides the weights (for a
        clustering made on another matrix, e.g. the fallback evaluated on a slice)."""
        if len(members) == 1:                         # exact singleton: U = 0, I = Ξ_l
            xi = float(self.Xi[members[0]])
            return xi, xi
        r = self.n_rows
        m = self.M[members]
        S = m[:, :r].sum(axis=0)
        g2 = m[:, r] * m[:, r + 1]
        wm = m[:, r] if w is None else np.asarray(w, np.float64)[members]
        W = wm.sum()
        return (float(W * (g2 / wm).sum() - S @ S + m[:, r + 3].sum()),
                float(W * (self.Xi[members] / wm).sum()))

    def direction(self, c1, c2, rng):
        """Projection direction [§10.2]: raw δ = Â_c2 − Â_c1 (unnormalised: only the order of
        the projections matters), or a random Gaussian direction if either column or the
        difference is zero."""
        if self.nonzero_list[c1] and self.nonzero_list[c2]:
            d = self.B[c2] - self.B[c1]
            if d @ d > 0:
                return d                    # sorting needs no normalisation
        while self.n_rows:
            d = rng.standard_normal(self.n_rows)
            if d @ d > 0:
                return d
        return np.zeros(0)


def split_costs(local, order):
    """U+I of head + tail for every split point k = 1..n−1 of the columns `order` (in that
    order) by prefix sums (8): the very code the refinement uses. For tests and best_split."""
    f, const = _split_objective(np.cumsum(local.M[order], axis=0), local.n_rows)
    return f + const


def best_split(local, order):
    """k* ∈ 1..n−1: the first arg-min of split_costs (head = order[:k*])."""
    return int(np.argmin(split_costs(local, order))) + 1


class _Refiner:
    """Clusters as ranges [a, b) of a permutation of the VRLs [ALVRL m_vrls]; a max-heap of the
    splittable ones by U+I; the split history, so that any prefix of it can be restored."""

    def __init__(self, local, zero_mask, rng):
        self.local, self.rng = local, rng
        zero_mask = np.asarray(zero_mask, dtype=bool)
        nz, z = np.flatnonzero(~zero_mask), np.flatnonzero(zero_mask)
        self.perm = np.concatenate([nz, z]).astype(np.int64)
        self.nodes = []                    # (a, b, U+I, I)
        self.heap = []
        self.initial = []
        if nz.size:
            self.initial.append(self._add(0, nz.size))
        if z.size:                          # the zero cluster: never split [§9]
            self.initial.append(self._add(nz.size, self.perm.size, splittable=False))
        self.history = []                   # (parent, child, child)
        self._u, self._u_next = [], 0
        self.total = sum(self.nodes[i][2] for i in self.initial)

    def _add(self, a, b, cost=None, splittable=True):
        if cost is None:
            cost = self.local.cost(self.perm[a:b])
        i = len(self.nodes)
        self.nodes.append((a, b, cost[0], cost[1]))
        if splittable and b - a >= 2:
            heapq.heappush(self.heap, (-cost[0], i))
        return i

    @property
    def K(self):
        return len(self.initial) + len(self.history)

    def split_next(self):
        """Pop the cluster with the largest U+I and split it [§10]. False if none is left."""
        if not self.heap:
            return False
        _, i = heapq.heappop(self.heap)
        a, b, cost, _ = self.nodes[i]
        L, r = self.local, self.local.n_rows
        cols = self.perm[a:b]
        n = b - a
        m = L.M[cols]
        # two distinct columns ∝ w (the second with w of the first set to 0)  [§10.1]
        cw = m[:, r].cumsum()
        Wc = float(cw[-1])
        u1, u2 = self._uniforms()
        i1 = min(int(cw.searchsorted(u1 * Wc, side="right")), n - 1)
        lo1 = float(cw[i1 - 1]) if i1 else 0.0
        w1 = float(cw[i1]) - lo1
        u = u2 * (Wc - w1)                  # uniform on [0, W − w1), skipping column i1
        i2 = min(int(cw.searchsorted(u + w1 if u >= lo1 else u, side="right")), n - 1)
        if i2 == i1:                        # only by rounding at a range end
            i2 = i1 - 1 if i1 else i1 + 1
        delta = L.direction(int(cols[i1]), int(cols[i2]), self.rng)
        # project the normalised columns on δ and sort [§10.3]
        o = (L.Bn[cols] @ delta).argsort(kind="stable")
        first, last = int(cols[o[0]]), int(cols[o[-1]])
        self.perm[a:b] = cols[o]            # (cols is a view of perm: read it before this)
        # prefix sums and the best split point [§10.4–5]
        cs = m[o].cumsum(axis=0)
        f, _ = _split_objective(cs, r)
        k = int(f.argmin()) + 1
        # the halves' (U+I, I) from the same sums, each by (3); singletons exactly (Ξ, Ξ)
        hd = cs[k - 1]
        tl = cs[-1] - hd
        if k == 1:
            hc = (L.xi_list[first],) * 2
        else:
            W, Q, X, E = hd[r:].tolist()
            hc = (W * Q - float(hd[:r] @ hd[:r]) + E, W * X)
        if k == n - 1:
            tc = (L.xi_list[last],) * 2
        else:
            W, Q, X, E = tl[r:].tolist()
            tc = (W * Q - float(tl[:r] @ tl[:r]) + E, W * X)
        c1 = self._add(a, a + k, hc)
        c2 = self._add(a + k, b, tc)
        self.total += hc[0] + tc[0] - cost
        self.history.append((i, c1, c2))
        return True

    def _uniforms(self):
        if self._u_next >= len(self._u):    # draw uniforms in batches: one rng call per 64 splits
            self._u, self._u_next = self.rng.random(128).tolist(), 0
        self._u_next += 2
        return self._u[self._u_next - 2], self._u[self._u_next - 1]

    def clusters(self, steps=None):
        """Node ids of the clustering after the first `steps` splits (all if None)."""
        active = dict.fromkeys(self.initial)
        for parent, c1, c2 in self.history[:steps]:
            del active[parent]
            active[c1] = active[c2] = None
        return list(active)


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


def _refinement(ref, steps, c_trace=()):
    ids = ref.clusters(steps)
    nodes = [ref.nodes[i] for i in ids]
    return Refinement(
        clusters=[ref.perm[a:b].astype(np.int32) for a, b, _, _ in nodes],
        U=np.array([t - i for _, _, t, i in nodes]), I=np.array([i for _, _, _, i in nodes]),
        c_trace=list(c_trace), K0=len(ref.initial))


def refine_adaptive(local, zero_mask, rho, rng, early_exit=True):
    """Split until the minimum of c = (Nρ + K)(V_trace + Σ U+I) is found [§11] and return the
    best state. `early_exit=False` splits to singletons (tests: the bound must hold)."""
    ref = _Refiner(local, zero_mask, rng)
    base = local.N * rho
    c = (base + ref.K) * (local.v_trace + ref.total)
    best, best_steps, trace = c, 0, [c]
    while ref.split_next():
        c = (base + ref.K) * (local.v_trace + ref.total)
        trace.append(c)
        if c < best:
            best, best_steps = c, len(ref.history)
        if early_exit and (base + ref.K) * local.v_unc >= best:
            break
    return _refinement(ref, best_steps, trace)


def refine_fixed(local, zero_mask, target, rng):
    """Pop and split until `target` clusters exist or none can be split [§11 fixed / fallback]."""
    ref = _Refiner(local, zero_mask, rng)
    while ref.K < target and ref.split_next():
        pass
    return _refinement(ref, None)


# --------------------------------------------------------------------------------------------
# Representatives (§9)
# --------------------------------------------------------------------------------------------

def representative_table(w, members):
    """(p, weight) for every member of one cluster: p_l = w_l/W_C, weight W_C/w_l (1 for a
    singleton) [§9]. The sampler draws with exactly these."""
    wm = np.asarray(w, dtype=np.float64)[members]
    if len(wm) == 1:
        return np.ones(1), np.ones(1)
    W = wm.sum()
    return wm / W, W / wm


def sample_representatives(w, clusters, rng):
    """One representative per cluster, ∝ w, weight W_C/w_l; singletons weight 1 [§9].
    Returns (vrl int32, weight float64), one entry per cluster, vectorised over clusters."""
    if not clusters:
        return np.zeros(0, np.int32), np.zeros(0)
    w = np.asarray(w, dtype=np.float64)
    perm = np.concatenate(clusters)
    sizes = np.array([len(c) for c in clusters])
    start = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    wp = w[perm]
    cw = np.cumsum(wp)
    Wc = np.add.reduceat(wp, start)
    base = cw[start] - wp[start]
    j = np.searchsorted(cw, base + rng.random(len(clusters)) * Wc, side="right")
    j = np.clip(j, start, start + sizes - 1)
    vrl = perm[j]
    weight = np.where(sizes == 1, 1.0, Wc / w[vrl])
    return vrl.astype(np.int32), weight


# --------------------------------------------------------------------------------------------
# One pass
# --------------------------------------------------------------------------------------------

@dataclass
class Clustering:
    """Result of cluster_pass: a CSR list per slice for the gather kernel, plus estimates.

    Entry s < S is slice s, entry S the fallback (pixels with slice -1). Per-entry arrays
    (clusters_per_slice … n_rend_per_pixel) have S+1 entries, the last for the fallback. The
    estimates are λ-weighted per-row means over the entry's representative rows; c is
    (Nρ + K)·V (paper Eq. (1) divided by P²). Slices that use the fallback copy its list and
    draw; their estimates evaluate the fallback clusters on the slice's own rows.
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
    used_fallback: np.ndarray       # (S,) bool
    clusters: list                  # S+1 lists of int32 arrays of VRL indices
    zero_vrls: np.ndarray           # VRLs with Â = ξ̂² = 0 on every row (the zero cluster)
    method: str = "adaptive"
    n_nonfinite: int = 0            # non-finite matrix entries, set to 0 for the clustering only
    seconds: float = 0.0            # host time of cluster_pass

    @property
    def num_slices(self):
        return len(self.offsets) - 2

    def entries(self, s):
        """(vrl, weight) of slice s (s = num_slices for the fallback)."""
        a, b = self.offsets[s], self.offsets[s + 1]
        return self.vrl[a:b], self.weight[a:b]


def _estimates(local, ref, rho, K):
    v_clust, v_int = float(ref.U.sum()), float(ref.I.sum())
    return dict(v_trace=local.v_trace, v_clust=v_clust, v_int=v_int, v_unc=local.v_unc,
                c=(local.N * rho + K) * (local.v_trace + v_clust + v_int))


def cluster_pass(A, xi2, rows_slice, slice_sizes, num_vrls, method="adaptive", beta=None,
                 rng=None, debiased=False, floor=FLOOR, fallback_undersampling=FALLBACK_UNDERSAMPLING,
                 need_fallback=True):
    """Cluster the VRLs of one pass, per slice, and draw the representatives [§9–§12].

    A, xi2: (R, N) Â and ξ̂² of the representative rows (any float dtype; converted to float64).
    rows_slice: (R,) slice per row (-1: a row used by the fallback only). slice_sizes: (S,) P_s.
    method: "adaptive" (§11), "fixed" (N/β clusters per slice), "unclustered" (identity).
    need_fallback=False (no pixel has slice -1) builds the fallback only if a slice needs it;
    otherwise its list is left empty.
    """
    t0 = time.perf_counter()
    if method not in ("adaptive", "fixed", "unclustered"):
        raise ValueError(f"cluster_pass: unknown method {method!r}")
    if method == "fixed" and (beta is None or beta <= 0):
        raise ValueError("cluster_pass: method 'fixed' needs beta > 0")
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
    bounds = np.searchsorted(rows_slice[order], np.arange(S + 1))
    rows_of = [order[bounds[s]:bounds[s + 1]] for s in range(S)] + [np.arange(R)]
    rho_of = [rows_of[s].size / sizes[s] if sizes[s] else 0.0 for s in range(S)]
    rho_of.append(R / max(int(sizes.sum()), 1))

    est = {k: np.zeros(S + 1) for k in ("c", "v_trace", "v_clust", "v_int", "v_unc")}
    used_fb = np.zeros(S, dtype=bool)
    all_clusters = [[] for _ in range(S + 1)]
    lists = [(np.zeros(0, np.int32), np.zeros(0))] * (S + 1)

    def record(s, local, res):
        for k, v in _estimates(local, res, rho_of[s], res.K).items():
            est[k][s] = v
        all_clusters[s] = res.clusters

    def local_of(s):
        return LocalMatrix(A[rows_of[s]], xi2[rows_of[s]], debiased=debiased, floor=floor)

    if method == "unclustered":
        ident = [np.array([l], np.int32) for l in range(N)]
        for s in range(S + 1):
            local = local_of(s)
            record(s, local, Refinement(ident, np.zeros(N), local.Xi.copy()))
            lists[s] = (np.arange(N, dtype=np.int32), np.ones(N))
    else:
        fallback = []

        def get_fallback():             # [§11]: all rows flattened, uniform λ, fixed N/5
            if not fallback:
                local = local_of(S)
                res = refine_fixed(local, zero_mask, max(1, int(N / fallback_undersampling + 0.5)), rng)
                record(S, local, res)
                lists[S] = sample_representatives(local.w, res.clusters, rng)
                fallback.extend([local, res])
            return fallback

        if need_fallback:
            get_fallback()
        target = max(1, int(N / beta + 0.5)) if method == "fixed" else None
        for s in range(S):
            local = local_of(s)
            if local.n_rows == 0 or local.v_unc == 0:
                # nothing to cluster on: copy the fallback's list and draw [ALVRL refineSlice]
                used_fb[s] = True
                fb_local, fb = get_fallback()
                costs = np.array([local.cost(m, w=fb_local.w) for m in fb.clusters]).reshape(-1, 2)
                if local.n_rows:
                    record(s, local, Refinement(fb.clusters, costs[:, 0] - costs[:, 1], costs[:, 1]))
                all_clusters[s], lists[s] = fb.clusters, lists[S]
                continue
            if target is None:
                res = refine_adaptive(local, zero_mask, rho_of[s], rng)
            else:
                res = refine_fixed(local, zero_mask, target, rng)
            record(s, local, res)
            lists[s] = sample_representatives(local.w, res.clusters, rng)

    counts = np.array([len(v) for v, _ in lists], dtype=np.int64)
    offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int32)
    return Clustering(
        offsets=offsets,
        vrl=np.concatenate([v for v, _ in lists]).astype(np.int32),
        weight=np.concatenate([w for _, w in lists]).astype(np.float32),
        clusters_per_slice=counts.astype(np.int32),
        c=est["c"], v_trace=est["v_trace"], v_clust=est["v_clust"], v_int=est["v_int"],
        v_unc=est["v_unc"], n_prep=np.array([N * r.size for r in rows_of], dtype=np.int64),
        n_rend_per_pixel=counts.astype(np.int32),
        used_fallback=used_fb, clusters=all_clusters,
        zero_vrls=np.flatnonzero(zero_mask).astype(np.int32), method=method,
        n_nonfinite=n_bad, seconds=time.perf_counter() - t0)
