"""The placement check: which medium a point lies in (:func:`medium_at`), judged from the
surfaces around it, and the warnings for a camera or point emitter that seems to sit in a medium
it does not name."""
import numpy as np

from .. import shapes as shp
from .report import fmt, warn


def _directions():
    d = []
    for x in (-1, 0, 1):
        for y in (-1, 0, 1):
            for z in (-1, 0, 1):
                if (x, y, z) != (0, 0, 0):
                    d.append((x + 0.0123 * (y + 2), y + 0.0171 * (z + 2), z + 0.0097 * (x + 2)))
    d = np.array(d)
    return d / np.linalg.norm(d, axis=1, keepdims=True)


_DIRS = _directions()
_MAX_CHECK_TRIANGLES = 200_000


def medium_at(scene, point, dirs=None):
    """The medium a point lies in, judged from the surfaces around it that name media.

    Casts a few rays and, for each, takes the nearest surface that names an interior or exterior
    medium (surfaces naming none do not change the medium, as in Mitsuba): arriving on the normal
    side means the point is in that surface's ``exterior``, else in its ``interior``. Returns
    ``(medium, shape, confident)``; ``medium`` is None for vacuum, ``shape`` the surface that
    decided, ``confident`` False when too few rays hit or they disagree (then ``medium`` is the
    majority answer, or None when nothing was hit). Cost: brute force, a few rays per triangle
    of the medium-naming shapes; skipped (confident False) above 200k triangles.
    """
    dirs = _DIRS if dirs is None else dirs
    point = np.asarray(point, dtype=np.float64)
    cand = [s for s in scene.shapes if s.interior is not None or s.exterior is not None]
    if not cand or sum(s.num_triangles for s in cand) > _MAX_CHECK_TRIANGLES:
        return None, None, False
    best = np.full(len(dirs), np.inf)
    side = [None] * len(dirs)
    for s in cand:
        if s.kind == "mesh":
            t, f = shp.ray_mesh_hits(point, dirs, s.vertices, s.faces)
            n = shp.face_normals(s.vertices, s.faces[np.maximum(f, 0)])
            normal_side = np.einsum("ij,ij->i", dirs, n) < 0
        elif s.kind == "disk":
            t, normal_side = shp.ray_disk_hits(point, dirs, s.center, s.axes, s.normal)
        elif s.kind == "cylinder":
            t, normal_side = shp.ray_cylinder_hits(point, dirs, s.center, s.axes, s.radius,
                                                   s.length, s.flip_normals)
        else:
            t, inside = shp.ray_sphere_hits(point, dirs, s.center, s.radius)
            normal_side = ~inside if not s.flip_normals else inside
        for k in np.nonzero(t < best)[0]:
            best[k] = t[k]
            side[k] = (s.exterior if normal_side[k] else s.interior, s)
    hits = [x for x in side if x is not None]
    if not hits:
        return None, None, False
    votes = {}
    for med, s in hits:
        votes.setdefault(id(med), [med, s, 0])[2] += 1
    med, s, n = max(votes.values(), key=lambda v: v[2])
    confident = len(hits) * 2 >= len(dirs) and n >= 0.75 * len(hits)
    return med, s, confident


def _mname(m):
    if m is None:
        return "no medium"
    return f"medium '{m.id}'" if m.id else f"the medium defined at {m.source[0]}:{m.source[1]}"


def check_placement(scene):
    """Warn (:class:`SceneWarning`, from the caller of :func:`load_scene`) about each camera or
    point emitter that :func:`medium_at` confidently puts in a medium other than the one it
    names."""
    items = [("the camera", scene.camera.to_world[:3, 3], scene.camera.medium, scene.camera.source,
              "<sensor>")]
    items += [("the point emitter", e.position, e.medium, e.source, "<emitter>")
              for e in scene.point_emitters]
    for what, pos, attached, src, tag in items:
        med, shape, confident = medium_at(scene, pos)
        if not confident or med is attached:
            continue
        by = f"the surface at {shape.source[0]}:{shape.source[1]}"
        if attached is None:
            msg = (f"{what} at ({fmt(pos)}) appears to be inside {_mname(med)} (going by "
                   f"{by}) but names no medium, so Mitsuba renders it black; nest "
                   f"<ref id=\"{med.id or '...'}\"/> in its {tag}")
        elif med is None:
            msg = (f"{what} names {_mname(attached)} but {by} puts it outside any medium; "
                   "check which side the surfaces name (exterior is the side the normal points "
                   "to)")
        else:
            msg = (f"{what} names {_mname(attached)} but appears to be inside {_mname(med)} "
                   f"(going by {by})")
        warn(msg, src[0], src[1], stacklevel=3)
