"""Regenerate ``tests/data/roughplastic_mitsuba.npz``: Mitsuba 3's own ``roughplastic`` evaluated
on random direction pairs, the independent values that tests/test_roughplastic.py compares
bsdf_eval and bsdf_pdf with, and its albedo (the mean sample weight) at a few incidences. For
each case of CASES it stores ``<case>``: rows (wo xyz, wi xyz, f·cos θi rgb, pdf) in the local
frame (normal +z), wo being Mitsuba's ``si.wi`` (towards the viewer), wi the light's direction;
``<case>_albedo``: rows (cos θo, albedo rgb, its standard error rgb); and ``<case>_table``:
Mitsuba's coating tables (:func:`coating_table`). Run it in a Python with Mitsuba 3::

    $VRLCL_MITSUBA_PYTHON tests/data/make_roughplastic_table.py
"""
from pathlib import Path

import mitsuba as mi
import numpy as np
from mitsuba_bsdf_rows import eval_rows

mi.set_variant("scalar_rgb")
OUT = Path(__file__).resolve().parent / "roughplastic_mitsuba.npz"
ROWS = 400
ALBEDO_COS = (0.9, 0.5, 0.15)
ALBEDO_SAMPLES = 100_000
# name: the plugin's properties (Mitsuba's names), as tests/test_roughplastic.py writes them in XML
CASES = {
    "beckmann_default": {},
    "ggx_colour": {"distribution": "ggx", "alpha": 0.3, "int_ior": 1.7,
                   "diffuse_reflectance": mi.ScalarColor3f(0.8, 0.3, 0.1)},
    "beckmann_nonlinear_full": {"alpha": 0.25, "nonlinear": True, "sample_visible": False,
                                "diffuse_reflectance": mi.ScalarColor3f(0.9, 0.6, 0.2),
                                "specular_reflectance": mi.ScalarColor3f(0.7, 0.8, 0.9)},
    "ggx_water": {"distribution": "ggx", "alpha": 0.05, "int_ior": "water", "ext_ior": 1.0,
                  "diffuse_reflectance": 0.2},
}


def frame(cos):
    si = mi.SurfaceInteraction3f()
    si.sh_frame = mi.Frame3f(mi.Vector3f(0, 0, 1))
    si.wi = mi.Vector3f(np.sqrt(1 - cos * cos), 0, cos)
    return si


def coating_table(props):
    """Mitsuba's own coating tables for the case's microfacets and IORs, read back from its eval
    with specular_reflectance 0, where eval = R / (1 − R_int) · T(cos θi) T(cos θo) cos θo / (π η²):
    rows (cos θ, T(cos θ)) at the table's cosines, and a last row (−1, R_int). R_int from R = 1
    and 0.5 with nonlinear (R / (1 − R·R_int)), T(1) from the normalisation."""
    keep = {k: v for k, v in props.items() if k in ("distribution", "alpha", "int_ior", "ext_ior")}
    eta = float(mi.traverse(mi.load_dict({"type": "roughplastic", **keep}))["eta"])

    def f(ci, refl, nonlinear):
        b = mi.load_dict({"type": "roughplastic", **keep, "specular_reflectance": 0.0,
                          "diffuse_reflectance": refl, "nonlinear": nonlinear})
        return b.eval(mi.BSDFContext(), frame(ci), mi.Vector3f(0, 0, 1))[0]

    mu = np.maximum(np.linspace(0, 1, 64), 1e-6)
    r = f(1.0, 1.0, True) / (f(1.0, 0.5, True) / 0.5)          # (1 − R_int/2) / (1 − R_int)
    r_int = (r - 1) / (r - 0.5)
    f11 = f(1.0, 1.0, False)
    t1 = np.sqrt(f11 * (1 - r_int) * np.pi * eta * eta)
    t = np.array([f(c, 1.0, False) for c in mu]) / f11 * t1
    return np.vstack([np.column_stack([mu, t]), [-1.0, r_int]])


def main():
    rng = np.random.default_rng(2026)
    out = {}
    for name, props in CASES.items():
        bsdf = mi.load_dict({"type": "roughplastic", **props})
        ctx = mi.BSDFContext()
        out[name] = eval_rows(bsdf, rng, ROWS)
        alb = []
        for cos in ALBEDO_COS:
            si = frame(cos)
            w = np.zeros((ALBEDO_SAMPLES, 3))
            for i in range(ALBEDO_SAMPLES):
                _, v = bsdf.sample(ctx, si, rng.random(), mi.Point2f(*rng.random(2)))
                w[i] = [v[0], v[1], v[2]]
            alb.append([cos, *w.mean(0), *(w.std(0) / np.sqrt(ALBEDO_SAMPLES))])
        out[name + "_albedo"] = np.array(alb, np.float64)
        out[name + "_table"] = coating_table(props)
    np.savez_compressed(OUT, mitsuba=np.array(mi.__version__), **out)
    print(f"wrote {OUT} (Mitsuba {mi.__version__})")


if __name__ == "__main__":
    main()
