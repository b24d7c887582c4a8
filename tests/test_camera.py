"""Camera.basis() against Mitsuba 3, pixel for pixel.

tests/data/camera_ref_{x,y}.exr hold Mitsuba's depth AOV through every pixel centre of
camera_ref_{x,y}.xml (made by tests/data/make_camera_reference.py; Mitsuba is not needed here).
We load the same XML with load_scene, build our pixel-centre rays from Camera.basis(), intersect
them with a brute-force numpy tracer and compare the hit mask and depth. Mitsuba's depth is the
ray parameter from the near plane: |hit - origin| - near_clip / cos(ray, view axis).
"""
import os

import numpy as np
import pytest

from vrlcl.scene import load_scene

DATA = os.path.join(os.path.dirname(__file__), "data")


def read_depth(path):
    import OpenEXR
    with OpenEXR.File(path) as f:
        return np.array(f.channels()["depth"].pixels, dtype=np.float64)


def camera_rays(cam, du=0.0, dv=0.0):
    """Unit directions (H, W, 3) through pixel centres (+ an optional offset in pixels)."""
    origin, fwd, right, up = cam.basis()
    w, h = cam.width, cam.height
    u = (np.arange(w) + 0.5 + du) / w
    v = (np.arange(h) + 0.5 + dv) / h
    uu, vv = np.meshgrid(u, v)
    d = fwd + (2 * uu - 1)[..., None] * right + (1 - 2 * vv)[..., None] * up
    return origin, d / np.linalg.norm(d, axis=-1, keepdims=True)


def trace(scene, origin, dirs):
    """Nearest hit distance along unit rays (inf on a miss): triangles and spheres."""
    d = dirs.reshape(-1, 3)
    best = np.full(len(d), np.inf)
    for s in scene.shapes:
        if s.kind == "mesh":
            p0 = s.vertices[s.faces[:, 0]]
            e1 = s.vertices[s.faces[:, 1]] - p0
            e2 = s.vertices[s.faces[:, 2]] - p0
            for k in range(len(p0)):           # few triangles, many rays: loop triangles
                pv = np.cross(d, e2[k])
                det = pv @ e1[k]
                inv = 1.0 / np.where(np.abs(det) > 1e-12, det, np.nan)
                sv = origin - p0[k]
                u = (pv @ sv) * inv
                qv = np.cross(sv, e1[k])
                v = (d @ qv) * inv
                t = (e2[k] @ qv) * inv
                ok = (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)
                best = np.where(ok & (t < best), t, best)
        else:
            oc = origin - s.center
            b = d @ oc
            disc = b * b - (oc @ oc - s.radius ** 2)
            sq = np.sqrt(np.maximum(disc, 0))
            t = np.where(-b - sq > 0, -b - sq, -b + sq)
            ok = (disc >= 0) & (t > 0)
            best = np.where(ok & (t < best), t, best)
    return best.reshape(dirs.shape[:-1])


def mitsuba_depth(scene, du=0.0, dv=0.0):
    cam = scene.camera
    origin, dirs = camera_rays(cam, du, dv)
    t = trace(scene, origin, dirs)
    cos = dirs @ cam.basis()[1] / np.linalg.norm(cam.basis()[1])
    return np.where(np.isfinite(t), t - cam.near_clip / cos, 0.0)


@pytest.mark.parametrize("name", ["camera_ref_x", "camera_ref_y"])
def test_camera_matches_mitsuba(name):
    scene = load_scene(os.path.join(DATA, name + ".xml"))
    ref = read_depth(os.path.join(DATA, name + ".exr"))
    cam = scene.camera
    assert ref.shape == (cam.height, cam.width)
    ours = mitsuba_depth(scene)
    hit_ref, hit = ref > 0, ours > 0
    assert 0.2 < hit_ref.mean() < 0.99          # the reference has hits and misses
    # silhouettes through exact pixel centres: at most one grazing pixel may flip (none did
    # with Mitsuba 3.9.1: the match is exact up to float32, max relative error 7e-7)
    assert (hit != hit_ref).sum() <= 1
    both = hit & hit_ref
    rel = np.abs(ours - ref)[both] / ref[both]
    assert rel.max() < 1e-5


@pytest.mark.parametrize("name", ["camera_ref_x", "camera_ref_y"])
def test_reference_detects_half_pixel_errors(name):
    """The comparison is sensitive: a half-pixel shift (either axis) or a mirrored image fails."""
    scene = load_scene(os.path.join(DATA, name + ".xml"))
    ref = read_depth(os.path.join(DATA, name + ".exr"))
    for du, dv in ((0.5, 0.0), (0.0, 0.5)):
        ours = mitsuba_depth(scene, du, dv)
        both = (ours > 0) & (ref > 0)
        rel = np.abs(ours - ref)[both] / ref[both]
        assert np.median(rel) > 1e-4
    ours = mitsuba_depth(scene)[:, ::-1]
    assert ((ours > 0) != (ref > 0)).sum() > 20


def test_fov_axes_and_aspect():
    """basis() scaling per fov_axis (values Mitsuba uses: tan(fov/2) along the named axis)."""
    from vrlcl.scene.model import Camera
    t = np.tan(np.radians(30) / 2)
    for axis, w, h, tx, ty in [("x", 64, 48, t, t * 48 / 64), ("y", 64, 48, t * 64 / 48, t),
                               ("diagonal", 30, 40, t * 30 / 50, t * 40 / 50),
                               ("smaller", 64, 48, t * 64 / 48, t),
                               ("larger", 64, 48, t, t * 48 / 64)]:
        o, f, r, u = Camera(np.eye(4), 30.0, axis, w, h).basis()
        assert np.allclose([np.linalg.norm(r), np.linalg.norm(u)], [tx, ty])
        assert np.allclose(f, [0, 0, 1]) and np.allclose(r / tx, [-1, 0, 0])
