"""The per-slice refinement, compiled with numba (float64): local tables, splits (§10), the
adaptive stopping rule and the fixed target (§11), and the representatives (§9).

The quantities are those of model.py, equations (3)–(7), computed from per-cluster sums. One
call, :func:`refine_slices`, refines every slice of a pass in a loop; each slice draws its
random numbers from its own counter-based stream (splitmix64 keyed by the pass' seed and the
slice index), so a slice's clustering does not depend on the other slices or on the order in
which they are refined.

A slice's clusters are ranges [lo, hi) of a permutation of the VRLs [ALVRL m_vrls]; a split
re-sorts its range in place, so every later split only subdivides ranges. Nodes (all clusters
ever made) remember the split step that made them and the one that split them, so the state
after any prefix of the split sequence, the best one found by the stopping rule, is restored
without snapshots: the clusters alive at step t are the nodes with born ≤ t < died.
"""
import numpy as np
from numba import njit, prange

from ..hostrng import stream, uniform

ADAPTIVE, FIXED = 0, 1
# pairs the gather evaluates at once: the kernels' PAIR_LANES (vrlcl/cl/dtypes.py; equal by
# tests/test_clustering.py), not imported so that the clustering needs no OpenCL
PAIR_LANES = 8


@njit(cache=True)
def local_table(A, xi2, rows, lam, kappa, debiased, floor):
    """The LocalMatrix table (model.py) of the rows `rows` of A, xi2 (R × N) with weights lam:
    (B (N, r), w, q, x, e, inv, Xi, v_trace)."""
    r, N = rows.size, A.shape[1]
    B = np.empty((N, r))
    a2, Xm = np.zeros(N), np.zeros(N)
    v_trace = 0.0
    for t in range(r):
        i = rows[t]
        s, lt = np.sqrt(lam[t]), lam[t]
        mean = 0.0
        for l in range(N):
            mean += A[i, l]
        mean /= max(N, 1)
        dev2, xs = 0.0, 0.0
        for l in range(N):
            a = A[i, l]
            B[l, t] = s * a
            a2[l] += lt * a * a
            Xm[l] += lt * xi2[i, l]
            dev2 += (a - mean) * (a - mean)
            xs += xi2[i, l]
        if N >= 2:                                   # (4): the bracket of this row
            v_trace += lt * (N / (N - 1.0) * dev2 - xs)
    v_trace = max(v_trace, 0.0)
    g2 = a2 + ((kappa - 1.0) if debiased else kappa) * Xm
    w = np.sqrt(np.maximum(g2, 0.0))
    mean = w.mean() if N else 0.0
    w += floor * (mean if mean > 0 else 1.0)
    inv = np.zeros(N)
    for l in range(N):
        if a2[l] > 0:
            inv[l] = 1.0 / np.sqrt(a2[l])
    e = Xm.copy() if debiased else np.zeros(N)
    return B, w, g2 / w, kappa * Xm / w, e, inv, kappa * Xm, v_trace


@njit(cache=True)
def _pick(w, perm, lo, hi, u, skip):
    """The member of perm[lo:hi] (other than `skip`) where the running sum of w passes u."""
    acc, last = 0.0, -1
    for t in range(lo, hi):
        v = perm[t]
        if v == skip:
            continue
        acc += w[v]
        last = v
        if u < acc:
            return v
    return last


@njit(cache=True)
def _sums(B, w, q, x, e, perm, lo, hi):
    """The sums of (3) over the cluster perm[lo:hi]: S (the row vector Σ B_l), W, Q, X, E and
    ‖S‖²_λ."""
    r = B.shape[1]
    S = np.zeros(r)
    W = Q = X = E = 0.0
    for t in range(lo, hi):
        v = perm[t]
        for d in range(r):
            S[d] += B[v, d]
        W += w[v]
        Q += q[v]
        X += x[v]
        E += e[v]
    s2 = 0.0
    for d in range(r):
        s2 += S[d] * S[d]
    return S, W, Q, X, E, s2


@njit(cache=True)
def _split(B, w, q, x, e, inv, Xi, perm, lo, hi, state, proj):
    """Split the cluster perm[lo:hi] (≥ 2 members) [§10]: two distinct anchors ∝ w (the second
    ∝ w among the rest, as if w of the first were 0), δ = B_b − B_a
    (a Gaussian direction where either column or their difference is zero), sort by the
    projections of the normalised columns, and cut at the first arg-min of (7). Re-sorts the
    range; returns (k, head (U+I, I), tail (U+I, I))."""
    n, r = hi - lo, B.shape[1]
    Sn, Wn, Qn, Xn, En, s2n = _sums(B, w, q, x, e, perm, lo, hi)
    a1 = _pick(w, perm, lo, hi, uniform(state) * Wn, -1)
    a2 = _pick(w, perm, lo, hi, uniform(state) * (Wn - w[a1]), a1)
    delta = B[a2] - B[a1]
    ok = inv[a1] > 0 and inv[a2] > 0
    if ok:
        ok = False
        for d in range(r):
            if delta[d] != 0.0:
                ok = True
                break
    while not ok:                                    # Box–Muller normals; never all zero
        for d in range(r):
            u1 = 1.0 - uniform(state)
            delta[d] = np.sqrt(-2.0 * np.log(u1)) * np.cos(2.0 * np.pi * uniform(state))
            if delta[d] != 0.0:
                ok = True
        if r == 0:
            break
    for t in range(n):
        v = perm[lo + t]
        p = 0.0
        for d in range(r):
            p += B[v, d] * delta[d]
        proj[t] = p * inv[v]
    order = np.argsort(proj[:n], kind="mergesort")
    members = perm[lo:hi].copy()
    for t in range(n):
        perm[lo + t] = members[order[t]]
    # the prefix sums of (7) in sorted order
    Sk = np.zeros(r)
    W = Q = X = E = s2 = xk = 0.0
    best, kb = np.inf, 1
    bW = bQ = bX = bE = bs2 = bx = 0.0
    for t in range(n - 1):
        v = perm[lo + t]
        sb = bb = nb = 0.0
        for d in range(r):
            b = B[v, d]
            sb += Sk[d] * b
            bb += b * b
            nb += Sn[d] * b
            Sk[d] += b
        s2 += 2.0 * sb + bb
        xk += nb
        W += w[v]
        Q += q[v]
        X += x[v]
        E += e[v]
        f = W * Q + (Wn - W) * (Qn - Q) + 2.0 * (xk - s2)
        if f < best:
            best, kb = f, t + 1
            bW, bQ, bX, bE, bs2, bx = W, Q, X, E, s2, xk
    if kb == 1:
        hc = hI = Xi[perm[lo]]
    else:
        hc, hI = bW * bQ - bs2 + bE, bW * bX
    if n - kb == 1:
        tc = tI = Xi[perm[hi - 1]]
    else:
        tW = Wn - bW
        tc = tW * (Qn - bQ) - (s2n - 2.0 * bx + bs2) + (En - bE)
        tI = tW * (Xn - bX)
    return kb, hc, hI, tc, tI


@njit(cache=True)
def _initial_cost(B, w, q, x, e, Xi, perm, lo, hi):
    """(U+I, I) of the cluster perm[lo:hi] by (3); a singleton exactly."""
    if hi - lo == 1:
        return Xi[perm[lo]], Xi[perm[lo]]
    _, W, Q, X, E, s2 = _sums(B, w, q, x, e, perm, lo, hi)
    return W * Q - s2 + E, W * X


@njit(cache=True)
def refine(B, w, q, x, e, inv, Xi, zero, base, work, v_trace, mode, target, early_exit, patience,
           state, perm, bounds, cost_out, I_out, trace):
    """Refine one local matrix [§11]. The initial clustering is {VRLs with a non-zero column
    somewhere} ∪ {the zero cluster, never split} [§9, §12].

    mode ADAPTIVE: pop the cluster with the largest U+I and split it, tracking
    c(K) = (base + work[K])(V_trace + Σ U+I), base = Nρ, work[K] a pixel's gather cost with K
    clusters (K itself in pairs; gather_work() with lanes and a near field), non-decreasing;
    stop once no cluster can be split or, with early_exit, once (base + work[K])·V_unc ≥ best
    (no later state can do better: K only grows, work with it, and
    Σ U+I ≥ Σ κΞ = V_int^unc), or with patience > 0 once that many splits in a row found no
    better c; restore the best state. That bound alone splits about 2.4× past the optimum on
    real passes, where c(K) falls to one minimum and then rises: 4 splits of patience stop at
    1.7× and chose the bound's state in 99 % of the slices measured (BENCHMARKS.md). mode FIXED: split until `target`
    clusters exist or none can be split.

    Writes perm (N,) and bounds (K+1,) of the chosen clusters (ranges of perm, in order), their
    (U+I, I) into cost_out, I_out, and c(K) of every state evaluated into trace. Returns
    (K, Σ U, Σ I, c, K0, number of c values in trace)."""
    N = perm.size
    nz = 0
    for l in range(N):
        if not zero[l]:
            perm[nz] = l
            nz += 1
    t = nz
    for l in range(N):
        if zero[l]:
            perm[t] = l
            t += 1
    cap = 2 + 2 * N
    lo, hi = np.empty(cap, np.int64), np.empty(cap, np.int64)
    cost, Ic = np.empty(cap), np.empty(cap)
    born, died = np.zeros(cap, np.int64), np.full(cap, np.iinfo(np.int64).max)
    key = np.full(cap, -np.inf)
    nodes = 0
    if nz > 0:
        lo[0], hi[0] = 0, nz
        cost[0], Ic[0] = _initial_cost(B, w, q, x, e, Xi, perm, 0, nz)
        if nz >= 2:
            key[0] = cost[0]
        nodes = 1
    if nz < N:
        lo[nodes], hi[nodes] = nz, N
        cost[nodes], Ic[nodes] = _initial_cost(B, w, q, x, e, Xi, perm, nz, N)
        nodes += 1
    K0 = nodes
    K, steps, total = nodes, 0, 0.0
    for j in range(nodes):
        total += cost[j]
    v_unc = v_trace
    for l in range(N):
        v_unc += Xi[l]
    best = (base + work[K]) * (v_trace + total)
    best_steps = 0
    trace[0] = best
    ntrace = 1
    proj = np.empty(N)
    while True:
        if mode == FIXED and K >= target:
            break
        j, kmax = -1, -np.inf
        for c in range(nodes):
            if key[c] > kmax:
                kmax, j = key[c], c
        if j < 0:
            break                                    # every cluster is a singleton or zero
        key[j] = -np.inf
        k, hc, hI, tc, tI = _split(B, w, q, x, e, inv, Xi, perm, lo[j], hi[j], state, proj)
        steps += 1
        died[j] = steps
        a = nodes
        lo[a], hi[a], cost[a], Ic[a], born[a] = lo[j], lo[j] + k, hc, hI, steps
        lo[a + 1], hi[a + 1], cost[a + 1], Ic[a + 1], born[a + 1] = lo[j] + k, hi[j], tc, tI, steps
        if k >= 2:
            key[a] = hc
        if hi[j] - lo[j] - k >= 2:
            key[a + 1] = tc
        nodes += 2
        K += 1
        total += hc + tc - cost[j]
        if mode == ADAPTIVE:
            c = (base + work[K]) * (v_trace + total)
            trace[ntrace] = c
            ntrace += 1
            if c < best:
                best, best_steps = c, steps
            if early_exit and (base + work[K]) * v_unc >= best:
                break
            if patience > 0 and steps - best_steps >= patience:
                break
    if mode == FIXED:
        best_steps = steps
        best = (base + work[K]) * (v_trace + total)
    # the clusters alive after best_steps splits, in perm order
    alive = np.empty(nodes, np.int64)
    na = 0
    for c in range(nodes):
        if born[c] <= best_steps and died[c] > best_steps:
            alive[na] = c
            na += 1
    alive = alive[:na]
    alive = alive[np.argsort(lo[alive], kind="mergesort")]
    U = I = 0.0
    bounds[0] = 0
    for t in range(na):
        c = alive[t]
        bounds[t + 1] = hi[c]
        cost_out[t], I_out[t] = cost[c], Ic[c]
        U += cost[c] - Ic[c]
        I += Ic[c]
    return na, U, I, best, K0, ntrace


@njit(cache=True)
def draw_representatives(w, perm, bounds, K, state, vrl, weight, eps=0.0):
    """One representative per cluster C = perm[bounds[t]:bounds[t+1]] and its weight 1/p_rep
    (1 for a singleton) [§9, C.2]. The draw is the defensive mixture
        p_l = (1 − ε) w_l / W_C + ε / |C|,
    unbiased for every ε in [0, 1]; ε = 0 is the paper's p_l = w_l / W_C (weight W_C / w_l), and
    ε > 0 bounds every weight by |C| / ε, whatever the rows saw. One uniform per cluster: below ε
    it picks a member uniformly, above it (rescaled) ∝ w, so ε = 0 draws as before."""
    for t in range(K):
        a, b = bounds[t], bounds[t + 1]
        n = b - a
        if n == 1:
            vrl[t], weight[t] = perm[a], 1.0
            continue
        W = 0.0
        for j in range(a, b):
            W += w[perm[j]]
        u = uniform(state)
        pick = perm[b - 1]
        if u < eps:
            pick = perm[a + min(int(u / eps * n), n - 1)]
        else:
            u = (u - eps) / (1.0 - eps) * W
            acc = 0.0
            for j in range(a, b):
                acc += w[perm[j]]
                if u < acc:
                    pick = perm[j]
                    break
        vrl[t], weight[t] = pick, W / ((1.0 - eps) * w[pick] + eps * W / n)


@njit(cache=True, parallel=True)
def refine_slices(A, xi2, order, starts, rho, zero, kappa, debiased, floor, near, lane, mode,
                  target, patience, todo, seed, perm, bounds, K, U, I, c, v_trace, v_unc, w_out, vrl,
                  weight, eps=0.0):
    """Refine and draw every slice s with todo[s] (its rows order[starts[s]:starts[s+1]],
    λ = 1/n_s, base Nρ_s, gather cost gather_work(near pairs of its rows, lane)), the slices in
    parallel on the host's cores (each writes only its
    own rows of the outputs and draws from its own stream, so the result does not depend on
    the threads). A slice whose rows saw nothing (V_unc = 0) is left with K[s] = 0 for the
    caller (cluster_pass gives it one cluster). w_out gets each slice's column weights."""
    S = rho.size
    for s in prange(S):
        if todo[s]:
            _refine_slice(A, xi2, order[starts[s]:starts[s + 1]], rho[s], zero, kappa, debiased,
                          floor, near, lane, mode, target, patience, seed, s, perm[s], bounds[s], K,
                          U, I, c, v_trace, v_unc, w_out[s], vrl[s], weight[s], eps)


@njit(cache=True)
def lane_work(m, lane, lanes):
    """The gather's cost of m pairs of one pixel (a number or an array), in pairs evaluated at
    full lanes: (m + lane · L·⌈m / L⌉) / (1 + lane), L = lanes (see gather_work)."""
    return (m + lane * lanes * np.ceil(m / lanes)) / (1.0 + lane)


@njit(cache=True)
def gather_work(near, lane, lanes, work):
    """work[K], K = 0 … work.size − 1: a pixel's gather cost with K clusters, in pairs evaluated
    at full lanes (§11's K counted as the gather spends it, our extension), the mean over rows of
        (K + n_i + lane · L·⌈(K + n_i) / L⌉) / (1 + lane),
    n_i the row's near pairs (vrl/near.h, evaluated beside its K draws), L = lanes: a pixel whose
    pairs the gather evaluates L at a time on their own, where a batch costs lane × its L pairs'
    own work whether its lanes are full or not. Where a slice's pixels have alike eye chains the
    gather fills its lanes across them instead (gather.cl), and lane = 0 describes it. lane = 0
    and no near pairs: work[K] = K, the paper's."""
    m = max(near.size, 1)
    for k in range(work.size):
        acc = 0.0
        for i in range(m):
            acc += lane_work(k + (near[i] if near.size else 0.0), lane, lanes)
        work[k] = acc / m
    return work


@njit(cache=True)
def _refine_slice(A, xi2, rows, rho, zero, kappa, debiased, floor, near, lane, mode, target,
                  patience, seed, s, perm, bounds, K, U, I, c, v_trace, v_unc, w_out, vrl, weight,
                  eps):
    N = A.shape[1]
    lam = np.full(rows.size, 1.0 / rows.size)
    B, w, q, x, e, inv, Xi, vt = local_table(A, xi2, rows, lam, kappa, debiased, floor)
    w_out[:] = w
    vu = vt + Xi.sum()
    v_trace[s], v_unc[s] = vt, vu
    if vu == 0.0:
        K[s] = 0
        return
    state = stream(seed, s)
    trace = np.empty(N + 2)
    cost_out, I_out = np.empty(N + 1), np.empty(N + 1)
    work = gather_work(near[rows], lane, PAIR_LANES, np.empty(N + 2))
    k, u, i, cb, _, _ = refine(B, w, q, x, e, inv, Xi, zero, N * rho, work, vt, mode, target,
                               True, patience, state, perm, bounds, cost_out, I_out, trace)
    K[s], U[s], I[s], c[s] = k, u, i, cb
    draw_representatives(w, perm, bounds, k, state, vrl, weight, eps)
