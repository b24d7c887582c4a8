"""Rough dielectric (kernels/surface/bsdf.h rough_dielectric), read through the scene loader so that
Mitsuba 3's parameter names and defaults are checked too:

- bsdf_eval and bsdf_pdf against Mitsuba 3's own roughdielectric (values stored by
  tests/data/make_roughdielectric_table.py): reflection and transmission, the viewer outside and
  inside, Beckmann and GGX, visible and full-distribution sampling, tinted;
- the sampler against bsdf_pdf by a χ² test over the whole sphere (reflection and transmission
  bins), every weight equal to f·|cos|/pdf, in radiance mode; in importance mode (light
  tracing) the transmitted weights are η² times the radiance ones;
- a white furnace: the albedo in importance mode is at most 1 and tends to 1 as the roughness
  vanishes (a smooth interface loses nothing);
- the loader's errors.
Against Mitsuba 3 in a scene: tests/test_transport.py (frosted-fog)."""
from pathlib import Path

import numpy as np
import pytest

import vrlcl
from vrlcl.errors import VrlclError
from vrlcl.scene.device import DeviceScene
from surface_kernels import Z_MAX, run_rows, surface_dev

MITSUBA_TABLE = Path(__file__).resolve().parent / "data" / "roughdielectric_mitsuba.npz"
P_MIN = 1e-4
# the cases of tests/data/make_roughdielectric_table.py as XML properties, and the relative
# tolerance of the pdf: Mitsuba normalises Beckmann's visible normals with its rational G1 fit
# (< 0.35 % off the exact Smith term of vrlcl's pdf); without visible sampling Mitsuba also
# widens the sampled roughness (Walter's trick), which vrlcl does not, so that pdf is not compared
MITSUBA_CASES = {
    "beckmann_default": ("", 4e-3),
    "ggx_glass": ('<string name="distribution" value="ggx"/><float name="alpha" value="0.2"/>'
                  '<float name="int_ior" value="1.5"/><float name="ext_ior" value="1"/>', 1e-3),
    "ggx_water_full": ('<string name="distribution" value="ggx"/><float name="alpha" value="0.4"/>'
                       '<string name="int_ior" value="water"/>'
                       '<boolean name="sample_visible" value="false"/>', None),
    "beckmann_tinted": ('<float name="alpha" value="0.3"/><float name="int_ior" value="1.7"/>'
                        '<rgb name="specular_reflectance" value="0.9, 0.8, 0.7"/>'
                        '<rgb name="specular_transmittance" value="0.5, 0.7, 0.9"/>', 4e-3),
}
NRM = np.array([0.0, 0.0, 1.0])


@pytest.fixture(scope="module")
def dev():
    d, smp, ev = surface_dev()
    return d, ev, d.program("tests/surface_test.cl").kernel("bsdf_samples3")


def _table(d, tmp_path, props):
    xml = tmp_path / "bsdf.xml"
    xml.write_text(f"""<scene version="3.0.0"><sensor type="perspective"><film type="hdrfilm">
      <integer name="width" value="4"/><integer name="height" value="4"/></film></sensor>
      <shape type="rectangle"><bsdf type="roughdielectric">{props}</bsdf></shape></scene>""")
    return DeviceScene(d, vrlcl.load_scene(str(xml))).bsdfs


def _evals(dev, table, wi, wo):
    d, ev, _ = dev
    wo = np.broadcast_to(wo, wi.shape)
    rows = np.column_stack([np.zeros(len(wi)), np.tile(NRM, (len(wi), 1)), wi, wo])
    return run_rows(d, ev, table, rows, 4).astype(np.float64)


def _samples(dev, table, wo, n, seed, radiance=True):
    d, _, smp = dev
    u = np.random.default_rng(seed).random((n, 3))
    u3 = u[:, 2] if radiance else -1.0 - u[:, 2]
    rows = np.column_stack([np.zeros(n), np.tile(NRM, (n, 1)), np.tile(-wo, (n, 1)), u[:, :2], u3])
    return run_rows(d, smp, table, rows, 8).astype(np.float64)


def _from_cos(c, phi=0.3):
    s = np.sqrt(1 - c * c)
    return np.array([s * np.cos(phi), s * np.sin(phi), c])


@pytest.mark.parametrize("case", sorted(MITSUBA_CASES))
def test_eval_and_pdf_are_mitsubas(dev, tmp_path, case):
    props, pdf_rtol = MITSUBA_CASES[case]
    rows = np.load(MITSUBA_TABLE)[case]
    table = _table(dev[0], tmp_path, props)
    wo, wi, fcos, pdf = rows[:, 0:3], rows[:, 3:6], rows[:, 6:9], rows[:, 9]
    out = _evals(dev, table, wi, wo)
    got = out[:, :3] * np.abs(wi[:, 2:3])
    assert (pdf > 0).sum() > 200 and (wi[:, 2] * wo[:, 2] < 0).sum() > 150   # both lobes tested
    scale = np.abs(fcos).max()
    np.testing.assert_allclose(got, fcos, rtol=2e-3, atol=2e-5 * scale)
    if pdf_rtol is not None:
        np.testing.assert_allclose(out[:, 3], pdf, rtol=pdf_rtol, atol=1e-5 * pdf.max())
    else:
        assert np.array_equal(out[:, 3] > 0, pdf > 0) or np.mean((out[:, 3] > 0) == (pdf > 0)) > 0.99


def _sphere_bins(n_c, n_phi, sub):
    c = -1 + 2 * (np.arange(n_c * sub) + 0.5) / (n_c * sub)
    p = 2 * np.pi * (np.arange(n_phi * sub) + 0.5) / (n_phi * sub)
    C, P = np.meshgrid(c, p, indexing="ij")
    s = np.sqrt(1 - C * C)
    return np.stack([s * np.cos(P), s * np.sin(P), C], -1).reshape(-1, 3), (2 / (n_c * sub)) * (2 * np.pi / (n_phi * sub))


@pytest.mark.parametrize("case", ["ggx_glass", "beckmann_default", "ggx_water_full"])
@pytest.mark.parametrize("cos_o", [0.9, 0.35, -0.6])
def test_sampling_follows_the_pdf(dev, tmp_path, case, cos_o):
    """χ² of 200k samples in 32 × 24 (cos θ, φ) bins of the whole sphere against the pdf's
    integral over each bin (a 16 × 16 midpoint rule); every weight is f·|cos|/pdf."""
    from scipy import stats
    table = _table(dev[0], tmp_path, MITSUBA_CASES[case][0])
    wo = _from_cos(cos_o)
    n, nc, nphi, sub = 200_000, 32, 24, 16
    out = _samples(dev, table, wo, n, 5)
    ok = out[:, 6] == 1
    wi = out[ok, :3]
    g, cell = _sphere_bins(nc, nphi, sub)
    pdf = _evals(dev, table, g, wo)[:, 3]
    expect = (pdf * cell).reshape(nc, sub, nphi, sub).sum((1, 3)) * n
    ci = np.minimum(((wi[:, 2] + 1) / 2 * nc).astype(int), nc - 1)
    pi = np.minimum((np.mod(np.arctan2(wi[:, 1], wi[:, 0]), 2 * np.pi) / (2 * np.pi) * nphi)
                    .astype(int), nphi - 1)
    seen = np.bincount(ci * nphi + pi, minlength=nc * nphi).reshape(nc, nphi)
    big = expect >= 20
    obs, exp = seen[big], expect[big]
    small_obs, small_exp = seen[~big].sum(), expect[~big].sum()
    chi2 = np.sum((obs - exp) ** 2 / exp) + ((small_obs - small_exp) ** 2 / small_exp if small_exp > 5 else 0)
    p = stats.chi2.sf(chi2, big.sum() + (small_exp > 5))
    assert p > P_MIN, (case, cos_o, chi2, big.sum())
    # the absorbed samples (masking, the microfacet sampled towards the back) are the missing mass
    q = 1 - expect.sum() / n
    assert abs((~ok).mean() - q) < Z_MAX * np.sqrt(max(q * (1 - q), 1e-6) / n) + 3e-3
    fe = _evals(dev, table, wi, wo)
    good = fe[:, 3] > 1e-3 * fe[:, 3].max()
    np.testing.assert_allclose(out[ok, 3:6][good], (fe[:, :3] * np.abs(wi[:, 2:3]) / fe[:, 3:4])[good],
                               rtol=3e-3)


def test_importance_mode_drops_the_radiance_scaling(dev, tmp_path):
    table = _table(dev[0], tmp_path, MITSUBA_CASES["ggx_glass"][0])
    for cos_o, eta in ((0.7, 1.5), (-0.7, 1 / 1.5)):
        wo = _from_cos(cos_o)
        rad = _samples(dev, table, wo, 4000, 9, radiance=True)
        imp = _samples(dev, table, wo, 4000, 9, radiance=False)
        np.testing.assert_array_equal(rad[:, :3], imp[:, :3])
        through = (rad[:, 6] == 1) & (rad[:, 2] * cos_o < 0)
        assert through.sum() > 1000
        np.testing.assert_allclose(imp[through, 3:6], rad[through, 3:6] * eta * eta, rtol=1e-5)
        np.testing.assert_array_equal(imp[~through, 3:6], rad[~through, 3:6])


@pytest.mark.parametrize("alpha", [0.01, 0.3])
@pytest.mark.parametrize("cos_o", [0.8, -0.8, 0.3])
def test_white_furnace(dev, tmp_path, alpha, cos_o):
    """Importance mode (what light paths carry): the mean weight, reflection plus transmission, is
    at most 1; it equals ∫ f |cos| dω by quadrature with the transmitted part times η² (bsdf_eval
    is the radiance-mode f), by a Z test; a nearly smooth interface (α = 0.01) loses < 0.5 %."""
    table = _table(dev[0], tmp_path, f'<string name="distribution" value="ggx"/>'
                                     f'<float name="alpha" value="{alpha}"/>')
    wo = _from_cos(cos_o)
    out = _samples(dev, table, wo, 100_000, 11, radiance=False)
    w = np.where(out[:, 6] == 1, out[:, 3], 0.0)
    m, se = w.mean(), w.std() / np.sqrt(len(w))
    assert m < 1 + Z_MAX * se + 1e-6, (m, se)
    if alpha < 0.05:
        assert m > 0.995, (m, se)
        return
    g, cell = _sphere_bins(512, 512, 1)
    f = _evals(dev, table, g, wo)[:, 0] * np.abs(g[:, 2])
    eta = 1.5046 / 1.000277 if cos_o > 0 else 1.000277 / 1.5046      # bk7 / air, Mitsuba's
    through = g[:, 2] * cos_o < 0
    quad = (f[~through].sum() + eta * eta * f[through].sum()) * cell
    assert abs(m - quad) < Z_MAX * se + 2e-3 * quad, (m, se, quad)


@pytest.mark.parametrize("props, match", [
    ('<float name="int_ior" value="1.33"/><float name="ext_ior" value="1.33"/>', "must differ"),
    ('<string name="distribution" value="phong"/>', "distribution"),
    ('<float name="alpha_u" value="0.1"/><float name="alpha_v" value="0.3"/>', "anisotropic"),
])
def test_bad_input_is_one_line_error(dev, tmp_path, props, match):
    with pytest.raises(VrlclError, match=match):
        _table(dev[0], tmp_path, props)
