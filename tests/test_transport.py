"""Complete light transport against Mitsuba 3 (ALGORITHM.md Part A.2): E + D + V + R on the
scenes of scenes/tests/ against the stored Mitsuba 3 ``volpath`` references of
tests/data/reference/ (tests/data/make_references.py), plus the statistics and CLI plumbing of
vrlcl/experiments/reference.py and vrlcl/commands/{reference,compare}.py.

The stages are driven directly (DeviceScene, EyePass, DirectLighting, Residual, LightTracer +
Gather unclustered), as Renderer.render_pass does, so that every term is accumulated on its own.
One test pass = one light-tracing pass (V, unclustered, every VRL for every pixel), E + D with
EYE_SUB samples per pixel (cheap, and E's glints need many samples; stratified within the pass,
common/qmc.h, as a render's are) and R with R_SAMPLES paths per pixel (stratified likewise). Per pixel the mean and the variance of the mean over the passes are compared with the
reference by vrlcl.experiments.reference.compare:

* Z = (a − b) / sqrt(va + vb) for every 2×2 pixel block and channel, two-sided p-values with
  Welch–Satterthwaite degrees of freedom (Student t), Bonferroni-corrected at α = 0.01 over all
  24·24·3 tests. Blocks, not pixels: path-traced caustics (R: light reached only through glass
  or a mirror) and E's glints are so skewed that at the sample counts a test can afford, a
  per-pixel mean is not yet normal and its plug-in variance too often too small (the extreme
  per-pixel Z are nearly all negative: vrlcl low where it has not yet seen its rare large
  samples); a block mean averages 4× more samples. The per-pixel Z are reported too, and at most
  2.5 % of them may exceed 3 (0.27 % for a normal Z), which still catches local biases;
* the image mean per channel within max(1 %, 4 combined standard errors) of the reference's
  (4 SE: a false alarm rate of 6e-5 per channel when the 1 % bound is the looser one). vrlcl's
  standard error comes from the spread of the per-pass image means (the pixels of one pass share
  its VRLs, so their errors are correlated), Mitsuba's from its per-pixel variances (independent
  pixels).
"""
import os
import sys
from pathlib import Path

import numpy as np
import pyopencl as cl
import pytest

import vrlcl
from vrlcl import imageio
from vrlcl.commands import compare as compare_cmd, reference as reference_cmd
from vrlcl.direct import DirectLighting
from vrlcl.errors import VrlclError
from vrlcl.experiments import reference
from vrlcl.eyepass import EyePass
from vrlcl.gather import Gather
from vrlcl.lighttrace import LightTracer
from vrlcl.residual import Residual
from vrlcl.scene.device import DeviceScene

ROOT = Path(__file__).resolve().parents[1]
SCENES = ROOT / "scenes" / "tests"
REF = ROOT / "tests" / "data" / "reference"
ALPHA = 0.01
MEAN_REL_TOL = 0.01
MEAN_SE_TOL = 4.0
BLOCK = 2              # the Z test's verdict is on BLOCK x BLOCK pixel blocks (see the top)
MAX_FRAC_Z3 = 0.025    # per pixel: at most this fraction of |Z| > 3 (0.27 % for a normal Z)


def _scene(name, **defines):
    return vrlcl.load_scene(str(SCENES / f"{name}.xml"), {k: str(v) for k, v in defines.items()})


class Terms:
    """Per-term running sums over passes: ED (the film's direct layer, E + D), V, R and their
    per-pass sum, and E of the pass' first sample alone (for the tests of which terms vanish)."""

    NAMES = ("E", "ED", "V", "R", "sum")

    def __init__(self, shape, block=BLOCK):
        self.n = 0
        self.block = block
        bshape = (shape[0] // block, shape[1] // block, 3)
        self.s1 = {k: np.zeros(shape) for k in self.NAMES}
        self.s2 = {k: np.zeros(shape) for k in self.NAMES}
        self.b1 = {k: np.zeros(bshape) for k in self.NAMES}    # block-mean images
        self.b2 = {k: np.zeros(bshape) for k in self.NAMES}
        self.m1 = {k: np.zeros(3) for k in self.NAMES}         # per-pass image means
        self.m2 = {k: np.zeros(3) for k in self.NAMES}

    def add(self, imgs):
        imgs = dict(imgs)
        imgs["sum"] = sum(imgs[k] for k in ("ED", "V", "R"))
        for k in self.NAMES:
            x = np.asarray(imgs[k], np.float64)
            self.s1[k] += x
            self.s2[k] += x * x
            xb = reference.block_mean(x, self.block)
            self.b1[k] += xb
            self.b2[k] += xb * xb
            im = x.reshape(-1, 3).mean(0)
            self.m1[k] += im
            self.m2[k] += im * im
        self.n += 1

    def mean(self, k="sum"):
        return self.s1[k] / self.n

    def var_of_mean(self, k="sum"):
        m = self.mean(k)
        return np.maximum(self.s2[k] / self.n - m * m, 0.0) / (self.n - 1)

    def image_mean_var(self, k="sum"):
        """Variance of the image mean per channel, from the per-pass image means: the pixels of
        a pass are correlated (one set of VRLs for all of them)."""
        m = self.m1[k] / self.n
        return np.maximum(self.m2[k] / self.n - m * m, 0.0) / (self.n - 1)

    def as_compare_input(self, k="sum", blocks=False):
        """compare() input: per pixel, or per block with the exact variance of the block means
        over passes (the pixels of one pass are correlated through V's VRLs)."""
        if not blocks:
            return {"beauty": self.mean(k), "variance": self.var_of_mean(k), "passes": self.n,
                    "mean_var": self.image_mean_var(k)}
        m = self.b1[k] / self.n
        v = np.maximum(self.b2[k] / self.n - m * m, 0.0) / (self.n - 1)
        return {"beauty": m, "variance": v, "passes": self.n, "mean_var": self.image_mean_var(k)}


def render_terms(dctx, scene, passes, eye_sub=8, r_samples=16, vrls=100, seed=7, kvv=2, kvs=2):
    """Render ``passes`` passes of every term of ``scene``; returns (Terms, info)."""
    ds = DeviceScene(dctx, scene)
    eye = EyePass(dctx, ds)
    direct = DirectLighting(dctx, ds, eye, samples=eye_sub)
    resid = Residual(dctx, ds, eye, samples=r_samples)
    lights = LightTracer(dctx, ds)
    gather = Gather(dctx, ds, eye)
    num_paths = lights.calibrate(seed, vrls)
    H, W, P = eye.height, eye.width, eye.num_pixels
    terms = Terms((H, W, 3))
    nonfinite = 0
    for k in range(passes):
        imgs = {"V": np.zeros((H, W, 3))}
        eye.trace(seed, k)
        if num_paths:
            v = lights.trace(seed, k, num_paths)
            if len(v):
                buf = cl.Buffer(dctx.ctx, cl.mem_flags.READ_ONLY | cl.mem_flags.COPY_HOST_PTR,
                                hostbuf=v)
                n = len(v)
                img, nf = gather.render(buf, np.zeros(P, np.int32), np.array([0, n], np.int32),
                                        np.arange(n, dtype=np.int32), np.ones(n, np.float32),
                                        seed, k, kvv, kvs)
                imgs["V"] = img
                nonfinite += nf
        imgs["E"] = eye.read_emitted()
        imgs["ED"], nf = direct.render(seed, k)
        nonfinite += nf
        imgs["R"], nf = resid.render(seed, k)
        nonfinite += nf
        terms.add(imgs)
    return terms, {"num_paths": num_paths, "nonfinite": nonfinite + lights.nonfinite_paths}


def check_against_reference(terms, name, png_dir=None):
    ref = REF / f"{name}.exr"
    if not ref.is_file():
        pytest.fail(f"missing reference {ref}: run tests/data/make_references.py")
    layers, header = imageio.read_exr(ref, with_header=True)
    rb = {"beauty": reference.block_mean(layers["beauty"], BLOCK),
          "variance": reference.block_mean(layers["variance"], BLOCK) / BLOCK ** 2,   # independent pixels
          "passes": reference._header_passes(header)}
    png = None if png_dir is None else Path(png_dir) / f"{name}-z.png"
    per_pixel = reference.compare(terms.as_compare_input(), str(ref), png=png, alpha=ALPHA)
    r = reference.compare(terms.as_compare_input(blocks=True), rb, alpha=ALPHA)
    r["block"] = BLOCK          # (binned here, with the exact variance of vrlcl's block means)
    report = (f"{name}, per pixel:\n" + reference.format_report(per_pixel)
              + f"\n{name}, {BLOCK}x{BLOCK} blocks:\n" + reference.format_report(r))
    print(report)
    assert r["agree"], report
    assert per_pixel["frac_z_gt_3"] < MAX_FRAC_Z3, report
    ma, mb, se = (np.asarray(r[k]) for k in ("mean_a", "mean_b", "mean_se"))
    tol = np.maximum(MEAN_REL_TOL * np.abs(mb), MEAN_SE_TOL * se)
    assert np.all(np.abs(ma - mb) <= tol), report + f"\ntolerance {tol}"
    return r


# ------------------------------------------------------------------------------------------------
# E + D + R without media (V = 0), and every term on the medium scenes
# ------------------------------------------------------------------------------------------------
def test_no_media_emission_direct_residual_match_mitsuba(dctx, tmp_path):
    """No medium: V must be 0 (no VRL), and E + D + R must equal Mitsuba: direct light through
    mirror/glass chains, indirect light, and the caustics of the mirror and the glass sphere."""
    terms, info = render_terms(dctx, _scene("no-media"), passes=240, eye_sub=8, r_samples=64)
    assert info["num_paths"] == 0
    assert not terms.s1["V"].any()
    assert info["nonfinite"] == 0
    check_against_reference(terms, "no-media", tmp_path)


def test_max_depth_counts_vertices_as_mitsuba(dctx, tmp_path):
    """Diffuse surfaces only (no delta event, no medium): max_depth 1 leaves only the light
    (D = R = 0), 2 direct light only (R = 0), and 3 one indirect bounce must equal Mitsuba's
    volpath at max_depth 3."""
    for md, r_zero in ((1, True), (2, True)):
        terms, _ = render_terms(dctx, _scene("diffuse-room", res=16, max_depth=md), passes=2,
                                eye_sub=1, r_samples=4)
        assert not terms.s1["R"].any()
        assert (terms.s1["ED"] - terms.s1["E"]).any() == (md >= 2)     # one sample: ED − E = D
        assert terms.s1["E"].any()
    terms, info = render_terms(dctx, _scene("diffuse-room", max_depth=3), passes=128, eye_sub=4,
                               r_samples=16)
    assert info["num_paths"] == 0 and info["nonfinite"] == 0
    assert terms.s1["R"].any()
    check_against_reference(terms, "diffuse-room-depth3", tmp_path)


MEDIUM_SCENES = {
    # name: (passes, eye sub-passes, R paths per pass, VRLs per pass). R's caustic paths (light
    # reached only through a mirror or glass) are heavy-tailed: they need many paths per pixel
    # before the per-pixel means are close enough to normal for the t test; R costs little.
    "fog-ball": (128, 4, 1, 200),
    "glass-medium": (128, 8, 64, 150),
    "mirror-fog": (96, 8, 64, 150),
    "metal-glass-fog": (96, 8, 64, 150),
    "sun-fog": (128, 4, 16, 150),
    "fog-room": (128, 4, 16, 150),
    "spot-fog": (128, 8, 64, 150),
    "rough-fog": (96, 8, 64, 150),
    "plastic-fog": (96, 8, 64, 150),
    "sky-fog": (96, 8, 16, 150),
    "envmap-fog": (96, 8, 16, 150),
    "disk-fog": (96, 8, 16, 150),
    "tube-fog": (96, 8, 64, 150),
    "frosted-fog": (96, 8, 16, 150),
    "texture-fog": (96, 8, 16, 150),
    "gloss-fog": (96, 8, 64, 150),
}


@pytest.mark.parametrize("name", sorted(MEDIUM_SCENES))
def test_medium_scene_all_terms_match_mitsuba(dctx, tmp_path, name):
    passes, eye_sub, r_samples, vrls = MEDIUM_SCENES[name]
    terms, info = render_terms(dctx, _scene(name), passes, eye_sub, r_samples, vrls)
    assert info["num_paths"] > 0
    assert info["nonfinite"] == 0
    if name == "fog-ball":
        # no surface but the null sphere, no delta event, a point light: E = R = 0 exactly
        assert not terms.s1["E"].any() and not terms.s1["R"].any()
    check_against_reference(terms, name, tmp_path)


# ------------------------------------------------------------------------------------------------
# D alone against an independent quadrature
# ------------------------------------------------------------------------------------------------
def _fog_ball_single_scattering(scene, origins, dirs, nodes=256):
    """Single scattering of the fog ball's point light along rays (o, d) (unit d), by
    Gauss–Legendre quadrature: ∫ σs f_HG(d·wi) T(u) T_ball(x→light) I/|light − x|² du over the
    piece of the ray inside the ball (vacuum outside)."""
    m = scene.media[0]
    st, ss, g = np.asarray(m.sigma_t, float), np.asarray(m.sigma_s, float), float(m.g)
    sh = scene.shapes[0]
    c, R = np.asarray(sh.center, float), float(sh.radius)
    pe = scene.point_emitters[0]
    lp, inten = np.asarray(pe.position, float), np.asarray(pe.intensity, float)
    xg, wg = np.polynomial.legendre.leggauss(nodes)
    out = np.zeros((len(origins), 3))
    for i, (o, d) in enumerate(zip(origins, dirs)):
        oc = o - c
        b = oc @ d
        disc = b * b - (oc @ oc - R * R)
        if disc <= 0:
            continue
        t0, t1 = -b - np.sqrt(disc), -b + np.sqrt(disc)
        u = 0.5 * (xg + 1) * (t1 - t0)                       # distance inside the ball
        x = o + (t0 + u)[:, None] * d
        v = lp - x
        dist = np.linalg.norm(v, axis=1)
        wi = v / dist[:, None]
        # the light is outside the ball: the shadow ray's piece inside the ball ends where it
        # leaves the sphere
        xc = x - c
        bb = np.sum(xc * wi, 1)
        inside = -bb + np.sqrt(np.maximum(bb * bb - (np.sum(xc * xc, 1) - R * R), 0.0))
        cos = wi @ d
        fp = (1 - g * g) / (4 * np.pi * (1 + g * g - 2 * g * cos) ** 1.5)
        f = (ss[None] * fp[:, None] * np.exp(-st[None] * u[:, None]) * np.exp(-st[None] * inside[:, None])
             * inten[None] / (dist ** 2)[:, None])
        out[i] = 0.5 * (t1 - t0) * (wg @ f)
    return out


def test_direct_single_scattering_matches_quadrature(dctx):
    """D on pixel-centre eye rays of the fog ball (HG g = 0.4, chromatic σt, point light
    outside the ball) against numpy quadrature of the single-scattering integral."""
    scene = _scene("fog-ball", res=16)
    ds = DeviceScene(dctx, scene)
    eye = EyePass(dctx, ds)
    direct = DirectLighting(dctx, ds, eye)             # one sample: on these chains
    eye.trace(1, 0, centre=True)                       # the same centre rays every pass
    passes = 800
    s1 = np.zeros((16, 16, 3))
    s2 = np.zeros((16, 16, 3))
    for k in range(passes):
        img, nf = direct.render(1, k, emission=False)
        assert nf == 0
        s1 += img
        s2 += img.astype(np.float64) ** 2
    mean = s1 / passes
    var = np.maximum(s2 / passes - mean ** 2, 0) / (passes - 1)
    segs = np.empty(eye.num_pixels * eye.max_segments, vrlcl.cl.dtypes.EYE_SEGMENT)
    cl.enqueue_copy(dctx.queue, segs, eye.segments)
    # the centre rays, rebuilt from the camera
    cam = ds.camera
    o = np.array([cam["ox"], cam["oy"], cam["oz"]], float)
    dvec = np.array([cam["dx"], cam["dy"], cam["dz"]], float)
    rvec = np.array([cam["rx"], cam["ry"], cam["rz"]], float)
    uvec = np.array([cam["ux"], cam["uy"], cam["uz"]], float)
    j, i = np.mgrid[0:16, 0:16]
    u, v = (i.ravel() + 0.5) / 16, (j.ravel() + 0.5) / 16
    dirs = dvec[None] + (2 * u - 1)[:, None] * rvec[None] + (1 - 2 * v)[:, None] * uvec[None]
    dirs /= np.linalg.norm(dirs, axis=1)[:, None]
    expect = _fog_ball_single_scattering(scene, np.repeat(o[None], len(dirs), 0), dirs).reshape(16, 16, 3)
    hit = expect.sum(2) > 0
    assert hit.sum() > 80
    z = (mean - expect) / np.sqrt(var + 1e-30)
    p = reference.two_sided_p(z[hit], passes - 1)
    assert p.min() * p.size > ALPHA, f"max |Z| {np.abs(z[hit]).max():.2f}"
    rel = mean[hit].sum(0) / expect[hit].sum(0) - 1
    se = np.sqrt(var[hit].sum(0)) / expect[hit].sum(0)
    assert np.all(np.abs(rel) < np.maximum(0.005, 4 * se)), (rel, se)
    assert not mean[~hit].any()


# ------------------------------------------------------------------------------------------------
# vrlcl.experiments.reference: statistics, EXR layout; the reference and compare commands
# ------------------------------------------------------------------------------------------------
def _fake_render(rng, truth, sd, passes):
    x = truth[None] + sd[None] * rng.standard_normal((passes,) + truth.shape)
    return {"beauty": x.mean(0), "variance": x.var(0, ddof=1) / passes, "passes": passes}


def test_compare_statistics(tmp_path):
    rng = np.random.default_rng(5)
    truth = rng.uniform(0.1, 1.0, (24, 24, 3))
    sd = 0.3 * truth
    a, b = _fake_render(rng, truth, sd, 32), _fake_render(rng, truth, sd, 64)
    r = reference.compare(a, b, png=tmp_path / "z.png")
    assert r["agree"] and r["dof"] == "t" and r["tests"] == 24 * 24 * 3
    assert r["frac_z_gt_3"] < 0.02 and abs(np.asarray(r["mean_z"])).max() < 4
    assert (tmp_path / "z.png").stat().st_size > 100
    biased = dict(b, beauty=b["beauty"] * 1.2)
    r = reference.compare(a, biased)
    assert not r["agree"] and np.all(np.asarray(r["rel_diff"]) < -0.1)
    # a single wrong pixel is found
    one = dict(b, beauty=b["beauty"].copy())
    one["beauty"][3, 4, 1] += 20 * np.sqrt(a["variance"][3, 4, 1] + b["variance"][3, 4, 1])
    assert not reference.compare(a, one)["agree"]
    # exactly equal noiseless pixels (both variances 0) are not flagged
    flat = {"beauty": np.ones((4, 4, 3)), "variance": np.zeros((4, 4, 3))}
    noisy = {"beauty": np.ones((4, 4, 3)) * (1 + 1e-8), "variance": np.zeros((4, 4, 3))}
    assert reference.compare(flat, noisy)["agree"]
    with pytest.raises(VrlclError):
        reference.compare({"beauty": np.ones((4, 4, 3))}, {"beauty": np.ones((4, 4, 3))})
    with pytest.raises(VrlclError):
        reference.compare(flat, {"beauty": np.ones((5, 4, 3)), "variance": np.zeros((5, 4, 3))})


def test_compare_reads_exr_layout_and_cli(tmp_path, capsys):
    """compare() on EXR files in vrlcl's layout (beauty, variance, vrlcl.passes), and the
    `reference` / `compare` sub-commands as the CLI builds them."""
    import argparse
    rng = np.random.default_rng(9)
    truth = rng.uniform(0.1, 1.0, (16, 16, 3))
    paths = []
    for i, bias in enumerate((1.0, 1.0, 1.5)):
        d = _fake_render(rng, truth * bias, 0.2 * truth, 16)
        p = tmp_path / f"r{i}.exr"
        imageio.write_exr(p, {"beauty": d["beauty"], "variance": d["variance"]},
                          metadata={"vrlcl.passes": "16"})
        paths.append(str(p))
    r = reference.compare(paths[0], paths[1])
    assert r["agree"] and r["dof"] == "t"

    class P(argparse.ArgumentParser):
        def error(self, message):
            raise VrlclError(message)

    parser = P(prog="vrlcl")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=P)
    reference_cmd.add_parser(sub)
    compare_cmd.add_parser(sub)
    a = parser.parse_args(["reference", "s.xml", "-o", "o.exr", "--spp", "64", "-D", "res=8"])
    assert a.spp == 64 and a.batches == reference.DEFAULT_BATCHES and a.defines == [("res", "8")]
    for bad in (["reference", "s.xml", "-o", "o.exr", "--spp", "0"], ["reference", "s.xml", "--spp", "4"],
                ["compare", "a.exr"], ["compare", "a.exr", "b.exr", "--alpha", "2"]):
        with pytest.raises(VrlclError):
            parser.parse_args(bad)
    png = tmp_path / "d.png"
    assert compare_cmd.run(parser.parse_args(["compare", paths[0], paths[1], "--png", str(png)])) == 0
    assert png.is_file() and "AGREE" in capsys.readouterr().out
    assert compare_cmd.run(parser.parse_args(["compare", paths[0], paths[2]])) == 1
    with pytest.raises(VrlclError):
        compare_cmd.run(parser.parse_args(["compare", paths[0], str(tmp_path / "none.exr")]))
    with pytest.raises(VrlclError):
        reference_cmd.run(parser.parse_args(["reference", "s.xml", "-o", "o.png", "--spp", "4"]))


def test_missing_mitsuba_is_a_clear_error(monkeypatch):
    import importlib.util
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "mitsuba" else real(name, *a))
    monkeypatch.delenv("VRLCL_MITSUBA_PYTHON", raising=False)
    with pytest.raises(VrlclError, match=r"pip install vrlcl\[reference\]"):
        reference.mitsuba_python()
    monkeypatch.setenv("VRLCL_MITSUBA_PYTHON", "/some/python")
    with pytest.raises(VrlclError, match="VRLCL_MITSUBA_PYTHON=/some/python does not exist"):
        reference.mitsuba_python()
    monkeypatch.setenv("VRLCL_MITSUBA_PYTHON", sys.executable)   # named: taken before this one
    assert reference.mitsuba_python() == sys.executable


def _have_mitsuba():
    try:
        py = reference.mitsuba_python()
    except VrlclError:
        return None
    import subprocess
    ok = subprocess.run([py, "-c", "import mitsuba"], capture_output=True).returncode == 0
    return py if ok else None


@pytest.mark.skipif(_have_mitsuba() is None,
                    reason="no Python with Mitsuba (set VRLCL_MITSUBA_PYTHON to run this)")
def test_render_mitsuba_writes_mean_and_variance(tmp_path):
    out = tmp_path / "ref.exr"
    info = reference.render_mitsuba(SCENES / "fog-ball.xml", out, 32, variant="scalar_rgb",
                                    defines={"res": 8}, passes=4)
    assert info["spp"] == 32 and info["batches"] == 4 and info["resolution"] == [8, 8]
    assert info["rfilter"] == "BoxFilter" and info["max_depth"] == -1
    layers, header = imageio.read_exr(out, with_header=True)
    assert layers["beauty"].shape == (8, 8, 3) and layers["variance"].shape == (8, 8, 3)
    assert layers["beauty"].max() > 0 and (layers["variance"] >= 0).all()
    assert reference._header_passes(header) == 4


# ------------------------------------------------------------------------------------------------
# The whole product: the Renderer with adaptive clustering and every layer, against Mitsuba
# ------------------------------------------------------------------------------------------------
# glass-medium needs 384 passes: the light seen through the glass sphere covers a few pixels only in
# part, so their emission term is a rare event (1-2 % of eye samples, each worth about 3). At 96
# passes (one eye sample each) some of them had no hit at all, and their t statistic reached -10
# on seeds other than this one: a too-short sample of a heavy tail, not a bias. At 384 passes,
# seeds 1, 3, 7 and 21 all agree (max per-pixel |Z| 3.6-4.4).
@pytest.mark.parametrize("name, passes", [("fog-room", 96), ("glass-medium", 384)])
def test_renderer_adaptive_beauty_matches_mitsuba(tmp_path, name, passes):
    """`Renderer` as the CLI runs it (adaptive clustering, direct + vrl + residual layers):
    its beauty must match Mitsuba 3 volpath with the same statistics as above."""
    from vrlcl.integrator import Renderer, Settings
    r = Renderer(_scene(name), Settings(method="adaptive", vrls=150, seed=21, alpha=16,
                                        slices=24, residual_samples=32))
    terms = Terms((r.height, r.width, 3))
    zero = np.zeros((r.height, r.width, 3))

    def add(renderer, _stats):
        im = renderer.last_pass_images
        terms.add({"E": zero, "ED": im["direct"], "V": im["vrl"], "R": im["residual"]})

    r.run(passes=passes, progress=False, callback=add)
    assert np.allclose(terms.mean(), r.film.beauty(), rtol=1e-5, atol=1e-7)
    assert r.sidecar()["pair_evaluations"]["preprocessing"] > 0
    check_against_reference(terms, name, tmp_path)


def test_bench_transport_computes_no_efficiency_from_an_mse_its_reference_does_not_resolve():
    """experiments/transport.py: MSE less the reference's variance, and no efficiency where that
    is not RESOLVED standard errors above 0 (spot-fog's negative MSEs, which gave efficiencies of
    -30 and 1867); the median is over the resolved repeats; the squared difference, an upper
    bound of the MSE, comes with it."""
    from vrlcl.experiments import transport
    rng = np.random.default_rng(3)
    ref_var = np.full((48, 48, 3), 1e-4)
    ref = rng.normal(0.0, 1e-2, ref_var.shape)            # the reference's own noise
    for sd, resolved in ((3e-2, True), (5e-3, True), (0.0, False)):
        img = rng.normal(0.0, sd, ref.shape) if sd else np.zeros(ref.shape)
        mse, ok, sq = transport._mse(img, ref, ref_var)
        assert ok == resolved, (sd, mse)
        assert sq == pytest.approx(np.mean((img - ref) ** 2)) and sq >= mse
        if resolved:            # within 5 standard errors of sd², over the 6912 values
            se = np.std((img - ref) ** 2 - ref_var) / np.sqrt(img.size)
            assert abs(mse - sd * sd) < 5.0 * se, (sd, mse, se)
    assert transport._median([None, 2.0, 4.0]) == 3.0 and transport._median([None]) is None


def test_bench_transport_reports_each_layers_share_of_the_variance(monkeypatch):
    """bench transport's rows say which layer limits vrlcl at equal time. fog-ball has no
    surface, so no residual: its variance is the direct and VRL layers'. Each repeat's shares
    sum to 1 and it names the samples it rendered per pass. Mitsuba is left out here."""
    from vrlcl.experiments import transport

    def no_mitsuba():
        raise VrlclError("no Mitsuba in this test")
    monkeypatch.setattr(reference, "mitsuba_python", no_mitsuba)
    row = transport.transport(["fog-ball"], seconds=0.5, repeats=2)["fog-ball"]
    assert "efficiency_vs_mitsuba" not in row
    for x in row["repeats"]:
        share = x["layer_share"]
        assert set(share) == {"direct", "vrl", "residual"}
        assert sum(share.values()) == pytest.approx(1.0)
        assert share["residual"] == 0.0 and share["vrl"] > 0.0 and share["direct"] > 0.0
        assert x["samples"]["vrls"] == 300 and x["samples"]["direct"] >= 1
    assert row["layer_share"]["vrl"] == pytest.approx(np.median([x["layer_share"]["vrl"]
                                                                 for x in row["repeats"]]))
