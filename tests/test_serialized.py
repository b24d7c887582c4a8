"""Mitsuba's serialized meshes (vrlcl/scene/serialized.py): read through the loader, with the
shape index and the transform, errors naming file and line, and the writer's files read
identically by Mitsuba 3's own reader (where Mitsuba is installed)."""
import json
import os
import subprocess

import numpy as np
import pytest

import vrlcl
from vrlcl.errors import VrlclError
from vrlcl.scene.serialized import read_serialized, write_serialized

RNG = np.random.default_rng(5)
TET = (np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]]),
       np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]))
BLOB = (RNG.normal(size=(30, 3)), RNG.integers(0, 30, size=(40, 3)))


def _file(tmp_path, double=False):
    p = tmp_path / "m.serialized"
    write_serialized(p, [("tet", *TET), ("blob", *BLOB)], double=double)
    return p


@pytest.mark.parametrize("double", [False, True])
def test_round_trip(tmp_path, double):
    p = _file(tmp_path, double)
    for i, (v, f) in enumerate((TET, BLOB)):
        rv, rf, _ = read_serialized(p, i)
        assert np.allclose(rv, v, rtol=0 if double else 1e-6, atol=0 if double else 1e-6)
        assert np.array_equal(rf, f)


def _scene(tmp_path, shape):
    xml = tmp_path / "s.xml"
    xml.write_text(f"""<scene version="3.0.0">
  <sensor type="perspective"><film type="hdrfilm"><integer name="width" value="8"/>
    <integer name="height" value="8"/></film></sensor>
  {shape}
</scene>""")
    return vrlcl.load_scene(str(xml))


def test_loader_reads_the_shape_index_and_transform(tmp_path):
    _file(tmp_path)
    s = _scene(tmp_path, '<shape type="serialized"><string name="filename" value="m.serialized"/>'
                         '<integer name="shape_index" value="1"/><transform name="to_world">'
                         '<translate x="2"/></transform></shape>')
    (sh,) = s.shapes
    assert np.allclose(sh.vertices, BLOB[0].astype(np.float32) + [2, 0, 0], atol=1e-6)
    assert np.array_equal(sh.faces, BLOB[1])


@pytest.mark.parametrize("shape, match", [
    ('<shape type="serialized"><string name="filename" value="m.serialized"/>\n'
     '<integer name="shape_index" value="2"/></shape>', "s.xml:4: .*has 2 shape\\(s\\); shape_index 2"),
    ('<shape type="serialized"><string name="filename" value="bad.serialized"/></shape>',
     "is corrupt|truncated"),
    ('<shape type="serialized"><string name="filename" value="m.serialized"/>\n'
     '<integer name="shape_index" value="-1"/></shape>', "shape_index must be >= 0"),
    ('<shape type="serialized"><string name="filename" value="none.serialized"/></shape>',
     "not found"),
])
def test_errors_name_file_and_line(tmp_path, shape, match):
    _file(tmp_path)
    data = (tmp_path / "m.serialized").read_bytes()
    (tmp_path / "bad.serialized").write_bytes(data[:40])
    with pytest.raises(VrlclError, match=match):
        _scene(tmp_path, shape)


@pytest.mark.skipif(not os.environ.get("VRLCL_MITSUBA_PYTHON"),
                    reason="needs Mitsuba 3 ($VRLCL_MITSUBA_PYTHON)")
def test_mitsuba_reads_the_same_meshes(tmp_path):
    p = _file(tmp_path)
    code = ("import json, sys, numpy as np, mitsuba as mi; mi.set_variant('scalar_rgb');"
            "out = [];"
            "[out.append(np.array(mi.load_dict({'type': 'serialized', 'filename': sys.argv[1],"
            " 'shape_index': i}).vertex_positions_buffer()).tolist()) for i in (0, 1)];"
            "print(json.dumps(out))")
    r = subprocess.run([os.environ["VRLCL_MITSUBA_PYTHON"], "-c", code, str(p)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    theirs = json.loads(r.stdout.strip().splitlines()[-1])
    for i in (0, 1):
        v, f, _ = read_serialized(p, i)
        assert np.allclose(np.reshape(theirs[i], (-1, 3)), v, atol=1e-6)
