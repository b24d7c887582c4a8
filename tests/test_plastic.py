"""Smooth plastic (kernels/surface/bsdf.h plastic_lobe and the plastic's diffuse lobe), read
through the scene loader so that Mitsuba 3's parameter names and defaults are checked too:

- the diffuse lobe's f·cos against Mitsuba 3's own plastic (values stored by
  tests/data/make_plastic_table.py), and its pdf: Mitsuba's is the lobe's probability times
  the cosine density, vrlcl's bsdf_pdf the cosine density once the lobe is chosen;
- the lobe choice: the same uniform picks the same lobe as in Mitsuba, with its weight
  (specular ks·F/p_s, diffuse 1/(1 − p_s));
- the diffuse lobe's sampler against its pdf by a χ² test (tests/surface_kernels.py);
- the albedo (mean weight of the whole mixture) against Mitsuba 3's by a Z test, and a white
  furnace against its closed form;
- twosided and one-sided, and the loader.
Scenes that use it against Mitsuba 3: tests/test_transport.py (gloss-fog)."""
from pathlib import Path

import numpy as np
import pytest

import vrlcl
from vrlcl.scene.device import DeviceScene
from vrlcl.scene.plastic_tables import fresnel_diffuse_reflectance
from surface_kernels import NRM, Z_MAX, check_sampling, evals, run_rows, surface_dev

MITSUBA_TABLE = Path(__file__).resolve().parent / "data" / "plastic_mitsuba.npz"
MITSUBA_CASES = {
    "default": "",
    "colour": '<rgb name="diffuse_reflectance" value="0.8, 0.3, 0.1"/><float name="int_ior" value="1.7"/>',
    "nonlinear": ('<boolean name="nonlinear" value="true"/>'
                  '<rgb name="diffuse_reflectance" value="0.9, 0.6, 0.2"/>'
                  '<rgb name="specular_reflectance" value="0.7, 0.8, 0.9"/>'),
    "water": ('<string name="int_ior" value="water"/><float name="ext_ior" value="1"/>'
              '<rgb name="diffuse_reflectance" value="0.2, 0.5, 0.9"/>'),
}


@pytest.fixture(scope="module")
def dev():
    return surface_dev()


def _table(d, tmp_path, props, twosided=False):
    bsdf = f'<bsdf type="plastic">{props}</bsdf>'
    if twosided:
        bsdf = f'<bsdf type="twosided">{bsdf}</bsdf>'
    xml = tmp_path / "bsdf.xml"
    xml.write_text(f"""<scene version="3.0.0"><sensor type="perspective"><film type="hdrfilm">
      <integer name="width" value="4"/><integer name="height" value="4"/></film></sensor>
      <shape type="rectangle">{bsdf}</shape></scene>""")
    return DeviceScene(d, vrlcl.load_scene(str(xml))).bsdfs


def _fresnel(c, eta):
    s2 = (1 - c * c) / (eta * eta)
    ct = np.sqrt(np.maximum(1 - s2, 0))
    rs = (c - eta * ct) / (c + eta * ct)
    rp = (eta * c - ct) / (eta * c + ct)
    return np.where(s2 >= 1, 1.0, 0.5 * (rs * rs + rp * rp))


def _p_specular(table, c):
    f, w = _fresnel(c, float(table[0]["eta"])), float(table[0]["spec_weight"])
    return f * w / (f * w + (1 - f) * (1 - w))


def scatters(dev, table, d, u):
    """bsdf_scatters rows for arriving directions d (n, 3) and uniforms u (n, 3): (d_out xyz,
    weight rgb, ok, specular)."""
    rows = np.column_stack([np.zeros(len(d)), np.tile(NRM, (len(d), 1)), d, u])
    kernel = dev[0].program("tests/surface_test.cl").kernel("bsdf_scatters")
    return run_rows(dev[0], kernel, table, rows, 8).astype(np.float64)


@pytest.mark.parametrize("case", sorted(MITSUBA_CASES))
def test_eval_and_pdf_match_mitsuba_3(dev, tmp_path, case):
    table = _table(dev[0], tmp_path, MITSUBA_CASES[case])
    m = np.load(MITSUBA_TABLE)
    rows = m[case]
    wo, wi = rows[:, :3], rows[:, 3:6]
    out = evals(dev, table, wi, wo)
    np.testing.assert_allclose(float(table[0]["internal"]), m[case + "_fdr_int"], rtol=1e-6)
    # 1e-4: float32, and 1 − F loses digits at grazing angles (Mitsuba's rows are float32 too)
    np.testing.assert_allclose(out[:, :3] * wi[:, 2:3], rows[:, 6:9], rtol=1e-4,
                               atol=1e-6 * rows[:, 6:9].max())
    p_d = 1 - _p_specular(table, wo[:, 2])
    np.testing.assert_allclose(out[:, 3] * p_d, rows[:, 9], rtol=1e-4, atol=1e-7)


@pytest.mark.parametrize("case", sorted(MITSUBA_CASES))
def test_the_lobe_choice_and_weights_are_mitsubas(dev, tmp_path, case):
    """Mitsuba's rows of (arrival, sample1) → lobe, weight: the same uniform chooses the same
    lobe; the specular weight and direction are Mitsuba's; a diffuse sample's weight divided by
    π f at its own direction is 1/(1 − p_s), which Mitsuba's diffuse weight divided by its own
    f·cos/pdf at its direction is too (their cosine warps differ, so the directions do)."""
    table = _table(dev[0], tmp_path, MITSUBA_CASES[case])
    rows = np.load(MITSUBA_TABLE)[case + "_sample"]
    wi_m = rows[:, :3]                      # Mitsuba's si.wi: towards the viewer
    u = np.column_stack([rows[:, 3], rows[:, 4], rows[:, 5]])
    out = scatters(dev, table, -wi_m, u)
    spec = rows[:, 13] == 1
    assert np.all(out[:, 6] == 1)
    np.testing.assert_array_equal(out[:, 7] == 1, spec)
    np.testing.assert_allclose(out[spec, :3], rows[spec, 6:9], atol=1e-6)
    np.testing.assert_allclose(out[spec, 3:6], rows[spec, 10:13], rtol=1e-5)
    dif = ~spec
    f = evals(dev, table, out[dif, :3], wi_m[dif])
    lobe = out[dif, 3:6] / (np.pi * f[:, :3])
    p_d = 1 - _p_specular(table, wi_m[dif, 2])
    np.testing.assert_allclose(lobe, np.tile(1 / p_d[:, None], (1, 3)), rtol=1e-4)
    # Mitsuba's diffuse weight is f·cos/pdf of its own sample: weight · pdf / cos = f(wo_m)
    f_m = evals(dev, table, rows[dif, 6:9], wi_m[dif])[:, :3]
    np.testing.assert_allclose(rows[dif, 10:13] * rows[dif, 9:10] / rows[dif, 8:9], f_m,
                               rtol=1e-4, atol=1e-7)


def test_the_diffuse_lobe_sampler_follows_its_pdf(dev, tmp_path):
    table = _table(dev[0], tmp_path, MITSUBA_CASES["colour"])
    for j, cos_o in enumerate((0.95, 0.4)):
        check_sampling(dev, table, cos_o, 100_000, 20 + j, "plastic")


@pytest.mark.parametrize("case", sorted(MITSUBA_CASES))
def test_albedo_matches_mitsuba_3(dev, tmp_path, case):
    """The whole mixture's mean weight per channel at Mitsuba's incidences, by a Z test."""
    table = _table(dev[0], tmp_path, MITSUBA_CASES[case])
    ref = np.load(MITSUBA_TABLE)[case + "_albedo"]
    rng = np.random.default_rng(31)
    n = 200_000
    for cos_o, *row in ref:
        mean_m, se_m = np.array(row[:3]), np.array(row[3:])
        wo = np.array([np.sqrt(1 - cos_o * cos_o), 0.0, cos_o])
        out = scatters(dev, table, np.tile(-wo, (n, 1)), rng.random((n, 3)))
        w = np.where(out[:, 6:7] == 1, out[:, 3:6], 0.0)
        tol = Z_MAX * np.sqrt((w.std(0) / np.sqrt(n)) ** 2 + se_m ** 2)
        assert np.all(np.abs(w.mean(0) - mean_m) < tol), (case, cos_o, w.mean(0), mean_m, tol)


def test_white_furnace(dev, tmp_path):
    """White base and coating: the mean weight is F + (1 − F)(1 − F_dr,ext)/(η² (1 − F_dr,int))
    in expectation over the diffuse exit. With Mitsuba's fits of F_dr that is 1.0012 at
    η = 1.49, not at most 1: Mitsuba's plastic gains 0.1 % there, and so does vrlcl's."""
    table = _table(dev[0], tmp_path, '<float name="diffuse_reflectance" value="1"/>')
    rng = np.random.default_rng(7)
    n = 200_000
    for cos_o in (0.9, 0.5, 0.1):
        wo = np.array([np.sqrt(1 - cos_o * cos_o), 0.0, cos_o])
        w = scatters(dev, table, np.tile(-wo, (n, 1)), rng.random((n, 3)))[:, 3]
        se = w.std() / np.sqrt(n)
        eta = float(table[0]["eta"])
        f = _fresnel(cos_o, eta)
        want = f + (1 - f) * (1 - fresnel_diffuse_reflectance(eta)) / (
            eta * eta * (1 - fresnel_diffuse_reflectance(1 / eta)))
        # F_dr,ext is Mitsuba's fit of ∫ F cos, within 0.3 %
        assert abs(w.mean() - want) < Z_MAX * se + 3e-3, (cos_o, w.mean(), want)
        assert want < 1.002


def test_twosided_and_one_sided(dev, tmp_path):
    one = _table(dev[0], tmp_path, MITSUBA_CASES["colour"])
    two = _table(dev[0], tmp_path, MITSUBA_CASES["colour"], twosided=True)
    rng = np.random.default_rng(5)
    d = np.tile([0.3, 0.0, 0.954], (200, 1))            # arriving from below the surface
    assert np.all(scatters(dev, one, d, rng.random((200, 3)))[:, 6] == 0)
    out = scatters(dev, two, d, rng.random((200, 3)))
    assert np.all(out[:, 6] == 1) and np.all(out[:, 2] < 0)
    assert 0 < out[:, 7].mean() < 1


def test_loader_reads_mitsubas_defaults(tmp_path):
    p = tmp_path / "s.xml"
    p.write_text('<scene version="3.0.0"><sensor type="perspective"/><shape type="sphere">'
                 '<bsdf type="plastic"/></shape></scene>')
    b = vrlcl.load_scene(str(p)).shapes[0].bsdf
    assert b.type == "plastic" and not b.nonlinear
    np.testing.assert_allclose(b.reflectance, 0.5)
    np.testing.assert_allclose(b.specular_reflectance, 1.0)
    assert (b.int_ior, b.ext_ior) == (1.49, 1.000277)
