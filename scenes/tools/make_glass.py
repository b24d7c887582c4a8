"""Generate the tumbler and the juice volume of scenes/grapefruit-glass.xml.

Deterministic (no randomness; trimesh only). Writes, next to this folder:
  scenes/meshes/glass.ply  closed, watertight glass: outer bottom, outer wall, rounded rim,
                           inner wall, inner bottom (with a rounded inner corner)
  scenes/meshes/juice.ply  closed liquid volume: the glass cavity shrunk by GAP (an air film)
                           and cut flat at FILL below the rim
Scene units are centimetres, y is up, the glass stands on y = LIFT (just above the floor y = 0),
its axis is the y axis. Both meshes have outward normals (positive volume).

Usage:  python scenes/tools/make_glass.py        (needs numpy and trimesh)
"""
import os

import numpy as np
import trimesh

H = 8.0            # glass height (cm)
R_BOT = 2.75       # outer radius at the bottom
R_TOP = 3.30       # outer radius at the rim
WALL = 0.22        # wall thickness (measured horizontally)
BASE = 0.75        # thickness of the base
FILLET_OUT = 0.25  # outer bottom edge rounding
FILLET_IN = 0.50   # inner bottom corner rounding
FILL = 6.6         # juice level (cm above the glass bottom), 1.4 cm below the rim
GAP = 0.01         # air film between juice and glass (0.1 mm)
LIFT = 0.002       # the glass bottom hovers 20 micrometres above the floor (no coincident faces)
SECTIONS = 144     # segments around the axis

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(os.path.dirname(HERE), "meshes")


def r_out(y):
    return R_BOT + (R_TOP - R_BOT) * y / H


def r_in(y):
    return r_out(y) - WALL


def arc(cx, cy, rad, a0, a1, n):
    a = np.linspace(np.radians(a0), np.radians(a1), n)
    return np.stack([cx + rad * np.cos(a), cy + rad * np.sin(a)], axis=1)


def glass_profile():
    """(r, y) polyline from the axis at the outer bottom, round the rim, to the axis at the
    inner bottom."""
    pts = [[0.0, 0.0], [R_BOT - FILLET_OUT, 0.0]]
    pts += arc(R_BOT - FILLET_OUT, FILLET_OUT, FILLET_OUT, -90, 0, 7)[1:].tolist()
    ys = np.linspace(FILLET_OUT, H - WALL / 2, 12)[1:]
    pts += [[r_out(y), y] for y in ys]
    # rim: half circle of diameter WALL joining outer and inner wall
    cx = 0.5 * (r_out(H - WALL / 2) + r_in(H - WALL / 2))
    pts += arc(cx, H - WALL / 2, WALL / 2, 0, 180, 11)[1:].tolist()
    ys = np.linspace(H - WALL / 2, BASE + FILLET_IN, 12)[1:]
    pts += [[r_in(y), y] for y in ys]
    pts += arc(r_in(BASE + FILLET_IN) - FILLET_IN, BASE + FILLET_IN, FILLET_IN, 0, -90, 10)[1:].tolist()
    pts += [[0.0, BASE]]
    return np.array(pts)


def cavity_samples():
    """Points on the cavity wall (inner bottom, rounded corner, inner wall) with their 2-D normals
    pointing into the cavity: a list of ((r, y), (nr, ny)) from the axis up to the FILL level."""
    out = []
    # inner bottom: flat, normal +y
    xs = np.linspace(0.0, r_in(BASE + FILLET_IN) - FILLET_IN, 4)
    out += [((x, BASE), (0.0, 1.0)) for x in xs]
    cx, cy = r_in(BASE + FILLET_IN) - FILLET_IN, BASE + FILLET_IN
    for a in np.radians(np.linspace(-90, 0, 10))[1:]:
        p = (cx + FILLET_IN * np.cos(a), cy + FILLET_IN * np.sin(a))
        out.append((p, (-np.cos(a), -np.sin(a))))
    # straight tapered wall: inward normal is perpendicular to the wall direction
    d = np.array([R_TOP - R_BOT, H]) / np.hypot(R_TOP - R_BOT, H)
    n = (-d[1], d[0])
    for y in np.linspace(BASE + FILLET_IN, FILL, 10)[1:]:
        out.append(((r_in(y), y), n))
    return out


def juice_profile():
    pts = []
    for (px, py), (nx, ny) in cavity_samples():
        pts.append([px + GAP * nx, py + GAP * ny])
    pts = np.array(pts)
    pts[0, 0] = 0.0                       # stays on the axis
    # the wall points were offset along the normal: put the top one back at the fill level
    top_r = r_in(FILL) - GAP / np.cos(np.arctan2(R_TOP - R_BOT, H))
    pts[-1] = [top_r, FILL]
    pts = np.vstack([pts, [[0.0, FILL]]])
    return pts


def revolve(profile, sections):
    mesh = trimesh.creation.revolve(profile, sections=sections)
    # trimesh revolves about +z: make the axis +y (z -> y, y -> -z)
    rot = trimesh.transformations.rotation_matrix(-np.pi / 2, [1, 0, 0])
    mesh.apply_transform(rot)
    mesh.apply_translation([0.0, LIFT, 0.0])
    mesh.merge_vertices()
    mesh.update_faces(mesh.nondegenerate_faces())
    mesh.remove_unreferenced_vertices()
    if mesh.volume < 0:
        mesh.invert()
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0
    return mesh


def main():
    os.makedirs(OUT, exist_ok=True)
    glass = revolve(glass_profile(), SECTIONS)
    juice = revolve(juice_profile(), SECTIONS)
    for name, m in (("glass", glass), ("juice", juice)):
        path = os.path.join(OUT, name + ".ply")
        with open(path, "wb") as f:
            f.write(trimesh.exchange.ply.export_ply(m, encoding="binary", include_attributes=False))
        print(f"{path}: {len(m.vertices)} vertices, {len(m.faces)} triangles, "
              f"volume {m.volume:.3f} cm^3, bounds {np.round(m.bounds, 4).tolist()}, "
              f"{os.path.getsize(path)} bytes")
    # the juice must lie strictly inside the glass cavity: 2-D distance of the juice profile
    # vertices to the glass profile polyline (the meshes share the same SECTIONS angles)
    print(f"juice profile: min distance to the glass profile {profile_gap():.4f} cm")


def profile_gap():
    g, j = glass_profile(), juice_profile()
    a, b = g[:-1], g[1:]
    ab = b - a
    best = np.inf
    for p in j:
        t = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.einsum("ij,ij->i", ab, ab), 0, 1)
        best = min(best, np.min(np.linalg.norm(a + t[:, None] * ab - p, axis=1)))
    return best


if __name__ == "__main__":
    main()
