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
from mitsuba_bsdf_rows import eval_rows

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


def main():
    rng = np.random.default_rng(2026)
    out = {}
    for name, props in CASES.items():
        out[name] = eval_rows(mi.load_dict({"type": "roughconductor", **props}), rng, ROWS)
    np.savez_compressed(OUT, mitsuba=np.array(mi.__version__), **out)
    print(f"wrote {OUT} (Mitsuba {mi.__version__})")


if __name__ == "__main__":
    main()
