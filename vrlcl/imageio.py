"""Image and sidecar output: OpenEXR layers, sRGB PNG previews, false colour, JSON sidecars.

Pure host code (numpy, the ``OpenEXR`` 3.5 binding, Pillow, matplotlib's colour maps); no OpenCL.

EXR layer naming
----------------
:func:`write_exr` takes a ``dict`` of *layers*, ``name -> array``, each ``(H, W, 3)`` RGB or
``(H, W)`` (also ``(H, W, 1)``) single channel, and writes one float32 channel per component:

==========================  ==================================  ===============================
layer key                   EXR channels                        meaning (as written by the film)
==========================  ==================================  ===============================
``"beauty"``                ``R``, ``G``, ``B``                 the image every viewer shows
``"variance"``              ``variance.R/G/B``                  variance of the beauty's mean
``"<layer>"``               ``<layer>.R/G/B``                   e.g. ``direct``, ``vrl``,
                                                                ``residual``
``"<layer>.variance"``      ``<layer>.variance.R/G/B``          variance of that layer's mean
``"<aux>"`` (single)        ``<aux>.Y``                         e.g. ``slice_id``, ``clusters``
==========================  ==================================  ===============================

So the beauty is the default (unprefixed) ``R, G, B`` and everything else is an EXR *layer*
(the prefix before the last ``.``), which is how Nuke, Blender, tev and Mitsuba 3 name AOVs.
Variances are ordinary layers whose name ends in ``.variance`` (the beauty's is plain
``variance``). The film writes the *variance of the mean* (per-pass sample variance divided by
the number of passes, in radiance² units), so a per-pixel Z test against another render is
``(a - b) / sqrt(var_a + var_b)`` with no further scaling. A single-channel beauty would be
written as ``Y``.

:func:`read_exr` is the inverse: channels are grouped by the prefix before the last ``.``; a
group holding ``R, G, B`` becomes an ``(H, W, 3)`` array under the prefix (``"beauty"`` for the
unprefixed group), a lone ``Y`` an ``(H, W)`` array; any other channel (``A``, ``vrl.A``, ``Z``)
comes back on its own as ``(H, W)`` under its full channel name. Arrays come back as float32.

OpenEXR 3.5 binding pitfalls handled here (found by experiment, see the tests): it silently
writes wrong pixels for non-contiguous arrays (``img[..., 0]``, transposes, strided slices), so
every channel is passed through :func:`numpy.ascontiguousarray`; it rejects float64; it mutates
the header dict it is given (adds ``dataWindow``), so a fresh header is built per file; and it
groups ``R, G, B`` into one ``RGB`` array on read unless ``separate_channels=True``.

PNG previews
------------
:func:`write_png` writes an 8-bit sRGB PNG (Pillow, atomically) from *linear* radiance:
``rgb * 2**exposure``, NaN → 0, clip to [0, 1], the piecewise sRGB transfer function, round.
A ``uint8`` array is taken as already display-encoded (what :func:`false_colour` returns) and
written as is. :func:`false_colour` maps scalar inspection data through matplotlib's colour
maps: ``viridis`` (perceptual, for magnitudes), ``diverging`` (``coolwarm``, symmetric about
0, for signed values) or ``categorical`` (``tab20``, for integer ids such as slices or
clusters).

Sidecars
--------
:func:`write_sidecar` writes a JSON file (atomically), converting numpy scalars and arrays,
paths, sets and tuples; non-finite floats become the strings ``"NaN"``, ``"Infinity"``,
``"-Infinity"`` so the file stays standard JSON. :func:`read_sidecar` reads one back.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path

import numpy as np

__all__ = [
    "BEAUTY",
    "write_exr",
    "read_exr",
    "write_png",
    "srgb_encode",
    "false_colour",
    "write_sidecar",
    "read_sidecar",
    "to_jsonable",
    "atomic_write_bytes",
]

#: The layer key written as the unprefixed R, G, B channels.
BEAUTY = "beauty"

_RGB = ("R", "G", "B")


# --------------------------------------------------------------------------------------------
# Atomic file writes
# --------------------------------------------------------------------------------------------
def _atomic_replace(path, produce, suffix=".tmp"):
    """Call ``produce(tmp_path)`` to write a temporary file next to ``path``, then
    ``os.replace`` it onto ``path``; the temporary file is removed if anything fails."""
    path = Path(path)
    directory = path.parent if str(path.parent) else Path(".")
    fd, tmp = tempfile.mkstemp(prefix="." + path.name + ".", suffix=suffix, dir=directory)
    os.close(fd)
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)       # mkstemp makes 0600; outputs get the usual mode
        produce(tmp)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def _atomic_write(path, write):
    """Call ``write(fileobj)`` on a temporary file next to ``path``, then ``os.replace`` it."""
    def produce(tmp):
        with open(tmp, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
    _atomic_replace(path, produce)


def atomic_write_bytes(path, data: bytes):
    """Write ``data`` to ``path`` atomically (temporary file in the same folder + os.replace)."""
    _atomic_write(path, lambda f: f.write(data))


# --------------------------------------------------------------------------------------------
# OpenEXR
# --------------------------------------------------------------------------------------------
def _channels_of(name, arr):
    """Split one layer into EXR channel name -> contiguous float32 (H, W) array."""
    a = np.asarray(arr)
    if a.ndim == 3 and a.shape[2] == 1:
        a = a[..., 0]
    prefix = "" if name == BEAUTY else name + "."
    if a.ndim == 2:
        return {prefix + "Y": np.ascontiguousarray(a, dtype=np.float32)}
    if a.ndim == 3 and a.shape[2] == 3:
        return {prefix + c: np.ascontiguousarray(a[..., i], dtype=np.float32)
                for i, c in enumerate(_RGB)}
    raise ValueError(f"layer {name!r}: expected shape (H, W) or (H, W, 3), got {a.shape}")


def write_exr(path, layers: dict, metadata: dict | None = None, compression: str = "zip"):
    """Write ``layers`` (name -> (H, W, 3) or (H, W) array) as a float32 scanline OpenEXR.

    ``layers["beauty"]`` becomes the default ``R, G, B`` channels, every other layer
    ``<name>.R/G/B`` or ``<name>.Y`` (see the module docstring). ``metadata`` (optional) is
    stored as string header attributes (values JSON-encoded unless already strings).
    ``compression``: ``"zip"`` (default, lossless), ``"piz"`` or ``"none"``.
    The file is written to a temporary name and renamed, so readers never see half a file.
    """
    import OpenEXR

    if not layers:
        raise ValueError("write_exr: no layers")
    channels = {}
    shape = None
    for name, arr in layers.items():
        if not isinstance(name, str) or not name or name.startswith(".") or name.endswith("."):
            raise ValueError(f"write_exr: bad layer name {name!r}")
        for cname, c in _channels_of(name, arr).items():
            if shape is None:
                shape = c.shape
            elif c.shape != shape:
                raise ValueError(f"write_exr: layer {name!r} is {c.shape[1]}x{c.shape[0]}, "
                                 f"others are {shape[1]}x{shape[0]}")
            if cname in channels:
                raise ValueError(f"write_exr: channel {cname!r} given twice")
            channels[cname] = c
    comp = {"zip": OpenEXR.ZIP_COMPRESSION, "piz": OpenEXR.PIZ_COMPRESSION,
            "none": OpenEXR.NO_COMPRESSION}[compression]
    # A fresh header per file: the binding adds dataWindow/displayWindow to the dict it is given.
    header = {"compression": comp, "type": OpenEXR.scanlineimage}
    for key, value in (metadata or {}).items():
        header[str(key)] = value if isinstance(value, str) else json.dumps(to_jsonable(value))

    def produce(tmp):
        with OpenEXR.File(header, channels) as f:
            f.write(tmp)
    _atomic_replace(path, produce, suffix=".exr")


def read_exr(path, with_header: bool = False):
    """Read an OpenEXR file written by :func:`write_exr` (or Mitsuba, tev, ...) into layers.

    Returns ``dict name -> float32 array`` ((H, W, 3) for R/G/B groups, (H, W) otherwise);
    see the module docstring for the grouping. With ``with_header=True`` returns
    ``(layers, header_dict)``.
    """
    import OpenEXR

    path = str(path)
    if not os.path.exists(path):
        raise FileNotFoundError(path)
    with OpenEXR.File(path, separate_channels=True) as f:
        header = dict(f.header())
        raw = {name: np.array(ch.pixels, dtype=np.float32, copy=True)
               for name, ch in f.channels().items()}

    groups: dict[str, dict[str, np.ndarray]] = {}
    for name, pix in raw.items():
        prefix, _, comp = name.rpartition(".")
        groups.setdefault(prefix, {})[comp] = pix
    out = {}
    for prefix, comps in groups.items():
        key = prefix if prefix else BEAUTY
        rest = dict(comps)
        if all(c in comps for c in _RGB):
            out[key] = np.stack([rest.pop(c) for c in _RGB], axis=-1)
        elif set(comps) == {"Y"}:
            out[key] = rest.pop("Y")
        for comp, pix in rest.items():
            out[f"{prefix}.{comp}" if prefix else comp] = pix
    return (out, header) if with_header else out


# --------------------------------------------------------------------------------------------
# PNG
# --------------------------------------------------------------------------------------------
def srgb_encode(linear):
    """The sRGB transfer function (IEC 61966-2-1) on values clipped to [0, 1]; NaN -> 0."""
    x = np.clip(np.nan_to_num(np.asarray(linear, dtype=np.float64), nan=0.0), 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1.0 / 2.4) - 0.055)


def _to_uint8(rgb, exposure):
    a = np.asarray(rgb)
    if a.ndim == 3 and a.shape[2] == 1:
        a = a[..., 0]
    if a.ndim == 2:
        a = np.repeat(a[..., None], 3, axis=2)
    if a.ndim != 3 or a.shape[2] not in (3, 4):
        raise ValueError(f"write_png: expected (H, W), (H, W, 3) or (H, W, 4), got {a.shape}")
    if a.dtype == np.uint8:
        if exposure:
            raise ValueError("write_png: exposure applies to linear float images, not uint8")
        return np.ascontiguousarray(a[..., :3])
    lin = a[..., :3].astype(np.float64) * (2.0 ** float(exposure))
    return np.ascontiguousarray(np.round(srgb_encode(lin) * 255.0).astype(np.uint8))


def write_png(path, rgb, exposure: float = 0.0):
    """Write an 8-bit sRGB preview PNG (Pillow, tagged sRGB), atomically.

    ``rgb``: linear radiance, (H, W, 3) or (H, W) float; scaled by ``2**exposure`` (stops),
    clipped to [0, 1] and sRGB-encoded. A uint8 array is written unchanged (already encoded).
    """
    from PIL import Image, PngImagePlugin

    image = Image.fromarray(_to_uint8(rgb, exposure))
    info = PngImagePlugin.PngInfo()
    info.add(b"sRGB", b"\x00")                   # sRGB, perceptual rendering intent
    _atomic_write(path, lambda f: image.save(f, format="PNG", pnginfo=info))


# --------------------------------------------------------------------------------------------
# False colour
# --------------------------------------------------------------------------------------------
#: matplotlib colour map per ``false_colour`` map name (tab20: qualitative, 20 colours).
_CMAPS = {"viridis": "viridis", "diverging": "coolwarm", "categorical": "tab20"}


def false_colour(values, vmin=None, vmax=None, cmap: str = "viridis", log: bool = False):
    """Map a scalar image to a display-encoded (H, W, 3) uint8 RGB image for inspection PNGs,
    through matplotlib's colour maps.

    ``values``: (H, W) array (an (H, W, 3) array is reduced to its channel mean).
    ``cmap``: ``"viridis"`` maps [vmin, vmax] (default: the finite min / max) through viridis;
    ``log=True`` maps log10 of the positive values instead (non-positive ones get the bottom
    colour). ``"diverging"`` maps signed values through matplotlib's ``coolwarm`` (blue - light
    grey - red) with the middle at 0 and the range symmetric, ±max(|vmin|, |vmax|) (default
    ±max |value|). ``"categorical"`` gives integer ids the colours of ``tab20`` (id mod 20, so
    neighbouring ids differ; negative ids, e.g. "none", are black). NaN / Inf pixels are
    magenta in every map.
    """
    from matplotlib import colormaps, colors

    v = np.asarray(values, dtype=np.float64)
    if v.ndim == 3:
        v = v.mean(axis=2)
    if v.ndim != 2:
        raise ValueError(f"false_colour: expected (H, W) or (H, W, 3), got {np.shape(values)}")
    if cmap not in _CMAPS:
        raise ValueError(f"false_colour: unknown cmap {cmap!r} (viridis, diverging, categorical)")
    if log and cmap != "viridis":
        raise ValueError("false_colour: log=True needs cmap='viridis'")
    bad = ~np.isfinite(v)
    table = colormaps[_CMAPS[cmap]].with_extremes(bad="magenta")
    if cmap == "categorical":
        table = table.with_extremes(under="black")
        ids = np.round(np.where(bad, 0.0, v)).astype(np.int64)
        x = np.where(ids < 0, -1, ids % table.N)          # integers index the colour list
    else:
        ok = ~bad & (v > 0) if log else ~bad   # log: non-positive values get the bottom colour
        fv = v[ok]
        if cmap == "viridis":
            lo = vmin if vmin is not None else (float(fv.min()) if fv.size else 1.0)
            hi = vmax if vmax is not None else (float(fv.max()) if fv.size else lo)
            norm, fill = (colors.LogNorm if log else colors.Normalize)(lo, hi), lo
        else:
            if vmin is None and vmax is None:
                m = float(np.abs(fv).max()) if fv.size else 0.0
            else:
                m = max(abs(vmin or 0.0), abs(vmax or 0.0))
            norm, fill = colors.CenteredNorm(0.0, m if m > 0 else 1.0), 0.0
        x = np.ma.getdata(norm(np.where(ok, v, fill)))
    rgba = table(np.ma.masked_array(x, bad), bytes=True)
    return np.ascontiguousarray(rgba[..., :3])


# --------------------------------------------------------------------------------------------
# JSON sidecar
# --------------------------------------------------------------------------------------------
def _float(x):
    x = float(x)
    if math.isfinite(x):
        return x
    return "NaN" if math.isnan(x) else ("Infinity" if x > 0 else "-Infinity")


def to_jsonable(obj):
    """Recursively convert numpy scalars/arrays, paths, tuples and sets to plain JSON types."""
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple, set, frozenset)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return _float(obj)
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    if obj is None or isinstance(obj, str):
        return obj
    if isinstance(obj, bytes):
        return obj.decode("utf-8", "replace")
    raise TypeError(f"cannot convert {type(obj).__name__} to JSON")


def write_sidecar(path, data: dict):
    """Write ``data`` as indented, standard JSON (numpy types converted), atomically."""
    text = json.dumps(to_jsonable(data), indent=2, sort_keys=False, allow_nan=False) + "\n"
    atomic_write_bytes(path, text.encode("utf-8"))


def read_sidecar(path) -> dict:
    """Read a JSON sidecar written by :func:`write_sidecar`."""
    with open(path, encoding="utf-8") as f:
        return json.load(f)
