"""The rough conductor of kernels/surface/bsdf.h (microfacet.h), Beckmann and GGX, each sampled by
its visible normals and by its full distribution:

- bsdf_eval and bsdf_pdf against Mitsuba 3's own roughconductor (values stored by
  tests/data/make_roughconductor_table.py), read through the scene loader so that Mitsuba's
  parameter names and defaults are checked too;
- the same against Mitsuba 3's formulas written out here in float64 (D, Smith's G1 with
  Beckmann's rational fit, the visible-normal pdf with the exact Smith term that normalises it),
  on random direction pairs, twosided too;
- the sampler against bsdf_pdf by a χ² test of the sampled directions binned on the hemisphere
  (the expected counts integrate the pdf over each bin), and the absorbed fraction against
  1 − ∫ pdf by a binomial Z test;
- every sample's weight equals f·cos/pdf at the sampled direction;
- white furnace: with Fresnel 1, the mean weight (the albedo) equals ∫ f cos dω by quadrature,
  and stays at most 1.
Scenes that use it against Mitsuba 3: tests/test_transport.py (rough-fog)."""
from pathlib import Path

import numpy as np
import pyopencl as cl
import pytest
from scipy import stats

import vrlcl
from vrlcl.cl import DeviceContext
from vrlcl.cl import dtypes
from vrlcl.scene.device import DeviceScene
from surface_kernels import run_rows

E = dtypes.ENUMS
Z_MAX = 4.5
P_MIN = 1e-4            # χ² p-value below which the sampler and its pdf disagree
CASES = [("beckmann", 0.1, 1), ("beckmann", 0.4, 1), ("ggx", 0.1, 1), ("ggx", 0.4, 1),
         ("ggx", 0.25, 0), ("beckmann", 0.25, 0)]
COS_O = [0.95, 0.6, 0.2]
NRM = np.array([0.0, 0.0, 1.0])


@pytest.fixture(scope="module")
def dev():
    d = DeviceContext()
    prg = d.program("tests/surface_test.cl")
    return d, prg.kernel("bsdf_samples"), prg.kernel("bsdf_evals")


def _run(d, kernel, table, rows, width):
    return run_rows(d, kernel, table, rows, width).astype(np.float64)


def _bsdf(dist, alpha, visible, twosided=0, refl=(1.0, 1.0, 1.0), eta=None, k=None):
    t = np.zeros(1, dtypes.BSDF)
    t["type"] = E["BSDF_ROUGHCONDUCTOR"]
    t["distribution"] = E["MF_GGX"] if dist == "ggx" else E["MF_BECKMANN"]
    t["alpha"], t["visible"], t["twosided"] = alpha, visible, twosided
    t["r"], t["g"], t["b"] = refl
    if eta is not None:
        t["fresnel"], t["cond_eta"], t["cond_k"] = 1, eta, k
    return t


# --- Mitsuba 3's microfacet formulas, in float64 -------------------------------------------------
def ref_D(dist, a, c):
    c2 = c * c
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        if dist == "ggx":
            d = a * a / (np.pi * (c2 * (a * a - 1) + 1) ** 2)
        else:
            d = np.exp(-(1 - c2) / (c2 * a * a)) / (np.pi * a * a * c2 * c2)
    return np.where(c > 0, d, 0.0)


def ref_G1(dist, a, cv, vm):
    with np.errstate(divide="ignore", invalid="ignore"):
        t2 = a * a * (1 - cv * cv) / (cv * cv)
        if dist == "ggx":
            g = 2 / (1 + np.sqrt(1 + t2))
        else:
            x = 1 / np.sqrt(t2)
            g = np.where(x >= 1.6, 1.0, (3.535 * x + 2.181 * x * x) / (1 + 2.276 * x + 2.577 * x * x))
    g = np.where(t2 > 0, g, 1.0)
    return np.where(vm * cv > 0, g, 0.0)


def ref_G1_exact(dist, a, cv, vm):
    """The Smith G1 that normalises the visible normals: GGX's G1, Beckmann's 1/(1 + Λ)."""
    if dist == "ggx":
        return ref_G1(dist, a, cv, vm)
    from scipy.special import erf
    with np.errstate(divide="ignore", invalid="ignore"):
        x = cv / (a * np.sqrt(1 - cv * cv))
        lam = 0.5 * (erf(x) - 1) + np.exp(-x * x) / (2 * x * np.sqrt(np.pi))
        g = np.where(np.sqrt(1 - cv * cv) > 0, 1 / (1 + lam), 1.0)
    return np.where(vm * cv > 0, g, 0.0)


def ref_eval_pdf(dist, a, visible, wi, wo):
    """f (Fresnel 1, reflectance 1) and the sampler's pdf of wi given wo; normal +z."""
    ci, co = wi[:, 2], wo[:, 2]
    m = wi + wo
    m /= np.linalg.norm(m, axis=1, keepdims=True)
    om, cm = np.sum(wo * m, 1), m[:, 2]
    D = ref_D(dist, a, cm)
    ok = (ci > 0) & (co > 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        f = D * ref_G1(dist, a, co, om) * ref_G1(dist, a, ci, om) / (4 * ci * co)
        pdf = ref_G1_exact(dist, a, co, om) * D / (4 * co) if visible else D * cm / (4 * om)
    return np.where(ok, f, 0.0), np.where(ok & (om > 0), pdf, 0.0)


def _dirs(rng, n):
    v = rng.standard_normal((n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def _from_cos(c, phi=0.0):
    s = np.sqrt(1 - c * c)
    return np.array([s * np.cos(phi), s * np.sin(phi), c])


# --- tests -------------------------------------------------------------------------------------------
MITSUBA_TABLE = Path(__file__).resolve().parent / "data" / "roughconductor_mitsuba.npz"
# the cases of tests/data/make_roughconductor_table.py as XML properties, and the relative
# tolerance of the pdf: Mitsuba normalises Beckmann's visible normals with its rational G1 fit
# (< 0.35 % off the exact Smith term that vrlcl uses), the others exactly
MITSUBA_CASES = {
    "beckmann_default": ("", 4e-3),
    "beckmann_cu_full": ('<float name="alpha" value="0.3"/><string name="material" value="Cu"/>'
                         '<boolean name="sample_visible" value="false"/>', 1e-3),
    "ggx_au": ('<string name="distribution" value="ggx"/><float name="alpha" value="0.2"/>'
               '<string name="material" value="Au"/>', 1e-3),
    "ggx_rgb_full": ('<string name="distribution" value="ggx"/><float name="alpha" value="0.05"/>'
                     '<boolean name="sample_visible" value="false"/>'
                     '<rgb name="eta" value="0.27, 0.68, 1.3"/><rgb name="k" value="3.6, 2.6, 2.3"/>'
                     '<rgb name="specular_reflectance" value="0.9, 0.8, 0.7"/>', 1e-3),
}


@pytest.mark.parametrize("case", sorted(MITSUBA_CASES))
def test_eval_and_pdf_match_mitsuba_3(dev, tmp_path, case):
    d, _, ev = dev
    props, pdf_rtol = MITSUBA_CASES[case]
    xml = tmp_path / "bsdf.xml"
    xml.write_text(f"""<scene version="3.0.0"><sensor type="perspective"><film type="hdrfilm">
      <integer name="width" value="4"/><integer name="height" value="4"/></film></sensor>
      <shape type="rectangle"><bsdf type="roughconductor">{props}</bsdf></shape></scene>""")
    table = DeviceScene(d, vrlcl.load_scene(str(xml))).bsdfs
    m = np.load(MITSUBA_TABLE)[case]
    wo, wi = m[:, :3], m[:, 3:6]
    rows = np.column_stack([np.zeros(len(m)), np.tile(NRM, (len(m), 1)), wi, wo])
    out = _run(d, ev, table, rows, 4)
    f = out[:, :3] * wi[:, 2:3]                         # Mitsuba's eval includes cos θi
    scale = m[:, 6:9].max()
    np.testing.assert_allclose(f, m[:, 6:9], rtol=1e-3, atol=1e-6 * scale)
    np.testing.assert_allclose(out[:, 3], m[:, 9], rtol=pdf_rtol, atol=1e-6 * m[:, 9].max())


@pytest.mark.parametrize("dist,alpha,visible", CASES)
def test_eval_and_pdf_match_mitsubas_formulas(dev, dist, alpha, visible):
    d, _, ev = dev
    rng = np.random.default_rng(3)
    wi, wo = _dirs(rng, 4000), _dirs(rng, 4000)
    wi[:, 2], wo[:, 2] = np.abs(wi[:, 2]), np.abs(wo[:, 2])
    wi[:200, 2] *= -1                                   # some from below: 0
    rows = np.column_stack([np.zeros(4000), np.tile(NRM, (4000, 1)), wi, wo])
    out = _run(d, ev, _bsdf(dist, alpha, visible), rows, 4)
    f, pdf = ref_eval_pdf(dist, alpha, visible, wi, wo)
    np.testing.assert_allclose(out[:, 0], f, rtol=2e-3, atol=1e-6 * f.max())
    np.testing.assert_allclose(out[:, 2], f, rtol=2e-3, atol=1e-6 * f.max())
    np.testing.assert_allclose(out[:, 3], pdf, rtol=2e-3, atol=1e-6 * pdf.max())
    assert np.all(out[:200, :] == 0)
    # twosided: seen from below it is the same surface mirrored; one-sided it is black there
    out2 = _run(d, ev, _bsdf(dist, alpha, visible, twosided=1),
                np.column_stack([np.zeros(4000), np.tile(-NRM, (4000, 1)), wi * [1, 1, -1],
                                 wo * [1, 1, -1]]), 4)
    np.testing.assert_allclose(out2, out, rtol=1e-5, atol=1e-6 * f.max())
    out3 = _run(d, ev, _bsdf(dist, alpha, visible),
                np.column_stack([np.zeros(4000), np.tile(-NRM, (4000, 1)), wi, wo]), 4)
    assert np.all(out3 == 0)


def _sample(dev, table, cos_o, n, seed):
    d, smp, _ = dev
    rng = np.random.default_rng(seed)
    wo = _from_cos(cos_o, 0.3)
    rows = np.column_stack([np.zeros(n), np.tile(NRM, (n, 1)), np.tile(-wo, (n, 1)),
                            rng.random((n, 2))])
    return wo, _run(d, smp, table, rows, 8)


def _grid_eval(dev, table, wo, nc, nphi):
    """bsdf_evals on the midpoints of an nc × nphi grid of the upper hemisphere in (cos θ, φ),
    where every cell has the same solid angle: (directions, out rows (nc, nphi, 4), the cell's
    dω = dcos dφ)."""
    d, _, ev = dev
    c = (np.arange(nc) + 0.5) / nc
    p = 2 * np.pi * (np.arange(nphi) + 0.5) / nphi
    C, P = np.meshgrid(c, p, indexing="ij")
    s = np.sqrt(1 - C * C)
    wi = np.stack([s * np.cos(P), s * np.sin(P), C], -1).reshape(-1, 3)
    rows = np.column_stack([np.zeros(len(wi)), np.tile(NRM, (len(wi), 1)), wi,
                            np.tile(wo, (len(wi), 1))])
    return wi, _run(d, ev, table, rows, 4).reshape(nc, nphi, 4), (1.0 / nc) * (2 * np.pi / nphi)


def _bin_pdf(dev, table, wo, nc, nphi, sub=24):
    """∫ pdf over each (cos θ, φ) bin of the upper hemisphere, by a sub × sub midpoint rule."""
    _, out, cell = _grid_eval(dev, table, wo, nc * sub, nphi * sub)
    return (out[..., 3] * cell).reshape(nc, sub, nphi, sub).sum((1, 3))


@pytest.mark.parametrize("dist,alpha,visible", CASES)
def test_sampling_follows_the_pdf(dev, dist, alpha, visible):
    """χ² of the sampled directions against the integrated pdf, per incidence; the weight of
    every sample is f·cos/pdf there."""
    table = _bsdf(dist, alpha, visible)
    n, nc, nphi = 200_000, 16, 24
    for j, cos_o in enumerate(COS_O):
        wo, out = _sample(dev, table, cos_o, n, 10 + j)
        ok = out[:, 6] == 1
        wi = out[ok, :3]
        assert np.allclose(np.linalg.norm(wi, axis=1), 1, atol=1e-4) and np.all(wi[:, 2] > 0)
        expect = _bin_pdf(dev, table, wo, nc, nphi) * n
        ci = np.minimum((wi[:, 2] * nc).astype(int), nc - 1)
        pi = np.minimum((np.mod(np.arctan2(wi[:, 1], wi[:, 0]), 2 * np.pi) / (2 * np.pi) * nphi)
                        .astype(int), nphi - 1)
        seen = np.bincount(ci * nphi + pi, minlength=nc * nphi).reshape(nc, nphi)
        big = expect >= 5
        # pool the small bins into one, so that no sample goes untested
        obs = np.append(seen[big], seen[~big].sum())
        exp = np.append(expect[big], expect[~big].sum())
        keep = exp > 0
        chi2 = np.sum((obs[keep] - exp[keep]) ** 2 / exp[keep])
        p = stats.chi2.sf(chi2, keep.sum() - 1)
        assert p > P_MIN, (dist, alpha, visible, cos_o, chi2, keep.sum())
        # the absorbed fraction is the pdf's missing mass (reflections below the horizon); the
        # quadrature's error is estimated from the same integral at half the resolution
        q = 1 - expect.sum() / n
        quad = abs(expect.sum() / n - _bin_pdf(dev, table, wo, nc, nphi, 12).sum())
        tol = Z_MAX * np.sqrt(max(n * q * (1 - q), 1.0)) + 2 * n * quad
        assert abs((~ok).sum() - n * q) < tol, (cos_o, (~ok).mean(), q, quad)
        # weight = f cos / pdf at the sampled direction
        d, _, ev = dev
        rows = np.column_stack([np.zeros(ok.sum()), np.tile(NRM, (ok.sum(), 1)), wi,
                                np.tile(wo, (ok.sum(), 1))])
        fe = _run(d, ev, table, rows, 4)
        good = fe[:, 3] > 1e-3 * fe[:, 3].max()
        np.testing.assert_allclose(out[ok, 3][good], (fe[:, 0] * wi[:, 2] / fe[:, 3])[good],
                                   rtol=2e-3)


@pytest.mark.parametrize("dist,alpha,visible", CASES)
def test_white_furnace(dev, dist, alpha, visible):
    """Fresnel 1: E[weight] = ∫ f cos dω (quadrature of bsdf_eval) and ≤ 1; with a coloured
    specular_reflectance and gold's eta, k the weight's channels scale accordingly."""
    table = _bsdf(dist, alpha, visible)
    n = 200_000
    for j, cos_o in enumerate(COS_O):
        wo, out = _sample(dev, table, cos_o, n, 40 + j)
        w = np.where(out[:, 6] == 1, out[:, 3], 0.0)
        wi, out_f, cell = _grid_eval(dev, table, wo, 256, 256)
        albedo = np.sum(out_f[..., 0].ravel() * wi[:, 2]) * cell
        se = w.std() / np.sqrt(n)
        # the quadrature's own error: a narrow lobe (alpha 0.1) needs a relative allowance
        assert abs(w.mean() - albedo) < Z_MAX * se + 0.01 * albedo, (cos_o, w.mean(), albedo)
        # energy conservation; Beckmann's rational G1 may exceed the exact one by 0.35 %
        assert w.mean() <= 1 + Z_MAX * se + (4e-3 if dist == "beckmann" else 1e-6)
        if visible and dist == "ggx":
            assert w.max() <= 1 + 1e-5                 # the visible normals' weight F·G1 ≤ 1
    gold = _bsdf(dist, alpha, visible, refl=(0.9, 0.8, 0.7), eta=(0.2, 0.5, 1.4), k=(3.6, 2.4, 1.8))
    wo, out = _sample(dev, gold, 0.6, 20_000, 77)
    wo, white = _sample(dev, table, 0.6, 20_000, 77)
    ok = out[:, 6] == 1
    ratio = out[ok, 3:6] / white[ok, 3:4]
    assert np.all(ratio > 0) and np.all(ratio <= np.array([0.9, 0.8, 0.7]) + 1e-5)
