"""The constant environment (Mitsuba 3's ``constant``) against closed forms, through the public API
with every layer: under uniform radiance L from every direction
- a convex diffuse object of albedo ρ has radiance ρ·L at every point (each point sees the whole
  sky over its hemisphere and nothing else), and the sky is L around it;
- a medium that does not absorb (albedo 1), of any density and phase function, leaves the
  uniform field unchanged: every pixel is L, whatever its mix of E (the sky through the fog),
  D (single scattering of the sky), V (the sky's light paths, VRLs) and R;
each pixel's mean over passes is tested against the closed form by a t test with its own
measured standard error (pixels that the object's outline crosses are left out). The same holds
for an envmap whose image is uniform (sampled by its own distribution, through its own
lookups). Bad input is a one-line error. Against Mitsuba 3: tests/test_transport.py (sky-fog,
and envmap-fog for an image sky; tests/test_envmap.py tests the envmap's parts)."""
import numpy as np
import pytest

import vrlcl
from vrlcl.errors import VrlclError

L = np.array([0.5, 0.6, 0.8])
RHO = np.array([0.6, 0.5, 0.3])
RES = 24
Z_MAX = 4.5


def _xml(body, emitter=f'<emitter type="constant"><rgb name="radiance" value="{", ".join(map(str, L))}"/></emitter>'):
    return f"""<scene version="3.0.0">
  <sensor type="perspective"><float name="fov" value="40"/>
    <transform name="to_world"><lookat origin="0, 0, 4" target="0, 0, 0" up="0, 1, 0"/></transform>
    <film type="hdrfilm"><integer name="width" value="{RES}"/><integer name="height" value="{RES}"/>
      <rfilter type="box"/></film></sensor>
  {emitter}
  {body}
</scene>"""


def _sky(tmp_path, kind):
    """The emitter XML of a uniform sky of radiance L: a constant, or an envmap of a uniform
    image, turned."""
    if kind == "constant":
        return {}
    from vrlcl.imageio import write_exr
    write_exr(tmp_path / "uniform.exr", {"beauty": np.tile(L.astype(np.float32), (5, 8, 1))})
    return {"emitter": '<emitter type="envmap"><string name="filename" value="uniform.exr"/>'
                       '<transform name="to_world"><rotate x="1" angle="35"/></transform></emitter>'}


def _load(tmp_path, body, **kw):
    p = tmp_path / "sky.xml"
    p.write_text(_xml(body, **kw))
    return vrlcl.load_scene(str(p))


def _covered(scene, radius):
    """Per pixel: 1 if all of it sees the unit-centred sphere of `radius`, 0 if none, else −1."""
    o, fwd, right, up = scene.camera.basis()
    corners = []
    for du in (0.0, 1.0):
        for dv in (0.0, 1.0):
            u = (np.arange(RES)[None, :] + du) / RES
            v = (np.arange(RES)[:, None] + dv) / RES
            d = fwd + (2 * u - 1)[..., None] * right + (1 - 2 * v)[..., None] * up
            d /= np.linalg.norm(d, axis=-1, keepdims=True)
            b = d @ o
            corners.append(b * b - (o @ o - radius * radius) > 0)
    hit = np.sum(corners, axis=0)
    return np.where(hit == 4, 1, np.where(hit == 0, 0, -1))


def _rtol(r):
    """A pixel that sees the sky alone is exact up to float32 rounding: of the envmap's lookups,
    and of the float32 sum of a pass' n direct samples (2.4e-6 relative at n = 256, which auto
    may choose), about n · 2^-24 at most."""
    return 1e-6 + max(r.allocator.counts().get("direct", 1), 1) * 2.0 ** -24


def _check(r, want, use, passes):
    """Each pixel's mean over the passes against `want` by a t test (passes − 1 degrees of
    freedom, the per-pass estimates being independent), Bonferroni-corrected over the pixels and
    channels at α = 0.01; then the image mean by its standard error."""
    from scipy import stats
    mean = r.film.mean().reshape(-1, 3)[use]
    se = np.sqrt(r.film.variance_of_mean().reshape(-1, 3)[use])
    # the sky seen directly: the same value every pass, up to float32 rounding of an envmap's
    # lookups where the stratified camera positions differ (se 4e-10 on 0.8 was seen)
    exact = se <= 1e-6 * want
    assert np.allclose(mean[exact], want[exact], rtol=_rtol(r), atol=0)
    t = np.abs(mean - want)[~exact] / se[~exact]
    t_max = stats.t.isf(0.005 / max(t.size, 1), passes - 1)
    assert t.max(initial=0.0) < t_max, (t.max(), t_max, mean.mean(0), want.mean(0))
    # the image mean, with the standard error of the mean of independent pixels
    m, s = mean.mean(0), np.sqrt((se ** 2).sum(0)) / len(mean)
    assert np.all(np.abs(m - want.mean(0)) < Z_MAX * s + 1e-6), (m, want.mean(0), s)


@pytest.mark.parametrize("sky", ["constant", "envmap"])
def test_a_diffuse_sphere_under_the_sky_is_rho_times_the_sky(tmp_path, sky):
    rho = ", ".join(map(str, RHO))
    scene = _load(tmp_path, f'<shape type="sphere"><float name="radius" value="1"/>'
                            f'<bsdf type="diffuse"><rgb name="reflectance" value="{rho}"/></bsdf></shape>',
                  **_sky(tmp_path, sky))
    r = vrlcl.Renderer(scene, seed=2)
    r.run(passes=12, progress=False)
    cov = _covered(scene, 1.0).reshape(-1)
    use = cov >= 0
    want = np.where(cov[use, None] == 1, RHO * L, L)
    _check(r, want, use, 12)
    assert np.allclose(r.film.mean().reshape(-1, 3)[cov == 0], L, rtol=_rtol(r))   # the sky itself
    assert r.film.variance_of_mean().reshape(-1, 3)[cov == 1].min() > 0
    assert not r.film.mean("vrl").any()


def _fog_ball(tmp_path, phase, sky="constant"):
    return _load(tmp_path, f"""<medium type="homogeneous" id="fog"><float name="sigma_t" value="2"/>
        <float name="albedo" value="1"/>{phase}</medium>
      <shape type="sphere"><float name="radius" value="1"/><bsdf type="null"/>
        <ref name="interior" id="fog"/></shape>""", **_sky(tmp_path, sky))


@pytest.mark.parametrize("sky", ["constant", "envmap"])
def test_a_fog_that_does_not_absorb_leaves_the_sky_uniform(tmp_path, sky):
    """Per pixel unclustered, over 64 passes: a pixel's pass estimates are skewed (D's sky
    sample through the fog, max ~20x the median), so that over 16 passes a t test failed 3 of 8
    seeds with low means and small standard errors, over 64 none (max |t| 3.4 against 4.7).
    The adaptive render's clustered draws add a heavier tail (issue 11), which fails a
    per-pixel t test even over 256 passes (over 2000 its pixels' t had mean +0.07 and sd 0.99):
    for it the image mean, and clustered against unclustered per pixel in tests/test_render.py."""
    scene = _fog_ball(tmp_path, '<phase type="isotropic"/>', sky)
    r = vrlcl.Renderer(scene, seed=3, vrls=200, method="unclustered")
    r.run(passes=64, progress=False)
    _check(r, np.tile(L, (RES * RES, 1)), np.ones(RES * RES, bool), 64)
    inside = _covered(scene, 1.0).reshape(-1) == 1
    assert r.film.mean("vrl").reshape(-1, 3)[inside].min() > 0     # multiple scattering is V's
    r = vrlcl.Renderer(scene, seed=3, vrls=200)
    r.run(passes=64, progress=False)
    _check_image_mean(r)


def test_a_forward_scattering_fog_that_does_not_absorb_leaves_the_sky_uniform(tmp_path):
    """HG g = 0.6: the image mean only. Its pixels are heavy-tailed: after 16 passes most pixels
    sit low with a small standard error and a few far high, which a per-pixel t test cannot
    judge."""
    scene = _fog_ball(tmp_path, '<phase type="hg"><float name="g" value="0.6"/></phase>')
    r = vrlcl.Renderer(scene, seed=4, vrls=200)
    r.run(passes=48, progress=False)
    _check_image_mean(r)


def _check_image_mean(r):
    """The image mean against L, by its standard error (pixels taken as independent)."""
    mean = r.film.mean().reshape(-1, 3)
    se = np.sqrt(r.film.variance_of_mean().reshape(-1, 3).sum(0)) / len(mean)
    assert np.all(np.abs(mean.mean(0) - L) < Z_MAX * se), (mean.mean(0), L, se)


def test_loader_reads_mitsubas_default(tmp_path):
    scene = _load(tmp_path, '<shape type="rectangle"/>', emitter='<emitter type="constant"/>')
    np.testing.assert_array_equal(scene.environment.radiance, 1.0)


@pytest.mark.parametrize("emitter, body, match", [
    ('<emitter type="constant"/><emitter type="constant"/>', '<shape type="rectangle"/>',
     "sky.xml:6: only one environment emitter"),
    ('<emitter type="constant"><medium type="homogeneous"/></emitter>', "",
     "cannot contain nested objects"),
    ('<emitter type="constant"><rgb name="radiance" value="-1"/></emitter>', "",
     "must not be negative"),
    ('<emitter type="constant"/>', '<medium type="homogeneous" id="m"/><shape type="rectangle">'
     '<ref name="exterior" id="m"/></shape>', "a directional, constant or envmap emitter in a scene with a medium"),
])
def test_bad_input_is_one_line_error(tmp_path, emitter, body, match):
    with pytest.raises(VrlclError, match=match):
        _load(tmp_path, body, emitter=emitter)
