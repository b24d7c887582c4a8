"""The directional light (Mitsuba 3's ``directional``): its next-event estimate on a bare floor
equals the closed form ρ/π · E · cos θ at every pixel (the estimate has no randomness: one
direction, no distance falloff), ``to_world`` reads as ``direction``, and bad input is a
one-line error. Its light paths (VRLs) are checked against Mitsuba 3 in test_transport.py
(sun-fog)."""
import numpy as np
import pytest

import vrlcl
from vrlcl.errors import VrlclError

DIRECTION = np.array([0.45, -1.0, -0.3])
E = np.array([3.0, 2.0, 1.0])
RHO = np.array([0.6, 0.5, 0.4])


def _xml(emitter):
    return f"""<scene version="3.0.0">
  <sensor type="perspective"><float name="fov" value="40"/>
    <transform name="to_world"><lookat origin="0, 3, 3" target="0, 0, 0" up="0, 1, 0"/></transform>
    <film type="hdrfilm"><integer name="width" value="24"/><integer name="height" value="24"/>
      <rfilter type="box"/></film></sensor>
  {emitter}
  <shape type="rectangle"><transform name="to_world"><scale value="20"/><rotate x="1" angle="-90"/>
    </transform><bsdf type="diffuse"><rgb name="reflectance" value="{', '.join(map(str, RHO))}"/>
    </bsdf></shape>
</scene>"""


def _load(tmp_path, emitter, name="sun.xml"):
    p = tmp_path / name
    p.write_text(_xml(emitter))
    return vrlcl.load_scene(str(p))


@pytest.mark.parametrize("emitter", [
    f'<emitter type="directional"><vector name="direction" value="{", ".join(map(str, DIRECTION))}"/>'
    f'<rgb name="irradiance" value="{", ".join(map(str, E))}"/></emitter>',
    f'<emitter type="directional"><transform name="to_world"><lookat origin="1, 2, 3" '
    f'target="{", ".join(map(str, [1, 2, 3] + DIRECTION))}"/></transform>'
    f'<rgb name="irradiance" value="{", ".join(map(str, E))}"/></emitter>',
])
def test_directional_light_on_a_floor_is_the_closed_form(tmp_path, emitter):
    scene = _load(tmp_path, emitter)
    (sun,) = scene.directional_emitters
    assert np.allclose(sun.direction, DIRECTION / np.linalg.norm(DIRECTION))
    r = vrlcl.Renderer(scene, components=("direct", "residual"), seed=3)
    r.run(passes=2, progress=False)
    cos = abs(DIRECTION[1]) / np.linalg.norm(DIRECTION)
    want = RHO / np.pi * E * cos
    got = r.film.mean("direct").reshape(-1, 3)
    assert np.allclose(got, want, rtol=2e-5), (got.min(0), got.max(0), want)
    assert not r.film.mean("residual").any()          # one plane: nothing bounces back to it


@pytest.mark.parametrize("emitter, match", [
    ('<emitter type="directional"><vector name="direction" value="0, 0, 0"/></emitter>',
     "must be a non-zero vector"),
    ('<emitter type="directional"><vector name="direction" value="0, -1, 0"/><transform '
     'name="to_world"><rotate x="1" angle="90"/></transform></emitter>',
     "'direction' or 'to_world', not both"),
    ('<emitter type="directional"><medium type="homogeneous"/></emitter>',
     "cannot contain nested objects"),
    ('<emitter type="directional"><rgb name="irradiance" value="-1"/></emitter>',
     "must not be negative"),
])
def test_directional_bad_input(tmp_path, emitter, match):
    with pytest.raises(VrlclError, match=match):
        _load(tmp_path, emitter)


def test_directional_with_a_medium_outside_the_shapes_is_refused(tmp_path):
    p = tmp_path / "s.xml"
    p.write_text("""<scene version="3.0.0">
  <medium type="homogeneous" id="fog"><float name="sigma_t" value="1"/></medium>
  <sensor type="perspective"><ref name="medium" id="fog"/><film type="hdrfilm">
    <integer name="width" value="8"/><integer name="height" value="8"/></film></sensor>
  <emitter type="directional"><vector name="direction" value="0, -1, 0"/></emitter>
  <shape type="rectangle"><bsdf type="diffuse"/></shape>
</scene>""")
    with pytest.raises(VrlclError, match="s.xml:5: a directional, constant or envmap emitter in a scene with a medium"):
        vrlcl.load_scene(str(p))


@pytest.mark.parametrize("extra, match", [
    ('<emitter type="directional"><vector name="direction" value="0, -1, 0"/></emitter>',
     "thindielectric with point, spot or directional"),
    ('<integrator type="volpath"><integer name="max_depth" value="4"/></integrator>',
     "thindielectric with a finite max_depth"),
])
def test_thin_glass_where_vrlcl_would_differ_from_mitsuba_is_refused(tmp_path, extra, match):
    p = tmp_path / "s.xml"
    p.write_text(f"""<scene version="3.0.0">
  <sensor type="perspective"><film type="hdrfilm">
    <integer name="width" value="8"/><integer name="height" value="8"/></film></sensor>
  {extra}
  <shape type="rectangle"><bsdf type="thindielectric"/></shape>
</scene>""")
    with pytest.raises(VrlclError, match="s.xml:5: a " + match):
        vrlcl.load_scene(str(p))
