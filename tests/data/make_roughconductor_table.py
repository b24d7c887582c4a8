"""Regenerate ``tests/data/roughconductor_mitsuba.npz``: Mitsuba 3's own ``roughconductor``
evaluated on random direction pairs, the independent values that
tests/test_roughconductor.py compares bsdf_eval and bsdf_pdf with. For each case of CASES it
stores ``<case>``: rows (wo xyz, wi xyz, f·cos θi rgb, pdf) in the local frame (normal +z); wo
is Mitsuba's ``si.wi`` (towards the viewer), wi the light's direction. Run it in a Python with
Mitsuba 3::

    $VRLCL_MITSUBA_PYTHON tests/data/make_roughconductor_table.py
"""
from pathlib import Path

import mitsuba as mi
import numpy as np

mi.set_variant("scalar_rgb")
OUT = Path(__file__).resolve().parent / "roughconductor_mitsuba.npz"
ROWS = 400
# name: the plugin's properties (Mitsuba's names); the pdf is compared where vrlcl samples as
# Mitsuba does: GGX always, Beckmann with sample_visible false (vrlcl samples Beckmann's full
# distribution either way)
CASES = {
    "beckmann_default": {},
    "beckmann_cu_full": {"alpha": 0.3, "material": "Cu", "sample_visible": False},
    "ggx_au": {"distribution": "ggx", "alpha": 0.2, "material": "Au"},
    "ggx_rgb_full": {"distribution": "ggx", "alpha": 0.05, "sample_visible": False,
                     "eta": mi.ScalarColor3f(0.27, 0.68, 1.3), "k": mi.ScalarColor3f(3.6, 2.6, 2.3),
                     "specular_reflectance": mi.ScalarColor3f(0.9, 0.8, 0.7)},
}


def directions(rng, n):
    v = rng.standard_normal((n, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    v[:, 2] = np.abs(v[:, 2])
    return v


def main():
    rng = np.random.default_rng(2026)
    out = {}
    for name, props in CASES.items():
        bsdf = mi.load_dict({"type": "roughconductor", **props})
        wo, wi = directions(rng, ROWS), directions(rng, ROWS)
        # half of the pairs near the mirror configuration, where the lobe is
        wi[: ROWS // 2] = np.stack([-wo[: ROWS // 2, 0], -wo[: ROWS // 2, 1], wo[: ROWS // 2, 2]], 1)
        wi[: ROWS // 2] += 0.15 * rng.standard_normal((ROWS // 2, 3))
        wi /= np.linalg.norm(wi, axis=1, keepdims=True)
        wi[:, 2] = np.abs(wi[:, 2])
        rows = []
        for a, b in zip(wo, wi):
            si = mi.SurfaceInteraction3f()
            si.wi = mi.Vector3f(*a)
            si.sh_frame = mi.Frame3f(mi.Vector3f(0, 0, 1))
            ctx = mi.BSDFContext()
            f = bsdf.eval(ctx, si, mi.Vector3f(*b))
            rows.append([*a, *b, f[0], f[1], f[2], bsdf.pdf(ctx, si, mi.Vector3f(*b))])
        out[name] = np.array(rows, np.float64)
    np.savez_compressed(OUT, mitsuba=np.array(mi.__version__), **out)
    print(f"wrote {OUT} (Mitsuba {mi.__version__})")


if __name__ == "__main__":
    main()
