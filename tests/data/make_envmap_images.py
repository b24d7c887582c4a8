"""Write the envmap images of the tests (deterministic, numpy only; run with vrlcl's Python):

- scenes/tests/textures/sunset.exr (64 × 32): the sky of scenes/tests/envmap-fog.xml, and
  scenes/gallery/textures/sunset.exr (512 × 256), the same sky with a smaller, lower sun (3°
  across, 10° up) for the gallery's colonnade: a
  blue-to-warm gradient above the horizon, a dark ground below it and a small bright sun (4
  texels, a quarter of the map's luminance integral from under 1 % of its solid angle), so that
  sampling the map by its image matters;
- tests/data/envmap_small.exr (7 × 5, random radiance with a row and a column of zeros) and
  tests/data/envmap_small.png (6 × 4, random 8-bit sRGB): the images that
  tests/data/make_envmap_table.py evaluates with Mitsuba 3's envmap.

    .venv/bin/python tests/data/make_envmap_images.py
"""
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from vrlcl.imageio import write_exr  # noqa: E402


def sunset(w=64, h=32, sun_degrees=6.0, elevation=25.0):
    theta = np.arange(h)[:, None] * np.pi / (h - 1)       # Mitsuba's rows: 0 at +Y, h-1 at -Y
    phi = (np.arange(w)[None, :] + 0.5) * 2 * np.pi / w
    up = np.cos(theta)
    zenith, horizon = np.array([0.25, 0.4, 0.8]), np.array([0.9, 0.6, 0.4])
    a = np.clip(up, 0.0, 1.0)[..., None] ** 0.5
    sky = (1 - a) * horizon + a * zenith
    ground = np.array([0.12, 0.1, 0.08])
    img = np.where(up[..., None] > 0.0, sky, ground) * np.ones((h, w, 1))
    # the sun: `elevation` degrees up, at azimuth phi = 2.0 (x = sin phi sin theta,
    # z = -cos phi sin theta)
    e = np.radians(elevation)
    d_sun = np.array([np.sin(2.0) * np.cos(e), np.sin(e), -np.cos(2.0) * np.cos(e)])
    st = np.sin(theta)
    d = np.stack([np.sin(phi) * st, np.cos(theta) * np.ones_like(phi), -np.cos(phi) * st], -1)
    c = d @ d_sun
    img = img + np.where(c > np.cos(np.radians(sun_degrees)), 1.0, 0.0)[..., None] * np.array([40.0, 32.0, 22.0])
    return img.astype(np.float32)


def main():
    (ROOT / "scenes" / "tests" / "textures").mkdir(parents=True, exist_ok=True)
    write_exr(ROOT / "scenes" / "tests" / "textures" / "sunset.exr", {"beauty": sunset()})
    (ROOT / "scenes" / "gallery" / "textures").mkdir(parents=True, exist_ok=True)
    write_exr(ROOT / "scenes" / "gallery" / "textures" / "sunset.exr", {"beauty": sunset(512, 256, 3.0, 10.0)})
    rng = np.random.default_rng(7)
    small = rng.uniform(0.0, 3.0, (5, 7, 3)).astype(np.float32)
    small[2] = 0.0
    small[:, 4] = 0.0
    write_exr(ROOT / "tests" / "data" / "envmap_small.exr", {"beauty": small})
    from PIL import Image
    png = rng.integers(0, 256, (4, 6, 3), dtype=np.uint8)
    Image.fromarray(png, "RGB").save(ROOT / "tests" / "data" / "envmap_small.png")


if __name__ == "__main__":
    main()
