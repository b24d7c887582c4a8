"""Write the texture images of the tests (deterministic, numpy only; run with vrlcl's Python):

- tests/data/texture_small.png (7 wide × 5 high, random 8-bit sRGB RGB; non-square, so that a
  swapped u and v or a transposed lookup shows);
- tests/data/texture_small.exr (6 wide × 4 high, float32 RGB, random linear values in
  [0, 1.5], some above 1 so that no clamping to [0, 1] goes unnoticed):

the images that tests/data/make_texture_table.py evaluates with Mitsuba 3's ``bitmap`` texture;
and the textures of scenes/tests/texture-fog.xml:

- scenes/tests/textures/tiles.png (16 × 16 sRGB: a brick-like pattern of warm tiles and grey
  joints, its rows distinct so that a flipped v shows), also scenes/gallery/textures/tiles.png
  for the hazy hall's back wall;
- scenes/tests/textures/marble.exr (32 × 16 float32: smooth veins between 0.1 and 0.9).

    .venv/bin/python tests/data/make_texture_images.py
"""
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from vrlcl.imageio import write_exr  # noqa: E402


def main():
    from PIL import Image
    rng = np.random.default_rng(23)
    png = rng.integers(0, 256, (5, 7, 3), dtype=np.uint8)          # rows top to bottom
    Image.fromarray(png, "RGB").save(ROOT / "tests" / "data" / "texture_small.png")
    exr = rng.uniform(0.0, 1.5, (4, 6, 3)).astype(np.float32)
    write_exr(ROOT / "tests" / "data" / "texture_small.exr", {"beauty": exr})
    scenes = ROOT / "scenes" / "tests" / "textures"
    y, x = np.mgrid[0:16, 0:16]
    joint = (y % 4 == 0) | ((x + 4 * ((y // 4) % 2)) % 8 == 0)
    shade = 150 + 60 * ((x // 8 + y // 4) % 3) + 5 * y
    tiles = np.stack([np.where(joint, 90, shade), np.where(joint, 90, shade * 0.6),
                      np.where(joint, 95, shade * 0.35)], axis=-1)
    for folder in (scenes, ROOT / "scenes" / "gallery" / "textures"):
        Image.fromarray(np.clip(tiles, 0, 255).astype(np.uint8), "RGB").save(folder / "tiles.png")
    v, u = np.mgrid[0:16, 0:32] / np.array([16.0, 32.0])[:, None, None]
    vein = 0.5 + 0.4 * np.sin(2 * np.pi * (3 * u + 1.5 * v) + 2.0 * np.sin(2 * np.pi * v))
    marble = np.stack([vein, 0.9 * vein + 0.05, 0.8 * vein + 0.1], axis=-1).astype(np.float32)
    write_exr(scenes / "marble.exr", {"beauty": marble})


if __name__ == "__main__":
    main()
