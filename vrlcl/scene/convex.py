"""Media whose connections need no shadow ray (issue 10): a medium that fills the inside of one
convex shape holding no other geometry. Two points in such a medium see each other through it
alone, so the visibility of a VRL connection between them is 1 and its transmittance is
exp(-σt d) (kernels/geometry/visibility.h, vis_clear_medium).

A medium M qualifies when
  - exactly one shape S names M, on its inside: S's interior with outward normals (Mitsuba 3's
    rule: the interior is the side away from the geometric normal), its exterior with inward ones;
  - S is closed and convex: an analytic sphere, or a watertight convex mesh (trimesh's checks);
  - no other shape meets S's inside: every other triangle, sphere, disk and cylinder (as a
    polygon or prism that contains it) is separated from S by a
    plane (a face plane of S, or a plane tangent to a sphere S); touching counts as separated (a
    segment between two inside points cannot reach a supporting plane), within a margin of
    MARGIN × S's size for rounding;
  - the camera and every point emitter that start in M lie strictly inside S.
Then every eye segment and every VRL in M lies inside S (a path enters M only through S), and
the segment between two of their points lies inside S too (convexity). Every test errs on the
side of "not clear", which costs a shadow ray but never changes the image.
"""
import numpy as np
from numba import njit

MARGIN = 1e-6      # separation margin, relative to S's extent


def clear_media(scene, media):
    """Indices into ``media`` (DeviceScene's medium table order) of the media whose connections
    need no shadow ray."""
    out = []
    for i, m in enumerate(media):
        names = [(s, side) for s in scene.shapes for side in ("interior", "exterior")
                 if getattr(s, side) is m]
        if len(names) != 1:
            continue
        shape, side = names[0]
        region = _convex_region(shape, side)
        if region is None:
            continue
        others = [s for s in scene.shapes if s is not shape]
        starts = ([scene.camera.to_world[:3, 3]] if scene.camera.medium is m else []) + \
                 [e.position for e in scene.point_emitters if e.medium is m]
        if all(region.contains(np.asarray(p, float)) for p in starts) and \
                all(region.separated_from(s) for s in others):
            out.append(i)
    return out


def _convex_region(shape, side):
    """The convex region on ``side`` of ``shape``, or None where that side is not the inside of a
    closed convex shape."""
    if shape.kind == "sphere":
        outward = not shape.flip_normals
        if (side == "interior") != outward:
            return None
        return _Ball(np.asarray(shape.center, float), abs(float(shape.radius)))
    if shape.kind != "mesh" or shape.faces is None or len(shape.faces) < 4:
        return None
    import trimesh
    faces = np.asarray(shape.faces, np.int64)
    if shape.flip_normals:
        faces = faces[:, [0, 2, 1]]
    mesh = trimesh.Trimesh(np.asarray(shape.vertices, float), faces, process=True)
    if not (mesh.is_watertight and mesh.is_winding_consistent):
        return None
    outward = mesh.volume > 0
    if (side == "interior") != outward:
        return None
    if not outward:
        mesh.invert()                                       # outward normals from here on
    if not mesh.is_convex:
        return None
    n = mesh.face_normals                                   # unit, pointing out of the region
    keep = np.linalg.norm(n, axis=1) > 0.5                  # drop degenerate faces
    n = n[keep]
    d = np.einsum("ij,ij->i", n, mesh.triangles[keep, 0])
    # one plane per facet is enough: coplanar faces give the same test
    key = np.round(np.column_stack([n, d]) * 1e9)
    _, first = np.unique(key, axis=0, return_index=True)
    return _Polytope(n[first], d[first], mesh.extents.max())


class _Ball:
    def __init__(self, c, r):
        self.c, self.r = c, r
        self.eps = MARGIN * max(r, 1e-12)

    def contains(self, p):
        return np.linalg.norm(p - self.c) < self.r - self.eps

    def separated_from(self, shape):
        if shape.kind == "sphere":
            c, r = np.asarray(shape.center, float), abs(float(shape.radius))
            dist = np.linalg.norm(c - self.c)
            # disjoint, or the ball lies inside the other sphere (its surface is all outside)
            return dist >= self.r + r - self.eps or dist + self.r <= r + self.eps
        tris = _triangles(shape) - self.c                  # (T, 3, 3), centred
        if len(tris) == 0:
            return True
        # candidate separating directions: the triangle's normal (towards it), its centroid and
        # its vertices, each as seen from the centre; separated if all three vertices lie
        # beyond the tangent plane with that normal
        nrm = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
        nrm *= np.sign(np.einsum("ij,ij->i", nrm, tris[:, 0]))[:, None]
        axes = np.stack([nrm, tris.mean(1), tris[:, 0], tris[:, 1], tris[:, 2]], axis=1)
        ln = np.linalg.norm(axes, axis=2, keepdims=True)
        axes = np.where(ln > 0, axes / np.where(ln > 0, ln, 1), 0)
        proj = np.einsum("tav,tkv->tak", axes, tris).min(2)          # (T, 5)
        return bool(np.all(proj.max(1) >= self.r - self.eps))


class _Polytope:
    """{p : n_f·p < d_f for every face f}: a convex mesh's inside, n_f unit outward normals."""

    def __init__(self, n, d, extent):
        self.n, self.d = n, d
        self.eps = MARGIN * max(float(extent), 1e-12)

    def contains(self, p):
        return bool(np.all(self.n @ p - self.d < -self.eps))

    def separated_from(self, shape):
        if shape.kind == "sphere":
            c, r = np.asarray(shape.center, float), abs(float(shape.radius))
            return bool(np.any(self.n @ c - self.d >= r - self.eps))
        return _all_separated(_triangles(shape), self.n, self.d, self.eps)


@njit(cache=True)
def _all_separated(tris, n, d, eps):
    """Whether every triangle has all three vertices beyond (or on) one of the planes n·p = d.
    Neighbouring triangles tend to share their separating plane, so each search starts from the
    last one found: about one plane test per triangle."""
    F = len(d)
    last = 0
    for t in range(len(tris)):
        found = False
        for k in range(F):
            f = (last + k) % F
            ok = True
            for v in range(3):
                s = n[f, 0] * tris[t, v, 0] + n[f, 1] * tris[t, v, 1] + n[f, 2] * tris[t, v, 2] - d[f]
                if s < -eps:
                    ok = False
                    break
            if ok:
                last = f
                found = True
                break
        if not found:
            return False
    return True


def _triangles(shape):
    """A mesh's triangles; a disk's or a cylinder's those of a polygon or prism that contains it
    (erring towards "not clear")."""
    from .shapes import cylinder_prism, disk_polygon
    if shape.kind == "disk":
        return disk_polygon(np.asarray(shape.center, float), np.asarray(shape.axes, float))
    if shape.kind == "cylinder":
        return cylinder_prism(np.asarray(shape.center, float), np.asarray(shape.axes, float),
                              float(shape.radius), float(shape.length))
    if shape.faces is None or len(shape.faces) == 0:
        return np.zeros((0, 3, 3))
    return np.asarray(shape.vertices, float)[np.asarray(shape.faces, np.int64)]
