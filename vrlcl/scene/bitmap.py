"""Images that scenes name (an envmap's ``filename``), read to linear RGB as Mitsuba 3's ``Bitmap``
reads them in its RGB variants.

- OpenEXR (``.exr``), through the ``OpenEXR`` binding: the unprefixed ``R, G, B`` channels as
  stored (linear), or a lone ``Y`` repeated into the three; other layers are not read.
- PNG, JPEG, BMP and TGA, through Pillow: 8- and 16-bit values are sRGB-encoded, as Mitsuba assumes
  for these formats, and are decoded with the exact piecewise sRGB curve; grey images are repeated
  into the three channels and alpha is dropped.

RGBE (``.hdr``) and PFM are refused with an error that says how to convert them. Pixels must be
finite and not negative.
"""
import os

import numpy as np

from ..errors import VrlclError

PILLOW = (".png", ".jpg", ".jpeg", ".bmp", ".tga")


def srgb_to_linear(v):
    """The sRGB transfer function's inverse on values in [0, 1] (IEC 61966-2-1)."""
    v = np.asarray(v, dtype=np.float64)
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)


def read_rgb(path, display, file=None, line=None, decode_srgb=True):
    """The image at ``path`` as a float64 (H, W, 3) array of linear RGB (row 0 at the top); with
    ``decode_srgb`` False (a bitmap's ``raw``) PNG, JPEG, BMP and TGA values stay as stored, in
    [0, 1]. Errors name ``display`` (the name as the scene gives it) and the scene's ``file`` and
    ``line``."""
    ext = os.path.splitext(path)[1].lower()
    if ext == ".exr":
        rgb = _exr(path, display, file, line)
    elif ext in PILLOW:
        rgb = _pillow(path, display, file, line, decode_srgb)
    else:
        raise VrlclError(f"image '{display}': vrlcl reads OpenEXR, PNG, JPEG, BMP and TGA, not "
                         f"'{ext or 'no extension'}'" + (" (convert RGBE to OpenEXR, e.g. with "
                         "oiiotool or Blender)" if ext in (".hdr", ".pic", ".rgbe") else ""),
                         file, line)
    bad = ~np.isfinite(rgb)
    if bad.any():
        y, x = np.argwhere(bad.any(axis=-1))[0]
        raise VrlclError(f"image '{display}' has a non-finite value at pixel ({x}, {y})", file, line)
    if (rgb < 0).any():
        y, x = np.argwhere((rgb < 0).any(axis=-1))[0]
        raise VrlclError(f"image '{display}' has a negative value at pixel ({x}, {y}) (radiance "
                         "and reflectance cannot be negative)", file, line)
    return rgb


def _exr(path, display, file, line):
    from ..imageio import read_exr
    try:
        layers = read_exr(path)
    except Exception as e:           # the binding raises plain RuntimeErrors on bad files
        raise VrlclError(f"image '{display}' is not a readable OpenEXR file ({e})", file, line) from None
    img = layers.get("beauty")
    if img is None:
        raise VrlclError(f"image '{display}' has no R, G, B or Y channels (it has "
                         f"{', '.join(sorted(layers)) or 'none'})", file, line)
    img = np.asarray(img, dtype=np.float64)
    return np.repeat(img[..., None], 3, axis=-1) if img.ndim == 2 else img


def _pillow(path, display, file, line, decode_srgb=True):
    from PIL import Image
    try:
        with Image.open(path) as im:
            im.load()
            mode = im.mode
            if mode in ("I;16", "I;16B", "I;16L", "I"):
                a = np.asarray(im, dtype=np.float64) / 65535.0
            else:
                im = im.convert("RGB") if mode not in ("RGB", "L") else im
                a = np.asarray(im, dtype=np.float64) / 255.0
    except OSError as e:
        raise VrlclError(f"image '{display}' cannot be read ({e})", file, line) from None
    if decode_srgb:
        a = srgb_to_linear(a)
    return np.repeat(a[..., None], 3, axis=-1) if a.ndim == 2 else a[..., :3]
