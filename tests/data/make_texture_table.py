"""Mitsuba 3's ``bitmap`` and ``checkerboard`` textures and its surface uv of every shape vrlcl
reads, for the texture tests: (A) each texture's RGB ``eval`` at given uv and its ``mean()``;
(B) rays intersected with a scene holding one shape, with the hit's t, uv, position and
primitive. Run it in a Python that has Mitsuba (DRJIT_LIBLLVM_PATH is not needed: scalar_rgb),
after tests/data/make_texture_images.py::

    $VRLCL_MITSUBA_PYTHON tests/data/make_texture_table.py

writes tests/data/texture_mitsuba.npz (float32 unless said otherwise; k counts from 0):

- ``tex_xml`` (str, one per texture case): the ``<texture ... name="reflectance">`` element as
  it stands inside a ``<bsdf type="diffuse">``; file names are relative to tests/data.
- ``tex_uv_k`` (N, 2): the surface uv given to the texture (float32 values, exactly what
  Mitsuba evaluated). The first 500 are uniform in [-1.3, 2.4]² (rounded to multiples of
  2^-10 so that the file packs small), the rest texel centres and texel edges / corners (in
  the texture's own space, i.e. mapped back through ``to_uv``; some shifted by whole periods;
  for the checkerboard its 2 × 2 cells a period stand for texels).
- ``tex_kind_k`` (N,) int8: 0 random, 1 texel centre, 2 texel edge or corner. An edge point is
  a tie for ``nearest`` (decided by float32 rounding of u·W), so a test may skip kind 2 there.
- ``tex_rgb_k`` (N, 3): ``eval_diffuse_reflectance`` of the diffuse BSDF, i.e. the texture's
  ``eval(si)`` with ``si.uv`` set, in the ``scalar_rgb`` variant.
- ``tex_mean`` (cases,): the texture's ``mean()``.
- ``shape_xml`` (str, one per shape case): the ``<shape ...>`` element as in a scene file (no
  bsdf; file names relative to tests/data).
- ``ray_o_k``, ``ray_d_k`` (N, 3): ray origins (outside the shape's bounding sphere, rounded
  to multiples of 2^-8) and unit directions, aimed at points sampled on the shape plus a
  little noise, so most hit.
- ``hit_t_k`` (N,): ``si.t`` of ``scene.ray_intersect``, inf on a miss; ``hit_uv_k`` (N, 2)
  ``si.uv``, ``hit_p_k`` (N, 3) ``si.p`` (both 0 on a miss; p is within ~4e-6 of o + t d);
  ``hit_prim_k`` (N,) int32 ``si.prim_index`` (-1 on a miss).

What Mitsuba 3 (3.9.1, scalar_rgb) does, checked against these outputs to ~1e-6:

Bitmap. Texel (i, j) (column i from the left, row j from the top of the file as stored, the
first row of the PNG / EXR) has its centre at uv = ((i + 0.5) / W, (j + 0.5) / H): uv (0, 0) is
the top-left corner of the top-left texel, v grows downwards through the file; no v flip
anywhere in the lookup. ``to_uv`` is applied first: uv' = M uv, with M the 3×3 made of rows and
columns 0, 1, 3 of the XML's 4×4 ``<transform>`` (so ``translate`` x, y is kept; ``rotate``
z angle a gives [[cos a, -sin a], [sin a, cos a]]; later elements multiply on the left).
``nearest``: texel (floor(u' W), floor(v' H)), indices wrapped. ``bilinear`` (default):
x = u' W - 0.5, y = v' H - 0.5, the four texels around (floor x, floor y), each index wrapped
on its own, weights fract(x), fract(y). Wrap of an
integer index i in [0, n): ``repeat`` (default) i mod n; ``clamp`` min(max(i, 0), n - 1);
``mirror`` i → -i - 1 if i < 0, then m = i mod 2n, m if m < n else 2n - 1 - m (edge texels
repeated: ... 1 0 | 0 1 ... n-1 | n-1 n-2 ...). sRGB: an 8-bit PNG with ``raw`` false (default)
is decoded per texel with the exact piecewise sRGB curve (c/12.92 below 0.04045, else
((c + 0.055)/1.055)^2.4, c = byte/255) and the linear texels are interpolated (not the
encoded ones); ``raw`` true uses byte/255 as is. An EXR is linear float, used as stored (no
clamp; values above 1 only warn). ``mean()`` is the average over texels of the luminance
0.212671 R + 0.715160 G + 0.072169 B of the decoded (linear, or raw) texels; to_uv and the
filter do not enter.

Checkerboard. uv' = M uv (as above); m = (fract(u') > 0.5, fract(v') > 0.5); ``color0``
(default 0.4) where both components of m are equal, ``color1`` (default 0.2) elsewhere: the
cells [0, 0.5]² and (0.5, 1)² are color0 (fract exactly 0.5 counts as the lower half).
``mean()`` = (mean(color0) + mean(color1)) / 2, where an ``rgb`` colour's mean is the plain
average of its three channels (not luminance) and a float's is itself.

Surface uv (world point p; the object frame is the to_world with its scale removed where
Mitsuba does so):
- sphere: with to_world = translate(T) R scale(k) (k uniform) around the center c0 and
  radius r0 given: c = T + k R c0, r = k r0, local = R^T (p - c) / r;
  phi = atan2(local.y, local.x) in [0, 2π), θ = acos(local.z); uv = (phi / 2π, θ / π):
  v = 0 at the object +z pole, u = 0 along object +x, growing towards +y.
- rectangle: local = to_world^-1 p (the [-1, 1]² square in z = 0); uv = ((x + 1)/2, (y + 1)/2);
  prim_index 0 where u + v < 1, 1 where u + v > 1 (its two triangles).
- disk: local = to_world^-1 p (unit disk in z = 0, scales included, so an ellipse stays
  r ≤ 1); uv = (r, phi / 2π), r = hypot(x, y), phi = atan2(y, x) in [0, 2π) from object +x.
- cylinder: object frame: origin p0, axis n = (p1 - p0)/L, L = |p1 - p0|, local x, y = s, t of
  Mitsuba's coordinate_system(n) (Duff et al. 2017): sign = +1 if n.z ≥ 0 else -1,
  a = -1/(sign + n.z), b = n.x n.y a, s = (1 + sign n.x² a, sign b, -sign n.x),
  t = (b, sign + n.y² a, -n.y); then to_world (rotation R and uniform scale k, translation T)
  outside it: p = T + k R (p0 + r (cos phi s + sin phi t) + z n). uv = (phi / 2π, z / L) with
  phi in [0, 2π) from s towards t and z from p0 (v in [0, 1] from p0 to p1).
- cube (a 12-triangle mesh over [-1, 1]³ in object space, local = to_world^-1 p), per face:
  -y: ((z+1)/2, (x+1)/2); +y: ((1-x)/2, (1-z)/2); +x: ((y+1)/2, (1-z)/2);
  -x: ((y+1)/2, (z+1)/2); +z: ((y+1)/2, (x+1)/2); -z: ((1-y)/2, (x+1)/2).
- meshes: uv = (1 - b1 - b2) uv0 + b1 uv1 + b2 uv2 over the hit triangle's vertices in file
  order (b1, b2 Mitsuba's barycentrics of its 2nd and 3rd vertex); without texture coordinates
  uv = (b1, b2). The OBJ reader flips v (vt (s, t) becomes (s, 1 - t); its
  ``flip_tex_coords`` defaults to true) and splits a position used with different vt into
  separate vertices; the PLY reader (u, v, or s, t, or texture_u, texture_v) keeps v as stored.
  prim_index is the triangle's index in file order.
Note: Mitsuba's ``<rotate>`` does not normalise its axis; every axis here is a unit vector.
"""
import sys
from pathlib import Path

import mitsuba as mi
import numpy as np

DATA = Path(__file__).resolve().parent
PNG = '<string name="filename" value="texture_small.png"/>'
EXR = '<string name="filename" value="texture_small.exr"/>'
NEAREST = '<string name="filter_type" value="nearest"/>'


def _bitmap(*inner):
    return '<texture type="bitmap" name="reflectance">' + "".join(inner) + "</texture>"


TEX_CASES = [
    _bitmap(PNG),
    _bitmap(PNG, NEAREST),
    _bitmap(PNG, '<string name="wrap_mode" value="mirror"/>'),
    _bitmap(PNG, '<string name="wrap_mode" value="clamp"/>'),
    _bitmap(PNG, '<boolean name="raw" value="true"/>'),
    _bitmap(PNG, '<transform name="to_uv"><scale x="2" y="1.5"/>'
                 '<translate x="0.25" y="-0.1"/></transform>'),
    _bitmap(PNG, '<transform name="to_uv"><rotate z="1" angle="30"/><scale x="1.5" y="0.8"/>'
                 '<translate x="0.3" y="0.2"/></transform>'),
    _bitmap(EXR),
    _bitmap(EXR, NEAREST, '<string name="wrap_mode" value="clamp"/>'),
    '<texture type="checkerboard" name="reflectance"/>',
    '<texture type="checkerboard" name="reflectance"><rgb name="color0" value="0.9, 0.2, 0.1"/>'
    '<rgb name="color1" value="0.05, 0.3, 0.7"/><transform name="to_uv"><scale x="3" y="2"/>'
    '</transform></texture>',
    _bitmap(PNG, NEAREST, '<string name="wrap_mode" value="mirror"/>'),
]

SHAPE_CASES = [
    '<shape type="sphere"><point name="center" x="0.3" y="-0.2" z="0.5"/>'
    '<float name="radius" value="0.8"/></shape>',
    '<shape type="sphere"><transform name="to_world">'
    '<rotate x="0.48" y="0.6" z="0.64" angle="40"/><scale value="1.3"/>'
    '<translate x="0.5" y="0.1" z="-0.4"/></transform></shape>',
    '<shape type="rectangle"><transform name="to_world"><scale x="1.5" y="0.6"/>'
    '<rotate x="0" y="0.6" z="0.8" angle="70"/><translate x="0.2" y="0.3" z="-0.1"/>'
    '</transform></shape>',
    '<shape type="cube"><transform name="to_world"><scale x="0.7" y="1.2" z="0.9"/>'
    '<rotate x="0" y="0.6" z="0.8" angle="35"/><translate x="-0.2" y="0.4" z="0.1"/>'
    '</transform></shape>',
    '<shape type="disk"><transform name="to_world"><rotate x="0.6" y="0" z="0.8" angle="50"/>'
    '<translate x="0.2" y="-0.3" z="0.4"/></transform></shape>',
    '<shape type="cylinder"><point name="p0" x="0.1" y="-0.2" z="-0.5"/>'
    '<point name="p1" x="0.4" y="0.3" z="0.9"/><float name="radius" value="0.35"/></shape>',
    '<shape type="cylinder"><float name="radius" value="0.5"/><transform name="to_world">'
    '<scale value="0.8"/><rotate x="0.48" y="0.6" z="0.64" angle="-65"/>'
    '<translate x="0.3" y="0.2" z="-0.6"/></transform></shape>',
    '<shape type="obj"><string name="filename" value="uv_quad.obj"/></shape>',
    '<shape type="obj"><string name="filename" value="nouv_quad.obj"/></shape>',
    '<shape type="ply"><string name="filename" value="uv_quad.ply"/></shape>',
    # beyond the list: an elliptic disk, and a cylinder whose axis points down (the other
    # branch of coordinate_system)
    '<shape type="disk"><transform name="to_world"><scale x="1.5" y="0.7"/>'
    '<rotate x="0.6" y="0" z="0.8" angle="50"/><translate x="0.2" y="-0.3" z="0.4"/>'
    '</transform></shape>',
    '<shape type="cylinder"><point name="p0" x="0.1" y="-0.2" z="0.5"/>'
    '<point name="p1" x="0.4" y="0.3" z="-0.9"/><float name="radius" value="0.35"/></shape>',
]


def _special_uv(res, M):
    """Texel centres (kind 1) and edges / corners (kind 2) of a W × H grid, mapped back
    through the 3×3 to_uv matrix M into surface uv."""
    W, H = res
    centres = {(0, 0), (W - 1, 0), (0, H - 1), (W - 1, H - 1), (1 % W, 2 % H), (3 % W, 1 % H),
               (W // 2, H // 2)}
    pts, kinds = [], []
    for i, j in sorted(centres):
        for du, dv in ((0, 0), (-1, 1)):
            pts.append(((i + 0.5) / W + du, (j + 0.5) / H + dv))
            kinds.append(1)
    for i in sorted({0, 1, W - 1, W}):
        pts.append((i / W, (min(1, H - 1) + 0.5) / H))
        kinds.append(2)
    for j in sorted({0, 1, H}):
        pts.append(((min(2, W - 1) + 0.5) / W, j / H))
        kinds.append(2)
    for c in ((0, 0), (1, 0), (0, 1), (1, 1)):
        pts.append(c)
        kinds.append(2)
    s = np.c_[np.array(pts), np.ones(len(pts))]
    uv = np.linalg.solve(M, s.T).T[:, :2]
    return uv, np.array(kinds)


def textures(rng):
    out = {"tex_xml": np.array(TEX_CASES), "tex_mean": np.empty(len(TEX_CASES), np.float32)}
    for k, xml in enumerate(TEX_CASES):
        bsdf = mi.load_string(f'<bsdf version="3.0.0" type="diffuse">{xml}</bsdf>')
        params = mi.traverse(bsdf)
        M = np.array(params["reflectance.to_uv"].matrix, dtype=np.float64)
        res = (2, 2)                                   # checkerboard: 2 × 2 cells a period
        if "reflectance.data" in params:
            shape = np.array(params["reflectance.data"]).shape
            res = (shape[1], shape[0])
        sp_uv, sp_kind = _special_uv(res, M)
        rand = np.round(rng.uniform(-1.3, 2.4, (500, 2)) * 1024) / 1024   # packs small
        uv = np.r_[rand, sp_uv].astype(np.float32)
        kind = np.r_[np.zeros(500, np.int8), sp_kind.astype(np.int8)]
        rgb = np.empty((len(uv), 3), np.float32)
        tex = mi.load_string(xml.replace("<texture ", '<texture version="3.0.0" ', 1))
        for i, (u, v) in enumerate(uv):
            si = mi.SurfaceInteraction3f()
            si.uv = mi.Point2f(float(u), float(v))
            rgb[i] = np.array(bsdf.eval_diffuse_reflectance(si))
            if i % 97 == 0:                            # the texture alone says the same
                assert np.allclose(np.array(tex.eval(si)), rgb[i], atol=1e-6)
        out[f"tex_uv_{k}"], out[f"tex_kind_{k}"], out[f"tex_rgb_{k}"] = uv, kind, rgb
        out["tex_mean"][k] = tex.mean()
    return out


def shapes(rng, n=400):
    out = {"shape_xml": np.array(SHAPE_CASES)}
    for k, xml in enumerate(SHAPE_CASES):
        scene = mi.load_string(f'<scene version="3.0.0">{xml}</scene>')
        shape = scene.shapes()[0]
        bb = scene.bbox()
        lo, hi = np.array(bb.min, np.float64), np.array(bb.max, np.float64)
        c, radius = 0.5 * (lo + hi), 0.5 * np.linalg.norm(hi - lo)
        o = np.empty((n, 3), np.float32)
        d = np.empty((n, 3), np.float32)
        t = np.full(n, np.inf, np.float32)
        uv = np.zeros((n, 2), np.float32)
        p = np.zeros((n, 3), np.float32)
        prim = np.full(n, -1, np.int32)
        for i in range(n):
            w = rng.normal(size=3)
            q = c + w / np.linalg.norm(w) * radius * rng.uniform(1.5, 3.0)
            o[i] = np.round(q * 256) / 256
            ps = shape.sample_position(0.0, mi.Point2f(*rng.uniform(size=2)))
            aim = np.array(ps.p, np.float64) + rng.normal(size=3) * 0.03 * radius
            v = aim - o[i]
            d[i] = v / np.linalg.norm(v)
            si = scene.ray_intersect(mi.Ray3f(mi.Point3f(*map(float, o[i])),
                                              mi.Vector3f(*map(float, d[i]))))
            if si.is_valid():
                t[i], uv[i], p[i] = si.t, np.array(si.uv), np.array(si.p)
                prim[i] = si.prim_index
        out[f"ray_o_{k}"], out[f"ray_d_{k}"], out[f"hit_t_{k}"] = o, d, t
        out[f"hit_uv_{k}"], out[f"hit_p_{k}"], out[f"hit_prim_{k}"] = uv, p, prim
        print(f"shape {k}: {np.isfinite(t).sum()} of {n} rays hit", file=sys.stderr)
    return out


def main():
    mi.set_variant("scalar_rgb")
    mi.set_log_level(mi.LogLevel.Error)                # the EXR's texels above 1 only warn
    resolver = (mi.file_resolver() if hasattr(mi, "file_resolver")
                else mi.Thread.thread().file_resolver())
    resolver.prepend(str(DATA))
    rng = np.random.default_rng(5)
    out = textures(rng)
    out.update(shapes(rng))
    np.savez_compressed(DATA / "texture_mitsuba.npz", **out)
    print(f"wrote {DATA / 'texture_mitsuba.npz'} ({len(TEX_CASES)} texture cases, "
          f"{len(SHAPE_CASES)} shape cases)", file=sys.stderr)


if __name__ == "__main__":
    main()
