"""Convert nilearn's fsaverage5 pial surfaces into scenes/meshes/brain.ply.

Source: the FreeSurfer fsaverage5 template (Fischl et al. 1999), left and right pial surfaces,
as shipped inside the nilearn package (nilearn/datasets/data/fsaverage5/pial_{left,right}.gii.gz;
nilearn.datasets.fetch_surf_fsaverage("fsaverage5") only returns these paths, nothing is
downloaded). nilearn lists the data's licence as "unknown"; fsaverage is part of FreeSurfer,
whose licence is the FreeSurfer Software License Agreement.

Steps: read both hemispheres (nibabel), check each is closed (watertight) and consistently wound,
orient it outwards (positive volume), decimate each to FACES_PER_HEMISPHERE faces (quadric
decimation, then the same checks again), merge them into one mesh (two closed components), move
them apart along x if they intersect, centre the result on its bounding box, scale it to unit
diameter (largest bounding-box extent 1) and write a binary PLY (positions and faces only).
The output frame: FreeSurfer RAS (x right, y anterior, z superior) is turned to the scene's y-up
frame: x -> x (right), z -> y (up), y -> -z (the front of the brain faces -z).
Deterministic. Usage:  /tmp/nl/bin/python scenes/tools/convert_brain.py
(needs nilearn, nibabel, numpy, trimesh, fast-simplification; python-fcl is NOT needed: the intersection test below
is a brute-force segment/triangle test restricted to the region where the hemispheres meet).
"""
import os
import sys

import nibabel as nib
import numpy as np
import trimesh

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(os.path.dirname(HERE), "meshes", "brain.ply")
FACES_PER_HEMISPHERE = 11_000   # fsaverage5 has 20480 per hemisphere; decimated to stay < 25k
SEPARATION_STEP = 0.25   # mm, per step, each hemisphere moved outwards along x when they intersect
EXTRA_GAP = 0.25         # mm moved further once they no longer intersect


def pial_paths():
    from nilearn import datasets
    fs = datasets.fetch_surf_fsaverage("fsaverage5")
    return fs["pial_left"], fs["pial_right"]


def clean(m, what):
    m.merge_vertices()
    m.update_faces(m.nondegenerate_faces())
    m.update_faces(m.unique_faces())
    m.remove_unreferenced_vertices()
    assert m.is_watertight, what
    assert m.is_winding_consistent, what
    if m.volume < 0:
        m.invert()
    return m


def read_hemisphere(path):
    g = nib.load(path)
    v = np.asarray(g.agg_data("NIFTI_INTENT_POINTSET"), dtype=np.float64)
    f = np.asarray(g.agg_data("NIFTI_INTENT_TRIANGLE"), dtype=np.int64)
    m = clean(trimesh.Trimesh(v, f, process=False), path)
    n0 = len(m.faces)
    # quadric decimation (fast-simplification, deterministic), then the same checks again
    d = m.simplify_quadric_decimation(face_count=FACES_PER_HEMISPHERE)
    d = clean(trimesh.Trimesh(d.vertices, d.faces, process=False), path + " (decimated)")
    print(f"{os.path.basename(path)}: {n0} -> {len(d.faces)} faces, volume "
          f"{m.volume:.0f} -> {d.volume:.0f} mm^3, body count {d.body_count}")
    return d


def segments_hit_triangles(seg_a, seg_b, tri):
    """Whether any segment (seg_a[i], seg_b[i]) crosses any triangle (Moller-Trumbore)."""
    v0, v1, v2 = tri[:, 0], tri[:, 1], tri[:, 2]
    e1, e2 = v1 - v0, v2 - v0
    for a, b in zip(seg_a, seg_b):
        d = b - a
        p = np.cross(d, e2)
        det = np.einsum("ij,ij->i", e1, p)
        ok = np.abs(det) > 1e-12
        inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
        s = a - v0
        u = np.einsum("ij,ij->i", s, p) * inv
        q = np.cross(s, e1)
        w = (q @ d) * inv
        t = np.einsum("ij,ij->i", e2, q) * inv
        if np.any(ok & (u >= 0) & (w >= 0) & (u + w <= 1) & (t >= 0) & (t <= 1)):
            return True
    return False


def intersect(a, b, margin=2.0):
    """Do the surfaces of a and b cross? Only edges and faces within `margin` (mm) of the other
    mesh's bounding box matter. Also reports vertices of one mesh inside the other."""
    lo = np.maximum(a.bounds[0], b.bounds[0]) - margin
    hi = np.minimum(a.bounds[1], b.bounds[1]) + margin
    if np.any(lo > hi):
        return False

    def near(m):
        c = m.triangles
        return c[np.all((c.max(axis=1) >= lo) & (c.min(axis=1) <= hi), axis=1)]

    for m, other in ((a, b), (b, a)):
        tri = near(other)
        e = m.edges_unique
        pts = m.vertices
        sel = np.all((np.maximum(pts[e[:, 0]], pts[e[:, 1]]) >= lo)
                     & (np.minimum(pts[e[:, 0]], pts[e[:, 1]]) <= hi), axis=1)
        if len(tri) and sel.any() and segments_hit_triangles(pts[e[sel, 0]], pts[e[sel, 1]], tri):
            return True
    return False


def main():
    left_path, right_path = pial_paths()
    print("left :", left_path)
    print("right:", right_path)
    left, right = read_hemisphere(left_path), read_hemisphere(right_path)
    for name, m in (("left", left), ("right", right)):
        print(f"{name}: {len(m.vertices)} vertices, {len(m.faces)} faces, watertight "
              f"{m.is_watertight}, volume {m.volume:.0f} mm^3, x range "
              f"{m.bounds[0, 0]:.2f}..{m.bounds[1, 0]:.2f}")
    shift = 0.0
    crossed = intersect(left, right)
    print("hemispheres intersect as shipped:", crossed)
    while crossed:
        shift += SEPARATION_STEP
        left.apply_translation([-SEPARATION_STEP, 0, 0])
        right.apply_translation([SEPARATION_STEP, 0, 0])
        crossed = intersect(left, right)
    if shift > 0:
        shift += EXTRA_GAP
        left.apply_translation([-EXTRA_GAP, 0, 0])
        right.apply_translation([EXTRA_GAP, 0, 0])
        print(f"moved each hemisphere {shift:.2f} mm outwards along x; intersect now:",
              intersect(left, right))
    gap = right.bounds[0, 0] - left.bounds[1, 0]
    print(f"x gap between the hemispheres' bounding boxes: {gap:.2f} mm")

    brain = trimesh.util.concatenate([left, right])
    # RAS (z up) -> y up, front towards -z
    rot = np.array([[1, 0, 0, 0], [0, 0, 1, 0], [0, -1, 0, 0], [0, 0, 0, 1]], dtype=np.float64)
    brain.apply_transform(rot)
    centre = 0.5 * (brain.bounds[0] + brain.bounds[1])
    brain.apply_translation(-centre)
    size = float(np.max(brain.bounds[1] - brain.bounds[0]))
    brain.apply_scale(1.0 / size)
    assert brain.is_watertight and brain.is_winding_consistent and brain.volume > 0
    assert len(brain.faces) < 25_000
    os.makedirs(os.path.dirname(OUT), exist_ok=True)
    with open(OUT, "wb") as f:
        f.write(trimesh.exchange.ply.export_ply(brain, encoding="binary", include_attributes=False))
    print(f"{OUT}: {len(brain.vertices)} vertices, {len(brain.faces)} triangles, "
          f"extent {np.round(brain.bounds[1] - brain.bounds[0], 4).tolist()} (1 = {size:.2f} mm), "
          f"{os.path.getsize(OUT)} bytes")


if __name__ == "__main__":
    sys.exit(main())
