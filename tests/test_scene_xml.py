"""The Mitsuba 3 XML loader: good files load to the right model, bad files give one VrlclError that
names the file and the offending line."""
import os
import warnings

import numpy as np
import pytest

from vrlcl.errors import VrlclError
from vrlcl.scene import IOR_TABLE, SceneWarning, load_scene, medium_at
from vrlcl.scene import shapes as shp
from vrlcl.scene import transform as tf

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DEFAULT_SCENE = os.path.join(ROOT, "scenes", "cornell-fog.xml")
SENSOR = '  <sensor type="perspective"/>\n'
MARK = "<!--X-->"


def scene_text(body, sensor=True):
    return ('<?xml version="1.0"?>\n<scene version="3.0.0">\n' + body.strip("\n") + "\n"
            + (SENSOR if sensor else "") + "</scene>\n")


def write(tmp_path, text, name="scene.xml"):
    p = tmp_path / name
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(text)
    return p


def load(tmp_path, body, defines=None, sensor=True, name="scene.xml"):
    with warnings.catch_warnings():
        warnings.simplefilter("error", SceneWarning)
        return load_scene(str(write(tmp_path, scene_text(body, sensor), name)), defines)


def marked_line(text):
    lines = [i + 1 for i, line in enumerate(text.splitlines()) if MARK in line]
    assert len(lines) == 1, "mark exactly one line with <!--X-->"
    return lines[0]


def expect_error(tmp_path, body, match, defines=None, sensor=True, raw=False, file=None):
    """Load ``body`` and check the error: message contains ``match``, file and line are those of
    the line marked <!--X--> (in ``file``, a {name: text} of extra files, if it is marked there)."""
    text = body if raw else scene_text(body, sensor)
    path = write(tmp_path, text)
    where, line = str(path), None
    for name, t in (file or {}).items():
        q = write(tmp_path, t, name)
        if MARK in t:
            where, line = str(q), marked_line(t)
    if line is None:
        line = marked_line(text) if MARK in text else None
    with pytest.raises(VrlclError) as e:
        load_scene(str(path), defines)
    err = e.value
    assert match in err.message, str(err)
    assert err.file == where, str(err)
    assert err.line == line, str(err)
    if line is not None:
        assert str(err).startswith(f"{where}:{line}: ")
    return err


# --- property types and transforms ------------------------------------------------------------

def test_property_types(tmp_path):
    # (a sensor with string/float/integer/transform properties)
    s = load(tmp_path, """
  <integrator type="volpath">
    <integer name="max_depth" value="7"/>
    <integer name="rr_depth" value="3"/>
  </integrator>
  <shape type="rectangle">
    <boolean name="flip_normals" value="TRUE"/>
    <bsdf type="diffuse"><rgb name="reflectance" value="0.1, 0.2 0.3"/></bsdf>
  </shape>
  <shape type="sphere">
    <point name="center" x="1" y="0" z="3"/>
    <float name="radius" value="2.5e-1"/>
    <bsdf type="diffuse"><spectrum name="reflectance" value="0.25"/></bsdf>
  </shape>
  <shape type="cube"><bsdf type="diffuse"><rgb name="reflectance" value="0.4"/></bsdf></shape>
  <emitter type="point">
    <vector name="position" value="1, 2, 3"/>
    <integer name="intensity" value="5"/>
  </emitter>
  <sensor type="perspective">
    <float name="fov" value="30"/>
    <string name="fov_axis" value="Y"/>
    <float name="near_clip" value="0.5"/>
    <float name="far_clip" value="100"/>
    <transform name="to_world"><translate x="1"/></transform>
    <sampler type="independent"><integer name="sample_count" value="9"/></sampler>
    <film type="hdrfilm">
      <integer name="width" value="33"/><integer name="height" value="17"/>
      <string name="pixel_format" value="rgb"/>
      <rfilter type="gaussian"/>
    </film>
  </sensor>
""", sensor=False)
    assert s.max_depth == 7 and s.rr_depth == 3 and s.sample_count == 9
    rect, sph, cube = s.shapes
    assert np.allclose(rect.bsdf.reflectance, [0.1, 0.2, 0.3])
    assert np.allclose(shp.face_normals(rect.vertices, rect.faces), [[0, 0, -4]] * 2)  # flipped
    assert sph.kind == "sphere" and np.allclose(sph.center, [1, 0, 3]) and sph.radius == 0.25
    assert np.allclose(sph.bsdf.reflectance, 0.25) and np.allclose(cube.bsdf.reflectance, 0.4)
    pe = s.point_emitters[0]
    assert np.allclose(pe.position, [1, 2, 3]) and np.allclose(pe.intensity, 5)
    c = s.camera
    assert (c.fov, c.fov_axis, c.near_clip, c.width, c.height) == (30.0, "y", 0.5, 33, 17)
    assert np.allclose(c.to_world[:3, 3], [1, 0, 0])


def test_defaults(tmp_path):
    s = load(tmp_path, """
  <shape type="rectangle"/>
  <shape type="rectangle"><emitter type="area"/></shape>
  <shape type="sphere"><bsdf type="dielectric"/></shape>
  <shape type="cube"><bsdf type="conductor"/></shape>
  <medium type="homogeneous" id="m"/>
  <medium type="homogeneous" id="h"><phase type="hg"/></medium>
  <emitter type="point"/>
""")
    plain, emitting, glass, mirror = s.shapes
    assert plain.bsdf.type == "diffuse" and np.allclose(plain.bsdf.reflectance, 0.5)
    assert emitting.bsdf.type == "diffuse" and np.allclose(emitting.bsdf.reflectance, 0.0)
    assert np.allclose(emitting.emitter.radiance, 1.0)
    assert glass.bsdf.int_ior == 1.5046 and glass.bsdf.ext_ior == 1.000277
    assert mirror.bsdf.type == "conductor" and np.allclose(mirror.bsdf.reflectance, 1.0)
    assert glass.center.tolist() == [0, 0, 0] and glass.radius == 1.0
    assert np.allclose(s.point_emitters[0].position, 0) and s.point_emitters[0].medium is None
    cam = s.camera
    assert (cam.width, cam.height, cam.near_clip, cam.fov_axis) == (768, 576, 0.01, "diagonal")
    assert abs(cam.fov - np.degrees(2 * np.arctan(np.hypot(36, 24) / 100))) < 1e-9  # 50 mm
    assert s.max_depth == -1 and s.rr_depth == 5 and s.sample_count is None
    assert s.media == []            # media nobody names are not part of the scene


def test_medium_values(tmp_path):
    s = load(tmp_path, """
  <medium type="homogeneous" id="a">
    <rgb name="sigma_t" value="0.1, 0.2, 0.3"/><float name="albedo" value="0.5"/>
    <integer name="scale" value="20"/><boolean name="sample_emitters" value="false"/>
  </medium>
  <medium type="homogeneous" id="b">
    <float name="sigma_t" value="2.2"/><rgb name="albedo" value="0.9, 1, 0"/>
    <phase type="hg"><float name="g" value="-0.3"/></phase>
  </medium>
  <shape type="sphere">
    <point name="center" value="0, 0, -5"/>
    <ref name="interior" id="a"/><ref name="exterior" id="b"/>
  </shape>
""")
    a, b = s.shapes[0].interior, s.shapes[0].exterior
    assert np.allclose(a.sigma_t, [2, 4, 6]) and np.allclose(a.albedo, 0.5)
    assert a.phase == "isotropic" and a.g == 0.0 and a.id == "a"
    assert b.phase == "hg" and b.g == -0.3 and np.allclose(b.sigma_s, [1.98, 2.2, 0])
    assert s.media == [a, b]


def test_hg_default_g(tmp_path):
    s = load(tmp_path, """
  <shape type="sphere">
    <point name="center" value="0, 0, -5"/>
    <medium type="homogeneous" name="interior"><phase type="hg"/></medium>
  </shape>
""")
    assert s.shapes[0].interior.g == 0.8 and s.shapes[0].exterior is None


def test_transform_order(tmp_path):
    s = load(tmp_path, """
  <shape type="cube">
    <transform name="to_world">
      <translate x="1" y="2" z="3"/>
      <rotate y="1" angle="90"/>
      <scale x="2" y="3"/>
      <matrix value="1 0 0 0.5  0 1 0 0  0 0 1 0  0 0 0 1"/>
      <rotate value="0 0 1" angle="30"/>
      <scale value="0.5"/>
    </transform>
  </shape>
""")
    T = np.eye(4); T[:3, 3] = [1, 2, 3]
    Ry = np.array([[0, 0, 1, 0], [0, 1, 0, 0], [-1, 0, 0, 0], [0, 0, 0, 1.0]])
    S = np.diag([2, 3, 1, 1.0])
    M = np.eye(4); M[0, 3] = 0.5
    c, si = np.cos(np.radians(30)), np.sin(np.radians(30))
    Rz = np.array([[c, -si, 0, 0], [si, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])
    H = np.diag([0.5, 0.5, 0.5, 1])
    expect = H @ Rz @ M @ S @ Ry @ T        # each operation left-multiplied, document order
    assert np.allclose(s.shapes[0].vertices, tf.transform_points(expect, shp.CUBE_VERTICES))


def test_lookat_and_matrix(tmp_path):
    s = load(tmp_path, """
  <sensor type="perspective">
    <transform name="to_world">
      <lookat origin="1, 1, 1" target="1, 1, 3" up="0, 1, 0"/>
      <translate value="0 0 1"/>
    </transform>
  </sensor>
""", sensor=False)
    m = s.camera.to_world
    # Mitsuba: columns (left = up x dir, up, dir, origin); translate is applied after
    assert np.allclose(m, [[1, 0, 0, 1], [0, 1, 0, 1], [0, 0, 1, 2], [0, 0, 0, 1]])


def test_rotate_axis_not_normalised_like_mitsuba(tmp_path):
    """Mitsuba 3.9.1 gives this matrix for <rotate x="1" y="1" angle="40"/> (it does not
    normalise the axis); vrlcl reproduces it and warns."""
    with pytest.warns(SceneWarning, match="does not normalise"):
        s = load_scene(str(write(tmp_path, scene_text("""
  <shape type="cube">
    <transform name="to_world"><rotate x="1" y="1" angle="40"/></transform>
  </shape>"""))))
    mitsuba = np.array([[1.0, 0.23395556, 0.6427876], [0.23395556, 1.0, -0.6427876],
                        [-0.6427876, 0.6427876, 0.76604444]])
    expect = np.eye(4); expect[:3, :3] = mitsuba
    assert np.allclose(s.shapes[0].vertices, tf.transform_points(expect, shp.CUBE_VERTICES),
                       atol=1e-6)


def test_rectangle_and_cube_orientation(tmp_path):
    s = load(tmp_path, """
  <shape type="rectangle"/>
  <shape type="rectangle">
    <transform name="to_world"><scale x="-1"/></transform>
  </shape>
  <shape type="cube"><transform name="to_world"><translate x="5"/></transform></shape>
  <shape type="cube"><boolean name="flip_normals" value="true"/></shape>
""")
    r, mirrored, cube, flipped = s.shapes
    assert np.allclose(r.vertices.min(0), [-1, -1, 0]) and np.allclose(r.vertices.max(0), [1, 1, 0])
    n = shp.face_normals(r.vertices, r.faces)
    assert np.all(n[:, 2] > 0) and np.all(n[:, :2] == 0)
    # Mitsuba 3.9.1's rectangle is a mesh: a mirroring to_world turns its normal (to -z)
    assert np.all(shp.face_normals(mirrored.vertices, mirrored.faces)[:, 2] < 0)
    for c, sign in ((cube, 1), (flipped, -1)):
        n = shp.face_normals(c.vertices, c.faces)
        out = c.vertices[c.faces].mean(1) - c.vertices.mean(0)
        assert c.num_triangles == 12 and np.all(sign * np.einsum("ij,ij->i", n, out) > 0)
    assert np.allclose(cube.vertices.min(0), [4, -1, -1])


def test_sphere_to_world(tmp_path):
    # Mitsuba: to_world . translate(center) . scale(radius); this case's bbox in Mitsuba 3.9.1 is
    # [2,3,5]..[4,5,7]
    s = load(tmp_path, """
  <shape type="sphere">
    <point name="center" value="1 2 3"/><float name="radius" value="0.5"/>
    <transform name="to_world"><scale value="2"/><translate x="1"/></transform>
  </shape>
  <shape type="sphere">
    <transform name="to_world"><scale value="0.3"/><rotate x="1" angle="70"/></transform>
    <boolean name="flip_normals" value="true"/>
  </shape>
  <shape type="sphere">
    <transform name="to_world"><scale x="-2" y="2" z="2"/></transform>
  </shape>
""")
    a, b, c = s.shapes
    assert np.allclose(a.center, [3, 4, 6]) and np.isclose(a.radius, 1.0) and not a.flip_normals
    assert np.allclose(b.center, 0) and np.isclose(b.radius, 0.3) and b.flip_normals
    # a mirroring to_world: Mitsuba 3.9.1 reports inward normals for this sphere
    assert np.isclose(c.radius, 2.0) and c.flip_normals


# --- meshes ------------------------------------------------------------------------------------

def _tetra():
    import trimesh
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]])
    f = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    return trimesh.Trimesh(vertices=v, faces=f, process=False)


@pytest.mark.parametrize("kind", ["obj", "ply"])
def test_mesh_files(tmp_path, kind):
    m = _tetra()
    (tmp_path / "meshes").mkdir()
    m.export(str(tmp_path / "meshes" / f"t.{kind}"))
    s = load(tmp_path, f"""
  <shape type="{kind}">
    <string name="filename" value="meshes/t.{kind}"/>
    <boolean name="face_normals" value="true"/>
    <transform name="to_world"><translate z="2"/></transform>
  </shape>
  <shape type="{kind}">
    <string name="filename" value="meshes/t.{kind}"/>
    <boolean name="flip_normals" value="true"/>
  </shape>
""")
    a, b = s.shapes
    assert np.allclose(a.vertices, m.vertices + [0, 0, 2]) and np.array_equal(a.faces, m.faces)
    n = shp.face_normals(a.vertices, a.faces)
    out = a.vertices[a.faces].mean(1) - a.vertices.mean(0)
    assert np.all(np.einsum("ij,ij->i", n, out) > 0)          # winding kept: outward
    assert np.array_equal(b.faces, m.faces[:, [0, 2, 1]])     # flip_normals reverses winding


def test_obj_groups_merged(tmp_path):
    (tmp_path / "g.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n"
                                    "o first\nf 1 2 3\no second\nf 1 4 2\ng third\nf 2 4 3 1\n")
    s = load(tmp_path, '<shape type="obj"><string name="filename" value="g.obj"/></shape>')
    sh = s.shapes[0]
    assert sh.num_triangles == 4 and len(sh.vertices) == 4
    assert np.allclose(sh.vertices[sh.faces[0]], [[0, 0, 0], [1, 0, 0], [0, 1, 0]])


def test_mesh_path_relative_to_including_file(tmp_path):
    sub = tmp_path / "parts"
    sub.mkdir()
    _tetra().export(str(sub / "t.ply"))
    (sub / "part.xml").write_text(scene_text(
        '<shape type="ply"><string name="filename" value="t.ply"/></shape>\n'
        '<shape type="ply"><string name="filename" value="parts/t.ply"/></shape>', sensor=False))
    # Mitsuba resolves relative to the main file ("parts/t.ply"); vrlcl also finds "t.ply" next
    # to the including file, but warns that Mitsuba would not
    with pytest.warns(SceneWarning, match="Mitsuba 3 resolves file names relative to the main"):
        s = load_scene(str(write(tmp_path, scene_text('<include filename="parts/part.xml"/>'))))
    assert [sh.num_triangles for sh in s.shapes] == [4, 4]


# --- defaults, defines, include, refs ----------------------------------------------------------

def test_default_and_define(tmp_path):
    body = """
  <default name="res" value="20"/>
  <default name="resolution_y" value="10"/>
  <default name="r" value="0.5"/>
  <sensor type="perspective">
    <film type="hdrfilm">
      <integer name="width" value="$res"/><integer name="height" value="$resolution_y"/>
    </film>
  </sensor>
  <shape type="sphere"><float name="radius" value="$r"/></shape>
"""
    s = load(tmp_path, body, sensor=False)
    assert (s.camera.width, s.camera.height, s.shapes[0].radius) == (20, 10, 0.5)
    s = load(tmp_path, body, defines={"res": 64, "r": "2"}, sensor=False)
    assert (s.camera.width, s.camera.height, s.shapes[0].radius) == (64, 10, 2.0)


def test_include_and_forward_refs(tmp_path):
    write(tmp_path, scene_text("""
  <default name="rad" value="3"/>
  <shape type="rectangle"><ref id="white"/><ref name="exterior" id="fog"/></shape>
""", sensor=False), "inc/room.xml")
    s = load(tmp_path, """
  <include filename="inc/room.xml"/>
  <bsdf type="diffuse" id="white"><float name="reflectance" value="0.8"/></bsdf>
  <medium type="homogeneous" id="fog"><float name="sigma_t" value="$rad"/></medium>
  <shape type="cube">
    <transform name="to_world"><translate x="5"/></transform>
    <ref id="white"/><ref name="interior" id="fog"/>
  </shape>
""")
    a, b = s.shapes
    assert a.bsdf is b.bsdf and a.bsdf.id == "white" and np.allclose(a.bsdf.reflectance, 0.8)
    assert a.exterior is b.interior and np.allclose(a.exterior.sigma_t, 3)
    assert len(s.media) == 1 and len(s.bsdfs) == 1


def test_conductors_and_thin_dielectric(tmp_path):
    from vrlcl.scene.xml.plugins.conductor_table import CONDUCTORS
    s = load(tmp_path, """
  <shape type="rectangle"><bsdf type="conductor"><string name="material" value="au"/></bsdf></shape>
  <shape type="rectangle"><bsdf type="conductor"><rgb name="eta" value="0.2, 0.9, 1.1"/>
    <rgb name="k" value="3.9, 2.4, 1.9"/><rgb name="specular_reflectance" value="0.8"/></bsdf></shape>
  <shape type="rectangle"><bsdf type="twosided"><bsdf type="conductor">
    <string name="material" value="Cu"/></bsdf></bsdf></shape>
  <shape type="rectangle"><bsdf type="conductor"/></shape>
  <shape type="rectangle"><bsdf type="thindielectric"><float name="int_ior" value="1.33"/></bsdf></shape>
""")
    au, rgb, cu, mirror, thin = (sh.bsdf for sh in s.shapes)
    assert np.allclose(au.eta, CONDUCTORS["Au"][0]) and np.allclose(au.k, CONDUCTORS["Au"][1])
    assert np.allclose(rgb.eta, [0.2, 0.9, 1.1]) and np.allclose(rgb.k, [3.9, 2.4, 1.9])
    assert np.allclose(rgb.reflectance, 0.8)
    assert cu.twosided and np.allclose(cu.eta, CONDUCTORS["Cu"][0])
    assert mirror.eta is None and mirror.k is None           # material "none": the mirror
    assert thin.type == "thindielectric" and thin.int_ior == 1.33


def test_roughconductor(tmp_path):
    """Mitsuba 3's names and defaults: Beckmann, alpha 0.1, material "none", visible normals;
    alpha_u = alpha_v reads as alpha, and a twosided one keeps its microfacets."""
    from vrlcl.scene.xml.plugins.conductor_table import CONDUCTORS
    s = load(tmp_path, """
  <shape type="rectangle"><bsdf type="roughconductor"/></shape>
  <shape type="rectangle"><bsdf type="roughconductor"><string name="distribution" value="ggx"/>
    <float name="alpha" value="0.3"/><string name="material" value="Au"/>
    <boolean name="sample_visible" value="false"/></bsdf></shape>
  <shape type="rectangle"><bsdf type="twosided"><bsdf type="roughconductor">
    <float name="alpha_u" value="0.2"/><float name="alpha_v" value="0.2"/>
    <rgb name="specular_reflectance" value="0.5, 0.6, 0.7"/></bsdf></bsdf></shape>
""")
    d, au, two = (sh.bsdf for sh in s.shapes)
    assert (d.type, d.distribution, d.alpha, d.sample_visible) == ("roughconductor", "beckmann",
                                                                   0.1, True)
    assert d.eta is None and np.allclose(d.reflectance, 1)
    assert (au.distribution, au.alpha, au.sample_visible) == ("ggx", 0.3, False)
    assert np.allclose(au.eta, CONDUCTORS["Au"][0]) and np.allclose(au.k, CONDUCTORS["Au"][1])
    assert two.twosided and two.type == "roughconductor" and two.alpha == 0.2
    assert np.allclose(two.reflectance, [0.5, 0.6, 0.7])


def test_twosided_and_null(tmp_path):
    s = load(tmp_path, """
  <bsdf type="conductor" id="m"/>
  <shape type="rectangle">
    <bsdf type="twosided"><bsdf type="diffuse"><rgb name="reflectance" value="0.2"/></bsdf></bsdf>
  </shape>
  <shape type="rectangle"><bsdf type="twosided" id="tm"><ref id="m"/></bsdf></shape>
  <shape type="rectangle"><bsdf type="null"/></shape>
""")
    a, b, c = (sh.bsdf for sh in s.shapes)
    assert a.type == "diffuse" and a.twosided and np.allclose(a.reflectance, 0.2)
    assert b.type == "conductor" and b.twosided and b.id == "tm"
    assert c.type == "null" and not c.twosided


def test_ior_names(tmp_path):
    s = load(tmp_path, """
  <shape type="sphere"><bsdf type="dielectric">
    <string name="int_ior" value="water"/><string name="ext_ior" value="vacuum"/>
  </bsdf></shape>
  <shape type="sphere"><bsdf type="dielectric">
    <string name="int_ior" value="BK7"/><float name="ext_ior" value="1.2"/>
  </bsdf></shape>
  <shape type="sphere"><bsdf type="dielectric">
    <string name="int_ior" value="acrylic glass"/><string name="ext_ior" value="air"/>
  </bsdf></shape>
  <shape type="sphere"><bsdf type="dielectric">
    <string name="int_ior" value="diamond"/><float name="ext_ior" value="1"/>
  </bsdf></shape>
""")
    got = [(sh.bsdf.int_ior, sh.bsdf.ext_ior) for sh in s.shapes]
    assert got == [(1.333, 1.0), (1.5046, 1.2), (1.49, 1.000277), (2.419, 1.0)]
    assert len(IOR_TABLE) == 23 and IOR_TABLE["pet"] == 1.575


def test_endpoint_media(tmp_path):
    s = load(tmp_path, """
  <medium type="homogeneous" id="fog"/>
  <emitter type="point">
    <point name="position" value="0, 0, 5"/>
    <ref id="fog"/>
  </emitter>
  <emitter type="point">
    <transform name="to_world"><translate value="1, 2, 3"/></transform>
  </emitter>
  <sensor type="perspective"><ref id="fog"/></sensor>
""", sensor=False)
    e1, e2 = s.point_emitters
    assert e1.medium is s.camera.medium and e1.medium.id == "fog" and e2.medium is None
    assert np.allclose(e2.position, [1, 2, 3])


def test_comments_and_declaration(tmp_path):
    s = load(tmp_path, "  <!-- a comment -->\n  <shape type=\"cube\"/> <!-- another -->")
    assert len(s.shapes) == 1


# --- the default scene -------------------------------------------------------------------------

def test_default_scene():
    with warnings.catch_warnings():
        warnings.simplefilter("error", SceneWarning)
        s = load_scene(DEFAULT_SCENE, {"res": "32", "spp": "4"})
    assert (s.camera.width, s.camera.height, s.sample_count) == (32, 32, 4)
    assert len(s.shapes) == 9 and s.max_depth == -1 and not s.point_emitters
    fog, = s.media
    assert fog.id == "fog" and s.camera.medium is None        # outside, looking in
    assert s.camera.basis()[0][2] > s.bounds(shapes_only=True)[1][2]
    assert np.allclose(fog.sigma_s, 2.0) and np.allclose(fog.sigma_a, 0.2)
    assert fog.phase == "isotropic"
    by_id = {sh.id: sh for sh in s.shapes}
    walls = ["floor", "ceiling", "back", "front", "left", "right"]
    for w in walls:
        sh = by_id[w]
        n = shp.face_normals(sh.vertices, sh.faces)
        inward = -sh.vertices[sh.faces].mean(1)              # box centred on the origin
        assert np.all(np.einsum("ij,ij->i", n, inward) > 0), w
        assert sh.exterior is fog and sh.interior is None
        assert sh.bsdf.type == ("null" if w == "front" else "diffuse"), w   # the open front
    lo, hi = s.bounds(shapes_only=True)
    assert np.allclose(lo, -0.5) and np.allclose(hi, 0.5)
    assert by_id["left"].bsdf.reflectance[0] > by_id["left"].bsdf.reflectance[1]     # red
    assert by_id["right"].bsdf.reflectance[1] > by_id["right"].bsdf.reflectance[0]   # green
    light = by_id["light"]
    assert light.emitter is not None and np.all(light.emitter.radiance > 0)
    assert np.all(shp.face_normals(light.vertices, light.faces)[:, 1] < 0)  # facing down
    assert light.exterior is fog and light.interior is fog
    assert by_id["sphere"].bsdf.type == "conductor" and by_id["sphere"].exterior is fog
    assert by_id["box"].bsdf.type == "diffuse" and by_id["box"].num_triangles == 12
    assert sum(sh.emitter is not None for sh in s.shapes) == 1
    med, _, confident = medium_at(s, s.camera.to_world[:3, 3])
    assert med is None                                  # the camera sits in vacuum
    med, _, confident = medium_at(s, np.array([0.0, 0.0, 0.3]))
    assert med is fog and confident


# --- warnings ---------------------------------------------------------------------------------

def test_warns_camera_inside_medium_without_it(tmp_path):
    body = """
  <medium type="homogeneous" id="fog"/>
  <shape type="sphere"><float name="radius" value="10"/><ref name="interior" id="fog"/></shape>
  <sensor type="perspective">{}</sensor>
  <emitter type="point">{}</emitter>
"""
    p = write(tmp_path, scene_text(body.format("", '<ref id="fog"/>'), sensor=False))
    with pytest.warns(SceneWarning, match="camera.*inside medium 'fog'.*names no medium"):
        load_scene(str(p))
    p = write(tmp_path, scene_text(body.format('<ref id="fog"/>', ""), sensor=False))
    with pytest.warns(SceneWarning, match="point emitter.*inside medium 'fog'"):
        load_scene(str(p))
    load(tmp_path, body.format('<ref id="fog"/>', '<ref id="fog"/>'), sensor=False)  # no warning


def test_warns_medium_on_wrong_side(tmp_path):
    # inward-facing walls (a flipped cube) that name the fog as their *interior*: after a bounce
    # Mitsuba would be in vacuum; the camera names the fog
    with pytest.warns(SceneWarning, match="outside any medium"):
        load_scene(str(write(tmp_path, scene_text("""
  <medium type="homogeneous" id="fog"/>
  <shape type="cube"><boolean name="flip_normals" value="true"/><ref name="interior" id="fog"/></shape>
  <sensor type="perspective"><ref id="fog"/></sensor>""", sensor=False))))


# --- errors -----------------------------------------------------------------------------------

def test_error_malformed_xml(tmp_path):
    expect_error(tmp_path, '<?xml version="1.0"?>\n<scene version="3.0.0">\n  <shape type="cube">\n'
                 '  </shap> <!--X-->\n</scene>\n', "malformed XML: mismatched tag", raw=True)


def test_error_missing_version(tmp_path):
    expect_error(tmp_path, '<scene> <!--X-->\n' + SENSOR + '</scene>\n', "version", raw=True)


def test_error_root_not_scene(tmp_path):
    expect_error(tmp_path, '<shape type="cube"/> <!--X-->\n', "root element must be <scene>",
                 raw=True)


@pytest.mark.parametrize("body,match", [
    ('<foo/> <!--X-->', "unknown tag <foo>"),
    ('<texture type="bitmap"/> <!--X-->', 'needs a <string name="filename"'),
    ('<shape type="cube">\n<translate x="1"/> <!--X-->\n</shape>', "only appear inside a <transform>"),
    ('<shape type="cube">\n<transform name="to_world"><float name="a" value="1"/> <!--X-->\n'
     '</transform></shape>', "cannot appear inside a <transform>"),
    ('<float name="x" value="1"/> <!--X-->', "cannot appear directly in <scene>"),
    ('<film type="hdrfilm"/> <!--X-->', "a <film> cannot appear in <scene>"),
    ('<shape type="cube">\n<sensor type="perspective"/> <!--X-->\n</shape>',
     "a <sensor> cannot appear inside a <shape>"),
    ('<shape type="cube" color="red"/> <!--X-->', "unexpected attribute 'color'"),
    ('<shape/> <!--X-->', "missing the attribute 'type'"),
])
def test_error_structure(tmp_path, body, match):
    expect_error(tmp_path, body, match)


@pytest.mark.parametrize("body,match", [
    ('<shape type="cube"><bsdf type="principled"/></shape> <!--X-->',
     "unknown bsdf type 'principled' (supported: diffuse, dielectric, thindielectric, conductor, "
     "roughconductor, roughplastic, plastic, roughdielectric, twosided, null)"),
    ('<shape type="bsplinecurve"/> <!--X-->', "unknown shape type 'bsplinecurve' (supported: obj, ply, "
     "serialized, rectangle, cube, sphere, disk, cylinder)"),
    ('<emitter type="area_light"/> <!--X-->', "unknown emitter type 'area_light' (supported: area, point, spot, directional, constant, envmap)"),
    ('<integrator type="aov"/> <!--X-->', "unknown integrator type 'aov'"),
    ('<medium type="heterogeneous"/> <!--X-->', "unknown medium type"),
])
def test_error_unknown_plugin(tmp_path, body, match):
    expect_error(tmp_path, body, match)


@pytest.mark.parametrize("body,match", [
    ('<shape type="cube"><bsdf type="diffuse">\n<float name="roughness" value="0.1"/> <!--X-->\n'
     '</bsdf></shape>', "unused property 'roughness' in bsdf 'diffuse'"),
    ('<integrator type="volpath">\n<boolean name="hide_emitters" value="true"/> <!--X-->\n'
     '</integrator>', "unused property 'hide_emitters'"),
    ('<shape type="rectangle">\n<float name="radius" value="1"/> <!--X-->\n</shape>',
     "unused property 'radius' in shape 'rectangle'"),
    ('<medium type="homogeneous" id="m">\n<rgb name="sigma_s" value="1"/> <!--X-->\n</medium>',
     "accepts: sigma_t, albedo, scale, sample_emitters"),
])
def test_error_unused_property(tmp_path, body, match):
    expect_error(tmp_path, body, match)


def test_error_unused_fov_axis_without_fov(tmp_path):
    expect_error(tmp_path, '<sensor type="perspective">\n<string name="fov_axis" value="y"/> '
                 '<!--X-->\n</sensor>', "unused property 'fov_axis'", sensor=False)


@pytest.mark.parametrize("body,match", [
    ('<sensor type="perspective">\n<string name="fov" value="40"/> <!--X-->\n</sensor>',
     "property 'fov' of sensor 'perspective' must be a <float>, not <string>"),
    ('<integrator type="path">\n<float name="max_depth" value="3"/> <!--X-->\n</integrator>',
     "must be an <integer>, not <float>"),
    ('<shape type="cube">\n<string name="to_world" value="1"/> <!--X-->\n</shape>',
     "must be a <transform>"),
    ('<shape type="cube"><bsdf type="diffuse">\n<boolean name="reflectance" value="true"/> '
     '<!--X-->\n</bsdf></shape>', "must be a <float>, <rgb> or constant <spectrum>"),
    ('<shape type="cube">\n<float name="flip_normals" value="1"/> <!--X-->\n</shape>',
     "must be a <boolean>"),
    ('<medium type="homogeneous" id="m">\n<integer name="sigma_t" value="2"/> <!--X-->\n'
     '</medium>', "must be a <float>, <rgb> or constant <spectrum>, not <integer>"),
    ('<shape type="cube"><bsdf type="dielectric">\n<integer name="int_ior" value="2"/> <!--X-->\n'
     '</bsdf></shape>', "must be a <float> or a <string> name, not <integer>"),
])
def test_error_wrong_property_type(tmp_path, body, match):
    expect_error(tmp_path, body, match, sensor="<sensor" not in body)


@pytest.mark.parametrize("body,match", [
    ('<shape type="sphere">\n<float name="radius" value="nan"/> <!--X-->\n</shape>',
     "NaN or infinite"),
    ('<shape type="sphere">\n<point name="center" value="0, inf, 0"/> <!--X-->\n</shape>',
     "NaN or infinite"),
    ('<shape type="cube"><transform name="to_world">\n<translate x="1e999"/> <!--X-->\n'
     '</transform></shape>', "NaN or infinite"),
    ('<shape type="sphere">\n<float name="radius" value="1,5"/> <!--X-->\n</shape>',
     "could not parse"),
    ('<integrator type="path">\n<integer name="max_depth" value="3.5"/> <!--X-->\n</integrator>',
     "could not parse integer value '3.5'"),
    ('<shape type="cube">\n<boolean name="flip_normals" value="yes"/> <!--X-->\n</shape>',
     "must be true or false"),
    ('<shape type="cube"><bsdf type="diffuse">\n<rgb name="reflectance" value="1 2"/> <!--X-->\n'
     '</bsdf></shape>', "must have 1 or 3 numbers"),
    ('<emitter type="point">\n<point name="position" x="1" z="2"/> <!--X-->\n</emitter>',
     "missing the attribute 'y'"),
    ('<shape type="cube"><bsdf type="diffuse">\n<spectrum name="reflectance" '
     'value="400:0.1, 700:0.5"/> <!--X-->\n</bsdf></shape>', "only constant spectra"),
    ('<shape type="cube"><transform name="to_world">\n<matrix value="1 0 0 0 1 0"/> <!--X-->\n'
     '</transform></shape>', "must have 16 or 9 numbers"),
    ('<shape type="cube"><transform name="to_world">\n<rotate x="1"/> <!--X-->\n'
     '</transform></shape>', "missing the attribute 'angle'"),
    ('<shape type="cube"><transform name="to_world">\n<rotate angle="3"/> <!--X-->\n'
     '</transform></shape>', "non-zero axis"),
    ('<sensor type="perspective"><transform name="to_world">\n'
     '<lookat origin="0,0,0" target="0,0,0"/> <!--X-->\n</transform></sensor>', "invalid <lookat>"),
])
def test_error_bad_values(tmp_path, body, match):
    expect_error(tmp_path, body, match, sensor="<sensor" not in body)


@pytest.mark.parametrize("body,match", [
    ('<medium type="homogeneous" id="m">\n<rgb name="sigma_t" value="1, -1, 1"/> <!--X-->\n'
     '</medium>', "'sigma_t' of medium 'homogeneous' must not be negative"),
    ('<medium type="homogeneous" id="m">\n<float name="albedo" value="1.01"/> <!--X-->\n</medium>',
     "'albedo' of medium 'homogeneous' must lie in [0, 1]"),
    ('<medium type="homogeneous" id="m">\n<rgb name="albedo" value="0.5, -0.1, 0"/> <!--X-->\n'
     '</medium>', "must not be negative"),
    ('<medium type="homogeneous" id="m">\n<float name="scale" value="-2"/> <!--X-->\n</medium>',
     "'scale' of medium 'homogeneous' must not be negative"),
    ('<medium type="homogeneous" id="m">\n<rgb name="sigma_t" value="2, 1, 1"/> <!--X-->\n'
     '</medium>', "<rgb> 'sigma_t' of medium 'homogeneous' must lie in [0, 1]"),
    ('<shape type="cube"><bsdf type="diffuse">\n<rgb name="reflectance" value="1.5"/> <!--X-->\n'
     '</bsdf></shape>', "Mitsuba 3 reads an <rgb> as a reflectance"),
    ('<shape type="cube"><emitter type="area">\n<rgb name="radiance" value="-1"/> <!--X-->\n'
     '</emitter></shape>', "'radiance' of emitter 'area' must not be negative"),
    ('<emitter type="point">\n<float name="intensity" value="-3"/> <!--X-->\n</emitter>',
     "'intensity' of emitter 'point' must not be negative"),
    ('<shape type="cube"><bsdf type="diffuse">\n<float name="reflectance" value="-0.5"/> '
     '<!--X-->\n</bsdf></shape>', "'reflectance' of bsdf 'diffuse' must not be negative"),
    ('<shape type="cube"><bsdf type="conductor">\n<float name="specular_reflectance" '
     'value="-1"/> <!--X-->\n</bsdf></shape>', "must not be negative"),
    ('<medium type="homogeneous" id="m"><phase type="hg">\n<float name="g" value="1"/> <!--X-->\n'
     '</phase></medium>', "hg 'g' must lie in (-1, 1)"),
    ('<shape type="sphere">\n<float name="radius" value="0"/> <!--X-->\n</shape>',
     "radius must be positive"),
    ('<shape type="sphere"><bsdf type="dielectric">\n<float name="int_ior" value="-1"/> <!--X-->\n'
     '</bsdf></shape>', "'int_ior' must be positive"),
    ('<sensor type="perspective">\n<float name="fov" value="180"/> <!--X-->\n</sensor>',
     "fov must lie in (0, 180)"),
    ('<sensor type="perspective"><film type="hdrfilm">\n<integer name="width" value="0"/> '
     '<!--X-->\n</film></sensor>', "film width must be positive"),
    ('<integrator type="volpath">\n<integer name="max_depth" value="-2"/> <!--X-->\n'
     '</integrator>', "max_depth must be -1"),
])
def test_error_out_of_range(tmp_path, body, match):
    expect_error(tmp_path, body, match, sensor="<sensor" not in body)


@pytest.mark.parametrize("body,match", [
    ('<shape type="cube"><bsdf type="conductor">\n<string name="material" value="Xx"/> <!--X-->\n'
     '</bsdf></shape>', "unknown conductor material 'Xx' (Mitsuba's names: "),
    ('<shape type="cube"><bsdf type="conductor">\n<string name="material" value="Au"/> <!--X-->\n'
     '<float name="eta" value="2"/></bsdf></shape>', "either 'material' or 'eta' and 'k'"),
    ('<shape type="cube"><bsdf type="conductor">\n<float name="k" value="-2"/> <!--X-->\n'
     '</bsdf></shape>', "'k' of bsdf 'conductor' must not be negative"),
    ('<shape type="sphere"><bsdf type="dielectric">\n<string name="int_ior" value="polycarbonate"/>'
     ' <!--X-->\n</bsdf></shape>', "unknown int_ior 'polycarbonate' (Mitsuba's names: vacuum"),
    ('<shape type="sphere"><bsdf type="twosided"><bsdf type="dielectric"/> <!--X-->\n'
     '</bsdf></shape>', "can only wrap a diffuse, conductor, roughconductor, plastic or roughplastic"),
    ('<shape type="cube"><bsdf type="roughconductor">\n<string name="distribution" '
     'value="phong"/> <!--X-->\n</bsdf></shape>', "unknown microfacet distribution 'phong'"),
    ('<shape type="cube"><bsdf type="roughconductor">\n<float name="alpha_u" value="0.1"/> '
     '<!--X-->\n<float name="alpha_v" value="0.3"/></bsdf></shape>',
     "anisotropic roughness (alpha_u 0.1 != alpha_v 0.3) is not supported"),
    ('<shape type="cube"><bsdf type="roughconductor">\n<float name="alpha" value="0"/> <!--X-->\n'
     '</bsdf></shape>', "'alpha' of bsdf 'roughconductor' must be positive"),
    ('<shape type="cube"><bsdf type="roughconductor">\n<string name="material" value="Au"/> '
     '<!--X-->\n<rgb name="k" value="2"/></bsdf></shape>',
     "a roughconductor takes either 'material' or 'eta' and 'k'"),
    ('<shape type="sphere"><bsdf type="twosided"><bsdf type="diffuse"/>\n<bsdf type="diffuse"/> '
     '<!--X-->\n</bsdf></shape>', "exactly one bsdf"),
    ('<shape type="sphere">\n<transform name="to_world"><scale x="2"/></transform> <!--X-->\n'
     '</shape>', "non-uniform scale"),
    ('<emitter type="area"/> <!--X-->', "must be nested in a <shape>"),
    ('<shape type="cube">\n<emitter type="point"/> <!--X-->\n</shape>', "only an area emitter"),
    ('<shape type="cube">\n<bsdf type="diffuse"/>\n<bsdf type="null"/> <!--X-->\n</shape>',
     "only one bsdf"),
    ('<medium type="homogeneous" id="m"/>\n<shape type="cube">\n<ref id="m"/> <!--X-->\n</shape>',
     "must be named \"interior\" or \"exterior\""),
    ('<bsdf type="diffuse" id="w"/>\n<shape type="cube">\n<ref name="interior" id="w"/> <!--X-->\n'
     '</shape>', "'w' is a <bsdf>, but the shape's interior must be a <medium>"),
    ('<sensor type="perspective">\n<transform name="to_world"><scale value="2"/></transform> '
     '<!--X-->\n</sensor>', "must not contain a scale"),
    ('<emitter type="point">\n<point name="position" value="1"/>\n<transform name="to_world"/> '
     '<!--X-->\n</emitter>', "'position' or 'to_world', not both"),
    ('<integrator type="path"/>\n<integrator type="path"/> <!--X-->', "only one <integrator>"),
])
def test_error_semantics(tmp_path, body, match):
    expect_error(tmp_path, body, match, sensor="<sensor" not in body)


def test_error_zero_area_emitter(tmp_path):
    """An area emitter on a shape scaled to nothing would render black: refused, at the to_world
    (without an emitter such a shape is merely invisible, and loads)."""
    shape = ('<shape type="rectangle">\n<transform name="to_world"><scale value="0"/></transform>'
             '{}\n{}</shape>')
    expect_error(tmp_path, shape.format(" <!--X-->", '<emitter type="area"/>\n'),
                 "shape 'rectangle' has zero area after its to_world, so its area emitter would "
                 "emit nothing")
    assert load(tmp_path, shape.format("", "")).shapes[0].emitter is None


def test_error_no_sensor(tmp_path):
    expect_error(tmp_path, '<scene version="3.0.0"> <!--X-->\n<shape type="cube"/>\n</scene>\n',
                 "no <sensor>", raw=True)


def test_error_undefined_parameter(tmp_path):
    expect_error(tmp_path, '<shape type="sphere">\n<float name="radius" value="$rad"/> <!--X-->\n'
                 '</shape>', "undefined parameter $rad")


def test_error_default_after_use(tmp_path):
    expect_error(tmp_path, '<shape type="sphere">\n<float name="radius" value="$rad"/> <!--X-->\n'
                 '</shape>\n<default name="rad" value="1"/>', "undefined parameter $rad")


def test_error_define_substitutes_bad_value(tmp_path):
    expect_error(tmp_path, '<default name="r" value="1"/>\n<shape type="sphere">\n'
                 '<float name="radius" value="$r"/> <!--X-->\n</shape>', "could not parse",
                 defines={"r": "big"})


def test_error_unused_define(tmp_path):
    err = expect_error(tmp_path, '<shape type="cube"/>', "unused define(s) -D spp=4",
                       defines={"spp": "4"})
    assert err.line is None


def test_error_unknown_ref(tmp_path):
    expect_error(tmp_path, '<shape type="cube">\n<ref id="nothere"/> <!--X-->\n</shape>',
                 "reference to unknown id 'nothere'")


def test_error_duplicate_id(tmp_path):
    err = expect_error(tmp_path, '<bsdf type="diffuse" id="a"/>\n<bsdf type="null" id="a"/> '
                       '<!--X-->', "duplicate id 'a' (first defined at ")
    assert err.message.endswith(":3)")


def test_error_duplicate_property(tmp_path):
    expect_error(tmp_path, '<shape type="sphere">\n<float name="radius" value="1"/>\n'
                 '<float name="radius" value="2"/> <!--X-->\n</shape>', "given twice")


def test_error_missing_mesh(tmp_path):
    expect_error(tmp_path, '<shape type="obj">\n<string name="filename" value="nope.obj"/> '
                 '<!--X-->\n</shape>', "mesh file 'nope.obj' not found")


def test_error_mesh_without_filename(tmp_path):
    expect_error(tmp_path, '<shape type="ply"/> <!--X-->', "needs a <string name=\"filename\"")


def test_error_unreadable_mesh(tmp_path):
    (tmp_path / "bad.ply").write_text("this is not a ply file\n")
    expect_error(tmp_path, '<shape type="ply">\n<string name="filename" value="bad.ply"/> '
                 '<!--X-->\n</shape>', "could not read ply mesh 'bad.ply'")


def test_error_empty_mesh(tmp_path):
    (tmp_path / "empty.obj").write_text("v 0 0 0\nv 1 0 0\n")
    expect_error(tmp_path, '<shape type="obj">\n<string name="filename" value="empty.obj"/> '
                 '<!--X-->\n</shape>', "contains no triangles")


def test_error_in_included_file(tmp_path):
    inc = ('<scene version="3.0.0">\n  <shape type="cube">\n'
           '    <bsdf type="principled"/> <!--X-->\n  </shape>\n</scene>\n')
    expect_error(tmp_path, '<include filename="inc.xml"/>', "unknown bsdf type 'principled'",
                 file={"inc.xml": inc})


def test_error_missing_include(tmp_path):
    expect_error(tmp_path, '<include filename="gone.xml"/> <!--X-->', "included file 'gone.xml'")


def test_error_include_cycle(tmp_path):
    expect_error(tmp_path, '<include filename="a.xml"/>', "include cycle",
                 file={"a.xml": '<scene version="3.0.0">\n<include filename="a.xml"/> <!--X-->\n'
                                '</scene>\n'})


def test_error_missing_file(tmp_path):
    with pytest.raises(VrlclError, match="cannot read scene file"):
        load_scene(str(tmp_path / "none.xml"))


# --- spot lights (Mitsuba 3's `spot`) ---------------------------------------------------------

def test_spot_defaults_and_lookat(tmp_path):
    sc = load(tmp_path, """<emitter type="spot">
        <transform name="to_world"><lookat origin="1, 2, 3" target="1, 0, 3" up="0, 0, 1"/></transform>
    </emitter>""")
    (s,) = sc.point_emitters
    assert np.allclose(s.position, [1, 2, 3]) and np.allclose(s.direction, [0, -1, 0])
    assert np.isclose(s.cutoff, np.radians(20)) and np.isclose(s.beam, np.radians(15))
    assert np.allclose(s.intensity, 1.0)
    c, b = s.cutoff, s.beam
    assert np.isclose(s.solid_angle(), 2 * np.pi * (1 - (np.sin(c) - np.sin(b)) / (c - b)))


@pytest.mark.parametrize("body,match", [
    ('<emitter type="spot"><float name="cutoff_angle" value="95"/> <!--X-->\n</emitter>',
     "'cutoff_angle' of"),
    ('<emitter type="spot"><float name="beam_width" value="30"/> <!--X-->\n</emitter>',
     "'beam_width' of"),
    ('<emitter type="spot"><transform name="to_world"><scale value="2"/></transform> <!--X-->\n'
     '</emitter>', "scales or shears"),
    ('<emitter type="spot"><texture name="texture" type="bitmap"/> <!--X-->\n</emitter>',
     "texture"),
])
def test_spot_errors(tmp_path, body, match):
    expect_error(tmp_path, body, match)
