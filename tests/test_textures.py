"""Textures (Mitsuba 3's ``bitmap`` and ``checkerboard``) and surface uv, in three parts:
- against Mitsuba's own plugins: tests/data/texture_mitsuba.npz holds what Mitsuba's texture
  ``eval`` returns at random uv (PNG and OpenEXR bitmaps under every filter and wrap mode,
  ``raw``, ``to_uv``; checkerboards) and the uv of Mitsuba's ray hits on every shape type,
  meshes with and without texture coordinates among them (generators
  tests/data/make_texture_images.py, make_texture_table.py);
- the plumbing: a texture whose texels are all one colour renders exactly the image of that
  constant colour, in every layer and for every textured BSDF, and a bitmap's mean is what the
  BSDF's sampling weights see;
- the loader: Mitsuba's names and defaults, one-line errors for bad input.
Against a Mitsuba 3 render of a whole scene: tests/test_transport.py (texture-fog)."""
from pathlib import Path

import numpy as np
import pyopencl as cl
import pytest

import vrlcl
from vrlcl.errors import VrlclError
from vrlcl.imageio import write_exr

from small_scenes import load_body

DATA = Path(__file__).resolve().parent / "data"
TABLE = DATA / "texture_mitsuba.npz"


class TexKernels:
    """kernels/tests/texture_test.cl on one scene."""

    def __init__(self, dctx, scene):
        from vrlcl.scene.device import DeviceScene
        self.d, self.ds = dctx, DeviceScene(dctx, scene)
        self.prg = dctx.program("tests/texture_test.cl")

    def _run(self, name, rows, *args):
        rows = np.ascontiguousarray(rows, np.float32)
        n = len(rows)
        out = np.empty((n, 4), np.float32)
        mf = cl.mem_flags
        ib = cl.Buffer(self.d.ctx, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=rows)
        ob = cl.Buffer(self.d.ctx, mf.WRITE_ONLY, out.nbytes)
        self.prg.kernel(name)(self.d.queue, (n,), None, *self.ds.args(), *args, ib, np.int32(n), ob)
        cl.enqueue_copy(self.d.queue, out, ob)
        return out

    def hits(self, o, d):
        rays = np.zeros((len(o), 8), np.float32)
        rays[:, 0:3], rays[:, 3], rays[:, 4:7] = o, np.inf, d
        return self._run("hit_uvs", rays)

    def texture(self, uv, tex=0):
        return self._run("texture_evals", uv, np.int32(tex))[:, :3]


def _diffuse(texture_xml):
    return f'<shape type="rectangle"><bsdf type="diffuse">{texture_xml}</bsdf></shape>'


# --- against Mitsuba 3 ---------------------------------------------------------------------------
def _table():
    return np.load(TABLE)


@pytest.mark.parametrize("case", range(len(np.load(TABLE)["tex_xml"])))
def test_texture_values_are_mitsubas(dctx, tmp_path, case):
    t = _table()
    xml = str(t["tex_xml"][case]).replace('value="texture_small', f'value="{DATA}/texture_small')
    scene = load_body(tmp_path, _diffuse(xml))
    tex = scene.shapes[0].bsdf.textures["reflectance"]
    uv, want = t[f"tex_uv_{case}"], t[f"tex_rgb_{case}"]
    got = TexKernels(dctx, scene).texture(uv)
    # points exactly on a texel edge (kind 2) are ties for the discontinuous lookups, which
    # float32 rounding decides either way; bilinear is continuous there
    use = np.ones(len(uv), bool) if tex.kind == "bitmap" and tex.filter == "bilinear" \
        else t[f"tex_kind_{case}"] != 2
    np.testing.assert_allclose(got[use], want[use], rtol=2e-5, atol=2e-5, err_msg=xml)
    np.testing.assert_allclose(tex.sampling_mean(), t["tex_mean"][case], rtol=1e-5)


_TEXTURED = '<bsdf type="diffuse"><texture type="checkerboard" name="reflectance"/></bsdf>'


@pytest.mark.parametrize("case", range(len(np.load(TABLE)["shape_xml"])))
def test_surface_uv_is_mitsubas(dctx, tmp_path, case):
    t = _table()
    xml = str(t["shape_xml"][case]).replace('value="uv_', f'value="{DATA}/uv_') \
        .replace('value="nouv_', f'value="{DATA}/nouv_')
    # a textured BSDF, without which the scene's uv tables are not built
    scene = load_body(tmp_path, xml.replace("</shape>", _TEXTURED + "</shape>"))
    o, d = t[f"ray_o_{case}"], t[f"ray_d_{case}"]
    want_t, want_uv = t[f"hit_t_{case}"], t[f"hit_uv_{case}"]
    got = TexKernels(dctx, scene).hits(o, d)
    hit = np.isfinite(want_t)
    assert hit.sum() > 100, xml
    both = hit & (got[:, 0] > 0)
    assert both.sum() >= hit.sum() - 4, xml               # silhouette rays may go either way
    np.testing.assert_allclose(got[both, 0], want_t[both], rtol=1e-4, atol=1e-5)
    du = np.abs(got[both, 1:3] - want_uv[both])
    du = np.minimum(du, np.abs(1.0 - du))               # φ / 2π wraps at the seam
    assert du.max() < 2e-4, (xml, du.max(axis=0))


# --- plumbing ------------------------------------------------------------------------------------
FOG_BOX = """<medium type="homogeneous" id="fog"><float name="sigma_t" value="1.5"/>
  <float name="albedo" value="0.8"/></medium>
<shape type="sphere"><float name="radius" value="3"/><bsdf type="null"/>
  <ref name="interior" id="fog"/></shape>
<shape type="rectangle"><transform name="to_world"><scale value="0.4"/><rotate x="1" angle="90"/>
  <translate y="1.2"/></transform><emitter type="area"><rgb name="radiance" value="9, 8, 7"/></emitter></shape>
<sensor type="perspective"><transform name="to_world"><lookat origin="0, 0.4, 2.5" target="0, 0, 0" up="0, 1, 0"/></transform>
  <ref id="fog"/><film type="hdrfilm"><integer name="width" value="12"/><integer name="height" value="12"/></film></sensor>"""

SURFACES = """<shape type="rectangle"><transform name="to_world"><rotate x="1" angle="-90"/>
  <translate y="-0.6"/></transform><ref name="exterior" id="fog"/><bsdf type="diffuse">{c0}</bsdf></shape>
<shape type="sphere"><point name="center" x="-0.5" y="0" z="0"/><float name="radius" value="0.35"/>
  <ref name="exterior" id="fog"/><bsdf type="roughplastic">{c1}</bsdf></shape>
<shape type="cube"><transform name="to_world"><scale value="0.3"/><translate x="0.5"/></transform>
  <ref name="exterior" id="fog"/><bsdf type="roughconductor">{c2}</bsdf></shape>"""


def _scene_file(tmp_path, c0, c1, c2, name):
    p = tmp_path / name
    p.write_text(f'<scene version="3.0.0">{FOG_BOX}{SURFACES.format(c0=c0, c1=c1, c2=c2)}</scene>')
    return vrlcl.load_scene(str(p))


def test_a_one_colour_texture_renders_exactly_as_that_constant(tmp_path):
    """Same seed, same random streams: a texture changes only the colour lookups, so a bitmap
    of one colour (and a checkerboard of two equal ones) must give the constant's image in
    every layer, through the light tracer, the eye pass, D, V and R."""
    cols = {"a": (0.25, 0.5, 0.75), "b": (0.5, 0.25, 0.125), "c": (0.75, 0.625, 0.5)}
    for k, c in cols.items():
        write_exr(tmp_path / f"{k}.exr", {"beauty": np.tile(np.float32(c), (3, 5, 1))})
    rgb = {k: ", ".join(map(str, c)) for k, c in cols.items()}
    plain = _scene_file(tmp_path, f'<rgb name="reflectance" value="{rgb["a"]}"/>',
                        f'<rgb name="diffuse_reflectance" value="{rgb["b"]}"/>'
                        f'<rgb name="specular_reflectance" value="{rgb["c"]}"/>',
                        f'<rgb name="specular_reflectance" value="{rgb["c"]}"/>', "plain.xml")
    bm = '<texture type="bitmap" name="{n}"><string name="filename" value="{f}.exr"/></texture>'
    cb = '<texture type="checkerboard" name="{n}"><rgb name="color0" value="{c}"/><rgb ' \
         'name="color1" value="{c}"/></texture>'
    # checkerboards on the plastic: a bitmap's sampling mean is its luminance (Mitsuba), a
    # constant's its channel mean, so a bitmap would change the lobe choice, not the expectation
    textured = _scene_file(
        tmp_path, bm.format(n="reflectance", f="a"),
        cb.format(n="diffuse_reflectance", c=rgb["b"]) + cb.format(n="specular_reflectance",
                                                                   c=rgb["c"]),
        bm.format(n="specular_reflectance", f="c"), "tex.xml")
    assert all(s.bsdf.textures for s in textured.shapes[2:])
    images = []
    for scene in (plain, textured):
        r = vrlcl.Renderer(scene, seed=5, vrls=64)
        r.run(passes=2, progress=False)
        images.append({k: r.film.mean(k) for k in ("beauty", "direct", "vrl", "residual")})
    for k in images[0]:
        assert images[0][k].any(), k
        np.testing.assert_array_equal(images[0][k], images[1][k], err_msg=k)


def test_a_texture_changes_the_image_where_the_surface_shows_it(tmp_path):
    """The converse: a checkerboard of colours 1 and 0 on a square under a point light must
    double or blacken the pixels inside its cells against grey 0.5 (the test above would pass if
    textures were ignored). The pixels that a cell's edge crosses take the covered fraction, as a
    pass' samples of a pixel are stratified: 26 of the 64 here, 19 black and 19 doubled."""
    out = []
    for refl in ('<rgb name="reflectance" value="0.5"/>',
                 '<texture type="checkerboard" name="reflectance"><transform name="to_uv"><scale '
                 'value="2"/></transform><float name="color0" value="1"/><float name="color1" '
                 'value="0"/></texture>'):
        scene = load_body(tmp_path, f'<shape type="rectangle"><bsdf type="diffuse">{refl}</bsdf>'
                                    '</shape><emitter type="point"><point name="position" x="0" '
                                    'y="0" z="3"/><rgb name="intensity" value="5"/></emitter>')
        r = vrlcl.Renderer(scene, seed=6, components=("direct",))
        r.run(passes=1, progress=False)
        out.append(r.film.mean("direct").reshape(-1, 3).sum(1))
    floor = out[0] > 0
    ratio = out[1][floor] / out[0][floor]
    assert floor.sum() > 8 and (ratio < 0.3).mean() > 0.2 and (ratio > 1.7).mean() > 0.2, ratio


def test_the_texture_mean_is_the_bsdfs_constant(tmp_path):
    img = np.zeros((2, 2, 3), np.float32)
    img[0, 0] = (1.0, 0.5, 0.25)
    write_exr(tmp_path / "m.exr", {"beauty": img})
    scene = load_body(tmp_path, '<shape type="sphere"><bsdf type="roughplastic"><texture '
                                'type="bitmap" name="diffuse_reflectance"><string name="filename" '
                                'value="m.exr"/></texture></bsdf></shape>')
    b = scene.shapes[0].bsdf
    np.testing.assert_allclose(b.reflectance, [0.25, 0.125, 0.0625])
    assert set(b.textures) == {"reflectance"}


# --- meshes' texture coordinates ---------------------------------------------------------------
OBJ = """v 0 0 0
v 1 0 0
v 1 1 0
v 0 1 0
vt 0.1 0.2
vt 0.9 0.2
vt 0.9 0.7
vt 0.1 0.7
vt 0.5 0.5
f 1/1 2/2 3/3
f 1/5 3/3 4/4
"""


def test_obj_texture_coordinates_keep_their_seams_and_flip_v(tmp_path):
    (tmp_path / "q.obj").write_text(OBJ)
    for flip, v in (("", lambda x: 1 - x), ('<boolean name="flip_tex_coords" value="false"/>',
                                            lambda x: x)):
        s = load_body(tmp_path, f'<shape type="obj"><string name="filename" value="q.obj"/>{flip}'
                                '</shape>').shapes[0]
        want = np.array([[[0.1, 0.2], [0.9, 0.2], [0.9, 0.7]], [[0.5, 0.5], [0.9, 0.7], [0.1, 0.7]]])
        want[..., 1] = v(want[..., 1])
        np.testing.assert_allclose(s.uv, want)
        np.testing.assert_array_equal(s.faces, [[0, 1, 2], [0, 2, 3]])


def test_flip_normals_keeps_each_corners_uv(tmp_path):
    (tmp_path / "q.obj").write_text(OBJ)
    a = load_body(tmp_path, '<shape type="obj"><string name="filename" value="q.obj"/></shape>').shapes[0]
    b = load_body(tmp_path, '<shape type="obj"><string name="filename" value="q.obj"/><boolean '
                            'name="flip_normals" value="true"/></shape>').shapes[0]
    np.testing.assert_allclose(a.vertices[a.faces], b.vertices[b.faces][:, [0, 2, 1]])
    np.testing.assert_allclose(a.uv, b.uv[:, [0, 2, 1]])


# --- the loader ----------------------------------------------------------------------------------
def test_loader_reads_mitsubas_names_and_defaults(tmp_path):
    write_exr(tmp_path / "t.exr", {"beauty": np.full((2, 3, 3), 0.5, np.float32)})
    s = load_body(tmp_path, '<texture type="bitmap" id="t"><string name="filename" value="t.exr"/>'
                            '</texture><shape type="sphere"><bsdf type="diffuse"><ref '
                            'name="reflectance" id="t"/></bsdf></shape>'
                            '<shape type="disk"><bsdf type="diffuse"><texture type="checkerboard" '
                            'name="reflectance"/></bsdf></shape>')
    t = s.shapes[0].bsdf.textures["reflectance"]
    assert (t.kind, t.filter, t.wrap) == ("bitmap", "bilinear", "repeat")
    np.testing.assert_array_equal(t.to_uv, np.eye(3))
    c = s.shapes[1].bsdf.textures["reflectance"]
    np.testing.assert_allclose([c.color0, c.color1], [[0.4] * 3, [0.2] * 3])
    np.testing.assert_allclose(s.shapes[1].bsdf.reflectance, 0.3)


BAD = [
    ('<bsdf type="dielectric"><texture type="checkerboard" name="specular_reflectance"/></bsdf>',
     "has no property that a texture can give"),
    ('<bsdf type="diffuse"><texture type="checkerboard" name="albedo"/></bsdf>',
     "a texture can give"),
    ('<bsdf type="diffuse"><rgb name="reflectance" value="0.5"/><texture type="checkerboard" '
     'name="reflectance"/></bsdf>', "given twice"),
    ('<bsdf type="diffuse"><texture type="bitmap" name="reflectance"><string name="filename" '
     'value="nope.png"/></texture></bsdf>', "image file 'nope.png' not found"),
    ('<bsdf type="diffuse"><texture type="bitmap" name="reflectance"><string name="filename" '
     'value="t.exr"/><string name="filter_type" value="cubic"/></texture></bsdf>',
     "unknown filter_type 'cubic'"),
    ('<bsdf type="diffuse"><texture type="bitmap" name="reflectance"><string name="filename" '
     'value="t.exr"/><string name="wrap_mode" value="tile"/></texture></bsdf>',
     "unknown wrap_mode 'tile'"),
    ('<bsdf type="diffuse"><texture type="checkerboard" name="reflectance"><transform '
     'name="to_uv"><rotate x="1" angle="30"/></transform></texture></bsdf>', "uv plane"),
    ('<bsdf type="diffuse"><texture type="checkerboard" name="reflectance"><texture '
     'type="checkerboard" name="color0"/></texture></bsdf>', "cannot appear inside a <texture>"),
    ('<bsdf type="twosided"><texture type="checkerboard" name="reflectance"/></bsdf>',
     "wraps a bsdf, not a <texture>"),
    ('<bsdf type="diffuse"><texture type="noise" name="reflectance"/></bsdf>',
     "unknown texture type 'noise'"),
]


@pytest.mark.parametrize("bsdf,match", BAD)
def test_bad_input_is_one_line_error(tmp_path, bsdf, match):
    write_exr(tmp_path / "t.exr", {"beauty": np.full((2, 2, 3), 0.5, np.float32)})
    with pytest.raises(VrlclError) as e:
        load_body(tmp_path, f'<shape type="sphere">{bsdf}</shape>')
    assert match in e.value.message and "\n" not in e.value.message, e.value.message
    assert e.value.line is not None


def test_analytic_shapes_made_in_python_get_their_uv_frame(dctx, tmp_path):
    """A sphere, disk and cylinder built through the Python API (no to_object): the same uv as
    the loader's shapes of the same geometry."""
    import dataclasses
    xml = ('<shape type="sphere"><point name="center" x="0.2" y="0" z="0"/><float name="radius" '
           'value="0.7"/>{b}</shape>'
           '<shape type="disk"><transform name="to_world"><scale x="0.5" y="0.3"/><translate '
           'x="-1.5"/></transform>{b}</shape>'
           '<shape type="cylinder"><point name="p0" x="1.5" y="-0.5" z="0"/><point name="p1" '
           'x="1.5" y="0.5" z="0"/><float name="radius" value="0.2"/>{b}</shape>').format(b=_TEXTURED)
    scene = load_body(tmp_path, xml)
    api = dataclasses.replace(scene, shapes=[dataclasses.replace(s, to_object=None)
                                             for s in scene.shapes])
    rng = np.random.default_rng(3)
    o = np.tile([0.0, 0.0, 4.0], (600, 1))
    tgt = np.c_[rng.uniform(-2, 2, 600), rng.uniform(-0.8, 0.8, 600), np.zeros(600)]
    d = (tgt - o) / np.linalg.norm(tgt - o, axis=1, keepdims=True)
    a, b = TexKernels(dctx, scene).hits(o, d), TexKernels(dctx, api).hits(o, d)
    assert (a[:, 0] > 0).sum() > 100
    np.testing.assert_allclose(b, a, atol=2e-5)


def test_huge_uv_stay_inside_the_texture(dctx, tmp_path):
    """Texel indices come from uv folded into one period first: uv of 1e9 or ±inf neither
    overflow nor read outside the texels; within float precision a period away is the same."""
    img = np.random.default_rng(1).uniform(0.1, 0.9, (3, 5000, 3)).astype(np.float32)
    write_exr(tmp_path / "wide.exr", {"beauty": img})
    for wrap in ("repeat", "mirror", "clamp"):
        scene = load_body(tmp_path, _diffuse(
            f'<texture type="bitmap" name="reflectance"><string name="filename" value="wide.exr"/>'
            f'<string name="wrap_mode" value="{wrap}"/></texture>'))
        uv = np.array([[1e9, 0.5], [-1e9, 0.5], [np.inf, 0.5], [np.nan, 0.2], [0.3, 3e8],
                       [0.3001, 0.5], [4.3001, 0.5]], np.float32)
        got = TexKernels(dctx, scene).texture(uv)
        assert np.all(np.isfinite(got)) and np.all(got >= 0.1 - 1e-6) and np.all(got <= 0.9 + 1e-6)
        if wrap != "clamp":
            np.testing.assert_allclose(got[6], got[5], atol=0.05)   # 4 periods on, 2e-7 · 5000


def test_an_obj_with_faces_without_vt_loads_but_cannot_be_textured(tmp_path):
    (tmp_path / "part.obj").write_text(OBJ.replace("f 1/5 3/3 4/4", "f 1 3 4"))
    s = load_body(tmp_path, '<shape type="obj"><string name="filename" value="part.obj"/></shape>')
    assert s.shapes[0].uv is None
    flipped = load_body(tmp_path, '<shape type="obj"><string name="filename" value="part.obj"/>'
                                  '<boolean name="flip_normals" value="true"/></shape>').shapes[0]
    np.testing.assert_array_equal(flipped.uv[0], [[0, 0], [0, 1], [1, 0]])
    with pytest.raises(VrlclError, match="faces without texture coordinates"):
        load_body(tmp_path, f'<shape type="obj"><string name="filename" value="part.obj"/>'
                            f'{_TEXTURED}</shape>')
