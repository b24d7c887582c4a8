"""Rough plastic (kernels/surface/bsdf.h, vrlcl/scene/plastic_tables.py), read through the scene
loader so that Mitsuba 3's parameter names and defaults are checked too:

- the coating's precomputed transmittance against the smooth interface's 1 − F as the roughness
  vanishes, an analytic limit the quadrature knows nothing of;
- bsdf_eval and bsdf_pdf against Mitsuba 3's own roughplastic (values stored by
  tests/data/make_roughplastic_table.py), Beckmann and GGX, nonlinear, coloured;
- the sampler against bsdf_pdf by a χ² test over the hemisphere, the absorbed fraction by a Z
  test, every weight equal to f·cos/pdf (tests/surface_kernels.py);
- the albedo (mean weight) against Mitsuba 3's, sampled there, by a Z test, and a white
  furnace: the albedo against ∫ f cos dω by quadrature, at most 1;
- twosided and one-sided, and the loader's errors.
Scenes that use it against Mitsuba 3: tests/test_transport.py (plastic-fog)."""
from pathlib import Path

import numpy as np
import pytest

import vrlcl
from vrlcl.cl import dtypes
from vrlcl.errors import VrlclError
from vrlcl.scene import plastic_tables
from vrlcl.scene.device import DeviceScene
from surface_kernels import (NRM, Z_MAX, albedo, check_sampling, evals, ref_D, ref_G1, ref_G1_exact,
                             run_rows, sample, surface_dev)

MITSUBA_TABLE = Path(__file__).resolve().parent / "data" / "roughplastic_mitsuba.npz"
# the cases of tests/data/make_roughplastic_table.py as XML properties, and the relative tolerance
# of the pdf and of the albedo: Mitsuba normalises Beckmann's visible normals with its rational G1
# fit (< 0.35 % off the exact Smith term of vrlcl's pdf), which also biases its sample weights
MITSUBA_CASES = {
    "beckmann_default": ("", 4e-3),
    "ggx_colour": ('<string name="distribution" value="ggx"/><float name="alpha" value="0.3"/>'
                   '<float name="int_ior" value="1.7"/>'
                   '<rgb name="diffuse_reflectance" value="0.8, 0.3, 0.1"/>', 1e-3),
    "beckmann_nonlinear_full": ('<float name="alpha" value="0.25"/>'
                                '<boolean name="nonlinear" value="true"/>'
                                '<boolean name="sample_visible" value="false"/>'
                                '<rgb name="diffuse_reflectance" value="0.9, 0.6, 0.2"/>'
                                '<rgb name="specular_reflectance" value="0.7, 0.8, 0.9"/>', 1e-3),
    "ggx_water": ('<string name="distribution" value="ggx"/><float name="alpha" value="0.05"/>'
                  '<string name="int_ior" value="water"/><float name="ext_ior" value="1"/>'
                  '<float name="diffuse_reflectance" value="0.2"/>', 1e-3),
}
COS_O = [0.95, 0.6, 0.2]


@pytest.fixture(scope="module")
def dev():
    return surface_dev()


def _scene_xml(tmp_path, bsdf):
    xml = tmp_path / "bsdf.xml"
    xml.write_text(f"""<scene version="3.0.0"><sensor type="perspective"><film type="hdrfilm">
      <integer name="width" value="4"/><integer name="height" value="4"/></film></sensor>
      <shape type="rectangle">{bsdf}</shape></scene>""")
    return xml


def _table(d, tmp_path, props, twosided=False):
    bsdf = f'<bsdf type="roughplastic">{props}</bsdf>'
    if twosided:
        bsdf = f'<bsdf type="twosided">{bsdf}</bsdf>'
    return DeviceScene(d, vrlcl.load_scene(str(_scene_xml(tmp_path, bsdf)))).bsdfs


def test_the_tables_resolution_is_the_kernels():
    assert plastic_tables.ROUGH_T_RES == dtypes.ENUMS["ROUGH_T_RES"]
    assert dtypes.BSDF["ext_t"].shape == (plastic_tables.ROUGH_T_RES,)


@pytest.mark.parametrize("eta", [1.49, 1.33, 2.0])
def test_a_nearly_smooth_coating_transmits_one_minus_fresnel(eta):
    """α → 0: the visible normals collapse onto the normal, T(cos θ) → 1 − F(cos θ, η)."""
    T, R_int = plastic_tables.rough_plastic_tables("ggx", 1e-4, eta)
    mu = np.linspace(0, 1, plastic_tables.ROUGH_T_RES)[8:]
    st = np.sqrt(1 - (1 - mu * mu) / eta ** 2)
    rs = (mu - eta * st) / (mu + eta * st)
    rp = (eta * mu - st) / (eta * mu + st)
    np.testing.assert_allclose(T[8:], 1 - 0.5 * (rs * rs + rp * rp), rtol=2e-3)
    assert 0 < R_int < 1


def _lerp(table, c):
    """Mitsuba's lerp_gather of a coating table at cosines c."""
    x = c * (len(table) - 1)
    i = np.minimum(x.astype(int), len(table) - 2)
    return table[i] + (x - i) * (table[i + 1] - table[i])


def _pdf(T, spec_weight, dist, alpha, visible, wi, wo, g1):
    """Rough plastic's pdf of wi for the viewer wo (normal +z) from a coating table T: the
    specular lobe's probability from T at wo, its visible-normal pdf normalised by g1, and the
    cosine lobe."""
    t = _lerp(T, wo[:, 2])
    ps = (1 - t) * spec_weight / ((1 - t) * spec_weight + t * (1 - spec_weight))
    m = wi + wo
    m /= np.linalg.norm(m, axis=1, keepdims=True)
    co, om, cm = wo[:, 2], np.sum(wo * m, 1), m[:, 2]
    D = ref_D(dist, alpha, cm)
    spec = g1(dist, alpha, co, om) * D / (4 * co) if visible else D * cm / (4 * om)
    return ps * spec + (1 - ps) * wi[:, 2] / np.pi


def test_coating_tables_match_mitsuba_3(tmp_path):
    """Mitsuba's tables read back from its eval (make_roughplastic_table.coating_table); T within
    5e-4: the two quadratures (ours is converged to 1e-5: 48, 64 and 96 nodes agree)."""
    ref = np.load(MITSUBA_TABLE)
    for case, (props, _) in MITSUBA_CASES.items():
        b = vrlcl.load_scene(str(_scene_xml(tmp_path, f'<bsdf type="roughplastic">{props}</bsdf>'))).bsdfs[0]
        T, R_int = plastic_tables.rough_plastic_tables(b.distribution, b.alpha, b.int_ior / b.ext_ior)
        t = ref[case + "_table"]
        np.testing.assert_allclose(T, t[:-1, 1], rtol=5e-4, err_msg=case)
        assert abs(R_int - t[-1, 1]) < 2e-4, (case, R_int, t[-1, 1])


@pytest.mark.parametrize("case", sorted(MITSUBA_CASES))
def test_eval_and_pdf_match_mitsuba_3(dev, tmp_path, case):
    """f·cos against Mitsuba's directly. The pdf in two links, since its specular probability
    turns on 1 − T, which magnifies the tables' 5e-4 (0.5 % in the pdf at T = 0.98): the
    kernel's pdf against the formula with vrlcl's table and the exact Smith normalisation, and
    the formula with Mitsuba's table and its G1 (Beckmann's rational fit) against Mitsuba's."""
    props, _ = MITSUBA_CASES[case]
    table = _table(dev[0], tmp_path, props)
    m = np.load(MITSUBA_TABLE)
    rows, mt = m[case], m[case + "_table"][:-1, 1]
    wo, wi = rows[:, :3], rows[:, 3:6]
    out = evals(dev, table, wi, wo)
    f = out[:, :3] * wi[:, 2:3]                         # Mitsuba's eval includes cos θi
    # 1e-3: the float32 kernels and the two quadratures of the coating's tables (< 5e-4 apart)
    np.testing.assert_allclose(f, rows[:, 6:9], rtol=1e-3, atol=1e-6 * rows[:, 6:9].max())
    b = table[0]
    dist = "ggx" if b["distribution"] == dtypes.ENUMS["MF_GGX"] else "beckmann"
    args = (float(b["spec_weight"]), dist, float(b["alpha"]), bool(b["visible"]), wi, wo)
    ours = _pdf(b["ext_t"].astype(np.float64), *args, ref_G1_exact)
    np.testing.assert_allclose(out[:, 3], ours, rtol=2e-3, atol=1e-6 * ours.max())
    theirs = _pdf(mt, *args, ref_G1)
    np.testing.assert_allclose(theirs, rows[:, 9], rtol=1e-3, atol=1e-6 * rows[:, 9].max())


@pytest.mark.parametrize("case", sorted(MITSUBA_CASES))
def test_sampling_follows_the_pdf(dev, tmp_path, case):
    table = _table(dev[0], tmp_path, MITSUBA_CASES[case][0])
    for j, cos_o in enumerate(COS_O):
        check_sampling(dev, table, cos_o, 200_000, 10 + j, case)


@pytest.mark.parametrize("case", sorted(MITSUBA_CASES))
def test_albedo_matches_mitsuba_3(dev, tmp_path, case):
    """The mean sample weight per channel at Mitsuba's incidences, within the two estimates'
    standard errors (Z test) and, for Beckmann's visible normals, Mitsuba's fit error."""
    props, rtol = MITSUBA_CASES[case]
    table = _table(dev[0], tmp_path, props)
    ref = np.load(MITSUBA_TABLE)[case + "_albedo"]
    for j, (cos_o, *row) in enumerate(ref):
        mean_m, se_m = np.array(row[:3]), np.array(row[3:])
        _, out = sample(dev, table, cos_o, 200_000, 60 + j)
        w = np.where(out[:, 6:7] == 1, out[:, 3:6], 0.0)
        se = w.std(0) / np.sqrt(len(w))
        tol = Z_MAX * np.sqrt(se ** 2 + se_m ** 2) + (rtol if rtol > 1e-3 else 0.0) * mean_m
        assert np.all(np.abs(w.mean(0) - mean_m) < tol), (case, cos_o, w.mean(0), mean_m, tol)


@pytest.mark.parametrize("props", [
    "", '<string name="distribution" value="ggx"/><float name="alpha" value="0.5"/>',
    '<string name="distribution" value="ggx"/><float name="int_ior" value="2.2"/>'])
def test_white_furnace(dev, tmp_path, props):
    """A white base (diffuse_reflectance 1): the mean weight (the albedo) equals ∫ f cos dω by
    quadrature of bsdf_eval and stays at most 1. It is well below 1 for rough coatings (0.42–0.54
    at GGX α 0.5, as Mitsuba 3's: its single-scattering coating loses energy). The 256² grid
    resolves lobes of α ≥ 0.1 (at α 0.02 its error is 6 %)."""
    table = _table(dev[0], tmp_path, props + '<float name="diffuse_reflectance" value="1"/>')
    for j, cos_o in enumerate(COS_O):
        mean, se, quad, _ = albedo(dev, table, cos_o, 200_000, 80 + j)
        # the quadrature's own error: a narrow lobe needs a relative allowance
        assert abs(mean - quad) < Z_MAX * se + 0.01 * quad, (cos_o, mean, quad)
        assert mean <= 1 + Z_MAX * se, (cos_o, mean)


def test_twosided_and_one_sided(dev, tmp_path):
    props = MITSUBA_CASES["ggx_colour"][0]
    one, two = _table(dev[0], tmp_path, props), _table(dev[0], tmp_path, props, twosided=True)
    rng = np.random.default_rng(5)
    wi, wo = rng.standard_normal((500, 3)), rng.standard_normal((500, 3))
    wi /= np.linalg.norm(wi, axis=1, keepdims=True)
    wo /= np.linalg.norm(wo, axis=1, keepdims=True)
    wi[:, 2], wo[:, 2] = np.abs(wi[:, 2]), np.abs(wo[:, 2])
    front = evals(dev, one, wi, wo)
    assert np.all(front[:, :3] > 0)
    # the same directions on the normal's other side: the back
    rows = np.column_stack([np.zeros(500), np.tile(-NRM, (500, 1)), wi, wo])
    back_one = run_rows(dev[0], dev[2], one, rows, 4)
    back_two = run_rows(dev[0], dev[2], two, rows, 4)
    assert np.all(back_one == 0)
    np.testing.assert_allclose(back_two, front, rtol=1e-5, atol=1e-7)
    # sampling from behind a one-sided plastic absorbs; twosided it reflects on the viewer's side
    d, smp, _ = dev
    rows = np.column_stack([np.zeros(100), np.tile(NRM, (100, 1)), np.tile([0.3, 0, 0.954], (100, 1)),
                            rng.random((100, 2))])
    assert np.all(run_rows(d, smp, one, rows, 8)[:, 6] == 0)
    out = run_rows(d, smp, two, rows, 8)
    ok = out[:, 6] == 1                 # a specular reflection below the horizon is absorbed
    assert ok.mean() > 0.9 and np.all(out[ok, 2] < 0)


def test_loader_reads_mitsubas_defaults(tmp_path):
    scene = vrlcl.load_scene(str(_scene_xml(tmp_path, '<bsdf type="roughplastic"/>')))
    b = scene.bsdfs[0]
    assert (b.type, b.distribution, b.alpha, b.sample_visible, b.nonlinear) == \
        ("roughplastic", "beckmann", 0.1, True, False)
    assert (b.int_ior, b.ext_ior) == (1.49, 1.000277)             # polypropylene, air
    np.testing.assert_array_equal(b.reflectance, 0.5)
    np.testing.assert_array_equal(b.specular_reflectance, 1.0)


@pytest.mark.parametrize("props,message", [
    ('<float name="int_ior" value="1.3"/><float name="ext_ior" value="1.3"/>', "must differ"),
    ('<float name="alpha_u" value="0.1"/><float name="alpha_v" value="0.3"/>', "anisotropic"),
    ('<string name="distribution" value="phong"/>', "unknown microfacet distribution"),
    ('<float name="alpha" value="0"/>', "must be positive"),
    ('<string name="int_ior" value="unobtainium"/>', "unknown int_ior"),
])
def test_loader_errors_name_the_line(tmp_path, props, message):
    xml = _scene_xml(tmp_path, f'<bsdf type="roughplastic">\n{props}</bsdf>')
    with pytest.raises(VrlclError, match=message) as e:
        vrlcl.load_scene(str(xml))
    assert "bsdf.xml" in str(e.value) and ":4" in str(e.value)
