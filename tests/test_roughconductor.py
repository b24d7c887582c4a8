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
import pytest

import vrlcl
from vrlcl.cl import dtypes
from vrlcl.scene.device import DeviceScene
from surface_kernels import (NRM, Z_MAX, albedo, check_sampling, ref_D, ref_G1, ref_G1_exact, run_rows,
                             sample, surface_dev)

E = dtypes.ENUMS
CASES = [("beckmann", 0.1, 1), ("beckmann", 0.4, 1), ("ggx", 0.1, 1), ("ggx", 0.4, 1),
         ("ggx", 0.25, 0), ("beckmann", 0.25, 0)]
COS_O = [0.95, 0.6, 0.2]


@pytest.fixture(scope="module")
def dev():
    return surface_dev()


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


@pytest.mark.parametrize("dist,alpha,visible", CASES)
def test_sampling_follows_the_pdf(dev, dist, alpha, visible):
    """χ² of the sampled directions against the integrated pdf, per incidence; the weight of
    every sample is f·cos/pdf there."""
    table = _bsdf(dist, alpha, visible)
    for j, cos_o in enumerate(COS_O):
        check_sampling(dev, table, cos_o, 200_000, 10 + j, (dist, alpha, visible))


@pytest.mark.parametrize("dist,alpha,visible", CASES)
def test_white_furnace(dev, dist, alpha, visible):
    """Fresnel 1: E[weight] = ∫ f cos dω (quadrature of bsdf_eval) and ≤ 1; with a coloured
    specular_reflectance and gold's eta, k the weight's channels scale accordingly."""
    table = _bsdf(dist, alpha, visible)
    for j, cos_o in enumerate(COS_O):
        mean, se, quad, out = albedo(dev, table, cos_o, 200_000, 40 + j)
        # the quadrature's own error: a narrow lobe (alpha 0.1) needs a relative allowance
        assert abs(mean - quad) < Z_MAX * se + 0.01 * quad, (cos_o, mean, quad)
        # energy conservation; Beckmann's rational G1 may exceed the exact one by 0.35 %
        assert mean <= 1 + Z_MAX * se + (4e-3 if dist == "beckmann" else 1e-6)
        if visible and dist == "ggx":
            assert out[:, 3].max() <= 1 + 1e-5        # the visible normals' weight F·G1 ≤ 1
    gold = _bsdf(dist, alpha, visible, refl=(0.9, 0.8, 0.7), eta=(0.2, 0.5, 1.4), k=(3.6, 2.4, 1.8))
    wo, out = sample(dev, gold, 0.6, 20_000, 77)
    wo, white = sample(dev, table, 0.6, 20_000, 77)
    ok = out[:, 6] == 1
    ratio = out[ok, 3:6] / white[ok, 3:4]
    assert np.all(ratio > 0) and np.all(ratio <= np.array([0.9, 0.8, 0.7]) + 1e-5)
