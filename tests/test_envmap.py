"""The envmap environment (Mitsuba 3's ``envmap``), in three parts:
- its radiance against Mitsuba's own plugin: tests/data/envmap_mitsuba.npz holds what Mitsuba's
  ``eval`` returns at 400 random directions for an OpenEXR and an sRGB PNG image, scaled and
  turned (generators tests/data/make_envmap_images.py, make_envmap_table.py);
- its sampling against its pdf (kernels/lights/emitters.h env_sample, env_pdf_sa): the pdf of a
  sampled direction is the pdf evaluated there, the pdf integrates to 1, a χ² test of sampled
  directions against the pdf's integral over bins, and E[L/pdf] against the quadrature of L;
- the loader: Mitsuba's names and defaults, one-line errors for bad input.
Under a uniform image it is the constant environment's closed forms (tests/test_constant.py);
against a Mitsuba 3 render of a whole scene: tests/test_transport.py (envmap-fog)."""
from pathlib import Path

import numpy as np
import pyopencl as cl
import pytest

import vrlcl
from vrlcl.errors import VrlclError
from vrlcl.imageio import write_exr

DATA = Path(__file__).resolve().parent / "data"
Z_MAX = 4.5
P_MIN = 1e-4


def _rotation(axis, degrees):
    a = np.asarray(axis, np.float64) / np.linalg.norm(axis)
    t = np.radians(degrees)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(t) * k + (1 - np.cos(t)) * k @ k


def _xml(emitter, body='<shape type="sphere"/>'):
    return f"""<scene version="3.0.0">
  <sensor type="perspective"><film type="hdrfilm"><integer name="width" value="8"/>
    <integer name="height" value="8"/></film></sensor>
  {emitter}
  {body}
</scene>"""


def _load(tmp_path, emitter, body='<shape type="sphere"/>'):
    p = tmp_path / "env.xml"
    p.write_text(_xml(emitter, body))
    return vrlcl.load_scene(str(p))


def _envmap(fn, scale=1.0, axis=(0, 1, 0), angle=0.0):
    a = ", ".join(map(str, axis))
    return (f'<emitter type="envmap"><string name="filename" value="{fn}"/>'
            f'<float name="scale" value="{scale}"/><transform name="to_world">'
            f'<rotate value="{a}" angle="{angle}"/></transform></emitter>')


class EnvKernels:
    """kernels/tests/emitter_test.cl on one scene."""

    def __init__(self, scene):
        from vrlcl.cl import DeviceContext
        from vrlcl.scene.device import DeviceScene
        self.d = DeviceContext()
        self.ds = DeviceScene(self.d, scene)
        self.prg = self.d.program("tests/emitter_test.cl")

    def _run(self, name, rows, width):
        rows = np.ascontiguousarray(rows, np.float32)
        out = np.empty((len(rows), width), np.float32)
        mf = cl.mem_flags
        ib = cl.Buffer(self.d.ctx, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=rows)
        ob = cl.Buffer(self.d.ctx, mf.WRITE_ONLY, out.nbytes)
        self.prg.kernel(name)(self.d.queue, (len(rows),), None, *self.ds.args(), ib,
                              np.int32(len(rows)), ob)
        cl.enqueue_copy(self.d.queue, out, ob)
        return out.astype(np.float64)

    def evals(self, dirs):
        """(radiance (n, 3), pdf per solid angle (n,)) along world directions (n, 3)."""
        o = self._run("env_evals", dirs, 4)
        return o[:, :3], o[:, 3]

    def samples(self, n, seed):
        """n sampled (directions (n, 3), pdf (n,), radiance (n, 3))."""
        o = self._run("env_samples", np.random.default_rng(seed).random((n, 2)), 8)
        return o[:, :3], o[:, 3], o[:, 4:7]


@pytest.mark.parametrize("case", range(3))
def test_radiance_is_mitsubas(tmp_path, case):
    table = np.load(DATA / "envmap_mitsuba.npz")
    fn, scale, axis, angle = str(table["cases"][case]).split("|")
    axis = [float(a) for a in axis.split(",")]
    scene = _load(tmp_path, _envmap(str(DATA / fn), scale, axis, angle))
    rgb, _ = EnvKernels(scene).evals(table[f"dirs_{case}"])
    want = table[f"rgb_{case}"]
    assert np.abs(rgb - want).max() <= 1e-4 * (1 + np.abs(want).max()), np.abs(rgb - want).max()


def _grid(n):
    """Midpoints of an n × 2n grid in (cos θ, φ) of equal solid angles 4π/(2n²), as directions."""
    c = (np.arange(n) + 0.5) / n * 2 - 1
    p = (np.arange(2 * n) + 0.5) / (2 * n) * 2 * np.pi
    C, P = np.meshgrid(c, p, indexing="ij")
    S = np.sqrt(1 - C * C)
    return np.stack([S * np.cos(P), C, S * np.sin(P)], -1).reshape(-1, 3), 4 * np.pi / (2 * n * n)


@pytest.fixture(scope="module")
def sunset_env():
    root = Path(__file__).resolve().parents[1]
    scene = vrlcl.load_scene(str(root / "scenes" / "tests" / "envmap-fog.xml"))
    return EnvKernels(scene)


def test_sampled_pdf_is_the_evaluated_pdf_and_integrates_to_one(sunset_env):
    d, pdf, L = sunset_env.samples(20000, 1)
    L2, pdf2 = sunset_env.evals(d)
    assert np.all(pdf > 0)
    np.testing.assert_allclose(pdf2, pdf, rtol=2e-3)
    np.testing.assert_allclose(L2, L, rtol=1e-5, atol=1e-6)
    g, w = _grid(600)
    _, p = sunset_env.evals(g)
    assert abs(p.sum() * w - 1) < 2e-3


def test_sampled_directions_follow_the_pdf(sunset_env):
    """χ² of 400k samples in 24 × 48 (cos θ, φ) world bins against the pdf's integral over each
    bin (a 40 × 40 midpoint quadrature per bin: the pdf is a step function with the sun's sharp
    edges); bins expecting < 20 samples are pooled."""
    from scipy import stats
    n, nb = 400_000, 24
    d, _, _ = sunset_env.samples(n, 2)
    ci = np.minimum(((d[:, 1] + 1) / 2 * nb).astype(int), nb - 1)
    pi = np.minimum((np.mod(np.arctan2(d[:, 2], d[:, 0]), 2 * np.pi) / (2 * np.pi) * 2 * nb)
                    .astype(int), 2 * nb - 1)
    counts = np.bincount(ci * 2 * nb + pi, minlength=2 * nb * nb)
    g, w = _grid(nb * 40)
    _, p = sunset_env.evals(g)
    expect = (p * w).reshape(nb, 40, 2 * nb, 40).sum(axis=(1, 3)).reshape(-1) * n
    small = expect < 20
    obs, exp = counts[~small], expect[~small]
    if small.any():
        obs, exp = np.append(obs, counts[small].sum()), np.append(exp, expect[small].sum())
    exp *= obs.sum() / exp.sum()
    chi2 = ((obs - exp) ** 2 / exp).sum()
    p_value = stats.chi2.sf(chi2, len(obs) - 1)
    assert p_value > P_MIN, (chi2, len(obs), p_value)


def test_light_sampling_estimates_the_integral_of_the_radiance(sunset_env):
    d, pdf, L = sunset_env.samples(200_000, 3)
    est = L / pdf[:, None]
    g, w = _grid(800)
    Lg, _ = sunset_env.evals(g)
    want = Lg.sum(0) * w
    se = est.std(0) / np.sqrt(len(est))
    assert np.all(np.abs(est.mean(0) - want) < Z_MAX * se + 1e-3 * want), (est.mean(0), want, se)


def test_loader_reads_mitsubas_names_and_defaults(tmp_path):
    img = np.random.default_rng(0).uniform(0, 1, (4, 6, 3)).astype(np.float32)
    write_exr(tmp_path / "sky.exr", {"beauty": img})
    scene = _load(tmp_path, '<emitter type="envmap"><string name="filename" value="sky.exr"/></emitter>')
    env = scene.environment
    np.testing.assert_allclose(env.image, img, rtol=1e-7)
    np.testing.assert_array_equal(env.to_world, np.eye(3))
    scene = _load(tmp_path, _envmap("sky.exr", 2.0, (0, 0, 1), 90))
    np.testing.assert_allclose(scene.environment.image, 2 * img, rtol=1e-7)
    np.testing.assert_allclose(scene.environment.to_world, _rotation((0, 0, 1), 90), atol=1e-6)


def test_an_srgb_png_is_decoded_to_linear(tmp_path):
    from PIL import Image
    px = np.array([[[0, 10, 128], [255, 64, 200]]] * 3, np.uint8)
    Image.fromarray(px, "RGB").save(tmp_path / "sky.png")
    scene = _load(tmp_path, '<emitter type="envmap"><string name="filename" value="sky.png"/></emitter>')
    v = px / 255.0
    want = np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)
    np.testing.assert_allclose(scene.environment.image, want, rtol=1e-12)


@pytest.mark.parametrize("emitter, body, image, match", [
    ('<emitter type="envmap"/>', None, None, "needs a <string name=\"filename\""),
    ('<emitter type="envmap"><string name="filename" value="none.exr"/></emitter>', None, None,
     "env.xml:4: image file 'none.exr' not found"),
    ('<emitter type="envmap"><string name="filename" value="sky.hdr"/></emitter>', None, "sky.hdr",
     "convert RGBE to OpenEXR"),
    ('<emitter type="envmap"><string name="filename" value="sky.exr"/></emitter>', None, "negative",
     "has a negative value at pixel"),
    ('<emitter type="envmap"><string name="filename" value="sky.exr"/></emitter>', None, "nan",
     "has a non-finite value at pixel"),
    ('<emitter type="envmap"><string name="filename" value="sky.exr"/></emitter>', None, "tiny",
     "must be at least 2×3 pixels"),
    ('<emitter type="envmap"><string name="filename" value="sky.exr"/><transform name="to_world">'
     '<scale value="2"/></transform></emitter>', None, "ok", "must be a rotation"),
    ('<emitter type="envmap"><string name="filename" value="sky.exr"/>'
     '<float name="scale" value="-1"/></emitter>', None, "ok", "must be finite and not negative"),
    ('<emitter type="envmap"><string name="filename" value="sky.exr"/><medium type="homogeneous"/>'
     '</emitter>', None, "ok", "cannot contain nested objects"),
    ('<emitter type="constant"/><emitter type="envmap"><string name="filename" value="sky.exr"/>'
     '</emitter>', None, "ok", "only one environment emitter"),
    ('<emitter type="envmap"><string name="filename" value="sky.exr"/></emitter>',
     '<medium type="homogeneous" id="m"/><shape type="rectangle"><ref name="exterior" id="m"/>'
     '</shape>', "ok", "a directional, constant or envmap emitter in a scene with a medium"),
])
def test_bad_input_is_one_line_error(tmp_path, emitter, body, image, match):
    img = np.ones((4, 6, 3), np.float32)
    if image == "negative":
        img[1, 2, 0] = -0.5
    elif image == "nan":
        img[3, 1, 2] = np.nan
    elif image == "tiny":
        img = img[:2]
    if image == "sky.hdr":
        (tmp_path / "sky.hdr").write_bytes(b"#?RADIANCE\n")
    elif image is not None:
        write_exr(tmp_path / "sky.exr", {"beauty": img})
    with pytest.raises(VrlclError, match=match):
        _load(tmp_path, emitter, body if body is not None else '<shape type="sphere"/>')
