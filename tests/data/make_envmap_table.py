"""Mitsuba 3's envmap radiance at random directions, for tests/test_envmap.py: for each image of
tests/data/make_envmap_images.py (an OpenEXR and an sRGB PNG), a scale and a to_world rotation,
the radiance ``eval`` returns for 400 uniform directions. Run it in a Python that has Mitsuba
(DRJIT_LIBLLVM_PATH is not needed: scalar_rgb)::

    /tmp/mi/bin/python tests/data/make_envmap_table.py

writes tests/data/envmap_mitsuba.npz: for case k, ``dirs_k`` (400, 3), the world direction
from the scene towards the environment, and ``rgb_k`` (400, 3); ``cases`` lists (file, scale,
rotation axis, angle in degrees).
"""
import sys
from pathlib import Path

import mitsuba as mi
import numpy as np

DATA = Path(__file__).resolve().parent
CASES = [("envmap_small.exr", 1.0, (0, 1, 0), 0.0),
         ("envmap_small.exr", 2.5, (0.6, 0.8, 0.0), 70.0),
         ("envmap_small.png", 0.7, (1, 0, 0), -35.0)]


def main():
    mi.set_variant("scalar_rgb")
    rng = np.random.default_rng(11)
    out = {"cases": np.array([f"{f}|{s}|{a[0]},{a[1]},{a[2]}|{g}" for f, s, a, g in CASES])}
    for k, (fn, scale, axis, angle) in enumerate(CASES):
        em = mi.load_dict({"type": "envmap", "filename": str(DATA / fn), "scale": scale,
                           "to_world": mi.ScalarTransform4f().rotate(list(axis), angle)})
        d = rng.normal(size=(400, 3))
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        rgb = np.empty_like(d)
        for i, v in enumerate(d):
            si = mi.SurfaceInteraction3f()
            si.wi = mi.Vector3f(-v)
            rgb[i] = np.array(em.eval(si))
        out[f"dirs_{k}"], out[f"rgb_{k}"] = d, rgb
    np.savez_compressed(DATA / "envmap_mitsuba.npz", **out)
    print(f"wrote {DATA / 'envmap_mitsuba.npz'} ({len(CASES)} cases)", file=sys.stderr)


if __name__ == "__main__":
    main()
