"""Mitsuba's ``serialized`` mesh files (the format Mitsuba 0.6 exporters wrote and Mitsuba 3
still reads), read into vertices and triangles.

A file is a sequence of shapes, then a table of their byte offsets and their count. Each shape
is a uint16 format id 0x041C, a uint16 version (3 or 4), and a zlib stream holding, little
endian: uint32 flags; (version 4) the shape's name, NUL-terminated; uint64 vertex and triangle
counts; the positions (float32, or float64 with flag 0x2000); the normals (flag 0x0001),
texture coordinates (0x0002) and vertex colours (0x0008), which vrlcl does not use; the
triangles as uint32 indices (uint64 beyond 2³² vertices). :func:`write_serialized` writes the
same layout; the tests check it against Mitsuba 3's own reader.
"""
import struct
import zlib

import numpy as np

from ..errors import VrlclError

FORMAT_ID = 0x041C
HAS_NORMALS, HAS_TEXCOORDS, HAS_COLORS, SINGLE, DOUBLE = 0x0001, 0x0002, 0x0008, 0x1000, 0x2000

__all__ = ["read_serialized", "write_serialized"]


def _streams(data, shown):
    """Yield (version, decompressed bytes) of each shape from the start of the file."""
    pos = 0
    while pos + 4 <= len(data):
        fmt, version = struct.unpack_from("<HH", data, pos)
        if fmt != FORMAT_ID:
            return                                # the offset table at the end of the file
        if version not in (3, 4):
            raise VrlclError(f"serialized mesh '{shown}': unsupported version {version} "
                             "(Mitsuba writes 3 or 4)")
        d = zlib.decompressobj()
        try:
            payload = d.decompress(data[pos + 4:])
        except zlib.error as e:
            raise VrlclError(f"serialized mesh '{shown}' is corrupt ({e})") from None
        if not d.eof:
            raise VrlclError(f"serialized mesh '{shown}' is truncated")
        yield version, payload
        pos = len(data) - len(d.unused_data)


def read_serialized(path, shape_index=0, shown=None):
    """(vertices (n, 3) float64, faces (m, 3) int64, uv (n, 2) float64 or None) of shape
    ``shape_index`` of the file (uv: its texture coordinates, as stored)."""
    shown = shown or path
    try:
        with open(path, "rb") as f:
            data = f.read()
    except OSError as e:
        raise VrlclError(f"cannot read serialized mesh '{shown}': {e.strerror}") from None
    count = 0
    for i, (version, p) in enumerate(_streams(data, shown)):
        count += 1
        if i != shape_index:
            continue
        try:
            flags, = struct.unpack_from("<I", p, 0)
            pos = 4
            if version == 4:
                end = p.index(b"\0", pos)
                pos = end + 1
            nv, nt = struct.unpack_from("<QQ", p, pos)
            pos += 16
            real = np.float64 if flags & DOUBLE else np.float32
            rs = np.dtype(real).itemsize
            v = np.frombuffer(p, real, 3 * nv, pos).reshape(nv, 3)
            pos += 3 * nv * rs
            uv = None
            for flag, width in ((HAS_NORMALS, 3), (HAS_TEXCOORDS, 2), (HAS_COLORS, 3)):
                if flags & flag:
                    if flag == HAS_TEXCOORDS:
                        uv = np.frombuffer(p, real, 2 * nv, pos).reshape(nv, 2).astype(np.float64)
                    pos += width * nv * rs
            index = np.uint64 if nv > 0xFFFFFFFF else np.uint32
            faces = np.frombuffer(p, index, 3 * nt, pos).reshape(nt, 3)
        except (struct.error, ValueError) as e:
            raise VrlclError(f"serialized mesh '{shown}', shape {shape_index}, is corrupt "
                             f"({e})") from None
        return v.astype(np.float64), faces.astype(np.int64), uv
    raise VrlclError(f"serialized mesh '{shown}' has {count} shape(s); shape_index "
                     f"{shape_index} is out of range")


def write_serialized(path, meshes, double=False):
    """Write ``meshes``, a list of (name, vertices (n, 3), faces (m, 3)), as a version-4 file."""
    real = np.float64 if double else np.float32
    out, offsets = bytearray(), []
    for name, v, f in meshes:
        v, f = np.asarray(v, real), np.asarray(f, np.uint32)
        payload = (struct.pack("<I", DOUBLE if double else SINGLE) + name.encode() + b"\0"
                   + struct.pack("<QQ", len(v), len(f)) + v.tobytes() + f.tobytes())
        offsets.append(len(out))
        out += struct.pack("<HH", FORMAT_ID, 4) + zlib.compress(payload)
    out += struct.pack(f"<{len(offsets)}Q", *offsets) + struct.pack("<I", len(offsets))
    with open(path, "wb") as fh:
        fh.write(bytes(out))
