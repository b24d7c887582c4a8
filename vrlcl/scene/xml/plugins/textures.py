"""Texture plugins: Mitsuba 3's ``bitmap`` and ``checkerboard``, each a :class:`model.Texture`
that a BSDF's reflectance-like property names (nested, or by <ref>)."""
import numpy as np

from ... import model
from ...bitmap import read_rgb
from ..params import Args, Bool, Color, String, Transform
from ..report import err

TEXTURE = {"to_uv": Transform()}
BITMAP = {**TEXTURE, "filename": String(None), "filter_type": String("bilinear"),
          "wrap_mode": String("repeat"), "raw": Bool(False), "accel": Bool(True),
          "format": String("variant")}
FILTERS = ("bilinear", "nearest")
WRAPS = ("repeat", "mirror", "clamp")


def _to_uv(args):
    """The affine 2-D part of ``to_uv`` (Mitsuba's Transform4f::extract): rows and columns 0, 1
    and the translation, (3, 3)."""
    m = args["to_uv"]
    if np.any(m[2, [0, 1]] != 0) or np.any(m[[0, 1], 2] != 0):
        raise err("'to_uv' must act in the uv plane (a scale, rotate about z, or translate in "
                  "x and y)", args.where("to_uv"))
    return m[np.ix_([0, 1, 3], [0, 1, 3])].copy()


def _choice(args, name, allowed):
    v = args[name].strip().lower()
    if v not in allowed:
        raise err(f"unknown {name} '{args[name]}' (Mitsuba's names: {', '.join(allowed)})",
                  args.where(name))
    return v


def bitmap(b, obj):
    """An image (OpenEXR linear; PNG, JPEG, BMP, TGA sRGB-decoded unless ``raw``, as Mitsuba 3
    reads them: vrlcl/scene/bitmap.py), looked up with ``filter_type`` and ``wrap_mode``.
    ``accel`` and ``format`` change only how Mitsuba stores it, and are read and ignored."""
    b.no_kids(obj, f"{obj.desc} cannot contain nested objects")
    args = Args(obj, BITMAP)
    fn, path, where = b.named_file(obj, args, "image")
    filt, wrap = _choice(args, "filter_type", FILTERS), _choice(args, "wrap_mode", WRAPS)
    raw = bool(args["raw"])
    to_uv = _to_uv(args)
    args.ignore_rest()
    args.finish()
    image = read_rgb(path, fn, where.file, where.line, decode_srgb=not raw)
    return model.Texture("bitmap", image=image, filter=filt, wrap=wrap, to_uv=to_uv, filename=fn,
                         source=obj.source)


CHECKERBOARD = {**TEXTURE, "color0": Color(0.4), "color1": Color(0.2)}


def checkerboard(b, obj):
    """``color0`` where the fractional parts of u and v are both at most 1/2 or both above,
    ``color1`` elsewhere (Mitsuba 3's checkerboard; nested textures as its colours are refused)."""
    b.no_kids(obj, f"{obj.desc}: vrlcl reads constant colours only for color0 and color1")
    args = Args(obj, CHECKERBOARD)
    c0, c1, to_uv = args["color0"], args["color1"], _to_uv(args)
    args.finish()
    return model.Texture("checkerboard", color0=c0, color1=c1, to_uv=to_uv, source=obj.source)

