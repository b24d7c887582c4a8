"""A scene file around a few shapes, for the tests of single plugins (tests/test_disk.py,
tests/test_cylinder.py): a camera at (0, 0, 4) looking at the origin, an 8 × 8 film, then
``extra`` and ``body`` as given."""
import vrlcl


def load_body(tmp_path, body, extra="", name="scene.xml"):
    p = tmp_path / name
    p.write_text(f"""<scene version="3.0.0">
  <sensor type="perspective"><transform name="to_world"><lookat origin="0, 0, 4" target="0, 0, 0" up="0, 1, 0"/></transform>
    <film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="8"/></film></sensor>
  {extra}
  {body}
</scene>""")
    return vrlcl.load_scene(str(p))
