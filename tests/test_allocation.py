"""Samples per layer and pass (vrlcl/allocation.py): the chosen counts are the model's optimum
under its floor and cost cap, the model is measured from the pilot passes, the choice is
reproducible, the allocation never changes what the film converges to, and the sidecar reports
it."""
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from vrlcl import allocation
from vrlcl.allocation import SampleAllocator, best_counts, two_point_model


def _pass_image(rng, n, b, shape=(32, 32, 3), mu=0.5):
    """A layer's pass image with n samples: variance b/n per pixel around mu."""
    return mu + rng.normal(0.0, np.sqrt(b / n), shape)


def _product(models, v, c, counts):
    return ((v + sum(models[k][0] / counts[k] for k in models))
            * (c + sum(models[k][1] * counts[k] for k in models)))


def test_best_counts_is_the_grid_optimum_within_the_floor_and_the_cost_cap():
    models = {"direct": (0.5, 1000.0), "residual": (0.05, 3000.0)}
    v_fixed, c_fixed = 0.005, 20000.0
    grid = [{"direct": nd, "residual": nr} for nd in allocation.CHOICES for nr in allocation.CHOICES]
    got = best_counts(models, v_fixed, c_fixed)
    assert got == min(grid, key=lambda x: _product(models, v_fixed, c_fixed, x))
    floor = {"direct": 1, "residual": 4}
    got = best_counts(models, v_fixed, c_fixed, floor=floor, max_cost=40000.0)
    ok = [x for x in grid if x["residual"] >= 4
          and c_fixed + 1000.0 * x["direct"] + 3000.0 * x["residual"] <= 40000.0]
    assert got == min(ok, key=lambda x: _product(models, v_fixed, c_fixed, x))
    # a layer whose samples average nothing away (b = 0) keeps its floor
    assert best_counts({"direct": (0.0, 50.0)}, 0.1, 100.0, floor={"direct": 1})["direct"] == 1
    # a floor that alone exceeds the cap is kept
    assert best_counts(models, 0.0, 1e6, floor=floor, max_cost=1.0) == floor


def test_calibration_measures_the_model_and_picks_its_optimum():
    """Pilot passes at the defaults of layers with known per-sample variances and ray counts:
    the allocator recovers them (variances to a few per cent over 8 × 3072 pixel values) and
    chooses what the true model would."""
    rng = np.random.default_rng(3)
    true = {"direct": (0.4, 900.0), "residual": (0.05, 2500.0)}
    v_vrl, c_fixed = 0.01, 30000.0
    al = SampleAllocator({"direct": "auto", "residual": "auto"})
    assert al.counts() == allocation.DEFAULTS
    pilots = []
    for _ in range(8):
        counts = al.counts()
        images = {k: _pass_image(rng, counts[k], true[k][0]) for k in counts}
        images["vrl"] = _pass_image(rng, 1, v_vrl)
        queries = {k: true[k][1] * counts[k] for k in counts}
        queries["fixed"] = c_fixed
        pilots.append((images, counts, queries))
    al.calibrate(pilots)
    m = al.model["per_sample"]
    for k in true:
        assert m[k]["variance"] == pytest.approx(true[k][0], rel=0.08)
        assert m[k]["rays"] == pytest.approx(true[k][1])
    assert al.model["fixed"]["variance"] == pytest.approx(v_vrl, rel=0.08)
    default_cost = c_fixed + sum(true[k][1] * allocation.DEFAULTS[k] for k in true)
    expect = best_counts(true, v_vrl, c_fixed, floor=allocation.DEFAULTS,
                         max_cost=allocation.pass_cost_cap(default_cost))
    assert al.chosen == expect and al.counts() == expect
    assert expect != allocation.DEFAULTS           # the test would notice a choice not made
    rep = al.report()
    assert rep["per_pass"] == expect and rep["pilot_passes"] == 8


def test_fixed_counts_are_kept_and_count_as_fixed_cost():
    al = SampleAllocator({"direct": "auto", "residual": 32})
    rng = np.random.default_rng(4)
    pilots = []
    for _ in range(4):
        counts = al.counts()
        assert counts["residual"] == 32
        images = {"direct": _pass_image(rng, counts["direct"], 0.5),
                  "residual": _pass_image(rng, 32, 0.5), "vrl": _pass_image(rng, 1, 0.01)}
        pilots.append((images, counts, {"direct": 100.0 * counts["direct"], "residual": 3200.0,
                                        "fixed": 1000.0}))
    al.calibrate(pilots)
    assert al.counts()["residual"] == 32
    assert al.model["fixed"]["rays"] == pytest.approx(4200.0)
    assert al.counts()["direct"] > 1          # cheap and noisy: more direct samples


def test_two_point_model_goes_through_both_measurements():
    n = np.asarray(allocation.CHOICES, float)
    i0, i1 = allocation.CHOICES.index(1), allocation.CHOICES.index(16)
    # variance ∝ n^-1.5 measured at 1 and 16; a first sample of 100 rays, further ones 300
    var, cost, p = two_point_model(1, 2.0, 100.0, 16, 2.0 * 16 ** -1.5, 100.0 + 15 * 300.0)
    assert p == pytest.approx(1.5)
    assert var[i0] == pytest.approx(2.0) and var[i1] == pytest.approx(2.0 * 16 ** -1.5)
    assert np.allclose(var[n <= 16], 2.0 * n[n <= 16] ** -1.5)
    assert np.allclose(var[n > 16], var[i1] * 16 / n[n > 16])     # beyond: 1/n, nothing promised
    assert np.allclose(cost, 100.0 + 300.0 * (n - 1))
    # the exponent is clamped to [1, P_MAX]: noise that says samples hurt, or a steep fall
    assert two_point_model(1, 1.0, 1.0, 4, 2.0, 4.0)[2] == 1.0
    assert two_point_model(1, 1.0, 1.0, 4, 1e-6, 4.0)[2] == allocation.P_MAX
    # a layer that has nothing left to average away at n1
    var, _, _ = two_point_model(4, 1.0, 1.0, 8, 0.0, 2.0)
    assert np.all(var[n >= 8] == 0.0)


def test_second_round_models_stratified_samples_and_costly_further_samples():
    """Layers whose variance falls as n^-p (p > 1, stratified) and whose first sample is cheaper
    than the others (the shared eye chain): the first round, which assumes b / n and r · n,
    chooses one thing; pilot passes at that choice let the second round see both effects and
    choose the true model's optimum."""
    rng = np.random.default_rng(5)
    P = {"direct": 1.7, "residual": 1.0}
    B = {"direct": 0.04, "residual": 7e-4}           # variance of a pass at n = 1
    first, further = {"direct": 1500.0, "residual": 3700.0}, {"direct": 4100.0, "residual": 3700.0}
    v_vrl, c_fixed = 1e-5, 57000.0

    def pass_var(k, n):
        return B[k] * n ** -P[k]

    def rays(k, n):
        return first[k] + further[k] * (n - 1)

    def pilots(al, passes=8):
        out = []
        for _ in range(passes):
            counts = al.counts()
            images = {k: _pass_image(rng, 1, pass_var(k, counts[k]), shape=(64, 64, 3)) for k in counts}
            images["vrl"] = _pass_image(rng, 1, v_vrl, shape=(64, 64, 3))
            queries = {k: rays(k, counts[k]) for k in counts}
            queries["fixed"] = c_fixed
            out.append((images, counts, queries))
        return out

    al = SampleAllocator({"direct": "auto", "residual": "auto"})
    al.calibrate(pilots(al))
    one_round = dict(al.chosen)
    assert al.second_round()
    al.recalibrate(pilots(al))
    assert not al.second_round() and al.pilot_passes == 16
    n = np.asarray(allocation.CHOICES, float)
    truth = {k: (pass_var(k, n), rays(k, n)) for k in P}
    cap = allocation.pass_cost_cap(c_fixed + rays("direct", 1) + rays("residual", 4))
    expect = best_counts(truth, v_vrl, c_fixed, floor=allocation.DEFAULTS, max_cost=cap)
    assert al.chosen == expect
    assert one_round != expect                   # the test would notice a second round not made
    assert al.model["first_choice"] == one_round and len(al.model["rounds"]) == 2
    assert al.model["exponent"]["direct"] == pytest.approx(1.7, abs=0.1)


def test_no_second_round_where_the_first_kept_the_defaults():
    al = SampleAllocator({"direct": "auto"})
    rng = np.random.default_rng(6)
    pilots = [({"direct": _pass_image(rng, 1, 1e-6), "vrl": _pass_image(rng, 1, 1.0)},
               {"direct": 1}, {"direct": 1e5, "fixed": 1e3}) for _ in range(4)]
    al.calibrate(pilots)
    assert al.chosen == {"direct": 1} and not al.second_round()


def test_calibration_passes_scale_with_the_film():
    assert allocation.calibration_passes(48 * 48) == 8
    assert allocation.calibration_passes(256 * 256) == 2
    assert allocation.calibration_passes(64 * 64) == 8
    assert allocation.calibration_passes(200 * 200) == 4


def test_auto_counts_render_the_same_image_as_fixed_counts_and_reproducibly(dctx):
    """Unbiased: the film of a render whose counts were chosen by the pilot converges to the
    same image as one with the default counts (image means from per-pass means, since the pixels
    of a pass share their VRLs; independent seeds; the whole pipeline with all three layers).
    Reproducible: the same seed chooses the same counts and renders the same image."""
    from vrlcl.integrator import Renderer, Settings
    from vrlcl.scene.xml import load_scene
    scene = _root() / "scenes" / "cornell-fog.xml"
    means, auto_images = {}, []
    for name, kw, seed in (("auto", dict(direct_samples="auto", residual_samples="auto"), 1),
                           ("auto", dict(direct_samples="auto", residual_samples="auto"), 1),
                           ("fixed", dict(direct_samples=1, residual_samples=4), 2)):
        sc = load_scene(scene)
        sc.camera.width = sc.camera.height = 24
        r = Renderer(sc, Settings(vrls=60, slices=4, alpha=8, seed=seed, **kw), device=dctx)
        per_pass = []
        r.run(passes=40, progress=False,
              callback=lambda rr, st: per_pass.append(sum(im.mean() for im in rr.last_pass_images.values())))
        means[name] = (np.mean(per_pass), np.std(per_pass, ddof=1) / np.sqrt(len(per_pass)))
        if name == "auto":                 # the pilots measured the model and chose
            rep = r.sidecar()["samples"]
            assert rep["requested"] == {"direct": "auto", "residual": "auto"}
            assert set(rep["model"]["per_sample"]) == {"direct", "residual"}
            assert rep["chosen"] == r.allocator.counts()
            assert rep["pilot_passes"] == 8 * len(rep["model"]["rounds"])
            assert r.film.passes == 40     # the pilots are not in the film
            auto_images.append((rep["chosen"], r.film.beauty()))
    (ma, sa), (mf, sf) = means["auto"], means["fixed"]
    assert abs(ma - mf) < 4.0 * np.hypot(sa, sf), means
    assert auto_images[0][0] == auto_images[1][0]
    assert np.array_equal(auto_images[0][1], auto_images[1][1])


def test_direct_samples_each_take_their_own_camera_ray(dctx):
    """n direct samples per pass are n E + D estimates, each on its own camera ray (direct.py)
    and stratified with the others (common/qmc.h): the variance of a pixel's pass estimate falls
    below 1/n of one sample's (here, where the sky's edges and its light sampling make the noise,
    independent samples gave 0.25 ± 0.05 over the pixels' mean at n = 4, 48 passes; stratified
    ones about 0.09), and the image stays the same (Z test of the image means)."""
    from vrlcl.integrator import Renderer, Settings
    from vrlcl.scene.xml import load_scene
    out = {}
    for n, seed in ((1, 5), (4, 6)):
        sc = load_scene(_root() / "scenes" / "tests" / "sky-fog.xml", {"res": "24"})
        r = Renderer(sc, Settings(components=("direct",), direct_samples=n, seed=seed), device=dctx)
        r.run(passes=48, progress=False)
        v = r.film.variance_of_mean("direct")
        out[n] = (r.film.mean("direct").reshape(-1, 3).mean(0), np.sqrt(v.reshape(-1, 3).sum(0)) / (v.size // 3),
                  v.mean())
    (m1, s1, v1), (m4, s4, v4) = out[1], out[4]
    assert 0.03 < v4 / v1 < 0.17, v4 / v1
    assert np.all(np.abs(m1 - m4) < 4.5 * np.hypot(s1, s4)), (m1, m4, s1, s4)


def test_cli_rejects_bad_sample_counts(tmp_path):
    scene = "scenes/cornell-fog.xml"
    for bad in ("0", "-2", "many"):
        p = subprocess.run([sys.executable, "-m", "vrlcl", "render", scene, "--residual-samples", bad,
                            "-o", str(tmp_path / "x.exr"), "--passes", "1"],
                           capture_output=True, text=True, cwd=str(_root()))
        assert p.returncode == 2, p.stderr
        assert "Traceback" not in p.stderr and "residual-samples" in p.stderr


def _root():
    return Path(__file__).resolve().parents[1]
