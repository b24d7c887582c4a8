"""Regenerate the Mitsuba 3 camera-alignment references camera_ref_{x,y}.exr.

Run it with a Python that has Mitsuba (it is NOT needed by the tests)::

    python3 -m venv /tmp/mi && /tmp/mi/bin/pip install mitsuba numpy OpenEXR
    /tmp/mi/bin/python tests/data/make_camera_reference.py

What was used for the stored files: Mitsuba 3.9.1 (pip wheel, Dr.Jit 1.5.0), variant
``scalar_rgb``, numpy 2.4.6, OpenEXR 3.5.3 (Python binding) to write the EXRs, Python 3.11.

Result (tests/test_camera.py): vrlcl's Camera.basis() reproduces these renders exactly, no hit-mask
differences and depth within 7e-7 relative (float32), for fov_axis x and y.

For each scene (camera_ref_x.xml: 64x48, fov 45 along x, near_clip 0.1, a rolled lookat;
camera_ref_y.xml: 40x56 portrait, fov 38 along y, near_clip 0.05, a to_world built from
rotate/translate; both include camera_ref_geometry.xml) it renders Mitsuba's ``aov`` integrator
(``aovs="dd.y:depth"``, passed to mi.render, so the XML keeps an integrator vrlcl accepts) at
1 sample per pixel. The XML's ``stratified`` sampler with ``jitter=false`` and one sample puts that
sample at the pixel centre, and the ``box`` filter (radius 0.5) gives each pixel exactly its own
sample, so pixel (i, j) holds the depth seen through film position ((i+0.5)/W, (j+0.5)/H).

The script checks both claims before writing: it re-traces every pixel centre with
``sensor.sample_ray`` + ``scene.ray_intersect`` and requires the render to agree.

What Mitsuba's ``depth`` AOV is (checked below, and relied on by tests/test_camera.py): the ray
parameter ``si.t`` of the camera ray, whose direction is unit length but whose origin Mitsuba's
perspective camera moves forward onto the near plane. So

    depth = |hit - camera origin| - near_clip / cos(angle between the ray and the view axis),

0 where the ray misses. (Not the z distance.)

Output: tests/data/camera_ref_x.exr, camera_ref_y.exr, one float32 channel "depth" (H x W),
ZIP-compressed.
"""
import os
import re
import sys

import numpy as np

import mitsuba as mi
import OpenEXR

HERE = os.path.dirname(os.path.abspath(__file__))
SCENES = ("camera_ref_x", "camera_ref_y")


def render_depth(path):
    scene = mi.load_file(path)
    aov = mi.load_dict({"type": "aov", "aovs": "dd.y:depth"})
    img = np.array(mi.render(scene, integrator=aov, spp=1), dtype=np.float64)[..., 0]
    return scene, img


def retrace(scene):
    """Depth through each pixel centre, traced directly; also the distance from the camera."""
    sensor = scene.sensors()[0]
    w, h = sensor.film().size()
    depth = np.zeros((h, w))
    dist = np.zeros((h, w))
    cos = np.zeros((h, w))
    m = np.array(sensor.world_transform().matrix)
    origin, fwd = m[:3, 3], m[:3, 2]
    for j in range(h):
        for i in range(w):
            ray, _ = sensor.sample_ray(0.0, 0.5, [(i + 0.5) / w, (j + 0.5) / h], [0.5, 0.5])
            si = scene.ray_intersect(ray)
            if si.is_valid():
                depth[j, i] = si.t
                dist[j, i] = np.linalg.norm(np.array(si.p) - origin)
                cos[j, i] = np.dot(np.array(ray.d), fwd)
    return depth, dist, cos, sensor


def main():
    mi.set_variant("scalar_rgb")
    for name in SCENES:
        xml = os.path.join(HERE, name + ".xml")
        scene, img = render_depth(xml)
        depth, dist, cos, sensor = retrace(scene)
        hit = depth > 0
        assert np.array_equal(hit, img > 0), f"{name}: render is not sampled at pixel centres"
        err = np.abs(img - depth)[hit] / depth[hit]
        assert err.max() < 1e-5, f"{name}: render differs from centre rays ({err.max():g})"
        near = _near_from_xml(xml)
        expect = dist - near / np.where(hit, cos, 1.0)
        rel = np.abs(expect - img)[hit] / img[hit]
        assert rel.max() < 1e-5, f"{name}: depth is not t from the near plane ({rel.max():g})"
        out = os.path.join(HERE, name + ".exr")
        header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
        data = np.ascontiguousarray(img.astype(np.float32))
        with OpenEXR.File(header, {"depth": data}) as f:   # (File() turns the dict's values
                                                          # into Channel objects in place)
            f.write(out)
        with OpenEXR.File(out) as f:   # round trip
            back = f.channels()["depth"].pixels
        assert back.dtype == np.float32 and np.array_equal(back, data)
        print(f"{out}: {img.shape[1]}x{img.shape[0]}, {hit.sum()} hits, depth "
              f"{img[hit].min():.4f}..{img.max():.4f}, {os.path.getsize(out)} bytes")


def _near_from_xml(xml):
    m = re.search(r'name="near_clip" value="([^"]+)"', open(xml).read())
    return float(m.group(1)) if m else 0.01


if __name__ == "__main__":
    sys.exit(main())
