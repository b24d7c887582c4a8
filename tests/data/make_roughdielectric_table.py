"""Regenerate ``tests/data/roughdielectric_mitsuba.npz``: Mitsuba 3's own ``roughdielectric``
evaluated on random direction pairs, the independent values that tests/test_roughdielectric.py
compares bsdf_eval and bsdf_pdf with. For each case of CASES it stores ``<case>``: rows (wo xyz,
wi xyz, f·|cos θi| rgb, pdf) in the local frame (normal +z, the exterior side), wo being
Mitsuba's ``si.wi`` (towards the viewer, on either side), wi the light's direction: a quarter
near the mirror direction, a quarter near the refracted one, the rest uniform on the sphere.
Radiance transport (Mitsuba's default mode). Run it in a Python with Mitsuba 3::

    $VRLCL_MITSUBA_PYTHON tests/data/make_roughdielectric_table.py
"""
from pathlib import Path

import mitsuba as mi
import numpy as np

mi.set_variant("scalar_rgb")
OUT = Path(__file__).resolve().parent / "roughdielectric_mitsuba.npz"
ROWS = 600
# name: the plugin's properties (Mitsuba's names), as tests/test_roughdielectric.py writes them
CASES = {
    "beckmann_default": {},
    "ggx_glass": {"distribution": "ggx", "alpha": 0.2, "int_ior": 1.5, "ext_ior": 1.0},
    "ggx_water_full": {"distribution": "ggx", "alpha": 0.4, "int_ior": "water",
                       "sample_visible": False},
    "beckmann_tinted": {"alpha": 0.3, "int_ior": 1.7,
                        "specular_reflectance": mi.ScalarColor3f(0.9, 0.8, 0.7),
                        "specular_transmittance": mi.ScalarColor3f(0.5, 0.7, 0.9)},
}


def unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def refract(wo, eta_rel):
    """The smooth refraction of wo (unit, either side) through the +z interface, or None."""
    eta = eta_rel if wo[2] > 0 else 1.0 / eta_rel
    c = abs(wo[2])
    s2 = (1 - c * c) / (eta * eta)
    if s2 >= 1:
        return None
    t = -wo / eta
    t[2] = -np.sign(wo[2]) * np.sqrt(1 - s2)
    return unit(t)


def rows_for(bsdf, eta_rel, rng):
    ctx = mi.BSDFContext()
    out = []
    for k in range(ROWS):
        wo = unit(rng.standard_normal(3))
        if k % 4 == 0:
            wi = unit(np.array([-wo[0], -wo[1], wo[2]]) + 0.15 * rng.standard_normal(3))
        elif k % 4 == 1 and refract(wo, eta_rel) is not None:
            wi = unit(refract(wo, eta_rel) + 0.15 * rng.standard_normal(3))
        else:
            wi = unit(rng.standard_normal(3))
        si = mi.SurfaceInteraction3f()
        si.wi = mi.Vector3f(*wo)
        si.sh_frame = mi.Frame3f(mi.Vector3f(0, 0, 1))
        f = bsdf.eval(ctx, si, mi.Vector3f(*wi))
        out.append([*wo, *wi, f[0], f[1], f[2], bsdf.pdf(ctx, si, mi.Vector3f(*wi))])
    return np.array(out, np.float64)


def main():
    rng = np.random.default_rng(17)
    tables = {}
    for name, props in CASES.items():
        bsdf = mi.load_dict({"type": "roughdielectric", **props})
        eta = float(mi.traverse(bsdf)["eta"]) if "eta" in mi.traverse(bsdf).keys() else None
        tables[name] = rows_for(bsdf, eta, rng)
        tables[name + "_eta"] = np.array(eta)
    np.savez_compressed(OUT, **tables)
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
