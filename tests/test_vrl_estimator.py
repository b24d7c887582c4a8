"""Statistical tests of the VRL estimator (kernels/vrl/estimator.h) and the media helpers
(kernels/vrl/media.h), on the OpenCL device (PoCL by default), through the entry kernels in
kernels/tests/vrl_test.cl. ALGORITHM.md Part B §2–§5.

1. χ² tests of the samplers against their own pdfs (Mitsuba 3 style): the sinh v-sampler (1D), the
   joint (v, u|v) sampler of the medium→medium estimator (2D), the equi-angular medium→surface
   sampler, and the channel-mixture free-flight sampler. Low-count bins are pooled, the seed is
   fixed, and the significance 1e-3 is Bonferroni-corrected over every χ² test of this file.
   The closed-form weights are also checked sample by sample against 1/(pdf·‖x−y‖²).
2. The vv estimator (RGB σt, short-VRL factor, isotropic and HG) against quadrature of §3.
3. The vs estimator (diffuse surface) against quadrature of its single integral.
4. The production pair estimate (kernels/vrl/pair.h pair_estimate, K = 2 + 2, in a scene without
   geometry): its mean against quadrature, and the §5 variance ξ̂² against the empirical variance
   of the K-sample means and against quadrature of the samples' second moments.
5. Free-flight sampling and P_surv, the short-VRL factor and the HG phase function.

Run: .venv/bin/python -m pytest tests/test_vrl_estimator.py -q
Throughput probe (information only): .venv/bin/python tests/test_vrl_estimator.py
"""
import numpy as np
import pyopencl as cl
import pytest
from scipy import stats

from vrlcl.bvh import build_bvh
from vrlcl.cl import DeviceContext
from vrlcl.cl.device import LOCAL_SIZE
from vrlcl.cl.dtypes import BSDF, ENUMS, EYE_HIT, EYE_SEGMENT, MEDIUM, SCENE_INFO, SHAPE, TEXTURE, VRL

SEED = 20240611
H_MIN = 1e-6
N_CHI2_TESTS = 7 * 2 + 3 + 2 + 4 + 3 + 3   # vv: 7 geometries × (v, joint); vs: 3; free flight:
                                            # 2; phase-aware: vv joint 4, vs 3, D's angle 3
ALPHA = 1e-3 / N_CHI2_TESTS            # Bonferroni
# Estimator-vs-quadrature comparisons: 5 vv + 3 vs configurations × 3 channels, and the mean and
# the mean ξ̂² of the pair estimate (luminance) = 26 comparisons, and the phase-aware samplers'
# 7 means against the uniform angle's: 33. |diff| < 4.5 σ has a two-sided false-alarm rate of
# 6.8e-6 per comparison, so ≤ 2.3e-4 over all of them (Bonferroni), well inside the 1e-3
# family-wise level used for the χ² tests.
Z_MAX = 4.5


# ---------------------------------------------------------------------------------------------
# device
@pytest.fixture(scope="module")
def dev():
    d = DeviceContext()
    prg = d.program("tests/vrl_test.cl")
    return d, prg


def _buf(d, a):
    return cl.Buffer(d.ctx, cl.mem_flags.READ_ONLY | cl.mem_flags.COPY_HOST_PTR,
                     hostbuf=np.ascontiguousarray(a))


def _run(d, kernel, n, out_shape, *args, local=None):
    out = np.empty(out_shape, np.float32)
    ob = cl.Buffer(d.ctx, cl.mem_flags.WRITE_ONLY, out.nbytes)
    kernel(d.queue, (n,), None if local is None else (local,), *args, ob)
    cl.enqueue_copy(d.queue, out, ob)
    return out


def unit(v):
    v = np.asarray(v, np.float64)
    return (v / np.linalg.norm(v)).astype(np.float32).astype(np.float64)


def f32(v):
    return np.asarray(v, np.float32).astype(np.float64)


# ---------------------------------------------------------------------------------------------
# χ² helpers
def pooled_chisquare(obs, exp, min_expected=5.0):
    """Pool consecutive bins (in the given order) until each pooled bin expects ≥ min_expected,
    then scipy's χ² test. Returns (p-value, number of pooled bins)."""
    obs = np.asarray(obs, np.float64).ravel()
    exp = np.asarray(exp, np.float64).ravel()
    po, pe, ao, ae = [], [], 0.0, 0.0
    for o, e in zip(obs, exp):
        ao += o
        ae += e
        if ae >= min_expected:
            po.append(ao)
            pe.append(ae)
            ao = ae = 0.0
    if ae > 0 or ao > 0:
        if pe:
            po[-1] += ao
            pe[-1] += ae
        else:
            po.append(ao)
            pe.append(ae)
    po, pe = np.array(po), np.array(pe)
    pe *= po.sum() / pe.sum()          # scipy wants equal sums; normalisation is checked separately
    return stats.chisquare(po, pe).pvalue, len(po)


def gauss_panels(a, b, panels, order=16):
    """Composite Gauss–Legendre nodes and weights on [a, b] (a, b arrays of equal shape, or scalars):
    returns arrays of shape a.shape + (panels*order,)."""
    x, w = np.polynomial.legendre.leggauss(order)
    a = np.asarray(a, np.float64)[..., None]
    b = np.asarray(b, np.float64)[..., None]
    k = np.arange(panels)
    lo = (k[:, None] + (x[None, :] + 1) / 2).ravel() / panels     # in [0, 1]
    ww = np.tile(w / 2, panels) / panels
    return a + (b - a) * lo, (b - a) * ww


# ---------------------------------------------------------------------------------------------
# host model of the vv and vs samplers (float64, from the float32 geometry)
class VV:
    def __init__(self, s, dl, L, e, w, U):
        self.s, self.dl, self.L, self.e, self.w, self.U = f32(s), unit(dl), float(np.float32(L)), \
            f32(e), unit(w), float(np.float32(U))
        c = np.cross(self.w, self.dl)
        self.st = np.linalg.norm(c)
        self.par = self.st < 1e-4
        w0 = self.e - self.s
        if not self.par:
            self.h = max(abs(w0 @ c) / self.st, H_MIN)
            # v of the VRL line's closest point: the point in the plane through the eye line
            # spanned by ω_j and c; exact even for the not-quite-unit float32 directions (the
            # textbook (q − b d)/sθ² form assumes |ω_j| = 1 and errs by ~1e-8/sθ² relative)
            self.vh = (np.cross(c, self.w) @ w0) / self.st ** 2
            self.A0 = np.arcsinh(self.st * (0 - self.vh) / self.h)
            self.A1 = np.arcsinh(self.st * (self.L - self.vh) / self.h)
            self.dA = self.A1 - self.A0

    def geo(self):
        g = np.zeros(16, np.float32)
        g[0:3], g[3:6], g[6], g[7:10], g[10:13], g[13], g[14] = \
            self.s, self.dl, self.L, self.e, self.w, self.U, H_MIN
        return g

    def A(self, v):
        return np.arcsinh(self.st * (v - self.vh) / self.h)

    def inv_cdf_v(self, q):
        q = np.asarray(q, np.float64)
        return q * self.L if self.par else self.vh + self.h / self.st * np.sinh(self.A0 + q * self.dA)

    def cdf_v(self, v):
        v = np.asarray(v, np.float64)
        return v / self.L if self.par else (self.A(v) - self.A0) / self.dA

    def pdf_v(self, v):
        if self.par:
            return np.full_like(np.asarray(v, np.float64), 1 / self.L)
        return self.st / (self.dA * np.sqrt(self.h ** 2 + self.st ** 2 * (v - self.vh) ** 2))

    def ty_D(self, v):
        y = self.s + np.asarray(v, np.float64)[..., None] * self.dl
        ye = y - self.e
        ty = ye @ self.w
        if self.par:
            D = np.maximum(np.linalg.norm(np.cross(ye, self.w), axis=-1), H_MIN)
        else:
            D = np.sqrt(self.h ** 2 + self.st ** 2 * (v - self.vh) ** 2)
        return ty, D

    def cdf_u(self, u, v):
        ty, D = self.ty_D(v)
        a0 = np.arctan(-ty / D)
        return (np.arctan((u - ty) / D) - a0) / (np.arctan((self.U - ty) / D) - a0)

    def joint_expected(self, vb, ub, order):
        """Probability of each (v-bin, u-bin) cell: ∫ p(v) [F(u_b|v) − F(u_a|v)] dv, integrated in
        A = asinh(sθ v̂/h) (where p(v) dv = dA/ΔA is flat) with Gauss–Legendre of `order` nodes."""
        out = np.zeros((len(vb) - 1, len(ub) - 1))
        for i in range(len(vb) - 1):
            if self.par:
                v, wv = gauss_panels(vb[i], vb[i + 1], 1, order)
                wv = wv / self.L
            else:
                Ab, wv = gauss_panels(self.A(vb[i]), self.A(vb[i + 1]), 1, order)
                v = self.vh + self.h / self.st * np.sinh(Ab)
                wv = wv / self.dA
            F = self.cdf_u(ub[None, :], v[:, None])          # (nodes, u edges)
            out[i] = wv @ np.diff(F, axis=1)
        return out


VV_GEOMS = {
    "generic": VV((0, 0, 0), (1, .3, .2), 1.5, (.2, -1, .5), (.1, 1, -.2), 2.0),
    # the eye ray passes 1e-3 from the middle of the VRL at 60°
    "close": VV((-0.5, 0, 0), (1, 0, 0), 1.0,
                np.array([0.1, 0, 1e-3]) - 0.7 * unit((0.5, 0.866, 0)), (0.5, 0.866, 0), 1.5),
    # sθ = 3e-5 < 1e-4: the uniform-v fallback
    "nearpar_below": VV((0, 0, 0), (1, 0, 0), 1.0, (0.2, 0.25, 0), (1, 3e-5, 0), 1.2),
    # sθ = 1.5e-4 just above the threshold, closest points ~13000 away (a far, flat sinh pdf)
    "nearpar_above": VV((0, 0, 0), (1, 0, 0), 1.0, (0.1, 0.3, 2.0), (1, 0, 1.5e-4), 1.0),
    "far": VV((50, 3, 0), (0.2, 1, 0.5), 0.5, (0, 0, 0), (1, 0.1, 0), 3.0),
    "behind": VV((-3, 0.5, 0.2), (0, 1, 0.3), 2.0, (0, 0, 0), (1, 0, 0), 10.0),
    "parallel_exact": VV((0.1, 0, 0), (0, 0, 1), 1.0, (0, 0, -0.3), (0, 0, 1), 2.0),
}
N_SAMPLER = 1 << 20


def mixed_edges(L, inv_cdf, n=64):
    """Bin edges on [0, L]: n uniform bins merged with n equal-probability bins (the quantiles of
    the pdf), so that both the tails and a narrow peak are resolved."""
    q = np.clip(inv_cdf(np.linspace(0, 1, n + 1)), 0, L)
    e = np.unique(np.concatenate([np.linspace(0, L, n + 1), q]))
    return e[np.concatenate([[True], np.diff(e) > 1e-9 * L])]


@pytest.fixture(scope="module")
def vv_samples(dev):
    d, prg = dev
    names = list(VV_GEOMS)
    geo = np.concatenate([VV_GEOMS[n].geo() for n in names])
    n = N_SAMPLER * len(names)
    out = _run(d, prg.sample_vv, n, (n, 3), _buf(d, geo), np.int32(N_SAMPLER), np.uint32(SEED),
               np.float32(0), np.float32(0))
    return {nm: out[i * N_SAMPLER:(i + 1) * N_SAMPLER].astype(np.float64) for i, nm in enumerate(names)}


@pytest.mark.parametrize("name", list(VV_GEOMS))
def test_chi2_vv_v_marginal(vv_samples, name):
    g = VV_GEOMS[name]
    v = vv_samples[name][:, 1]
    assert np.all(np.isfinite(v)) and v.min() >= 0 and v.max() <= g.L
    edges = mixed_edges(g.L, g.inv_cdf_v)
    obs = np.histogram(v, edges)[0]
    exp = np.diff(g.cdf_v(edges)) * len(v)
    assert abs(exp.sum() / len(v) - 1) < 1e-9
    p, nb = pooled_chisquare(obs, exp)
    assert p > ALPHA, f"{name}: p = {p:.3g} over {nb} bins"


@pytest.mark.parametrize("name", list(VV_GEOMS))
def test_chi2_vv_joint(vv_samples, name):
    g = VV_GEOMS[name]
    u, v = vv_samples[name][:, 0], vv_samples[name][:, 1]
    assert np.all(np.isfinite(u)) and u.min() >= 0 and u.max() <= g.U
    vb, ub = np.linspace(0, g.L, 25), np.linspace(0, g.U, 25)
    obs = np.histogram2d(v, u, [vb, ub])[0]
    exp = g.joint_expected(vb, ub, 48)
    exp_coarse = g.joint_expected(vb, ub, 24)
    assert abs(exp.sum() - 1) < 1e-9
    assert np.abs(exp - exp_coarse).max() < 1e-9, "cell quadrature not converged"
    p, nb = pooled_chisquare(obs, exp * len(u))
    assert p > ALPHA, f"{name}: p = {p:.3g} over {nb} cells"


@pytest.mark.parametrize("name", list(VV_GEOMS))
def test_vv_weight_closed_form(vv_samples, name):
    """G returned by the kernel equals 1/(p(v) p(u|v) ‖x−y‖²) of the host model, sample by sample."""
    g = VV_GEOMS[name]
    u, v, G = vv_samples[name].T
    ty, D = g.ty_D(v)
    x = g.e + u[:, None] * g.w
    y = g.s + v[:, None] * g.dl
    d2 = np.sum((x - y) ** 2, axis=1)
    da = np.arctan((g.U - ty) / D) - np.arctan(-ty / D)
    p_u = D / (da * np.maximum(D ** 2 + (u - ty) ** 2, 1e-300))
    G_ref = 1.0 / (g.pdf_v(v) * p_u * d2)
    rel = np.abs(G / G_ref - 1)
    assert np.all(np.isfinite(G)) and np.all(G > 0)
    assert np.median(rel) < 1e-4 and np.quantile(rel, 0.999) < 1e-2, \
        f"{name}: median {np.median(rel):.2e}, 99.9% {np.quantile(rel, .999):.2e}"


def test_vv_degenerate_inputs_finite(dev):
    """Zero lengths, intersecting and overlapping collinear segments: finite weights ≥ 0, equal to
    the closed forms of the host model (vv: ΔA Δα / sθ, or ℓ Δα / D near-parallel; vs: Δβ / D_s,
    towards x_s = the eye origin e; with h and D clamped to h_min)."""
    d, prg = dev
    cases = [
        VV((0, 0, 0), (1, 0, 0), 0.0, (0.5, -1, 0), (0, 1, 0), 2.0),     # ℓ = 0
        VV((0, 0, 0), (1, 0, 0), 1.0, (0.5, -1, 0), (0, 1, 0), 0.0),     # U = 0
        VV((0, 0, 0), (1, 0, 0), 1.0, (0.5, -1, 0), (0, 1, 0), 2.0),     # crossing, h = 0
        VV((0, 0, 0), (1, 0, 0), 1.0, (0.0, -1, 0), (0, 1, 0), 2.0),     # crossing at the VRL start
        VV((0, 0, 0), (1, 0, 0), 1.0, (-0.5, 0, 0), (1, 0, 0), 2.0),     # collinear, overlapping
        VV((0, 0, 0), (1, 0, 0), 1.0, (0.3, 0, 0), (-1, 0, 0), 0.2),     # collinear, opposite
    ]
    geo = np.concatenate([c.geo() for c in cases])
    out = _run(d, prg.degenerate, len(cases), (len(cases), 5), _buf(d, geo),
               np.float32(0)).astype(np.float64)
    assert np.all(np.isfinite(out)) and np.all(out[:, [0, 3]] >= 0), out
    for gph in (0.9, -0.95):        # the phase-aware samplers: finite, in range
        o = _run(d, prg.degenerate, len(cases), (len(cases), 5), _buf(d, geo), np.float32(gph))
        assert np.all(np.isfinite(o)) and np.all(o[:, [0, 3]] >= 0), (gph, o)
        assert o[0, 0] == 0 and o[1, 0] == 0
        assert all(0 <= oi[1] <= c.U and 0 <= oi[2] <= c.L and 0 <= oi[4] <= c.L
                   for c, oi in zip(cases, o))
    assert out[0, 0] == 0 and out[1, 0] == 0                     # nothing to integrate
    for i, (c, o) in enumerate(zip(cases, out)):
        assert 0 <= o[1] <= c.U and 0 <= o[2] <= c.L and 0 <= o[4] <= c.L
        ty, D = c.ty_D(np.array(o[2]))
        da = np.arctan((c.U - ty) / D) - np.arctan(-ty / D)
        G_ref = c.L * da / D if c.par else c.dA * da / c.st
        vs = VS(c.s, c.dl, c.L, c.e)
        assert np.isclose(o[0], G_ref, rtol=1e-5, atol=0), f"case {i}: G_vv {o[0]}, host {G_ref}"
        Gs_ref = vs.db / vs.D
        assert np.isclose(o[3], Gs_ref, rtol=1e-5, atol=0), f"case {i}: G_vs {o[3]}, host {Gs_ref}"


def test_inline_math(dev):
    """The vm_* polynomials of media.h (which replace the out-of-line builtins) to 1–3 ulp."""
    d, prg = dev
    rng = np.random.default_rng(3)
    n = 1 << 16

    def ev(x, y=None):
        x = np.asarray(x, np.float32)
        y = np.ones_like(x) if y is None else np.asarray(y, np.float32)
        o = _run(d, prg.vm_eval, len(x), (len(x), 7), _buf(d, x), _buf(d, y)).astype(np.float64)
        return o, x.astype(np.float64), y.astype(np.float64)

    def rel(a, b):
        return np.max(np.abs(a - b) / np.abs(b))

    o, x, _ = ev(rng.uniform(-87, 88, n))
    assert rel(o[:, 0], np.exp(x)) < 2.5e-7
    o, x, _ = ev([-1e30, -100, -87.5, 1e30])
    assert np.all(o[:3, 0] == 0) and abs(o[3, 0] / np.exp(88.0) - 1) < 2.5e-7    # clamped at 88
    o, x, _ = ev(10 ** rng.uniform(-30, 30, n))
    assert np.max(np.abs(o[:, 1] - np.log(x))) < 5e-6
    o, x, _ = ev(10 ** rng.uniform(-12, 13, n))
    assert rel(o[:, 2], np.log1p(x)) < 3e-7
    o, x, _ = ev(np.concatenate([rng.uniform(0, 40, n), 10 ** rng.uniform(-10, 0, n)]))
    assert rel(o[:, 3], np.expm1(x)) < 3e-7
    yy = 10 ** rng.uniform(-8, 4, n)
    xx = rng.choice([-1, 1], n) * 10 ** rng.uniform(-8, 4, n)
    o, x, y = ev(xx, yy)
    assert rel(o[:, 4], np.arctan2(y, x)) < 3e-7
    o, x, _ = ev(np.concatenate([rng.uniform(0, np.pi, n), 10 ** rng.uniform(-10, 0, n)]))
    assert np.max(np.abs(o[:, 5] - np.sin(x))) < 2e-7 and np.max(np.abs(o[:, 6] - np.cos(x))) < 2e-7
    assert rel(o[n:, 5], np.sin(x[n:])) < 3e-7                  # relative precision near 0


class VS:
    def __init__(self, s, dl, L, xs):
        self.s, self.dl, self.L, self.xs = f32(s), unit(dl), float(np.float32(L)), f32(xs)
        dd = self.xs - self.s
        self.tx = dd @ self.dl
        self.D = max(np.linalg.norm(np.cross(dd, self.dl)), H_MIN)
        self.b0 = np.arctan(-self.tx / self.D)
        self.db = np.arctan((self.L - self.tx) / self.D) - self.b0

    def geo(self):
        g = np.zeros(16, np.float32)
        g[0:3], g[3:6], g[6], g[7:10], g[10] = self.s, self.dl, self.L, self.xs, H_MIN
        return g

    def cdf(self, v):
        return (np.arctan((v - self.tx) / self.D) - self.b0) / self.db

    def inv_cdf(self, q):
        return self.tx + self.D * np.tan(self.b0 + np.asarray(q, np.float64) * self.db)


VS_GEOMS = {
    "generic": VS((-0.5, 0.1, 0.4), (1, 0.2, 0.3), 1.2, (0.3, -0.2, 0)),
    "touching": VS((0.3, -0.2, 2e-3), (0.3, 0.1, 1), 1.0, (0.3, -0.2, 0)),   # D_s = O(1e-3)
    "far": VS((20, 5, 3), (0, 1, 0.2), 0.7, (0, 0, 0)),
}


@pytest.fixture(scope="module")
def vs_samples(dev):
    d, prg = dev
    names = list(VS_GEOMS)
    geo = np.concatenate([VS_GEOMS[n].geo() for n in names])
    n = N_SAMPLER * len(names)
    out = _run(d, prg.sample_vs, n, (n, 2), _buf(d, geo), np.int32(N_SAMPLER), np.uint32(SEED),
               np.float32(0))
    return {nm: out[i * N_SAMPLER:(i + 1) * N_SAMPLER].astype(np.float64) for i, nm in enumerate(names)}


def _chi2_vs_samples(g, v, name):
    """χ² of vs samples v against the model g's CDF, on mixed uniform/quantile bins."""
    assert np.all(np.isfinite(v)) and v.min() >= 0 and v.max() <= g.L
    edges = mixed_edges(g.L, g.inv_cdf)
    obs = np.histogram(v, edges)[0]
    p, nb = pooled_chisquare(obs, np.diff(g.cdf(edges)) * len(v))
    assert p > ALPHA, f"{name}: p = {p:.3g} over {nb} bins"


@pytest.mark.parametrize("name", list(VS_GEOMS))
def test_chi2_vs(vs_samples, name):
    g = VS_GEOMS[name]
    v, G = vs_samples[name].T
    _chi2_vs_samples(g, v, name)
    # weight: G_s = Δβ / D_s = 1 / (p(v) ‖xs − y‖²)
    y = g.s + v[:, None] * g.dl
    pv = g.D / (g.db * np.sum((g.xs - y) ** 2, axis=1))
    G_ref = 1 / (pv * np.sum((g.xs - y) ** 2, axis=1))
    assert np.quantile(np.abs(G / G_ref - 1), 0.999) < 1e-4


# ---------------------------------------------------------------------------------------------
# phase-aware angles (vrl/pair.h lane_phase_angle, issue 12): the host model of the
# piecewise-linear angle density, in float64, and χ² tests of the samplers against it
PHASE_SEGS = 8


def pl_table(a0, delta, cos_l, gl, ge):
    """The table at the PHASE_SEGS + 1 angles a0 + kΔ/PHASE_SEGS (shape (..., PHASE_SEGS + 1)):
    hg(gl, cos_l(angle)) · hg(ge, −sin(angle)); hg(0, ·) = 1/(4π)."""
    ang = np.asarray(a0)[..., None] + np.asarray(delta)[..., None] * np.arange(PHASE_SEGS + 1) / PHASE_SEGS
    return hg(gl, cos_l(ang)) * hg(ge, -np.sin(ang))


def pl_cdf(f, frac):
    """CDF at frac ∈ [0, 1] of the density on [0, 1] through the table f (broadcast over the
    leading axes of f and frac)."""
    f, frac = np.broadcast_arrays(f, np.asarray(frac, np.float64)[..., None])
    frac = frac[..., 0]
    areas = (f[..., :-1] + f[..., 1:]) / 2
    cum = np.concatenate([np.zeros(areas.shape[:-1] + (1,)), np.cumsum(areas, -1)], -1)
    pos = np.clip(frac, 0, 1) * PHASE_SEGS
    k = np.clip(np.floor(pos).astype(int), 0, PHASE_SEGS - 1)
    t = pos - k
    take = lambda a, i: np.take_along_axis(a, i[..., None], -1)[..., 0]
    fa, fb = take(f, k), take(f, k + 1)
    return (take(cum, k) + fa * t + (fb - fa) * t * t / 2) / cum[..., -1]


def pl_pdf(f, frac):
    """The density on [0, 1] at frac."""
    f, frac = np.broadcast_arrays(f, np.asarray(frac, np.float64)[..., None])
    frac = frac[..., 0]
    pos = np.clip(frac, 0, 1) * PHASE_SEGS
    k = np.clip(np.floor(pos).astype(int), 0, PHASE_SEGS - 1)
    t = pos - k
    take = lambda a, i: np.take_along_axis(a, i[..., None], -1)[..., 0]
    fa, fb = take(f, k), take(f, k + 1)
    return (fa + (fb - fa) * t) / (np.sum(f[..., :-1] + f[..., 1:], -1) / (2 * PHASE_SEGS))


class VVPhase(VV):
    """The vv sampler with the phase-aware u | v: the u-angle α from the foot of y on the eye
    line drawn from the table of hg(gl, ω_l·ω_yx) · hg(ge, −ω_yx·ω_j) over [α0, α1]."""

    def __init__(self, geom, gl, ge):
        self.__dict__.update(geom.__dict__)
        self.gl, self.ge = gl, ge

    def _angles(self, v):
        ty, D = self.ty_D(v)
        y = self.s + np.asarray(v, np.float64)[..., None] * self.dl
        foot = self.e + ty[..., None] * self.w
        al = np.sum((foot - y) * self.dl, -1) / D
        bl = self.w @ self.dl
        a0 = np.arctan(-ty / D)
        delta = np.arctan((self.U - ty) / D) - a0
        f = pl_table(a0, delta, lambda ang: np.cos(ang) * al[..., None] + np.sin(ang) * bl,
                     self.gl, self.ge)
        return ty, D, a0, delta, f

    def cdf_u(self, u, v):
        ty, D, a0, delta, f = self._angles(v)
        return pl_cdf(f, (np.arctan((u - ty) / D) - a0) / delta)

    def pdf_u(self, u, v):
        ty, D, a0, delta, f = self._angles(v)
        frac = (np.arctan((u - ty) / D) - a0) / delta
        return pl_pdf(f, frac) / delta * D / (D ** 2 + (u - ty) ** 2)


VV_PHASE = {           # geometry (VV_GEOMS), g of the VRL's medium, g of the eye segment's
    "generic_fwd": ("generic", 0.8, 0.6),
    "close_mixed": ("close", 0.9, -0.5),
    "behind_eye_only": ("behind", 0.0, 0.95),
    "nearpar_below": ("nearpar_below", -0.7, 0.7),
}


@pytest.fixture(scope="module")
def vv_phase_samples(dev):
    d, prg = dev
    out = {}
    for i, (nm, (geom, gl, ge)) in enumerate(VV_PHASE.items()):
        out[nm] = _run(d, prg.sample_vv, N_SAMPLER, (N_SAMPLER, 3), _buf(d, VV_GEOMS[geom].geo()),
                       np.int32(N_SAMPLER), np.uint32(SEED + 10 + i), np.float32(gl),
                       np.float32(ge)).astype(np.float64)
    return out


@pytest.mark.parametrize("name", list(VV_PHASE))
def test_chi2_vv_phase_joint(vv_phase_samples, name):
    """The joint (v, u) of the phase-aware vv sampler against its pdf p(v) p(u | v): v as before
    (sinh), u | v from the piecewise-linear table of the two phase functions."""
    geom, gl, ge = VV_PHASE[name]
    g = VVPhase(VV_GEOMS[geom], gl, ge)
    u, v = vv_phase_samples[name][:, 0], vv_phase_samples[name][:, 1]
    assert np.all(np.isfinite(u)) and u.min() >= 0 and u.max() <= g.U
    vb, ub = np.linspace(0, g.L, 25), np.linspace(0, g.U, 25)
    obs = np.histogram2d(v, u, [vb, ub])[0]
    exp = g.joint_expected(vb, ub, 96)
    assert abs(exp.sum() - 1) < 1e-9
    # converged to well under one sample per cell (the table's kinks in u slow it down)
    assert np.abs(exp - g.joint_expected(vb, ub, 48)).max() * len(u) < 0.5, \
        "cell quadrature not converged"
    p, nb = pooled_chisquare(obs, exp * len(u))
    assert p > ALPHA, f"{name}: p = {p:.3g} over {nb} cells"


def _phase_product(g, u, v, G):
    """f_p(y) f_p(x) G per sample: an unbiased estimate of ∫∫ f_p f_p / ‖x−y‖² du dv."""
    x = g.e + u[:, None] * g.w
    y = g.s + v[:, None] * g.dl
    wyx = (x - y) / np.linalg.norm(x - y, axis=1)[:, None]
    return hg(g.gl, wyx @ g.dl) * hg(g.ge, -(wyx @ g.w)) * G


@pytest.mark.parametrize("name", list(VV_PHASE))
def test_vv_phase_weight_closed_form(vv_samples, vv_phase_samples, name):
    """G = 1/(p(v) p(u|v) ‖x−y‖²) with the phase-aware p(u|v), sample by sample; and the
    sampler does what it is for: f_p(y) f_p(x) G estimates the same integral as with the uniform
    angle (Z test), with a smaller relative variance."""
    geom, gl, ge = VV_PHASE[name]
    g = VVPhase(VV_GEOMS[geom], gl, ge)
    u, v, G = vv_phase_samples[name].T
    ya, yu = _phase_product(g, u, v, G), _phase_product(g, *vv_samples[geom].T)
    se = np.hypot(ya.std() / np.sqrt(len(ya)), yu.std() / np.sqrt(len(yu)))
    assert abs(ya.mean() - yu.mean()) < Z_MAX * se, (ya.mean(), yu.mean(), se)
    assert ya.var() / ya.mean() ** 2 < yu.var() / yu.mean() ** 2, \
        (ya.var() / ya.mean() ** 2, yu.var() / yu.mean() ** 2)
    x = g.e + u[:, None] * g.w
    y = g.s + v[:, None] * g.dl
    d2 = np.sum((x - y) ** 2, axis=1)
    G_ref = 1.0 / (g.pdf_v(v) * g.pdf_u(u, v) * d2)
    rel = np.abs(G / G_ref - 1)
    assert np.all(np.isfinite(G)) and np.all(G > 0)
    assert np.median(rel) < 1e-4 and np.quantile(rel, 0.999) < 1e-2, \
        f"{name}: median {np.median(rel):.2e}, 99.9% {np.quantile(rel, .999):.2e}"


class VSPhase(VS):
    """The vs sampler with the phase-aware v: the angle β at x_s drawn from the table of
    hg(gl, ω_l·ω_{y→x_s}) = hg(gl, −sin β)."""

    def __init__(self, geom, gl):
        self.__dict__.update(geom.__dict__)
        self.gl = gl
        self.f = pl_table(self.b0, self.db, lambda ang: -np.sin(ang), gl, 0.0)

    def cdf(self, v):
        return pl_cdf(self.f, (np.arctan((np.asarray(v) - self.tx) / self.D) - self.b0) / self.db)

    def inv_cdf(self, q):
        fr = np.linspace(0, 1, 4097)
        return self.tx + self.D * np.tan(self.b0 + self.db * np.interp(q, self.cdf_frac(fr), fr))

    def cdf_frac(self, fr):
        return pl_cdf(self.f, fr)

    def pdf(self, v):
        frac = (np.arctan((v - self.tx) / self.D) - self.b0) / self.db
        return pl_pdf(self.f, frac) / self.db * self.D / (self.D ** 2 + (v - self.tx) ** 2)


VS_PHASE = {"generic_fwd": ("generic", 0.8), "touching_back": ("touching", -0.6),
            "far_fwd": ("far", 0.95)}


@pytest.mark.parametrize("name", list(VS_PHASE))
def test_chi2_vs_phase(dev, vs_samples, name):
    """The phase-aware vs sampler against its pdf (χ²), its weight sample by sample, and
    f_p(y) G against the uniform angle's: the same mean (Z test), a smaller relative variance."""
    d, prg = dev
    geom, gl = VS_PHASE[name]
    g = VSPhase(VS_GEOMS[geom], gl)
    v, G = _run(d, prg.sample_vs, N_SAMPLER, (N_SAMPLER, 2), _buf(d, VS_GEOMS[geom].geo()),
                np.int32(N_SAMPLER), np.uint32(SEED + 20), np.float32(gl)).astype(np.float64).T
    _chi2_vs_samples(g, v, name)
    y = g.s + v[:, None] * g.dl
    G_ref = 1 / (g.pdf(v) * np.sum((g.xs - y) ** 2, axis=1))
    assert np.quantile(np.abs(G / G_ref - 1), 0.999) < 1e-3

    def fpG(v, G):
        y = g.s + v[:, None] * g.dl
        wyx = (g.xs - y) / np.linalg.norm(g.xs - y, axis=1)[:, None]
        return hg(gl, wyx @ g.dl) * G
    ya, yu = fpG(v, G), fpG(*vs_samples[geom].T)
    se = np.hypot(ya.std() / np.sqrt(len(ya)), yu.std() / np.sqrt(len(yu)))
    assert abs(ya.mean() - yu.mean()) < Z_MAX * se, (ya.mean(), yu.mean(), se)
    assert ya.var() / ya.mean() ** 2 < yu.var() / yu.mean() ** 2


@pytest.mark.parametrize("a0, delta, g", [(-1.2, 2.0, 0.7), (0.3, 0.9, -0.9), (-1.5, 3.1, 0.95)])
def test_chi2_phase_angle_scalar(dev, a0, delta, g):
    """D's scalar phase-aware angle (media.h phase_angle_sample, direct.cl) against the same
    piecewise-linear model: the angle by χ², 1/p(θ) sample by sample."""
    d, prg = dev
    th, w = _run(d, prg.phase_angle, N_SAMPLER, (N_SAMPLER, 2), np.float32(a0), np.float32(delta),
                 np.float32(g), np.uint32(SEED + 30)).astype(np.float64).T
    assert np.all(np.isfinite(th)) and th.min() >= 0 and th.max() <= delta * (1 + 1e-6)
    f = pl_table(a0, delta, lambda ang: np.zeros_like(ang), 0.0, g)     # hg(g, −sin)
    edges = np.linspace(0, 1, 65)
    obs = np.histogram(th / delta, edges)[0]
    p, nb = pooled_chisquare(obs, np.diff(pl_cdf(f, edges)) * len(th))
    assert p > ALPHA, f"p = {p:.3g} over {nb} bins"
    assert np.quantile(np.abs(w * pl_pdf(f, th / delta) / delta - 1), 0.999) < 1e-3

# ---------------------------------------------------------------------------------------------
# estimator vs quadrature
def medium(sigma_t, albedo, g=None):
    m = np.zeros((), MEDIUM)
    st = np.asarray(sigma_t, np.float32) * np.ones(3, np.float32)
    m["sigma_t"] = st
    m["sigma_s"] = st * np.asarray(albedo, np.float32)
    m["phase"] = 0 if g is None else 1
    m["g"] = 0.0 if g is None else g
    return m


def hg(g, c):
    t = 1 + g * g - 2 * g * c
    return (1 - g * g) / (4 * np.pi * t * np.sqrt(t))


def m_par(m):
    """(σt, σs, g) of a MEDIUM record as float64."""
    return (m["sigma_t"].astype(np.float64), m["sigma_s"].astype(np.float64),
            float(m["g"]) if int(m["phase"]) == 1 else 0.0)


def short_factor(st, v):
    T = np.exp(-np.asarray(v)[..., None] * st)
    return T / T.mean(axis=-1, keepdims=True)


MEDIA = np.array([medium((0.3, 0.8, 1.5), 0.8),                       # 0: isotropic, chromatic σt
                  medium((0.5, 1.0, 2.0), (0.9, 0.7, 0.5), g=0.6),      # 1: HG forward
                  medium((0.2, 0.4, 0.1), (0.6, 0.8, 0.9), g=-0.3),     # 2: HG backward
                  medium(0.5, 0.5)], dtype=MEDIUM)                      # 3: grey connection medium
PHI = np.array([1.0, 0.7, 0.4])
LUM = np.array([0.212671, 0.715160, 0.072169])        # luminance weights (Mitsuba's, math.h)
SEG_THR = np.array([0.9, 0.8, 1.0])
HIT_THR = np.array([0.7, 0.6, 0.5])


class VVPair:
    def __init__(self, geom, mv, me, mc):
        self.g, self.mv, self.me, self.mc = geom, mv, me, mc

    def records(self):
        vr = np.zeros((), VRL)
        g = self.g
        vr["sx"], vr["sy"], vr["sz"] = g.s
        vr["dx"], vr["dy"], vr["dz"] = g.dl
        vr["length"], vr["medium"] = g.L, self.mv
        vr["pr"], vr["pg"], vr["pb"] = PHI
        sg = np.zeros((), EYE_SEGMENT)
        sg["ox"], sg["oy"], sg["oz"] = g.e
        sg["dx"], sg["dy"], sg["dz"] = g.w
        sg["length"], sg["medium"] = g.U, self.me
        sg["tr"], sg["tg"], sg["tb"] = SEG_THR
        return vr, sg

    def g_num(self, u, v):
        """The §3 integrand times ‖x−y‖² (RGB, last axis)."""
        g = self.g
        (stl, ssl, gl), (ste, sse, ge), (stc, _, _) = m_par(MEDIA[self.mv]), m_par(MEDIA[self.me]), \
            m_par(MEDIA[self.mc])
        x = g.e + u[..., None] * g.w
        y = g.s + v[..., None] * g.dl
        d = np.linalg.norm(x - y, axis=-1)
        wyx = (x - y) / d[..., None]
        fp = hg(gl, wyx @ g.dl) * hg(ge, -(wyx @ g.w))
        T = short_factor(stl, v) * np.exp(-u[..., None] * ste) * np.exp(-d[..., None] * stc)
        return PHI * SEG_THR * ssl * sse * T * fp[..., None]

    def quad_plain(self, panels):
        g = self.g
        u, wu = gauss_panels(0.0, g.U, panels)
        v, wv = gauss_panels(0.0, g.L, panels)
        U, V = np.meshgrid(u, v, indexing="ij")
        d2 = np.sum((g.e + U[..., None] * g.w - g.s - V[..., None] * g.dl) ** 2, axis=-1)
        f = self.g_num(U, V) / d2[..., None]
        return np.einsum("i,j,ijc->c", wu, wv, f)

    def quad_angular(self, panels):
        """∫∫ g/‖x−y‖² du dv = (1/sθ) ∫∫ g dα dA: sinh substitution in v, equi-angular in u,
        which removes the near-singularity of close pairs."""
        g = self.g
        A, wA = gauss_panels(g.A0, g.A1, panels)
        v = g.vh + g.h / g.st * np.sinh(A)
        ty, D = g.ty_D(v)
        al, wal = gauss_panels(np.arctan(-ty / D), np.arctan((g.U - ty) / D), panels)   # (nA, nα)
        u = ty[:, None] + D[:, None] * np.tan(al)
        f = self.g_num(u, np.broadcast_to(v[:, None], u.shape))
        return np.einsum("i,ij,ijc->c", wA, wal, f) / g.st

    def lum_moments(self, panels):
        """E[Y] and E[Y²] of one sample's luminance Y = lum(F) (not near-parallel): the sampler
        is uniform in (A, α), each sample is F = g·ΔA·Δα/sθ, so
        E[Y^k] = ∫∫ Y^k dA dα / (ΔA Δα)."""
        g = self.g
        A, wA = gauss_panels(g.A0, g.A1, panels)
        v = g.vh + g.h / g.st * np.sinh(A)
        ty, D = g.ty_D(v)
        a0, a1 = np.arctan(-ty / D), np.arctan((g.U - ty) / D)
        al, wal = gauss_panels(a0, a1, panels)
        u = ty[:, None] + D[:, None] * np.tan(al)
        Y = self.g_num(u, np.broadcast_to(v[:, None], u.shape)) @ LUM * (g.dA * (a1 - a0) / g.st)[:, None]
        w = wA[:, None] * wal / (g.dA * (a1 - a0))[:, None]
        return np.sum(w * Y), np.sum(w * Y ** 2)


VV_PAIRS = {
    "generic_iso": VVPair(VV_GEOMS["generic"], 0, 0, 0),
    "hg_two_media": VVPair(VV((0, 0, 0), (0.3, 1, 0.2), 1.2, (-0.4, 0.3, 0.6), (1, -0.2, 0.1), 1.5),
                           1, 2, 3),
    "close_iso": VVPair(VV((-0.5, 0, 0), (1, 0, 0), 1.0, (0.1, -0.6, 0.02), (0.2, 1, 0), 1.4), 0, 0, 0),
    "nearpar_below": VVPair(VV_GEOMS["nearpar_below"], 1, 0, 0),
    "nearpar_above": VVPair(VV((0, 0, 0), (1, 0, 0), 1.0, (0.1, 0.3, 0.3), (1, 0, 3e-4), 1.0), 0, 2, 2),
}
N_EST = 1 << 20


def _zcheck(name, samples, ref):
    mean = samples.mean(axis=0)
    se = samples.std(axis=0, ddof=1) / np.sqrt(len(samples))
    z = (mean - ref) / se
    assert np.all(np.abs(z) < Z_MAX), f"{name}: mean {mean}, ref {ref}, se {se}, z {z}"
    assert np.all(se < 0.01 * np.abs(ref)), f"{name}: too noisy to be a test ({se / ref})"


def test_vv_estimator_vs_quadrature(dev):
    d, prg = dev
    names = list(VV_PAIRS)
    recs = [VV_PAIRS[n].records() for n in names]
    vrls = np.array([r[0] for r in recs], VRL)
    segs = np.array([r[1] for r in recs], EYE_SEGMENT)
    conn = np.array([VV_PAIRS[n].mc for n in names], np.int32)
    n = N_EST * len(names)
    out = _run(d, prg.vv_estimate, n, (n, 3), _buf(d, vrls), _buf(d, segs), _buf(d, MEDIA),
               _buf(d, conn), np.int32(N_EST), np.float32(H_MIN), np.uint32(SEED + 1))
    assert np.all(np.isfinite(out))
    for i, nm in enumerate(names):
        pr = VV_PAIRS[nm]
        if pr.g.par:
            ref, ref2 = pr.quad_plain(8), pr.quad_plain(16)
        else:
            ref, ref2 = pr.quad_angular(8), pr.quad_angular(16)
            if nm != "close_iso":    # an independent quadrature where the plain one converges
                assert np.allclose(pr.quad_plain(16), ref2, rtol=1e-7, atol=0)
        assert np.allclose(ref, ref2, rtol=1e-8, atol=0), f"{nm}: quadrature not converged"
        _zcheck(nm, out[i * N_EST:(i + 1) * N_EST].astype(np.float64), ref2)


class VSPair:
    def __init__(self, geom, mv, n, wo, rho, mc):
        self.g, self.mv, self.n, self.wo, self.mc = geom, mv, unit(n), unit(wo), mc
        self.rho = np.asarray(rho, np.float32)
        self.fs = self.rho / np.float32(np.pi)

    def records(self):
        vr = np.zeros((), VRL)
        g = self.g
        vr["sx"], vr["sy"], vr["sz"] = g.s
        vr["dx"], vr["dy"], vr["dz"] = g.dl
        vr["length"], vr["medium"] = g.L, self.mv
        vr["pr"], vr["pg"], vr["pb"] = PHI
        h = np.zeros((), EYE_HIT)
        h["px"], h["py"], h["pz"] = g.xs
        h["nx"], h["ny"], h["nz"] = self.n
        h["wox"], h["woy"], h["woz"] = self.wo
        h["shape"], h["medium"], h["nseg"] = 0, self.mv, 1
        h["tr"], h["tg"], h["tb"] = HIT_THR
        return vr, h

    def _integrand(self, panels):
        """g(β) at Gauss–Legendre nodes in β (the equi-angular variable) and their weights."""
        g = self.g
        (stl, ssl, gl), (stc, _, _) = m_par(MEDIA[self.mv]), m_par(MEDIA[self.mc])
        b, wb = gauss_panels(g.b0, g.b0 + g.db, panels)
        v = g.tx + g.D * np.tan(b)
        y = g.s + v[:, None] * g.dl
        dxy = y - g.xs
        dist = np.linalg.norm(dxy, axis=1)
        wxy = dxy / dist[:, None]
        cosx = np.abs(wxy @ self.n) * ((wxy @ self.n) * (self.wo @ self.n) > 0)
        f = (PHI * HIT_THR * ssl * self.fs.astype(np.float64) * short_factor(stl, v)
             * np.exp(-dist[:, None] * stc) * (hg(gl, -(wxy @ g.dl)) * cosx)[:, None])
        return f, wb

    def quad(self, panels):
        """∫ g/‖xs−y‖² dv = (1/D_s) ∫ g dβ (equi-angular substitution)."""
        f, wb = self._integrand(panels)
        return wb @ f / self.g.D

    def lum_moments(self, panels):
        """E[Y] and E[Y²] of one sample's luminance Y = lum(F): the sampler is uniform in β,
        each sample is F = g·Δβ/D_s, so E[Y^k] = ∫ Y^k dβ / Δβ."""
        g = self.g
        f, wb = self._integrand(panels)
        Y = f @ LUM * (g.db / g.D)
        return wb @ Y / g.db, wb @ Y ** 2 / g.db


VS_PAIRS = {
    "generic_iso": VSPair(VS_GEOMS["generic"], 0, (0, 0, 1), (0.2, 0.1, 1), (0.8, 0.5, 0.3), 0),
    "touching_hg": VSPair(VS_GEOMS["touching"], 1, (0, 0, 1), (-0.5, 0.3, 1), (0.6, 0.6, 0.6), 1),
    "tilted_hg_back": VSPair(VS((0.2, 0.5, 0.3), (0.6, -1, 0.4), 1.1, (0, 0, 0)), 2, (0.3, 0.1, 1),
                             (0.1, -0.4, 1), (0.3, 0.9, 0.5), 3),
}


def test_vs_estimator_vs_quadrature(dev):
    d, prg = dev
    names = list(VS_PAIRS)
    recs = [VS_PAIRS[n].records() for n in names]
    vrls = np.array([r[0] for r in recs], VRL)
    hits = np.array([r[1] for r in recs], EYE_HIT)
    conn = np.array([VS_PAIRS[n].mc for n in names], np.int32)
    fs = np.concatenate([VS_PAIRS[n].fs for n in names]).astype(np.float32)
    n = N_EST * len(names)
    out = _run(d, prg.vs_estimate, n, (n, 3), _buf(d, vrls), _buf(d, hits), _buf(d, MEDIA),
               _buf(d, conn), _buf(d, fs), np.int32(N_EST), np.float32(H_MIN), np.uint32(SEED + 2))
    assert np.all(np.isfinite(out))
    for i, nm in enumerate(names):
        pr = VS_PAIRS[nm]
        ref, ref2 = pr.quad(32), pr.quad(64)
        assert np.allclose(ref, ref2, rtol=1e-8, atol=0), f"{nm}: quadrature not converged"
        _zcheck(nm, out[i * N_EST:(i + 1) * N_EST].astype(np.float64), ref2)


def test_vs_opposite_side_is_zero(dev):
    """y below the surface while the eye is above: no contribution (non-delta surfaces reflect)."""
    d, prg = dev
    pr = VSPair(VS((-0.5, 0, -0.3), (1, 0, 0.1), 1.0, (0, 0, 0)), 0, (0, 0, 1), (0, 0.3, 1),
                (0.8, 0.8, 0.8), 0)
    vr, h = pr.records()
    out = _run(d, prg.vs_estimate, 1024, (1024, 3), _buf(d, np.array([vr], VRL)),
               _buf(d, np.array([h], EYE_HIT)), _buf(d, MEDIA), _buf(d, np.zeros(1, np.int32)),
               _buf(d, pr.fs.astype(np.float32)), np.int32(1024), np.float32(H_MIN),
               np.uint32(SEED))
    assert np.all(out == 0)


# ---------------------------------------------------------------------------------------------
# §5: ξ̂² of the K-sample mean
def empty_scene_args(d, media, rho, half_extent=4.0):
    """SCENE_ARGS of a scene without geometry (every connection clear, so visibility is 1 and
    shadow_transmittance is the transmittance of the start medium), the given media, and one
    shape (index 0, no geometry, names no media) with a one-sided diffuse BSDF of albedo rho,
    for the EyeHit of a vs pair. Bounding sphere and hull box: the cube of half side half_extent
    round the origin, which holds every test point; h_min = VRL_HMIN_REL·2·br."""
    bvh = build_bvh(np.zeros((0, 3, 3)))
    shape = np.zeros(1, SHAPE)
    shape["kind"], shape["bsdf"] = ENUMS["SHAPE_MESH"], 0
    shape["interior"] = shape["exterior"] = ENUMS["NO_MEDIUM"]
    shape["emitter"], shape["has_media"] = ENUMS["NO_INDEX"], 0
    bsdf = np.zeros(1, BSDF)
    bsdf["type"], bsdf["twosided"], bsdf["eta"] = ENUMS["BSDF_DIFFUSE"], 0, 1.0
    bsdf["r"], bsdf["g"], bsdf["b"] = rho
    bsdf["tex_kd"] = bsdf["tex_ks"] = ENUMS["NO_INDEX"]
    info = np.zeros(1, SCENE_INFO)
    info["num_nodes"], info["max_depth"], info["rr_depth"] = bvh.num_nodes, -1, 5
    info["br"] = half_extent * np.sqrt(3)
    for k in "xyz":
        info["hl" + k], info["hh" + k] = -half_extent, half_extent
    zf, zi = np.zeros(16, np.float32), np.zeros(1, np.int32)
    return [_buf(d, bvh.nodes), _buf(d, bvh.tris), _buf(d, zi), _buf(d, zf), _buf(d, zi),
            _buf(d, zf), _buf(d, zi),
            _buf(d, shape), _buf(d, bsdf), _buf(d, media), _buf(d, zf), _buf(d, np.ones(1, np.float32)),
            _buf(d, zf), _buf(d, bvh.nodes), _buf(d, bvh.tris), _buf(d, zi), _buf(d, info), _buf(d, zf),
            _buf(d, np.zeros(1, TEXTURE)), _buf(d, zf), _buf(d, zf), _buf(d, zf)]


def test_xi2_unbiased_variance(dev):
    """pair_estimate (vrl/pair.h, the estimator eval_matrix.cl and gather.cl run) on one pair with
    a vv part (one eye segment) and a vs part (a diffuse surface end): E[ξ̂²] = Var(Â)."""
    d, prg = dev
    vr, sg = VV_PAIRS["generic_iso"].records()
    _, hit = VS_PAIRS["generic_iso"].records()
    hit["px"], hit["py"], hit["pz"] = VS_GEOMS["generic"].xs
    # every connection of this pair lies in medium 0, as pair_estimate assumes (vv: the VRL's
    # medium; vs: the medium the chain arrives in, the shape naming no media)
    assert vr["medium"] == sg["medium"] == hit["medium"] == 0
    scene = empty_scene_args(d, MEDIA, VS_PAIRS["generic_iso"].rho)
    R, K = 1 << 19, 2
    # the renderer's work-group size (vrlcl.cl.device.LOCAL_SIZE; R is a multiple of it). Left
    # to PoCL (local size None), this launch segfaulted from R = 2^16 on the pthread device
    # (probably the large work-group's private BVH stacks exhausting the worker's stack)
    assert R % LOCAL_SIZE == 0
    out = _run(d, prg.pair_entry, R, (R, 4), *scene, _buf(d, np.array([vr], VRL)),
               _buf(d, np.array([sg], EYE_SEGMENT)), _buf(d, np.array([hit], EYE_HIT)),
               np.int32(K), np.uint32(SEED + 3), local=LOCAL_SIZE).astype(np.float64)
    A, xi2 = out[:, 2], out[:, 3]
    assert np.all(np.isfinite(out))
    # Â of the whole pair = the vv part + the vs part, each on the same random numbers
    assert np.allclose(A, out[:, 0] + out[:, 1], rtol=1e-6)
    # the mean of Â against the quadratures of the vv part and of the vs part (luminance); the
    # vs part joins this VRL (VV_GEOMS["generic"]'s) to the surface point of VS_PAIRS["generic_iso"]
    vv, vs = VV_PAIRS["generic_iso"], VS_PAIRS["generic_iso"]
    vs = VSPair(VS(vv.g.s, vv.g.dl, vv.g.L, vs.g.xs), vs.mv, vs.n, vs.wo, vs.rho, vs.mc)
    ref_vv, ref_vs = vv.quad_angular(16), vs.quad(64)
    assert np.allclose(vv.quad_angular(8), ref_vv, rtol=1e-8) and np.allclose(vs.quad(32), ref_vs, rtol=1e-8)
    ref = LUM @ ref_vv + LUM @ ref_vs
    se = A.std(ddof=1) / np.sqrt(R)
    assert abs(A.mean() - ref) < Z_MAX * se, f"mean Â {A.mean():.6g}, quadrature {ref:.6g}, se {se:.3g}"
    # E[ξ̂²] = Var(Â) and E[(Â − Ā)²]·R/(R−1) = Var(Â): their per-repeat difference has mean 0.
    dlt = xi2 - (A - A.mean()) ** 2 * R / (R - 1)
    z = dlt.mean() / (dlt.std(ddof=1) / np.sqrt(R))
    assert abs(z) < Z_MAX, f"mean ξ² {xi2.mean():.6g} vs var {A.var(ddof=1):.6g}, z = {z:.2f}"
    # and E[ξ̂²] = Var(Y_vv)/K + Var(Y_vs)/K from the quadrature moments of one sample
    (m1, m2), (n1, n2) = vv.lum_moments(16), vs.lum_moments(64)
    assert np.allclose((m1, m2, n1, n2), vv.lum_moments(8) + vs.lum_moments(32), rtol=1e-8)
    ref_xi2 = (m2 - m1 ** 2) / K + (n2 - n1 ** 2) / K
    z = (xi2.mean() - ref_xi2) / (xi2.std(ddof=1) / np.sqrt(R))
    assert abs(z) < Z_MAX, f"mean ξ² {xi2.mean():.6g} vs quadrature {ref_xi2:.6g}, z = {z:.2f}"


# ---------------------------------------------------------------------------------------------
# free flight, P_surv, short-VRL factor, phase function
def _ff(dev, sigma_t, n, seed):
    d, prg = dev
    return _run(d, prg.ff_samples, n, (n,), _buf(d, np.asarray(sigma_t, np.float32)),
                np.uint32(seed)).astype(np.float64)


def _ff_eval(dev, sigma_t, sigma_s, g, t):
    d, prg = dev
    par = np.zeros(8, np.float32)
    par[0:3], par[3:6], par[6] = sigma_t, sigma_s, g
    t = np.asarray(t, np.float32)
    return _run(d, prg.ff_eval, len(t), (len(t), 12), _buf(d, par), _buf(d, t)).astype(np.float64)


@pytest.mark.parametrize("sigma_t", [(0.5, 2.0, 8.0), (0.0, 1.0, 3.0)])
def test_chi2_free_flight(dev, sigma_t):
    st = f32(sigma_t)
    n = 1 << 20
    t = _ff(dev, st, n, SEED + 4)
    surv = lambda x: np.exp(-np.asarray(x)[..., None] * st).mean(axis=-1)   # noqa: E731
    inf = ~np.isfinite(t)
    # the mass at infinity is (number of zero channels)/3
    p_inf = np.mean(st == 0)
    assert abs(inf.mean() - p_inf) < 4.5 * np.sqrt(p_inf * (1 - p_inf) / n + 1e-30)
    # probability integral transform of the finite samples: F(t) = 1 − P_surv(t) ∈ [0, 1 − p_inf)
    F = (1 - surv(t[~inf])) / (1 - p_inf)
    obs = np.histogram(F, np.linspace(0, 1, 101))[0]
    p, nb = pooled_chisquare(obs, np.full(100, len(F) / 100))
    assert p > ALPHA, f"p = {p:.3g}"
    # P_surv from the device against the fraction of flights beyond t0 (binomial z test)
    t0 = np.array([0.05, 0.2, 0.5, 1.0, 2.0, 4.0])
    ev = _ff_eval(dev, st, 0.5 * st, 0.0, t0)
    frac = (t[:, None] > t0[None, :]).mean(axis=0)
    se = np.sqrt(ev[:, 1] * (1 - ev[:, 1]) / n)
    assert np.all(np.abs(frac - ev[:, 1]) < Z_MAX * se)
    # §3: a point at v on a short VRL is covered with probability P_surv(v); with the factor
    # T/P_surv the expected coverage weight is the transmittance T(v), per channel
    cov = frac[:, None] * ev[:, 2:5]
    T = np.exp(-t0[:, None] * st)
    assert np.all(np.abs(cov - T) < Z_MAX * se[:, None] * ev[:, 2:5] + 1e-7)


def test_media_helpers_values(dev):
    st = f32((0.3, 1.1, 4.0))
    ss = f32((0.2, 0.9, 1.0))
    t = np.array([0, 1e-3, 0.1, 0.7, 3, 30, 300, 1e4], np.float64)
    ev = _ff_eval(dev, st, ss, 0.0, t)
    T = np.exp(-t[:, None] * st)
    pdf = (st * T).mean(axis=1)
    surv = T.mean(axis=1)
    ok = surv > 1e-30
    assert np.allclose(ev[ok, 0], pdf[ok], rtol=1e-5, atol=1e-37)
    assert np.allclose(ev[ok, 1], surv[ok], rtol=1e-5, atol=1e-37)
    assert np.allclose(ev[:, 9:12], T, rtol=1e-5, atol=1e-37)
    # the ratios stay finite and exact where T and P_surv underflow in float32 (t = 300, 1e4)
    m = st.min()
    Tm = np.exp(-t[:, None] * (st - m))
    pass_ref = 3 * Tm / Tm.sum(axis=1, keepdims=True)
    event_ref = 3 * ss * Tm / (st * Tm).sum(axis=1, keepdims=True)
    assert np.all(np.isfinite(ev[:, 2:8]))
    assert np.allclose(ev[:, 2:5], pass_ref, rtol=1e-5, atol=1e-30)
    assert np.allclose(ev[:, 5:8], event_ref, rtol=1e-5, atol=1e-30)
    assert np.allclose(ev[-1, 2:5], [3, 0, 0])
    # grey σt: the short-VRL factor is exactly 1 (§3)
    ev = _ff_eval(dev, f32((0.8, 0.8, 0.8)), f32((0.5, 0.5, 0.5)), 0.0, t)
    assert np.allclose(ev[:, 2:5], 1.0, rtol=1e-6)
    assert np.allclose(ev[:, 5:8], 0.5 / 0.8, rtol=1e-6)


@pytest.mark.parametrize("g", [0.0, 0.8, -0.5, 0.3])
def test_phase_hg(dev, g):
    x, w = np.polynomial.legendre.leggauss(200)
    ev = _ff_eval(dev, f32((1, 1, 1)), f32((1, 1, 1)), g, x)
    f = ev[:, 8]
    assert np.allclose(f, hg(g, x), rtol=1e-5)
    assert abs(2 * np.pi * (w @ f) - 1) < 1e-4          # normalised over the sphere
    if g > 0:
        assert f[-1] > f[0]                              # forward peak at cos = +1


# ---------------------------------------------------------------------------------------------
def throughput_probe(n_seg=4096, n_vrl=512, reps=3):
    """Unoccluded vv samples per second on the default device (information only)."""
    import time
    d = DeviceContext()
    prg = d.program("tests/vrl_test.cl")
    rng = np.random.default_rng(1)
    vrls = np.zeros(n_vrl, VRL)
    for i, k in enumerate("xyz"):
        vrls["s" + k] = rng.uniform(-1, 1, n_vrl)
    dd = rng.normal(size=(n_vrl, 3))
    dd /= np.linalg.norm(dd, axis=1, keepdims=True)
    for i, k in enumerate("xyz"):
        vrls["d" + k] = dd[:, i]
    vrls["length"] = rng.uniform(0.05, 1.5, n_vrl)
    vrls["medium"] = 0
    vrls["pr"] = vrls["pg"] = vrls["pb"] = 1e-3
    segs = np.zeros(n_seg, EYE_SEGMENT)
    for i, k in enumerate("xyz"):
        segs["o" + k] = rng.uniform(-1, 1, n_seg)
    dd = rng.normal(size=(n_seg, 3))
    dd /= np.linalg.norm(dd, axis=1, keepdims=True)
    for i, k in enumerate("xyz"):
        segs["d" + k] = dd[:, i]
    segs["length"] = rng.uniform(0.5, 3, n_seg)
    segs["medium"] = 0
    segs["tr"] = segs["tg"] = segs["tb"] = 1
    args = (_buf(d, vrls), np.int32(n_vrl), _buf(d, segs), _buf(d, MEDIA), np.float32(H_MIN))
    rates = {}
    for name, n_items in (("vv_throughput", n_seg), ("vv_throughput_flat", n_seg * n_vrl),
                          ("vv_throughput_hash", n_seg * n_vrl),
                          ("vv_throughput_philox", n_seg * n_vrl)):
        out = cl.Buffer(d.ctx, cl.mem_flags.WRITE_ONLY, 4 * n_items)
        k = prg.kernel(name)
        k(d.queue, (n_items,), None, *args, np.uint32(0), out).wait()
        best = np.inf
        for r in range(reps):
            t0 = time.perf_counter()
            k(d.queue, (n_items,), None, *args, np.uint32(r + 1), out).wait()
            best = min(best, time.perf_counter() - t0)
        rates[name] = n_seg * n_vrl / best
        print(f"{d.description} [{name}]: {rates[name] / 1e6:.1f} M unoccluded vv samples/s "
              f"({n_seg}×{n_vrl} pairs in {best * 1e3:.1f} ms)")
    return rates


def test_rng_lanes_match_the_scalar_streams(dev):
    """The pair engine draws 8 streams at once (common/lanes.h RngLanes): every lane must give the
    words of its own scalar stream (common/rng.h), bit for bit, over several blocks, for any
    counter words, so that a pair's draws depend on (seed, pass, pixel, stream, VRL) only."""
    d, prg = dev
    rng = np.random.default_rng(7)
    groups, nblocks = 16, 3
    c = rng.integers(0, 2**32, size=8 * groups, dtype=np.uint64).astype(np.uint32)
    c[:8] = np.arange(8)                                 # small VRL indices, as in a render
    W = 4 * nblocks
    for seed, pass_, a, b in [(1, 0, 0, 4), (2**32 - 1, 17, 123456, 3), (9, 2**31, 2**31 + 5, 5)]:
        out = _run(d, prg.rng_lanes_words, groups, (8 * groups, 2 * W), np.uint32(seed),
                   np.uint32(pass_), np.uint32(a), np.uint32(b), _buf(d, c), np.int32(nblocks))
        bits = out.view(np.uint32)
        assert np.array_equal(bits[:, :W], bits[:, W:])
        assert len(np.unique(bits[:, :W])) > 0.99 * bits[:, :W].size     # not a constant


if __name__ == "__main__":
    throughput_probe()

