"""Samples per layer and pass (vrlcl/allocation.py): the variance and cost models are fitted
correctly, the chosen counts are the model's optimum, the allocation never changes what the film
converges to, and the sidecar reports it."""
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from vrlcl import allocation
from vrlcl.allocation import LayerModel, SampleAllocator, best_counts


def _pass_image(rng, n, a, b, shape=(32, 32, 3), mu=0.5):
    """A layer's pass image with n samples: variance a + b/n per pixel around mu."""
    return mu + rng.normal(0.0, np.sqrt(a + b / n), shape)


def test_layer_model_recovers_variance_and_cost():
    rng = np.random.default_rng(1)
    m = LayerModel()
    a, b, t0, c = 0.02, 0.3, 0.01, 0.005
    for p in range(40):
        n = (1, 4, 16)[p % 3]
        m.add(_pass_image(rng, n, a, b), n, t0 + c * n)
    fa, fb, ft0, fc = m.fit()
    # 13 passes per count over 3072 pixel values: variances to about 2 %
    assert fa == pytest.approx(a, rel=0.2, abs=0.005)
    assert fb == pytest.approx(b, rel=0.05)
    assert (ft0, fc) == pytest.approx((t0, c), rel=1e-6)


def test_one_count_is_not_enough_to_fit():
    m = LayerModel()
    rng = np.random.default_rng(2)
    for _ in range(5):
        m.add(_pass_image(rng, 4, 0.1, 0.1), 4, 0.1)
    assert m.fit() is None


def test_best_counts_is_the_grid_optimum():
    models = {"direct": (0.01, 0.5, 0.0, 0.01), "residual": (0.0, 0.05, 0.0, 0.02)}
    v_fixed, c_fixed = 0.005, 0.1
    got = best_counts(models, v_fixed, c_fixed, tie=0.0)

    def product(nd, nr):
        var = v_fixed + 0.01 + 0.5 / nd + 0.05 / nr
        return var * (c_fixed + 0.01 * nd + 0.02 * nr)
    brute = min(((nd, nr) for nd in allocation.CHOICES for nr in allocation.CHOICES),
                key=lambda x: product(*x))
    assert (got["direct"], got["residual"]) == brute
    # with a tie margin: the cheapest counts within it
    near = [x for x in ((nd, nr) for nd in allocation.CHOICES for nr in allocation.CHOICES)
            if product(*x) <= 1.05 * product(*brute)]
    cheap = best_counts(models, v_fixed, c_fixed, tie=0.05)
    assert (cheap["direct"], cheap["residual"]) == min(near, key=lambda x: 0.01 * x[0] + 0.02 * x[1])
    # a layer whose samples average nothing away (b = 0) gets one sample
    assert best_counts({"direct": (0.3, 0.0, 0.0, 0.05)}, 0.0, 0.1)["direct"] == 1


def test_allocator_calibrates_then_picks_the_true_models_optimum():
    rng = np.random.default_rng(3)
    true = {"direct": (0.02, 0.4, 0.0, 0.01), "residual": (0.005, 0.05, 0.0, 0.03)}
    al = SampleAllocator({"direct": "auto", "residual": "auto"})
    seen = []
    for p in range(30):
        counts = al.counts()
        seen.append(counts)
        images = {k: _pass_image(rng, counts[k], *true[k][:2]) for k in counts}
        images["vrl"] = _pass_image(rng, 1, 0.01, 0.0)
        seconds = {k: true[k][2] + true[k][3] * counts[k] for k in counts}
        al.record(images, counts, seconds, wall=0.1 + sum(seconds.values()))
    # calibration alternates the two counts of each layer
    assert [tuple(c.values()) for c in seen[:4]] == [(1, 4), (2, 8), (1, 4), (2, 8)]
    assert all(seen[p] == seen[p % 2] for p in range(allocation.CALIBRATION))
    assert seen[-1] == best_counts(true, 0.01, 0.1)
    rep = al.report()
    assert rep["per_pass"] == seen[-1] and rep["calibration_passes"] == allocation.CALIBRATION
    assert set(rep["model"]) == {"direct", "residual"}


def test_fixed_counts_are_kept():
    al = SampleAllocator({"direct": "auto", "residual": 32})
    rng = np.random.default_rng(4)
    for _ in range(12):
        counts = al.counts()
        assert counts["residual"] == 32
        images = {"direct": _pass_image(rng, counts["direct"], 0.0, 0.5),
                  "residual": _pass_image(rng, 32, 0.0, 0.5), "vrl": _pass_image(rng, 1, 0.01, 0)}
        al.record(images, counts, {"direct": 0.01 * counts["direct"], "residual": 0.3}, wall=0.5)
    assert al.counts()["direct"] > 1          # cheap and noisy: more direct samples


def test_auto_counts_render_the_same_image_as_fixed_counts(dctx):
    """Unbiased: the film of a render whose counts change after calibration converges to the
    same image as one with fixed counts. Image means from per-pass means (the pixels of a pass
    share their VRLs), independent seeds, the whole pipeline with all three layers."""
    from vrlcl.integrator import Renderer, Settings
    from vrlcl.scene.xml import load_scene
    scene = _root() / "scenes" / "cornell-fog.xml"
    means = {}
    for name, kw, seed in (("auto", dict(direct_samples="auto", residual_samples="auto"), 1),
                           ("fixed", dict(direct_samples=1, residual_samples=4), 2)):
        sc = load_scene(scene)
        sc.camera.width = sc.camera.height = 24
        r = Renderer(sc, Settings(vrls=60, slices=4, alpha=8, seed=seed, **kw), device=dctx)
        per_pass = []
        r.run(passes=40, progress=False,
              callback=lambda rr, st: per_pass.append(sum(im.mean() for im in rr.last_pass_images.values())))
        means[name] = (np.mean(per_pass), np.std(per_pass, ddof=1) / np.sqrt(len(per_pass)))
        if name == "auto":                 # the models were fitted and the counts chosen
            rep = r.sidecar()["samples"]
            assert rep["requested"] == {"direct": "auto", "residual": "auto"}
            assert set(rep["model"]) == {"direct", "residual"}
            assert r.allocator.chosen is not None
    (ma, sa), (mf, sf) = means["auto"], means["fixed"]
    assert abs(ma - mf) < 4.0 * np.hypot(sa, sf), means


def test_direct_samples_each_take_their_own_camera_ray(dctx):
    """n direct samples per pass are n independent E + D estimates, each on its own camera ray
    (direct.py): the variance of a pixel's pass estimate falls to 1/n of one sample's (here
    where the sky's edges and its light sampling make the noise; 0.25 ± 0.05 over the pixels'
    mean at n = 4, 48 passes), and the image stays the same (Z test of the image means)."""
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
    assert 0.2 < v4 / v1 < 0.3, v4 / v1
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
