"""Shape geometry for the Mitsuba loader: the built-in ``rectangle`` and ``cube`` meshes, ``obj`` /
``ply`` files through trimesh, and the analytic ``sphere``, ``disk`` and ``cylinder``.

Everything is returned in world space, float64 vertices and int64 faces. The geometric normal of a
triangle is cross(p1 - p0, p2 - p0) of its *world-space* vertices, so the winding carries the
orientation; ``flip_normals`` reverses the winding.

In Mitsuba 3 (checked against 3.9.1) ``rectangle`` and ``cube`` are meshes too, so under a
mirroring ``to_world`` (negative determinant) their geometric normals follow the transformed
winding, exactly as here; the analytic ``sphere``'s normal then points inwards (see
:func:`sphere_params`).
"""
import os

import numpy as np

from ..errors import VrlclError
from . import transform as tf

# rectangle: [-1,1]^2 in the XY plane, facing +Z
RECT_VERTICES = np.array([[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [1.0, 1.0, 0.0], [-1.0, 1.0, 0.0]])
RECT_FACES = np.array([[0, 1, 2], [0, 2, 3]], dtype=np.int64)
# Mitsuba's rectangle uv, ((x + 1) / 2, (y + 1) / 2), per face corner
RECT_UV = (RECT_VERTICES[RECT_FACES][..., :2] + 1.0) / 2.0
# a mesh's default uv without texture coordinates (Mitsuba): the barycentrics (b1, b2)
BARYCENTRIC_UV = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])

# cube: [-1,1]^3, outward normals, exactly Mitsuba 3's cube mesh (4 vertices per face, so faces
# stay separate, and its texture coordinates): per face, corners (a, b, c, d) with uv (0, 1),
# (1, 1), (1, 0), (0, 0) and triangles (a, b, c), (d, a, c)
_CUBE_QUADS = [  # the faces' corners, in Mitsuba's order
    [(1, -1, -1), (1, -1, 1), (-1, -1, 1), (-1, -1, -1)],
    [(1, 1, -1), (-1, 1, -1), (-1, 1, 1), (1, 1, 1)],
    [(1, -1, -1), (1, 1, -1), (1, 1, 1), (1, -1, 1)],
    [(1, -1, 1), (1, 1, 1), (-1, 1, 1), (-1, -1, 1)],
    [(-1, -1, 1), (-1, 1, 1), (-1, 1, -1), (-1, -1, -1)],
    [(1, 1, -1), (1, -1, -1), (-1, -1, -1), (-1, 1, -1)]]
CUBE_VERTICES = np.array(_CUBE_QUADS, dtype=np.float64).reshape(-1, 3)
CUBE_FACES = np.array([[4 * q + a, 4 * q + b, 4 * q + c] for q in range(6)
                       for a, b, c in ((0, 1, 2), (3, 0, 2))], dtype=np.int64)
CUBE_UV = np.tile(np.array([[0.0, 1.0], [1.0, 1.0], [1.0, 0.0], [0.0, 0.0]]), (6, 1))[CUBE_FACES]


def corner_uv(uv, num_faces, flipped):
    """A mesh's uv per face corner, (m, 3, 2) float64: ``uv`` as given, or Mitsuba's default
    (b1, b2) where it is None, with corners 1 and 2 swapped where the faces' winding was
    reversed (``flipped``: flip_normals), so that each corner keeps its uv."""
    uv = np.broadcast_to(BARYCENTRIC_UV, (num_faces, 3, 2)) if uv is None else uv
    uv = np.asarray(uv, np.float64)
    return np.ascontiguousarray(uv[:, [0, 2, 1]]) if flipped else uv


def to_object(m):
    """The (3, 4) affine inverse of the 4×4 object-to-world ``m`` (world → object)."""
    return np.linalg.inv(np.asarray(m, np.float64))[:3].copy()


def object_frame(shape):
    """A sphere's, disk's or cylinder's world → object map for its uv (model.Shape.to_object),
    from its own fields, for shapes made without one (through the Python API): a sphere's
    object space is then unrotated, as Mitsuba's from ``center`` and ``radius``."""
    m = np.eye(4)
    if shape.kind == "sphere":
        r = abs(float(shape.radius))
        m[:3, :3] *= r
        m[:3, 3] = shape.center
    elif shape.kind == "disk":
        m[:3, 0], m[:3, 1] = shape.axes
        m[:3, 2], m[:3, 3] = shape.normal, shape.center
    elif shape.kind == "cylinder":
        a, e1, e2 = np.asarray(shape.axes, np.float64)
        r = abs(float(shape.radius))
        m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = r * e1, r * e2, shape.length * a, shape.center
    else:
        raise ValueError(f"no object frame for a {shape.kind}")
    return to_object(m)


def face_normals(vertices, faces):
    """Unnormalised geometric normals cross(p1-p0, p2-p0), (m,3)."""
    p0, p1, p2 = (vertices[faces[:, k]] for k in range(3))
    return np.cross(p1 - p0, p2 - p0)


def place_mesh(vertices, faces, to_world, flip_normals=False):
    """World-space copy of a mesh; ``flip_normals`` reverses the winding."""
    v = tf.transform_points(to_world, vertices)
    f = np.array(faces, dtype=np.int64, copy=True)
    if flip_normals:
        f = f[:, [0, 2, 1]]
    return v, f


MISSING = -(1 << 40)        # a face corner without a vt index


def read_obj_uv(path, shown, file=None, line=None):
    """(vertices (n, 3), faces (m, 3), corner uv (m, 3, 2)) of an OBJ file whose faces give
    texture coordinates (``f v/vt ...``), polygons split into fans in file order as Mitsuba 3
    does; None when it has no ``vt`` (trimesh then reads it). The uv are as stored (v not
    flipped); NaN at corners whose face names no vt (the shape plugin refuses them under a
    texture and drops the uv otherwise)."""
    with open(path, "rb") as f:
        text = f.read().decode("utf-8", "replace")
    if "\nvt " not in text and not text.startswith("vt "):
        return None
    v, vt, faces, fuv = [], [], [], []
    for no, raw in enumerate(text.splitlines(), 1):
        parts = raw.split()
        if not parts:
            continue
        try:
            if parts[0] == "v":
                v.append([float(x) for x in parts[1:4]])
            elif parts[0] == "vt":
                vt.append([float(x) for x in parts[1:3]] + [0.0] * (2 - len(parts[1:3])))
            elif parts[0] == "f":
                idx = [c.split("/") for c in parts[1:]]
                pi = [int(c[0]) for c in idx]
                ti = [int(c[1]) if len(c) > 1 and c[1] else 0 for c in idx]
                pi = [i - 1 if i > 0 else len(v) + i for i in pi]
                ti = [i - 1 if i > 0 else (len(vt) + i if i < 0 else MISSING) for i in ti]
                for k in range(1, len(pi) - 1):
                    faces.append([pi[0], pi[k], pi[k + 1]])
                    fuv.append([ti[0], ti[k], ti[k + 1]])
        except (ValueError, IndexError):
            raise VrlclError(f"obj mesh '{shown}', line {no}: cannot read '{raw.strip()}'",
                             file, line) from None
    vt = np.array(vt, np.float64).reshape(-1, 2)
    fuv = np.array(fuv, np.int64).reshape(-1, 3)
    given = fuv != MISSING
    if np.any(fuv[given] >= len(vt)) or np.any(fuv[given] < 0):
        raise VrlclError(f"obj mesh '{shown}' has vt indices out of range", file, line)
    uv = np.where(given[..., None], vt[np.where(given, fuv, 0)] if len(vt) else 0.0, np.nan)
    return np.array(v, np.float64).reshape(-1, 3), np.array(faces, np.int64).reshape(-1, 3), uv


def load_mesh_file(path, kind, file=None, line=None, display=None, index=0):
    """Read an obj/ply file with trimesh, keeping vertex and face order (multiple OBJ groups are
    concatenated; an OBJ with texture coordinates is read by :func:`read_obj_uv`), or shape
    ``index`` of a Mitsuba serialized file (:mod:`.serialized`). Returns (vertices (n,3) float64,
    faces (m,3) int64, corner uv (m, 3, 2) float64 or None) in object space, the uv as stored.
    ``file``/``line`` locate the XML element for errors; ``display`` is the name shown."""
    shown = display or path
    if not os.path.isfile(path):
        raise VrlclError(f"mesh file '{shown}' not found", file, line)
    uv = None
    obj_uv = read_obj_uv(path, shown, file, line) if kind == "obj" else None
    if obj_uv is not None:
        vertices, faces, uv = obj_uv
    elif kind == "serialized":
        from .serialized import read_serialized
        try:
            vertices, faces, vuv = read_serialized(path, index, shown)
        except VrlclError as e:
            raise VrlclError(e.message, file, line) from None
        uv = None if vuv is None else vuv[faces] if len(faces) and faces.max() < len(vuv) else None
    else:
        try:
            import trimesh
            kwargs = {"maintain_order": True} if kind == "obj" else {}
            mesh = trimesh.load(path, file_type=kind, force="mesh", process=False, **kwargs)
        except Exception as e:  # trimesh raises many different exception types
            raise VrlclError(f"could not read {kind} mesh '{shown}': {e}", file, line) from None
        vertices = np.asarray(getattr(mesh, "vertices", np.zeros((0, 3))), dtype=np.float64)
        faces = np.asarray(getattr(mesh, "faces", np.zeros((0, 3))), dtype=np.int64)
        vuv = getattr(getattr(mesh, "visual", None), "uv", None)
        if vuv is not None and len(vuv) == len(vertices) and faces.ndim == 2 and len(faces) \
                and faces.max() < len(vertices):
            uv = np.asarray(vuv, np.float64)[faces]
    if faces.ndim != 2 or len(faces) == 0 or faces.shape[1] != 3:
        raise VrlclError(f"{kind} mesh '{shown}' contains no triangles", file, line)
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise VrlclError(f"{kind} mesh '{shown}' has face indices out of range", file, line)
    if not np.all(np.isfinite(vertices)):
        raise VrlclError(f"{kind} mesh '{shown}' has NaN or infinite vertex positions", file, line)
    if uv is not None and np.any(np.isinf(np.asarray(uv, np.float32))):
        raise VrlclError(f"{kind} mesh '{shown}' has infinite texture coordinates (or beyond "
                         "float32)", file, line)
    return vertices, faces, uv


def sphere_params(center, radius, to_world, file=None, line=None):
    """World (center, radius, mirrored) of Mitsuba's sphere: to_world · translate(center) ·
    scale(radius). A non-uniform scale or shear is an error (it would be an ellipsoid).
    ``mirrored`` is True when to_world has a negative determinant: Mitsuba 3 (3.9.1) then reports
    inward normals, as if flip_normals were set."""
    m = to_world @ tf.translate(center) @ tf.scale(radius)
    s = tf.uniform_scale(m)
    if s is None:
        raise VrlclError("sphere 'to_world' contains a non-uniform scale (an ellipsoid is not "
                         "supported; use a mesh)", file, line)
    if not s > 0:
        raise VrlclError("sphere radius must be positive", file, line)
    return m[:3, 3].copy(), s, bool(np.linalg.det(m[:3, :3]) < 0)


def disk_params(to_world, flip, file=None, line=None):
    """World (center, axes (2, 3), unit normal) of Mitsuba 3's disk: the unit disk in the XY
    plane, facing +Z, under to_world. The axes u, v are to_world's first two columns, the disk
    the points c + a·u + b·v with a² + b² ≤ 1 (an ellipse when |u| ≠ |v|, as in Mitsuba); the
    normal is to_world's normal transform of +Z, negated by flip_normals (Mitsuba's rule, so a
    mirroring to_world does not flip it). Shear between u, v and the normal is an error, as in
    Mitsuba 3."""
    m = np.asarray(to_world, np.float64)
    u, v = m[:3, 0].copy(), m[:3, 1].copy()
    lu, lv = np.linalg.norm(u), np.linalg.norm(v)
    if not (lu > 0 and lv > 0 and np.isfinite(lu * lv)) or abs(np.linalg.det(m[:3, :3])) < 1e-300:
        raise VrlclError("disk 'to_world' is degenerate (a zero or non-finite axis)", file, line)
    n = np.linalg.inv(m[:3, :3]).T @ np.array([0.0, 0.0, 1.0])
    n /= np.linalg.norm(n)
    if abs(u @ v) / (lu * lv) > 1e-5 or abs(u @ n) / lu > 1e-5:
        raise VrlclError("disk 'to_world' contains shear, which Mitsuba 3's disk does not support",
                         file, line)
    return m[:3, 3].copy(), np.stack([u, v]), -n if flip else n


def cylinder_params(p0, p1, radius, to_world, file=None, line=None):
    """World (p0, axes (3, 3) = (unit axis a, e1, e2), radius, length) of Mitsuba 3's cylinder:
    the open tube to_world · translate(p0) · frame(p1 − p0) · scale(radius, radius, |p1 − p0|) of
    the unit tube around the Z axis from 0 to 1. Shear, unequal scales across the axis and
    mirroring are errors (Mitsuba warns about the first two and renders something else)."""
    p0, p1 = np.asarray(p0, np.float64), np.asarray(p1, np.float64)
    d = p1 - p0
    ln = float(np.linalg.norm(d))
    if not (radius > 0 and ln > 0):
        raise VrlclError("a cylinder needs a positive radius and p0 ≠ p1", file, line)
    z = d / ln
    x, y = tf.coordinate_system(z)
    frame = np.eye(4)
    frame[:3, 0], frame[:3, 1], frame[:3, 2] = x, y, z
    m = np.asarray(to_world, np.float64) @ tf.translate(p0) @ frame @ tf.scale([radius, radius, ln])
    c0, c1, c2 = m[:3, 0], m[:3, 1], m[:3, 2]
    l0, l1, l2 = (float(np.linalg.norm(c)) for c in (c0, c1, c2))
    if not (l0 > 0 and l1 > 0 and l2 > 0 and np.isfinite(l0 * l1 * l2)):
        raise VrlclError("cylinder 'to_world' is degenerate (a zero or non-finite axis)", file, line)
    if max(abs(c0 @ c1) / (l0 * l1), abs(c0 @ c2) / (l0 * l2), abs(c1 @ c2) / (l1 * l2)) > 1e-5:
        raise VrlclError("cylinder 'to_world' contains shear (Mitsuba 3 does not support it)",
                         file, line)
    if abs(l0 - l1) > 1e-5 * max(l0, l1):
        raise VrlclError("cylinder 'to_world' scales unequally across the axis (an elliptic "
                         "tube; Mitsuba 3 does not support it)", file, line)
    if np.linalg.det(m[:3, :3]) < 0:
        raise VrlclError("cylinder 'to_world' mirrors; vrlcl does not read mirrored cylinders "
                         "(use flip_normals for inward normals)", file, line)
    return m[:3, 3].copy(), np.stack([c2 / l2, c0 / l0, c1 / l1]), l0, l2


def cylinder_prism(p0, axes, radius, length, sides=16):
    """(2·sides, 3, 3) triangles of a prism tube that contains the cylinder (circumscribed)."""
    a, e1, e2 = axes
    k = np.arange(sides + 1) * 2 * np.pi / sides
    ring = (radius / np.cos(np.pi / sides)) * (np.cos(k)[:, None] * e1 + np.sin(k)[:, None] * e2)
    lo, hi = p0 + ring, p0 + length * a + ring
    return np.concatenate([np.stack([lo[:-1], lo[1:], hi[1:]], 1),
                           np.stack([lo[:-1], hi[1:], hi[:-1]], 1)])


def disk_polygon(center, axes, sides=16):
    """(sides, 3, 3) triangles of a polygon that contains the disk (circumscribed about it): for
    tests that may err on the side of "the disk is there"."""
    k = np.arange(sides + 1) * 2 * np.pi / sides
    r = 1.0 / np.cos(np.pi / sides)
    ring = center + r * (np.cos(k)[:, None] * axes[0] + np.sin(k)[:, None] * axes[1])
    return np.stack([np.broadcast_to(center, (sides, 3)), ring[:-1], ring[1:]], axis=1)


# --- tiny brute-force intersector (used by the loader's placement warnings) -------------------

def ray_mesh_hits(origin, dirs, vertices, faces, eps=1e-9):
    """Nearest hit of rays (origin, dirs (k,3)) with triangles: returns (t (k,), face index (k,)),
    t = inf where a ray misses. Vectorised over triangles, looped over the few rays."""
    p0 = vertices[faces[:, 0]]
    e1 = vertices[faces[:, 1]] - p0
    e2 = vertices[faces[:, 2]] - p0
    s = origin - p0
    ts = np.full(len(dirs), np.inf)
    idx = np.full(len(dirs), -1, dtype=np.int64)
    for k, d in enumerate(dirs):
        pv = np.cross(d, e2)
        det = np.einsum("ij,ij->i", e1, pv)
        ok = np.abs(det) > eps
        inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
        u = np.einsum("ij,ij->i", s, pv) * inv
        qv = np.cross(s, e1)
        v = (qv @ d) * inv
        t = np.einsum("ij,ij->i", e2, qv) * inv
        hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 1e-7)
        if hit.any():
            t = np.where(hit, t, np.inf)
            j = int(np.argmin(t))
            ts[k], idx[k] = t[j], j
    return ts, idx


def ray_sphere_hits(origin, dirs, center, radius):
    """Nearest positive t of unit-direction rays with a sphere, and whether the hit is on the
    inside (the ray starts inside the sphere)."""
    oc = origin - center
    b = dirs @ oc
    c = oc @ oc - radius * radius
    disc = b * b - c
    sq = np.sqrt(np.maximum(disc, 0.0))
    t0, t1 = -b - sq, -b + sq
    t = np.where(t0 > 1e-7, t0, np.where(t1 > 1e-7, t1, np.inf))
    t = np.where(disc >= 0, t, np.inf)
    return t, np.full(len(dirs), c < 0)


def ray_disk_hits(origin, dirs, center, axes, normal):
    """Positive t of unit-direction rays with a disk (inf where they miss), and whether each hit
    is on the normal's side (the ray arrives against the normal)."""
    dn = dirs @ normal
    with np.errstate(divide="ignore", invalid="ignore"):
        t = ((center - origin) @ normal) / dn
    q = origin + np.where(np.isfinite(t), t, 0.0)[:, None] * dirs - center
    a = q @ axes[0] / (axes[0] @ axes[0])
    b = q @ axes[1] / (axes[1] @ axes[1])
    hit = np.isfinite(t) & (t > 1e-7) & (a * a + b * b <= 1.0)
    return np.where(hit, t, np.inf), dn < 0


def ray_cylinder_hits(origin, dirs, p0, axes, radius, length, flip=False):
    """Nearest positive t of unit-direction rays (origin (3,) or one per ray) with an open
    cylinder (inf where they miss), and whether each hit is on the normal's side (outside, or
    inside when flipped)."""
    a = axes[0]
    op = np.broadcast_to(np.asarray(origin, np.float64) - p0, dirs.shape)
    zo, zd = op @ a, dirs @ a
    oq = op - zo[:, None] * a
    dq = dirs - zd[:, None] * a
    A, B, C = np.sum(dq * dq, 1), np.sum(dq * oq, 1), np.sum(oq * oq, 1) - radius * radius
    disc = B * B - A * C
    with np.errstate(invalid="ignore", divide="ignore"):
        sq = np.sqrt(np.maximum(disc, 0.0))
        ts = np.stack([(-B - sq) / A, (-B + sq) / A])
    z = zo + ts * zd
    ok = (disc >= 0) & (A > 0) & (ts > 1e-7) & (z >= 0) & (z <= length)
    t = np.where(ok[0], ts[0], np.where(ok[1], ts[1], np.inf))
    p = origin + np.where(np.isfinite(t), t, 0.0)[:, None] * dirs - p0
    radial = p - (p @ a)[:, None] * a
    outside = np.sum(radial * dirs, 1) < 0
    return t, outside != flip
