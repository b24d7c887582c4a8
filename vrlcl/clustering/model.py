"""The variance model of the clustering, by its direct formulas (numpy float64, no OpenCL).

ALGORITHM.md §8–§10 and the paper's §3. These are the reference definitions: the compiled
refinement (refine.py) computes the same quantities from prefix sums, and the tests check one
against the other.

Notation [§1]: rows i are the representative pixels of one slice, λ_i = 1/n_s (Σ λ_i = 1);
columns l = 1..N are the VRLs; Â_il is a K-sample mean contribution, ξ̂²_il the variance of that
mean [§5]. For a cluster C: w_l column weights, W_C = Σ_{l∈C} w_l, S_i = Σ_{l∈C} A_il,
Ξ_l = Σ_i λ_i ξ²_il, ‖v‖²_λ = Σ_i λ_i v_i².

(1) Clustered estimator [§8; paper §3]. Each cluster draws one representative r ~ p_l = w_l/W_C
    and the pixel sums Y_i = Σ_C (W_C / w_r) F̂_ir, F̂ a fresh estimate. E[Y_i] = Σ_l A_il:
    unbiased iff every w_l > 0, hence the 1 % floor on w [§9, §15.11]. A singleton has weight 1.
    The defensive mixture p_l = (1 − ε) w_l/W_C + ε/|C| (C.2, Settings.defensive) draws with
    weight 1/p_l ≤ |C|/ε; the cost model below is the ε = 0 one.

(2) Variance of one cluster in one row [§8; the paper's V^und_i]. With E[F̂²] = A² + κξ²,
        Var = [W_C Σ A_il²/w_l − S_i²] + [W_C Σ κξ²_il/w_l] = U_C,i (V^clust) + I_C,i (V^int).
    κ = K_matrix / K_gather [§5, C.4]: the gather's F̂ may use fewer samples than the matrix
    entries whose ξ̂² were measured, and then has κ times their variance.

(3) Cost of a cluster, row-averaged [§8, §10]. g_l² = Σ_i λ_i (A_il² + κξ²_il):
        U_C + I_C = W_C·Q_C − ‖S‖²_λ + E_C,   Q_C = Σ g_l²/w_l,   I_C = W_C·X_C,   X_C = Σ κΞ_l/w_l.
    The optimal weights are w_l = g_l (the paper's p_l ∝ sqrt(Σ_i A² + ξ²)); the floor makes
    w = g + f, so the general form W·Q − ‖S‖² is kept. Plug-in (default, ALVRL): Â, ξ̂² go
    straight in, g² = Σλ(Â² + κξ̂²), E = 0. Debiased (§8 AMBIG, flag): E[Â²] = A² + ξ² and
    E[(ΣÂ)²] = (ΣA)² + Σξ², so g² = Σλ(Â² + (κ−1)ξ̂²) and E_C = Σ_{l∈C} Ξ_l.
    Both keep U + I ≥ Σ_{l∈C} κΞ_l, which the stopping rule's bound needs.

(4) Tracing variance [§8; the paper's V^trace_i], the VRLs as iid draws:
        V_trace = Σ_i λ_i [ N/(N−1) Σ_l (Â_il − Ā_i)² − Σ_l ξ̂²_il ],   clamped ≥ 0 [§15.9]
    (the matrix's own ξ̂², whatever κ: it removes the matrix entries' noise).

(5) Per-row variance V = V_trace + Σ_C (U_C + I_C); unclustered V_unc = V_trace + Σ_l κΞ_l.

(6) Convergence constant [paper Eq. (1); §11]: c = (N_prep + N_rend)(P/P_repr) Σ_i V_i
    = P² (Nρ + K) V̄ with ρ = P_repr/P; we minimise c_s = (Nρ_s + K)·V̄ (same arg-min). K counts
    every cluster the gather evaluates per pixel, singletons and the zero cluster too.

(7) Splitting by projection with prefix sums [§10]. Sort C by π_l = δ·Â_l/‖Â_l‖; with W_k,
    Q_k, S_k the sums over the first k members and x_k = ⟨S_n, S_k⟩_λ, the k-dependent part of
    head(k) + tail(k) is f(k) = W_k Q_k + (W_n − W_k)(Q_n − Q_k) + 2(x_k − ‖S_k‖²_λ);
    k* = the first arg-min over k = 1..n−1.
"""
import numpy as np

FLOOR = 0.01                  # safety floor: fraction of the mean column weight [§9]


def _lam(lam, rows):
    return np.full(rows, 1.0 / max(rows, 1)) if lam is None else np.asarray(lam, dtype=np.float64)


def _g2(A, xi2, lam, debiased, kappa=1.0):
    """g_l² of (3) and Ξ_l = Σ_i λ_i ξ̂²_il (the matrix's own)."""
    a2 = lam @ (A * A)
    Xi = lam @ xi2
    return a2 + (kappa - 1.0 if debiased else kappa) * Xi, Xi


def weights_from_g2(g2, floor=FLOOR):
    """w_l = sqrt(g_l²) + floor·mean_l sqrt(g_l²) [§9], along the last axis (one local matrix
    per row of a 2-D g2); the floor is `floor` itself where every g is 0."""
    g = np.sqrt(np.maximum(g2, 0.0))
    if g.shape[-1] == 0:
        return g
    mean = g.mean(axis=-1, keepdims=True)
    return g + floor * np.where(mean > 0, mean, 1.0)


def column_weights(A, xi2, lam=None, debiased=False, floor=FLOOR, kappa=1.0):
    """w_l = sqrt(g_l²) + floor·mean_l sqrt(g_l²)  (floor 0.01 if all are zero) [§9]."""
    A = np.asarray(A, dtype=np.float64)
    g2, _ = _g2(A, np.asarray(xi2, dtype=np.float64), _lam(lam, A.shape[0]), debiased, kappa)
    return weights_from_g2(g2, floor)


def trace_variance(A, xi2, lam=None, clamp=True):
    """V_trace of (4), clamped at 0 (`clamp=False`: the raw, unbiased estimate)."""
    A = np.asarray(A, dtype=np.float64)
    N = A.shape[1]
    if N < 2 or A.shape[0] == 0:
        return 0.0
    lam = _lam(lam, A.shape[0])
    dev = A - A.mean(axis=1, keepdims=True)
    v = float(lam @ (N / (N - 1.0) * (dev * dev).sum(axis=1) - np.asarray(xi2, np.float64).sum(axis=1)))
    return max(v, 0.0) if clamp else v


def cluster_cost(A, xi2, w, members, lam=None, debiased=False, kappa=1.0):
    """(U_C, I_C) of one cluster by the direct formulas (2)–(3)."""
    A = np.asarray(A, dtype=np.float64)[:, members]
    xi2 = np.asarray(xi2, dtype=np.float64)[:, members]
    lam = _lam(lam, A.shape[0])
    w = np.asarray(w, dtype=np.float64)[members]
    W = w.sum()
    g2, Xi = _g2(A, xi2, lam, debiased, kappa)
    S = A.sum(axis=1)
    total = W * (g2 / w).sum() - lam @ (S * S) + (Xi.sum() if debiased else 0.0)
    I = W * (kappa * Xi / w).sum()
    return total - I, I


class LocalMatrix:
    """A slice's reduced matrix (rows × N) as the refinement sees it [§7–§10], one row per VRL:
    B_l = sqrt(λ) ⊙ Â_·l, w_l [§9], q_l = g_l²/w_l, x_l = κΞ_l/w_l, e_l (Ξ_l debiased, else 0),
    inv_l = 1/‖B_l‖ (0 for a zero column), Xi_l = κΞ_l (a singleton's exact cost), and V_trace,
    V_int^unc, V_unc. Sums of (w, q, x, e) and of B over a cluster give (3)."""

    def __init__(self, A, xi2, lam=None, debiased=False, floor=FLOOR, kappa=1.0):
        A = np.asarray(A, dtype=np.float64)
        xi2 = np.asarray(xi2, dtype=np.float64)
        self.n_rows, self.N = r, N = A.shape
        lam = _lam(lam, r)
        g2, Xi = _g2(A, xi2, lam, debiased, kappa)
        self.w = w = weights_from_g2(g2, floor)
        self.B = np.ascontiguousarray((A * np.sqrt(lam)[:, None]).T)
        a2 = lam @ (A * A)
        self.q, self.x = g2 / w, kappa * Xi / w
        self.e = Xi.copy() if debiased else np.zeros(N)
        self.inv = np.where(a2 > 0, 1.0 / np.sqrt(np.where(a2 > 0, a2, 1.0)), 0.0)
        self.Xi = kappa * Xi
        self.v_trace = trace_variance(A, xi2, lam)
        self.v_int_unc = float(self.Xi.sum())

    @property
    def v_unc(self):
        return self.v_trace + self.v_int_unc

    def cost(self, members):
        """(U+I, I) of a cluster from its column sums (3); a singleton exactly (κΞ, κΞ)."""
        members = np.asarray(members)
        if len(members) == 1:
            xi = float(self.Xi[members[0]])
            return xi, xi
        S = self.B[members].sum(axis=0)
        W = self.w[members].sum()
        return (float(W * self.q[members].sum() - S @ S + self.e[members].sum()),
                float(W * self.x[members].sum()))


def split_costs(local, order):
    """U+I of head + tail for every split point k = 1..n−1 of the columns `order` (in that
    order), by the prefix sums of (7)."""
    order = np.asarray(order)
    B, w, q, e = local.B[order], local.w[order], local.q[order], local.e[order]
    Sk = np.cumsum(B, axis=0)[:-1]
    Wk, Qk = np.cumsum(w)[:-1], np.cumsum(q)[:-1]
    Sn, Wn, Qn = B.sum(axis=0), w.sum(), q.sum()
    f = Wk * Qk + (Wn - Wk) * (Qn - Qk) + 2.0 * (Sk @ Sn - np.einsum("kr,kr->k", Sk, Sk))
    return f + (e.sum() - Sn @ Sn)


def best_split(local, order):
    """k* ∈ 1..n−1: the first arg-min of split_costs (head = order[:k*])."""
    return int(np.argmin(split_costs(local, order))) + 1


def representative_table(w, members, eps=0.0):
    """(p, weight) for every member of one cluster: the defensive mixture p_l = (1 − ε) w_l/W_C
    + ε/|C| [C.2] (ε = 0: p_l = w_l/W_C, the paper's), weight 1/p_l (1 for a singleton) [§9].
    The samplers draw with exactly these."""
    wm = np.asarray(w, dtype=np.float64)[members]
    if len(wm) == 1:
        return np.ones(1), np.ones(1)
    W = wm.sum()
    q = (1.0 - eps) * wm + eps * W / len(wm)
    return q / W, W / q


def sample_representatives(w, clusters, rng, eps=0.0):
    """One representative per cluster (a list of VRL index arrays) from representative_table's
    p, with its weight; singletons weight 1 [§9, C.2]. Returns (vrl int32, weight float64), one
    entry per cluster."""
    if not clusters:
        return np.zeros(0, np.int32), np.zeros(0)
    vrl = np.empty(len(clusters), np.int32)
    weight = np.ones(len(clusters))
    for c, (m, u) in enumerate(zip(clusters, rng.random(len(clusters)))):
        m = np.asarray(m)
        if len(m) == 1:
            vrl[c] = m[0]
            continue
        p, wt = representative_table(w, m, eps)
        j = min(int(np.searchsorted(np.cumsum(p), u, side="right")), len(m) - 1)
        vrl[c], weight[c] = m[j], wt[j]
    return vrl, weight
