"""Regenerate ``tests/data/plastic_mitsuba.npz``: Mitsuba 3's own smooth ``plastic`` evaluated,
sampled and integrated, the independent values that the plastic BSDF's tests compare with. Run it
in a Python with Mitsuba 3 (made with 3.9.1, scalar_rgb)::

    $VRLCL_MITSUBA_PYTHON tests/data/make_plastic_table.py

Output, for each case of CASES (local frame, normal +z; "wo" is Mitsuba's ``si.wi``, towards the
viewer, "wi" the light's direction):

``<case>``          (400, 10): wo xyz, wi xyz, f·cos θi rgb, pdf — Mitsuba's eval and pdf, i.e. the
                    diffuse lobe only (the delta lobe has measure zero there).
``<case>_sample``   (300·len(SAMPLE1), 14): columns 0-2 si.wi xyz, 3 sample1, 4-5 sample2 (fixed,
                    SAMPLE2), 6-8 bs.wo xyz, 9 bs.pdf, 10-12 weight rgb, 13 specular (1 if
                    bs.sampled_type has DeltaReflection, else 0); the 300 si.wi are uniform on the
                    upper hemisphere, each with every sample1 of SAMPLE1.
``<case>_albedo``   rows (cos θo, albedo rgb, its standard error rgb), the mean sample weight over
                    ALBEDO_SAMPLES samples at ALBEDO_COS.
``<case>_eta``, ``<case>_fdr_int``, ``<case>_fdr_ext``: scalars, Mitsuba's eta (traverse) and
                    mi.fresnel_diffuse_reflectance(1/eta), (eta) (the values plastic stores; checked
                    against its to_string).
``mitsuba``         the version string.

Mitsuba 3.9.1's plastic (src/bsdfs/plastic.cpp), as :func:`check` verifies against the rows
(float64 model vs float32 Mitsuba: median relative error ~1e-7, at most 2e-5 at
grazing cos θ < 1e-3, where 1 − F cancels in float32). ci = cos θ of si.wi, co = cos θ of wo, F(c)
the unpolarised dielectric Fresnel reflectance ``fresnel(c, eta)`` (eta = int_ior / ext_ior),
Rd = diffuse_reflectance, Rs = specular_reflectance (1 when not given):

* ``fdr_int = Fdr(1/eta)``, ``fdr_ext = Fdr(eta)`` (fdr_ext is unused by plastic). Fdr(e):
  e < 1: −1.4399 e² + 0.7099 e + 0.6681 + 0.0636 / e   (Egan & Hilgeman);
  e ≥ 1: 0.919317 − 3.4793/e + 6.75335/e² − 7.80989/e³ + 4.98554/e⁴ − 1.36881/e⁵  (d'Eon & Irving).
* ``w_s = mean(Rs) / (mean(Rd) + mean(Rs))`` (mean = average of the RGB channels; mean(Rs) = 1 when
  specular_reflectance is absent). Default: 1 / 1.5 = 2/3.
* lobe choice: ``p_s = F(ci) w_s / (F(ci) w_s + (1 − F(ci))(1 − w_s))``, ``p_d = 1 − p_s``; the
  specular lobe is taken when ``sample1 < p_s``.
* D = Rd / (1 − fdr_int)  (nonlinear: Rd / (1 − Rd·fdr_int), per channel).
* eval (returns f·cos θo of the light's direction, zero unless ci > 0 and co > 0):
  ``D · (co / π) · eta⁻² · (1 − F(ci)) (1 − F(co))`` — the η⁻² factor and both (1 − F) appear;
  Rs does not.
* pdf: ``p_d · co / π`` (same positivity mask).
* sample, specular: ``wo = (−x, −y, z)`` of si.wi, ``bs.pdf = p_s`` (a probability, not a
  density), weight ``F(ci) · Rs / p_s``, sampled_type DeltaReflection.
* sample, diffuse: ``wo = square_to_cosine_hemisphere(sample2)`` (Shirley–Chiu concentric disk,
  lifted), ``bs.pdf = p_d · co / π``, weight ``D · eta⁻² (1 − F(ci)) (1 − F(co)) / p_d``.
"""
from pathlib import Path
import re

import mitsuba as mi
import numpy as np
from mitsuba_bsdf_rows import directions, eval_rows

mi.set_variant("scalar_rgb")
OUT = Path(__file__).resolve().parent / "plastic_mitsuba.npz"
ROWS = 400
SAMPLE_DIRS = 300
SAMPLE1 = (0.02, 0.1, 0.3, 0.5, 0.7, 0.9, 0.98)
SAMPLE2 = (0.37, 0.61)
ALBEDO_COS = (0.9, 0.5, 0.15)
ALBEDO_SAMPLES = 100_000
# name: the plugin's properties (Mitsuba's names)
CASES = {
    "default": {},
    "colour": {"diffuse_reflectance": mi.ScalarColor3f(0.8, 0.3, 0.1), "int_ior": 1.7},
    "nonlinear": {"nonlinear": True, "diffuse_reflectance": mi.ScalarColor3f(0.9, 0.6, 0.2),
                  "specular_reflectance": mi.ScalarColor3f(0.7, 0.8, 0.9)},
    "water": {"int_ior": "water", "ext_ior": 1.0,
              "diffuse_reflectance": mi.ScalarColor3f(0.2, 0.5, 0.9)},
}


def frame(wi):
    si = mi.SurfaceInteraction3f()
    si.sh_frame = mi.Frame3f(mi.Vector3f(0, 0, 1))
    si.wi = mi.Vector3f(*wi)
    return si


def sample_rows(bsdf, rng):
    ctx = mi.BSDFContext()
    out = []
    for wi in directions(rng, SAMPLE_DIRS):
        si = frame(wi)
        for s1 in SAMPLE1:
            bs, w = bsdf.sample(ctx, si, s1, mi.Point2f(*SAMPLE2))
            spec = int(mi.has_flag(bs.sampled_type, mi.BSDFFlags.DeltaReflection))
            out.append([*wi, s1, *SAMPLE2, bs.wo[0], bs.wo[1], bs.wo[2], bs.pdf,
                        w[0], w[1], w[2], spec])
    return np.array(out, np.float64)


def albedo_rows(bsdf, rng):
    ctx = mi.BSDFContext()
    alb = []
    for cos in ALBEDO_COS:
        si = frame((np.sqrt(1 - cos * cos), 0, cos))
        w = np.zeros((ALBEDO_SAMPLES, 3))
        for i in range(ALBEDO_SAMPLES):
            _, v = bsdf.sample(ctx, si, rng.random(), mi.Point2f(*rng.random(2)))
            w[i] = [v[0], v[1], v[2]]
        alb.append([cos, *w.mean(0), *(w.std(0) / np.sqrt(ALBEDO_SAMPLES))])
    return np.array(alb, np.float64)


# ---- numpy model of Mitsuba 3.9.1's plastic, checked against the rows ----

def fresnel(c, eta):
    """Unpolarised dielectric Fresnel reflectance for c > 0 (outside)."""
    ct2 = 1 - (1 - c * c) / (eta * eta)
    ct = np.sqrt(np.maximum(ct2, 0))
    a_s = (c - eta * ct) / (c + eta * ct)
    a_p = (ct - eta * c) / (ct + eta * c)
    return np.where(ct2 <= 0, 1.0, 0.5 * (a_s ** 2 + a_p ** 2))


def fdr(e):
    if e < 1:
        return -1.4399 * e * e + 0.7099 * e + 0.6681 + 0.0636 / e
    i = 1 / e
    return (0.919317 - 3.4793 * i + 6.75335 * i ** 2 - 7.80989 * i ** 3 + 4.98554 * i ** 4
            - 1.36881 * i ** 5)


def cosine_hemisphere(u):
    x, y = 2 * u[0] - 1, 2 * u[1] - 1
    q13 = abs(x) < abs(y)
    r, rp = (y, x) if q13 else (x, y)
    phi = 0.0 if (x == 0 and y == 0) else 0.25 * np.pi * rp / r
    if q13:
        phi = 0.5 * np.pi - phi
    dx, dy = r * np.cos(phi), r * np.sin(phi)
    return np.array([dx, dy, np.sqrt(max(0.0, 1 - dx * dx - dy * dy))])


class Model:
    def __init__(self, props, eta):
        rd = props.get("diffuse_reflectance", 0.5)
        self.rd = np.array([rd[0], rd[1], rd[2]] if not np.isscalar(rd) else [rd] * 3)
        rs = props.get("specular_reflectance", 1.0)
        self.rs = np.array([rs[0], rs[1], rs[2]] if not np.isscalar(rs) else [rs] * 3)
        self.eta = eta
        self.fdr_int, self.fdr_ext = fdr(1 / eta), fdr(eta)
        self.w_s = self.rs.mean() / (self.rd.mean() + self.rs.mean())
        fi = self.rd * self.fdr_int if props.get("nonlinear", False) else self.fdr_int
        self.d = self.rd / (1 - fi)

    def p_s(self, ci):
        f = fresnel(ci, self.eta)
        a, b = f * self.w_s, (1 - f) * (1 - self.w_s)
        return a / (a + b)

    def eval(self, ci, co):
        ok = (ci > 0) & (co > 0)
        t = (1 - fresnel(ci, self.eta)) * (1 - fresnel(co, self.eta)) / self.eta ** 2
        f = self.d[None] * (co / np.pi * t)[:, None]
        pdf = (1 - self.p_s(ci)) * co / np.pi
        return np.where(ok[:, None], f, 0), np.where(ok, pdf, 0)


def check(name, model, out, bsdf):
    txt = str(bsdf)
    for key, val in (("specular_sampling_weight", model.w_s), ("fdr_int", model.fdr_int),
                     ("fdr_ext", model.fdr_ext)):
        shown = float(re.search(key + r" = ([-0-9.e]+)", txt).group(1))
        assert abs(shown - val) < 2e-6 * max(1, abs(val)), (name, key, shown, val)
    assert np.isclose(out[name + "_fdr_int"], model.fdr_int, rtol=1e-5)
    assert np.isclose(out[name + "_fdr_ext"], model.fdr_ext, rtol=1e-5)

    r = out[name]
    f, pdf = model.eval(r[:, 2], r[:, 5])
    assert np.allclose(r[:, 6:9], f, rtol=1e-5, atol=1e-7), (name, np.abs(r[:, 6:9] - f).max())
    assert np.allclose(r[:, 9], pdf, rtol=1e-5, atol=1e-7), (name, np.abs(r[:, 9] - pdf).max())

    s = out[name + "_sample"]
    ci = s[:, 2]
    p_s = model.p_s(ci)
    spec = s[:, 13] == 1
    near = np.abs(s[:, 3] - p_s) < 1e-6
    assert np.all((s[:, 3] < p_s)[~near] == spec[~near]), name
    fi = fresnel(ci, model.eta)
    # specular rows
    wo_r = np.stack([-s[:, 0], -s[:, 1], s[:, 2]], 1)
    assert np.allclose(s[spec, 6:9], wo_r[spec], atol=1e-6)
    assert np.allclose(s[spec, 9], p_s[spec], rtol=1e-5)
    w = fi[:, None] * model.rs[None] / p_s[:, None]
    assert np.allclose(s[spec, 10:13], w[spec], rtol=1e-5), name
    # diffuse rows
    dif = ~spec
    wo_d = cosine_hemisphere(SAMPLE2)
    assert np.allclose(s[dif, 6:9], wo_d[None], atol=1e-6)
    co = wo_d[2]
    assert np.allclose(s[dif, 9], ((1 - p_s) * co / np.pi)[dif], rtol=1e-5)
    w = model.d[None] * ((1 - fi) * (1 - fresnel(np.array(co), model.eta)) / model.eta ** 2
                         / (1 - p_s))[:, None]
    assert np.allclose(s[dif, 10:13], w[dif], rtol=1e-5), name
    print(f"{name}: model matches ({spec.sum()} specular, {dif.sum()} diffuse samples, "
          f"{near.sum()} at the lobe boundary)")


def main():
    rng = np.random.default_rng(2027)
    out = {}
    for name, props in CASES.items():
        bsdf = mi.load_dict({"type": "plastic", **props})
        eta = float(mi.traverse(bsdf)["eta"])
        out[name] = eval_rows(bsdf, rng, ROWS)
        out[name + "_sample"] = sample_rows(bsdf, rng)
        out[name + "_albedo"] = albedo_rows(bsdf, rng)
        out[name + "_eta"] = np.float64(eta)
        out[name + "_fdr_int"] = np.float64(mi.fresnel_diffuse_reflectance(float(np.float32(1) / np.float32(eta))))
        out[name + "_fdr_ext"] = np.float64(mi.fresnel_diffuse_reflectance(eta))
        check(name, Model(props, eta), out, bsdf)
    np.savez_compressed(OUT, mitsuba=np.array(mi.__version__), **out)
    print(f"wrote {OUT} (Mitsuba {mi.__version__})")


if __name__ == "__main__":
    main()
