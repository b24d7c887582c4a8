"""The paper's glass-of-grapefruit-juice and marble-brain scenes (scenes/grapefruit-glass.xml,
scenes/brain-marble.xml): they load, carry the paper's media, their meshes are closed with
outward normals and bound the media as interiors, the camera looks into the medium, and a tiny
adaptive VRL render gives a finite, non-zero image."""
import os

import numpy as np
import pytest
import trimesh

import vrlcl
from vrlcl.scene import shapes as shp
from vrlcl.scene.xml import medium_at

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCENES = os.path.join(ROOT, "scenes")

# (file, small overrides, medium id, medium shape id, other closed shapes, paper sigma_s, sigma_a)
CASES = {
    "glass": ("grapefruit-glass.xml", {"res": "16", "h": "16"}, "juice", "juice-volume",
              ("glass-mesh",), (0.45, 0.32, 0.23), (0.41, 0.95, 4.73)),
    "brain": ("brain-marble.xml", {"res": "16"}, "marble", "brain", (),
              (10.1, 13.1, 15.0), (10.5e-3, 20.5e-3, 35.5e-3)),
}


@pytest.fixture(scope="module", params=sorted(CASES))
def case(request):
    fn, over, mid, sid, others, ss, sa = CASES[request.param]
    scene = vrlcl.load_scene(os.path.join(SCENES, fn), over)
    return dict(name=request.param, scene=scene, medium=mid, shape=sid, others=others,
                sigma_s=np.array(ss), sigma_a=np.array(sa))


def _shape(scene, sid):
    (s,) = [s for s in scene.shapes if s.id == sid]
    return s


def test_loads_with_small_resolution(case):
    cam = case["scene"].camera
    assert (cam.width, cam.height) == (16, 16)
    assert case["scene"].max_depth == -1


def test_full_resolution_defaults():
    g = vrlcl.load_scene(os.path.join(SCENES, "grapefruit-glass.xml"))
    assert (g.camera.width, g.camera.height) == (240, 360)
    b = vrlcl.load_scene(os.path.join(SCENES, "brain-marble.xml"))
    assert (b.camera.width, b.camera.height) == (256, 256)


def test_media_are_the_papers(case):
    (m,) = case["scene"].media
    assert m.id == case["medium"]
    assert m.phase == "isotropic"
    np.testing.assert_allclose(m.sigma_s, case["sigma_s"], rtol=1e-6, atol=0)
    np.testing.assert_allclose(m.sigma_a, case["sigma_a"], rtol=1e-6, atol=0)


def test_meshes_are_closed_with_outward_normals(case):
    scene = case["scene"]
    for sid in (case["shape"],) + case["others"]:
        s = _shape(scene, sid)
        m = trimesh.Trimesh(s.vertices, s.faces, process=False)
        assert m.is_watertight, sid
        assert m.is_winding_consistent, sid
        for body in m.split(only_watertight=False):
            assert body.is_watertight and body.volume > 0, sid   # outward normals
    # sizes: glass about 8 cm tall, brain unit diameter
    s = _shape(scene, case["shape"])
    ext = s.vertices.max(axis=0) - s.vertices.min(axis=0)
    if case["name"] == "brain":
        assert abs(ext.max() - 1.0) < 1e-6
    else:
        glass = _shape(scene, "glass-mesh")
        gext = glass.vertices.max(axis=0) - glass.vertices.min(axis=0)
        assert abs(gext[1] - 8.0) < 1e-6
        assert s.vertices[:, 1].max() < glass.vertices[:, 1].max() - 1.0   # below the rim


def test_medium_is_the_interior_of_its_closed_shape(case):
    scene = case["scene"]
    s = _shape(scene, case["shape"])
    assert s.interior is not None and s.interior.id == case["medium"]
    assert s.exterior is None
    assert s.bsdf.type == "dielectric"
    ior = 1.33 if case["name"] == "glass" else 1.5
    assert (s.bsdf.int_ior, s.bsdf.ext_ior) == (ior, 1.0)
    # every other shape bounds no medium (the glass is clear, floor and light are in vacuum)
    for o in scene.shapes:
        if o is not s:
            assert o.interior is None and o.exterior is None, o.id
    assert scene.camera.medium is None
    # a point just below the topmost face is inside the medium
    n = shp.face_normals(s.vertices, s.faces)
    c = s.vertices[s.faces].mean(axis=1)
    k = int(np.argmax(c[:, 1]))
    med, _, confident = medium_at(scene, c[k] - 0.01 * n[k])
    assert confident and med is s.interior


def test_central_camera_ray_enters_the_medium(case):
    scene = case["scene"]
    s = _shape(scene, case["shape"])
    o, fwd, right, up = scene.camera.basis()
    d = fwd + 0.0 * right + 0.0 * up                    # image centre, (u, v) = (0.5, 0.5)
    d = d / np.linalg.norm(d)
    t, f = shp.ray_mesh_hits(o, d[None], s.vertices, s.faces)
    assert np.isfinite(t[0])
    n = shp.face_normals(s.vertices, s.faces[f])[0]
    assert np.dot(d, n) < 0                             # arrives on the normal side: enters
    med, _, confident = medium_at(scene, o + (t[0] + 1e-3) * d)
    assert confident and med is s.interior


def test_tiny_adaptive_vrl_render_is_finite_and_nonzero(case):
    r = vrlcl.Renderer(case["scene"], vrlcl.Settings(method="adaptive", vrls=50,
                                                     components=("vrl",)))
    r.run(passes=2, progress=False)
    img = r.film.mean("vrl")
    assert img.shape == (16, 16, 3)
    assert np.all(np.isfinite(img))
    assert img.sum() > 0
    assert r.nonfinite_paths == 0
