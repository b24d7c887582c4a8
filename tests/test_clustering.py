"""Unit tests of vrlcl.clustering (numpy only): the variance model, the prefix-sum split, the
stopping rule, representative sampling, the zero cluster, the fallback, fixed-β and unclustered.

Every statistical tolerance is 5 standard errors of the quantity compared, with the standard
error measured from the simulated samples themselves (never tuned); with fixed seeds the tests
are deterministic, and a 5σ miss would have probability ~6e-7 per comparison.
"""
import itertools

import numpy as np
import pytest

from vrlcl.clustering import (
    LocalMatrix, benchmark_cluster_pass, best_split, cluster_cost, cluster_pass, column_weights,
    refine_adaptive, refine_fixed, representative_table, sample_representatives, split_costs,
    trace_variance)

Z5 = 5.0   # tolerance in standard errors


def structured_matrix(rng, rows=6, groups=4, per_group=10, rel_noise=0.3, n_zero=0):
    """A, ξ² with `groups` families of VRLs whose columns share a shape over the rows (the
    structure clustering can exploit), K = 2 style integration noise, and `n_zero` all-zero
    columns appended."""
    shapes = rng.random((groups, rows)) ** 3 + 0.01
    cols = [shapes[g] * rng.lognormal(0.0, 0.5, per_group)[:, None] for g in range(groups)]
    A = np.concatenate(cols).T                               # rows × (groups·per_group)
    xi2 = (rel_noise * A) ** 2 * rng.uniform(0.5, 1.5, A.shape)
    A = np.concatenate([A, np.zeros((rows, n_zero))], axis=1)
    xi2 = np.concatenate([xi2, np.zeros((rows, n_zero))], axis=1)
    return A, xi2


def brute_force_split_cost(A, xi2, w, order, lam, debiased):
    """U+I of head + tail for every split point by the direct formula (no prefix sums)."""
    out = []
    for k in range(1, len(order)):
        out.append(sum(sum(cluster_cost(A, xi2, w, part, lam, debiased))
                       for part in (order[:k], order[k:])))
    return np.array(out)


# ---------------------------------------------------------------------------------------------
# §10: the prefix-sum split cost
# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("debiased", [False, True])
def test_prefix_split_cost_equals_brute_force(debiased):
    rng = np.random.default_rng(1)
    for trial in range(20):
        rows, N = rng.integers(1, 9), rng.integers(2, 25)
        A = rng.random((rows, N)) * (rng.random((rows, N)) < 0.7)
        xi2 = 0.1 * rng.random((rows, N)) * (A > 0)
        lam = rng.random(rows) + 0.1
        lam /= lam.sum()
        local = LocalMatrix(A, xi2, lam, debiased=debiased)
        order = rng.permutation(N)
        fast = split_costs(local, order)
        slow = brute_force_split_cost(A, xi2, local.w, order, lam, debiased)
        scale = np.abs(slow).max() + 1e-300
        assert np.max(np.abs(fast - slow)) <= 1e-11 * scale
        assert best_split(local, order) == int(np.argmin(slow)) + 1 or \
            np.isclose(slow.min(), slow[best_split(local, order) - 1], rtol=1e-12)


def test_local_cost_matches_direct_formula_and_singletons():
    rng = np.random.default_rng(2)
    A, xi2 = structured_matrix(rng)
    for debiased in (False, True):
        local = LocalMatrix(A, xi2, debiased=debiased)
        members = rng.choice(A.shape[1], 7, replace=False)
        tot, I = local.cost(members)
        U_d, I_d = cluster_cost(A, xi2, local.w, members, debiased=debiased)
        assert np.isclose(tot, U_d + I_d, rtol=1e-12) and np.isclose(I, I_d, rtol=1e-12)
        if not debiased:                   # plug-in: U ≥ 0 (Cauchy–Schwarz); debiased U may be < 0
            assert U_d >= -1e-12 * tot
        assert tot >= local.Xi[members].sum() * (1 - 1e-12)           # U+I ≥ Σ Ξ (the bound of §11)
        l = members[0]
        assert local.cost([l]) == (local.Xi[l], local.Xi[l])          # singleton: U = 0, I = Ξ_l


def test_cost_identity_at_optimal_weights():
    # §8: with w_l = g_l exactly (no floor), U + I = W² − Σ_i λ_i S_i²
    rng = np.random.default_rng(3)
    A, xi2 = structured_matrix(rng)
    local = LocalMatrix(A, xi2, floor=0.0)
    members = np.arange(A.shape[1])
    W = local.w.sum()
    S = A.sum(axis=1)
    assert np.isclose(sum(cluster_cost(A, xi2, local.w, members)), W * W - np.mean(S * S), rtol=1e-12)


# ---------------------------------------------------------------------------------------------
# §8: the variance model against simulation, and the estimator's expectation
# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("kappa", [1.0, 2.0])
def test_predicted_variance_matches_simulated_estimator(kappa):
    """V_clust + V_int predicted from the true A, ξ² equals the λ-mean over rows of the variance
    of Y_i = Σ_C (W_C/w_r)(A_ir + ε), r ∝ w, ε ~ N(0, κξ²_ir): κ = K_matrix / K_gather is a
    gather with fewer samples than the matrix (C.4)."""
    rng = np.random.default_rng(4)
    A, xi2 = structured_matrix(rng, rows=5, groups=3, per_group=8, rel_noise=0.5)
    local = LocalMatrix(A, xi2, kappa=kappa)         # true values: the plug-in model is exact
    # an arbitrary clustering that mixes the families (so that U matters) plus a singleton
    perm = np.random.default_rng(5).permutation(A.shape[1])
    clusters = [perm[:1], perm[1:6], perm[6:14], perm[14:]]
    U = sum(cluster_cost(A, xi2, local.w, m, kappa=kappa)[0] for m in clusters)
    I = sum(cluster_cost(A, xi2, local.w, m, kappa=kappa)[1] for m in clusters)
    predicted = U + I
    assert U > 0.1 * predicted and I > 0.1 * predicted          # both parts matter here
    assert np.isclose(predicted, sum(local.cost(m)[0] for m in clusters), rtol=1e-12)

    M = 200_000
    Y = np.zeros((M, A.shape[0]))
    for members in clusters:
        p, weight = representative_table(local.w, members)
        pick = rng.choice(len(members), size=M, p=p)
        rep = members[pick]
        noise = rng.standard_normal((M, A.shape[0])) * np.sqrt(kappa * xi2[:, rep].T)
        Y += weight[pick][:, None] * (A[:, rep].T + noise)
    d = ((Y - A.sum(axis=1)) ** 2).mean(axis=1)     # Σ_i λ_i (Y_i − μ_i)², λ = 1/rows, μ exact
    se = d.std(ddof=1) / np.sqrt(M)
    assert abs(d.mean() - predicted) < Z5 * se, (d.mean(), predicted, se)


@pytest.mark.parametrize("eps", [0.0, 0.3])
def test_estimator_expectation_is_the_unclustered_sum_exactly(eps):
    """Enumerates every joint draw of the clusters' representatives (ε: the defensive mixture)."""
    rng = np.random.default_rng(6)
    A, xi2 = structured_matrix(rng, rows=4, groups=2, per_group=5)
    A[:, 0] = 0.0                                    # a locally zero VRL: only the floor keeps it
    xi2[:, 0] = 0.0
    local = LocalMatrix(A, xi2)
    res = refine_fixed(local, np.zeros(A.shape[1], bool), 3, np.random.default_rng(7))
    tables = [(m, *representative_table(local.w, m, eps)) for m in res.clusters]
    expect = np.zeros(A.shape[0])
    total_p = 0.0
    for draw in itertools.product(*[range(len(m)) for m, _, _ in tables]):
        prob = np.prod([p[j] for (_, p, _), j in zip(tables, draw)])
        value = sum(wt[j] * A[:, m[j]] for (m, _, wt), j in zip(tables, draw))
        expect += prob * value
        total_p += prob
    assert np.isclose(total_p, 1.0, rtol=1e-12)
    assert np.allclose(expect, A.sum(axis=1), rtol=1e-12, atol=0)


@pytest.mark.parametrize("eps", [0.0, 0.25])
def test_sampler_draws_with_the_table_probabilities(eps):
    rng = np.random.default_rng(8)
    A, xi2 = structured_matrix(rng, rows=4, groups=2, per_group=4, n_zero=2)
    local = LocalMatrix(A, xi2)
    clusters = [np.array([0, 1, 2]), np.array([3]), np.array([4, 5, 6, 7, 8, 9])]
    M = 10_000
    counts = np.zeros(A.shape[1])
    tables = [representative_table(local.w, c, eps) for c in clusters]
    for it in range(M):
        vrl, weight = sample_representatives(local.w, clusters, rng, eps)
        counts[vrl] += 1
        if it < 200:                       # the weight that goes with each drawn VRL
            for c, (_, tw), v, wt in zip(clusters, tables, vrl, weight):
                assert v in c and np.isclose(wt, tw[list(c).index(v)], rtol=1e-12)
    for c in clusters:
        p, _ = representative_table(local.w, c, eps)
        f = counts[c] / M
        se = np.sqrt(p * (1 - p) / M) + 1e-300
        assert np.all(np.abs(f - p) <= Z5 * se)
        assert np.all(p > 0)


@pytest.mark.parametrize("eps", [0.0, 0.1, 0.5])
def test_compiled_draw_uses_the_table_and_bounds_the_weights(eps):
    """refine.draw_representatives (what a render uses) draws each member with the defensive
    mixture's p (frequencies within 5 s.e.), returns the table's weight 1/p with it, and with
    ε > 0 no weight exceeds |C|/ε, even for a member the rows gave the floor weight only."""
    from vrlcl.clustering import refine as rf
    from vrlcl.hostrng import stream
    w = np.array([5.0, 1e-4, 0.3, 2.0, 1e-4, 7.0, 0.01])       # two members the rows barely saw
    perm = np.array([3, 0, 1, 6, 2, 5, 4], np.int64)
    bounds = np.array([0, 4, 5, 7], np.int64)                 # clusters {3,0,1,6}, {2}, {5,4}
    clusters = [perm[bounds[t]:bounds[t + 1]] for t in range(3)]
    tables = [representative_table(w, c, eps) for c in clusters]
    M = 20_000
    counts = np.zeros(w.size)
    vrl, weight = np.zeros(3, np.int64), np.zeros(3)
    state = stream(11, 3)
    for _ in range(M):
        rf.draw_representatives(w, perm, bounds, 3, state, vrl, weight, eps)
        counts[vrl] += 1
        for c, (_, tw), v, wt in zip(clusters, tables, vrl, weight):
            assert np.isclose(wt, tw[list(c).index(v)], rtol=1e-12)
            if eps > 0:
                assert wt <= len(c) / eps * (1 + 1e-12)
    for c, (p, _) in zip(clusters, tables):
        se = np.sqrt(p * (1 - p) / M)
        assert np.all(np.abs(counts[c] / M - p) <= Z5 * se + 1e-12)
    if eps == 0:      # the floor-weighted member of the big cluster: W_C/w, 7,000 times its share
        assert tables[0][1][list(clusters[0]).index(1)] > 7e4


def test_debiased_cost_is_unbiased_and_plugin_bias_is_as_predicted():
    """For fixed w and a fixed cluster, E[debiased cost(Â, ξ̂²)] = true cost, and the plug-in
    cost exceeds it by Σ_l Ξ_l (W/w_l − 1) [§8]."""
    rng = np.random.default_rng(9)
    A, xi2 = structured_matrix(rng, rows=5, groups=2, per_group=6, rel_noise=0.6)
    local = LocalMatrix(A, xi2)
    w, members = local.w, np.arange(A.shape[1])
    truth = sum(cluster_cost(A, xi2, w, members))
    K = 4                                            # K samples per pair: ξ̂² ~ ξ² χ²_{K−1}/(K−1)
    M = 10_000
    deb, plug = np.empty(M), np.empty(M)
    for m in range(M):
        Ah = A + np.sqrt(xi2) * rng.standard_normal(A.shape)
        xh = xi2 * rng.chisquare(K - 1, A.shape) / (K - 1)
        deb[m] = sum(cluster_cost(Ah, xh, w, members, debiased=True))
        plug[m] = sum(cluster_cost(Ah, xh, w, members, debiased=False))
    Xi = xi2.mean(axis=0)
    bias = (Xi * (w.sum() / w - 1)).sum()
    for est, target in ((deb, truth), (plug, truth + bias)):
        se = est.std(ddof=1) / np.sqrt(M)
        assert abs(est.mean() - target) < Z5 * se, (est.mean(), target, se)


def test_trace_variance_is_unbiased_with_the_paper_factor():
    """E[raw V_trace] = N·Var(C/N) for iid VRLs observed with integration noise [paper §3]."""
    rng = np.random.default_rng(10)
    rows, N, M = 3, 12, 20_000
    scale = np.array([1.0, 0.5, 2.0])[:, None]
    v = np.empty(M)
    for m in range(M):
        C = rng.exponential(1.0, (1, N)) * scale / N          # exact contributions C(X_l, i)/N
        sd = 0.3 * C
        Ah = C + sd * rng.standard_normal(C.shape)
        xh = sd ** 2 * rng.chisquare(1, C.shape)              # K = 2: unbiased for sd²
        v[m] = trace_variance(Ah, xh, clamp=False)
    target = np.mean((scale[:, 0] ** 2) * 1.0 / N)            # N·Var(C/N), Var(Exp(1)) = 1
    se = v.std(ddof=1) / np.sqrt(M)
    assert abs(v.mean() - target) < Z5 * se, (v.mean(), target, se)
    # and the clamp [§15.9]: pure noise gives a negative raw value, clamped to 0
    Ah = np.ones((2, 10))
    assert trace_variance(Ah, np.ones((2, 10))) == 0.0
    assert trace_variance(Ah, np.ones((2, 10)), clamp=False) < 0


# ---------------------------------------------------------------------------------------------
# §11: the stopping rule
# ---------------------------------------------------------------------------------------------

def test_stopping_rule_stops_at_the_minimum_of_c():
    rng = np.random.default_rng(11)
    A, xi2 = structured_matrix(rng, rows=8, groups=5, per_group=12, rel_noise=0.4, n_zero=3)
    zero = np.zeros(A.shape[1], bool)
    zero[-3:] = True
    local = LocalMatrix(A, xi2)
    rho = 0.05
    base = A.shape[1] * rho
    full = refine_adaptive(local, zero, rho, np.random.default_rng(12), early_exit=False)
    fast = refine_adaptive(local, zero, rho, np.random.default_rng(12), early_exit=True)
    c_all = np.array(full.c_trace)
    K_all = full.K0 + np.arange(len(c_all))
    assert K_all[-1] == A.shape[1] - 3 + 1          # split to singletons; the zero cluster stays whole
    k_best = int(np.argmin(c_all))                  # first minimum
    assert 0 < k_best < len(c_all) - 1              # an interior optimum: the example means something
    # the early-exit run follows the same split sequence and picks the global arg-min
    assert np.allclose(fast.c_trace, c_all[:len(fast.c_trace)], rtol=1e-12)
    assert len(fast.c_trace) < len(c_all)           # it did exit early
    assert fast.K == K_all[k_best]
    # the lower bound (Nρ + K) V_unc is never violated, anywhere along the sequence
    assert np.all(c_all >= (base + K_all) * local.v_unc * (1 - 1e-12))
    # Σ (U + I) never increases with a split
    sig = c_all / (base + K_all) - local.v_trace
    assert np.all(np.diff(sig) <= 1e-12 * sig[0])
    # the chosen state's c, recomputed from its clusters by the direct formula
    sig_direct = sum(sum(cluster_cost(A, xi2, local.w, m)) for m in fast.clusters)
    assert np.isclose((base + fast.K) * (local.v_trace + sig_direct), c_all[k_best], rtol=1e-9)
    assert np.isclose(fast.U.sum() + fast.I.sum(), sig_direct, rtol=1e-9)
    # a partition of all VRLs, the zero cluster kept whole
    allv = np.sort(np.concatenate(fast.clusters))
    assert np.array_equal(allv, np.arange(A.shape[1]))
    assert any(set(m) == {A.shape[1] - 3, A.shape[1] - 2, A.shape[1] - 1} for m in fast.clusters)


# ---------------------------------------------------------------------------------------------
# cluster_pass: the CSR lists, zero cluster, fallback, fixed-β, unclustered
# ---------------------------------------------------------------------------------------------

def make_pass(rng, S=6, rows_per=5, N=60, zero_vrls=(), dark_slices=()):
    """A small pass: slice s sees VRL family s % 4 strongly; `zero_vrls` are zero everywhere,
    `dark_slices` get all-zero rows."""
    R = S * rows_per
    rows_slice = np.repeat(np.arange(S), rows_per)
    fam = np.arange(N) % 4
    A = rng.random((R, N)) * 0.05
    A += (fam[None, :] == (rows_slice[:, None] % 4)) * rng.random((R, N))
    xi2 = (0.3 * A) ** 2
    A[:, list(zero_vrls)] = 0
    xi2[:, list(zero_vrls)] = 0
    for s in dark_slices:
        A[rows_slice == s] = 0
        xi2[rows_slice == s] = 0
    sizes = np.full(S, rows_per * 40)
    return A.astype(np.float32), xi2.astype(np.float32), rows_slice, sizes


def check_csr(cl, N, w_of=None):
    S = cl.num_slices
    assert cl.offsets.shape == (S + 2,) and cl.offsets[0] == 0
    assert np.all(np.diff(cl.offsets) == cl.clusters_per_slice)
    assert cl.vrl.dtype == np.int32 and cl.weight.dtype == np.float32 and cl.offsets.dtype == np.int32
    for s in range(S + 1):
        clusters = cl.clusters[s]
        assert np.array_equal(np.sort(np.concatenate(clusters)), np.arange(N))  # a partition
        vrl, wt = cl.entries(s)
        assert len(vrl) == len(clusters) == cl.n_rend_per_pixel[s]
        for m, v, x in zip(clusters, vrl, wt):
            assert v in m
            assert (x == 1.0) if len(m) == 1 else (x >= 1.0)


@pytest.mark.parametrize("debiased", [False, True])
def test_cluster_pass_adaptive_structure(debiased):
    rng = np.random.default_rng(13)
    N = 60
    A, xi2, rs, sizes = make_pass(rng, N=N, zero_vrls=(5, 17, 33))
    cl = cluster_pass(A, xi2, rs, sizes, N, rng=np.random.default_rng(14), debiased=debiased)
    check_csr(cl, N)
    assert set(cl.zero_vrls) == {5, 17, 33}
    S = cl.num_slices
    assert not cl.used_fallback.any()
    assert np.all(cl.v_trace >= 0) and np.all(cl.c > 0)
    assert np.array_equal(cl.n_prep, N * np.array([5] * S + [5 * S]))
    assert cl.clusters_per_slice[S] == round(N / 5)                   # fallback target N/5
    for s in range(S + 1):
        # the zero cluster: kept whole, one representative with weight |Z| (uniform floor weights)
        zc = [i for i, m in enumerate(cl.clusters[s]) if set(m) == {5, 17, 33}]
        assert len(zc) == 1
        vrl, wt = cl.entries(s)
        assert vrl[zc[0]] in (5, 17, 33) and np.isclose(wt[zc[0]], 3.0)
        # estimates recomputed from the clusters on the slice's rows
        rows = np.flatnonzero(rs == s) if s < S else np.arange(len(rs))
        local = LocalMatrix(A[rows].astype(float), xi2[rows].astype(float), debiased=debiased)
        sig = sum(sum(cluster_cost(A[rows].astype(float), xi2[rows].astype(float), local.w, m,
                                   debiased=debiased)) for m in cl.clusters[s])
        assert np.isclose(cl.v_clust[s] + cl.v_int[s], sig, rtol=1e-9)
        assert np.isclose(cl.v_trace[s], local.v_trace, rtol=1e-12)
        rho = len(rows) / (sizes[s] if s < S else sizes.sum())
        assert np.isclose(cl.c[s], (N * rho + len(cl.clusters[s])) * (local.v_trace + sig), rtol=1e-9)


def test_zero_weight_vrls_keep_positive_probability():
    rng = np.random.default_rng(15)
    N = 40
    A, xi2, rs, sizes = make_pass(rng, N=N)
    A[rs == 0, 7] = 0                      # VRL 7 is zero in slice 0 only
    xi2[rs == 0, 7] = 0
    rows = np.flatnonzero(rs == 0)
    w = column_weights(A[rows].astype(float), xi2[rows].astype(float))
    floor = 0.01 * np.sqrt(((A[rows].astype(float) ** 2 + xi2[rows]).mean(axis=0))).mean()
    assert w[7] > 0 and np.isclose(w[7], floor, rtol=1e-6)        # exactly the 1 % floor
    cl = cluster_pass(A, xi2, rs, sizes, N, rng=np.random.default_rng(16))
    local = LocalMatrix(A[rows].astype(float), xi2[rows].astype(float))
    for m in cl.clusters[0]:
        p, _ = representative_table(local.w, m)
        assert np.all(p > 0)
    # all weights zero: the floor is 0.01 and sampling is uniform
    assert np.allclose(column_weights(np.zeros((3, 5)), np.zeros((3, 5))), 0.01)


def test_dark_slices_get_one_cluster_and_slices_without_rows_the_fallback():
    rng = np.random.default_rng(17)
    N = 50
    A, xi2, rs, sizes = make_pass(rng, N=N, dark_slices=(2, 4))
    sizes = sizes.copy()
    sizes = np.append(sizes, 30)           # slice 6: pixels but no rows (an empty matrix)
    cl = cluster_pass(A, xi2, rs, sizes, N, rng=np.random.default_rng(18))
    S = cl.num_slices
    assert S == 7
    assert list(np.flatnonzero(cl.used_fallback)) == [6]
    fb_vrl, fb_w = cl.entries(S)
    assert np.array_equal(cl.entries(6)[0], fb_vrl) and np.array_equal(cl.entries(6)[1], fb_w)
    for s in (2, 4):                       # rows that saw nothing: V = 0 at every K, so K = 1
        assert cl.v_unc[s] == 0 and cl.clusters_per_slice[s] == 1 and cl.c[s] == 0
        assert len(cl.clusters[s]) == 1 and len(cl.clusters[s][0]) == N
    check_csr(cl, N)


def test_a_dark_slice_list_is_unbiased_for_pixels_that_do_see_light():
    """The one cluster of a dark slice must keep every VRL reachable: applied to rows that do
    receive light (a slice can be lit where its sampled rows were not), its estimate averages
    to Σ_l A[row, l] over passes, the zero-column VRLs included."""
    rng = np.random.default_rng(41)
    N = 40
    A, xi2, rs, sizes = make_pass(rng, N=N, zero_vrls=(3, 11), dark_slices=(1,))
    A64 = A.astype(float)
    lit = np.flatnonzero(rs != 1)
    probe = A64[lit].copy()
    probe[:, [3, 11]] = 0.5 * probe.max()  # light from VRLs that no sampled row saw
    truth = probe.sum(axis=1)
    passes = 400
    est = np.zeros((passes, len(lit)))
    for p in range(passes):
        cl = cluster_pass(A, xi2, rs, sizes, N, rng=np.random.default_rng(2000 + p))
        vrl, wt = cl.entries(1)
        assert len(vrl) == 1
        est[p] = wt[0] * probe[:, vrl[0]]
    mean = est.mean(axis=0)
    se = est.std(axis=0, ddof=1) / np.sqrt(passes)
    assert np.all(np.abs(mean - truth) <= Z5 * se + 1e-6 * truth)


def test_no_rows_at_all_gives_one_uniform_cluster():
    N = 12
    cl = cluster_pass(np.zeros((0, N), np.float32), np.zeros((0, N), np.float32),
                      np.zeros(0, np.int32), np.zeros(0, np.int64), N, rng=np.random.default_rng(0))
    assert cl.num_slices == 0 and cl.clusters_per_slice.tolist() == [1]
    vrl, wt = cl.entries(0)
    assert wt[0] == N                       # uniform pick among all N, weight N: still unbiased


def test_fixed_beta_gives_n_over_beta_clusters():
    rng = np.random.default_rng(19)
    N = 100
    A, xi2, rs, sizes = make_pass(rng, N=N, zero_vrls=(3, 4))
    for beta in (4, 10, 25):
        cl = cluster_pass(A, xi2, rs, sizes, N, method="fixed", beta=beta, rng=np.random.default_rng(20))
        assert np.all(cl.clusters_per_slice[:-1] == N // beta)
        check_csr(cl, N)
    # fewer splittable VRLs than asked: stops at all singletons (plus the zero cluster)
    cl = cluster_pass(A[:, :6], xi2[:, :6], rs, sizes, 6, method="fixed", beta=0.5,
                      rng=np.random.default_rng(21))
    assert np.all(cl.clusters_per_slice[:-1] == 5)
    with pytest.raises(ValueError):
        cluster_pass(A, xi2, rs, sizes, N, method="fixed")


def test_unclustered_is_the_identity():
    rng = np.random.default_rng(22)
    N = 30
    A, xi2, rs, sizes = make_pass(rng, N=N, zero_vrls=(1,))
    cl = cluster_pass(A, xi2, rs, sizes, N, method="unclustered", rng=np.random.default_rng(23))
    check_csr(cl, N)
    for s in range(cl.num_slices + 1):
        vrl, wt = cl.entries(s)
        assert np.array_equal(vrl, np.arange(N)) and np.all(wt == 1.0)
    assert np.all(cl.v_clust == 0)
    assert np.allclose(cl.v_trace + cl.v_int, cl.v_unc)


def test_nonfinite_entries_are_counted_not_propagated():
    rng = np.random.default_rng(24)
    N = 20
    A, xi2, rs, sizes = make_pass(rng, N=N)
    A[0, 3] = np.nan
    xi2[2, 4] = np.inf
    cl = cluster_pass(A, xi2, rs, sizes, N, rng=np.random.default_rng(25))
    assert cl.n_nonfinite == 2
    assert np.all(np.isfinite(cl.weight)) and np.all(np.isfinite(cl.c))


def test_fallback_built_only_when_needed():
    rng = np.random.default_rng(27)
    N = 40
    A, xi2, rs, sizes = make_pass(rng, N=N)
    cl = cluster_pass(A, xi2, rs, sizes, N, rng=np.random.default_rng(28), need_fallback=False)
    assert cl.clusters_per_slice[-1] == 0 and cl.offsets[-1] == cl.offsets[-2]
    A, xi2, rs, sizes = make_pass(rng, N=N, dark_slices=(1,))
    cl = cluster_pass(A, xi2, rs, sizes, N, rng=np.random.default_rng(29), need_fallback=False)
    assert cl.clusters_per_slice[1] == 1 and cl.clusters_per_slice[-1] == 0   # dark: no fallback
    sizes = np.append(sizes, 30)           # a slice without rows needs it
    cl = cluster_pass(A, xi2, rs, sizes, N, rng=np.random.default_rng(29), need_fallback=False)
    assert cl.used_fallback[-1] and cl.clusters_per_slice[-1] == round(N / 5)
    assert np.array_equal(cl.entries(cl.num_slices - 1)[0], cl.entries(cl.num_slices)[0])


@pytest.mark.parametrize("defensive", [0.0, 0.2])
def test_gather_of_the_csr_lists_is_unbiased_over_passes(defensive):
    """Σ_entries weight · A[row, vrl], as the gather kernel computes it, averages to Σ_l A[row, l]
    over passes (fresh clustering and draws each pass), for every slice and for the fallback,
    with and without the defensive mixture."""
    rng = np.random.default_rng(30)
    N = 40
    A, xi2, rs, sizes = make_pass(rng, N=N, zero_vrls=(2, 9))
    A64 = A.astype(float)
    truth = A64.sum(axis=1)
    passes = 300
    est = np.zeros((passes, 2, len(rs)))               # [slice list, fallback list] per row
    for p in range(passes):
        cl = cluster_pass(A, xi2, rs, sizes, N, rng=np.random.default_rng(1000 + p),
                          defensive=defensive)
        for i, s in enumerate(rs):
            for j, entry in enumerate((s, cl.num_slices)):
                vrl, wt = cl.entries(entry)
                est[p, j, i] = (wt.astype(float) * A64[i, vrl]).sum()
    mean = est.mean(axis=0)
    se = est.std(axis=0, ddof=1) / np.sqrt(passes)
    assert np.all(np.abs(mean - truth) <= Z5 * se + 1e-6 * truth)   # + float32 weight rounding


# ---------------------------------------------------------------------------------------------
# The compiled refinement (refine.py) against the direct formulas
# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("debiased", [False, True])
def test_compiled_split_is_the_best_split_of_its_order(debiased):
    """One split (refine_fixed to 2 clusters): the two halves are consecutive in the order the
    split sorted them, the cut is the first arg-min of the brute-force split cost over that
    order, and the halves' (U, I) are the direct formulas'."""
    rng = np.random.default_rng(42)
    for trial in range(15):
        A, xi2 = structured_matrix(rng, rows=int(rng.integers(2, 9)), groups=3, per_group=7)
        local = LocalMatrix(A, xi2, debiased=debiased)
        res = refine_fixed(local, np.zeros(A.shape[1], bool), 2, np.random.default_rng(trial))
        head, tail = res.clusters
        order = np.concatenate([head, tail])
        slow = brute_force_split_cost(A, xi2, local.w, order, None, debiased)
        assert len(head) == int(np.argmin(slow)) + 1 or np.isclose(slow[len(head) - 1], slow.min(),
                                                                    rtol=1e-12)
        for m, U, I in zip(res.clusters, res.U, res.I):
            U_d, I_d = cluster_cost(A, xi2, local.w, m, debiased=debiased)
            assert np.isclose(U + I, U_d + I_d, rtol=1e-10) and np.isclose(I, I_d, rtol=1e-10)


def test_patience_stops_no_later_than_the_bound_and_keeps_its_choice_here():
    rng = np.random.default_rng(11)
    A, xi2 = structured_matrix(rng, rows=8, groups=5, per_group=12, rel_noise=0.4)
    local = LocalMatrix(A, xi2)
    zero = np.zeros(A.shape[1], bool)
    exact = refine_adaptive(local, zero, 0.05, np.random.default_rng(12))
    for patience in (1, 2, 4):
        fast = refine_adaptive(local, zero, 0.05, np.random.default_rng(12), patience=patience)
        assert len(fast.c_trace) <= len(exact.c_trace)
        assert np.allclose(fast.c_trace, exact.c_trace[:len(fast.c_trace)], rtol=1e-12)
        best = int(np.argmin(fast.c_trace))
        assert len(fast.c_trace) - 1 - best <= patience      # stopped `patience` splits after it
    assert refine_adaptive(local, zero, 0.05, np.random.default_rng(12), patience=4).K == exact.K


def test_a_slice_clustering_depends_only_on_its_own_rows_and_the_seed():
    """Each slice draws from its own stream: changing another slice's rows (or how many slices
    there are before the fallback) leaves a slice's clusters and draws as they were."""
    rng = np.random.default_rng(43)
    N = 50
    A, xi2, rs, sizes = make_pass(rng, N=N)
    a = cluster_pass(A, xi2, rs, sizes, N, rng=np.random.default_rng(7), need_fallback=False)
    A2, xi22 = A.copy(), xi2.copy()
    A2[rs == 3] *= np.float32(3.0)
    xi22[rs == 3] *= np.float32(9.0)
    b = cluster_pass(A2, xi22, rs, sizes, N, rng=np.random.default_rng(7), need_fallback=False)
    for s in (0, 1, 2, 4, 5):
        assert all(np.array_equal(x, y) for x, y in zip(a.clusters[s], b.clusters[s]))
        assert np.array_equal(a.entries(s)[0], b.entries(s)[0])
    c = cluster_pass(A, xi2, rs, sizes, N, rng=np.random.default_rng(7), need_fallback=False)
    assert np.array_equal(a.vrl, c.vrl) and np.array_equal(a.weight, c.weight)   # reproducible


def test_benchmark_helper_runs():
    out = benchmark_cluster_pass(R=120, N=40, S=12, repeats=2, seed=1)
    assert len(out["wall"]) == 2 and out["wall_min"] <= max(out["wall"])
    assert 1 <= out["clusters_per_slice"] <= 40


def test_draw_variance_formula_matches_enumeration_and_is_unbiased_in_noisy_entries():
    """experiments.tails: V_draw(ε) of one entry's clusters equals the variance over every joint
    draw (enumerated) with exact entries, and averaged over noisy entries Â (variance ξ², ξ̂² = ξ²)
    it is the true variance with the gather's integration noise κξ² (within 5 s.e.)."""
    from vrlcl.experiments.tails import _entry_variance
    rng = np.random.default_rng(40)
    rows, N, kappa = 3, 7, 2.0
    A = rng.lognormal(0.0, 1.0, (rows, N)) * (rng.random((rows, N)) < 0.7)
    xi2 = (0.4 * A) ** 2
    w = rng.random(N) + 0.05
    perm = rng.permutation(N).astype(np.int64)
    bounds = np.array([0, 3, 4, 7], np.int64)
    clusters = [perm[bounds[t]:bounds[t + 1]] for t in range(3)]
    for eps in (0.0, 0.3):
        tables = [representative_table(w, c, eps) for c in clusters]
        mean, second = np.zeros(rows), np.zeros(rows)
        for draw in itertools.product(*[range(len(c)) for c in clusters]):
            prob = np.prod([p[j] for (p, _), j in zip(tables, draw)])
            y = sum(wt[j] * A[:, c[j]] for c, (_, wt), j in zip(clusters, tables, draw))
            noise = sum(wt[j] ** 2 * kappa * xi2[:, c[j]] for c, (_, wt), j in zip(clusters, tables, draw))
            mean += prob * y
            second += prob * (y * y + noise)
        truth = second - mean ** 2
        assert np.allclose(mean, A.sum(axis=1), rtol=1e-12)
        # exact entries without noise: the formula with ξ = 0 is the enumerated draw variance
        var0 = sum(
            np.prod([p[j] for (p, _), j in zip(tables, d)]) *
            sum(wt[j] * A[:, c[j]] for c, (_, wt), j in zip(clusters, tables, d)) ** 2
            for d in itertools.product(*[range(len(c)) for c in clusters])) - mean ** 2
        exact0 = _entry_variance(A, np.zeros_like(A), 1.0, perm, bounds, 3, w, [eps])[0]
        assert np.allclose(exact0, var0, rtol=1e-10)
        M = 20_000
        est = np.array([_entry_variance(A + rng.normal(0.0, 1.0, A.shape) * np.sqrt(xi2), xi2,
                                        kappa, perm, bounds, 3, w, [eps])[0] for _ in range(M)])
        se = est.std(axis=0, ddof=1) / np.sqrt(M)
        assert np.all(np.abs(est.mean(axis=0) - truth) <= Z5 * se)


# ---------------------------------------------------------------------------------------------
# §11's cost counted as the gather spends it: lane batches and near pairs
# ---------------------------------------------------------------------------------------------

def _work_direct(K, near, lane, L=8):
    n = K + np.asarray(near, float)
    return float(np.mean(n + lane * L * np.ceil(n / L)) / (1.0 + lane))


def test_gather_work_counts_lane_batches_and_near_pairs():
    from vrlcl.clustering.refine import gather_work
    assert np.array_equal(gather_work(np.zeros(3), 0.0, 8, np.empty(20)), np.arange(20.0))
    assert np.array_equal(gather_work(np.zeros(0), 0.0, 8, np.empty(5)), np.arange(5.0))
    near = np.array([0.0, 2.0, 3.0, 7.0])
    for lane in (0.0, 0.7, 1.0, 8.0):
        w = gather_work(near, lane, 8, np.empty(30))
        assert np.allclose(w, [_work_direct(k, near, lane) for k in range(30)], rtol=1e-12)
        assert np.all(np.diff(w) >= 0)                  # non-decreasing: the exit bound holds
    # full batches cost their pairs: K + n a multiple of 8 on every row
    assert np.isclose(gather_work(np.array([0.0]), 1.0, 8, np.empty(17))[16], 16.0)
    # a batch's lanes are paid whether full or not: 1 pair costs (1 + 8)/2 at lane 1
    assert np.isclose(gather_work(np.array([0.0]), 1.0, 8, np.empty(2))[1], 4.5)


def test_lane_cost_moves_the_stopping_rule_to_the_minimum_of_its_c():
    """The split sequence does not depend on the cost; with work[K] the rule picks the arg-min
    of (Nρ + work[K])·(V_trace + Σ U+I) along it, which lanes move to a full batch."""
    from vrlcl.clustering.refine import gather_work
    rng = np.random.default_rng(11)
    A, xi2 = structured_matrix(rng, rows=8, groups=5, per_group=12, rel_noise=0.4)
    zero = np.zeros(A.shape[1], bool)
    local = LocalMatrix(A, xi2)
    rho, N = 0.05, A.shape[1]
    plain = refine_adaptive(local, zero, rho, np.random.default_rng(12), early_exit=False)
    sig = np.array(plain.c_trace) / (N * rho + plain.K0 + np.arange(len(plain.c_trace)))
    K_all = plain.K0 + np.arange(len(sig))
    for lane in (0.0, 1.0, 4.0):
        work = gather_work(np.array([0.0, 1.0]), lane, 8, np.empty(N + 2))
        lanes = refine_adaptive(local, zero, rho, np.random.default_rng(12), early_exit=False,
                                work=work)
        c = (N * rho + work[K_all]) * sig
        assert np.allclose(lanes.c_trace, c, rtol=1e-9)
        assert lanes.K == K_all[int(np.argmin(c))]
        if lane == 0.0:
            assert lanes.K == plain.K or np.isclose(c.min(), c[K_all == plain.K][0])


def test_cluster_pass_costs_near_pairs_and_lanes():
    rng = np.random.default_rng(13)
    N = 60
    A, xi2, rs, sizes = make_pass(rng, N=N)
    near = rng.integers(0, 4, len(rs)).astype(float)
    for lane in (0.0, 1.0):
        cl = cluster_pass(A, xi2, rs, sizes, N, rng=np.random.default_rng(14), near_counts=near,
                          lane_cost=lane)
        check_csr(cl, N)
        for s in range(cl.num_slices):
            rows = rs == s
            rho = rows.sum() / sizes[s]
            V = cl.v_trace[s] + cl.v_clust[s] + cl.v_int[s]
            work = _work_direct(cl.clusters_per_slice[s], near[rows], lane)
            assert np.isclose(cl.c[s], (N * rho + work) * V, rtol=1e-9)
    with pytest.raises(ValueError):
        cluster_pass(A, xi2, rs, sizes, N, near_counts=near[:-1])
    with pytest.raises(ValueError):
        cluster_pass(A, xi2, rs, sizes, N, lane_cost=-1.0)


def test_the_clustering_counts_the_kernels_lanes():
    """refine.PAIR_LANES is a copy (the clustering imports no OpenCL) of the kernels' lane count."""
    from vrlcl.cl.dtypes import PAIR_LANES
    from vrlcl.clustering import refine
    assert refine.PAIR_LANES == PAIR_LANES
