"""The paper's experiments (vrlcl.experiments.convergence, `vrlcl reference --vrl`, `vrlcl bench
convergence --reference`): a resumed reference is the same render as an uninterrupted one, the
MSE against a noisy reference is unbiased, the speed-up arithmetic, and the CLI end to end."""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import vrlcl
from vrlcl.experiments import convergence as cv
from vrlcl.errors import VrlclError

SCENE = str(Path(__file__).resolve().parents[1] / "scenes" / "cornell-fog.xml")
SMALL = dict(vrls=60, alpha=16.0, slices=12)


def _scene():
    return vrlcl.load_scene(SCENE, {"res": "16"})


def test_resumed_reference_equals_one_uninterrupted_render(tmp_path, dctx):
    """Stopping and continuing a reference must not change it: the random numbers are keyed by
    (seed, pass, ...), so passes 3..4 of a resumed render are those of a straight one."""
    a = tmp_path / "a.exr"
    first = cv.vrl_reference(_scene(), a, passes=2, device=dctx, progress=False, **SMALL)
    assert first["passes"] == 2
    resumed = cv.vrl_reference(_scene(), a, passes=4, device=dctx, progress=False, **SMALL)
    straight = cv.vrl_reference(_scene(), tmp_path / "b.exr", passes=4, device=dctx,
                                progress=False, **SMALL)
    assert resumed["passes"] == straight["passes"] == 4
    np.testing.assert_allclose(resumed["mean"], straight["mean"], rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(resumed["var"], straight["var"], rtol=1e-4, atol=1e-10)
    assert resumed["mean"].max() > 0
    again = cv.vrl_reference(_scene(), a, passes=4, device=dctx, progress=False, **SMALL)
    assert again["passes"] == 4                     # already there: nothing rendered


def test_mse_against_a_noisy_reference_is_unbiased():
    """E[mean (a − r)² − mean Var(r)] = MSE(a): checked on synthetic images where MSE(a) is
    known, to within 5 standard errors of the estimate over 200 trials."""
    rng = np.random.default_rng(3)
    truth = rng.uniform(0.5, 2.0, (24, 24, 3))
    sa, sr = 0.1, 0.3                               # the reference noisier than the image
    est = [cv.mse_against(truth + rng.normal(0, sa, truth.shape),
                          {"mean": truth + rng.normal(0, sr, truth.shape),
                           "var": np.full(truth.shape, sr ** 2)}) for _ in range(200)]
    se = np.std(est, ddof=1) / np.sqrt(len(est))
    assert abs(np.mean(est) - sa ** 2) < 5 * se


def test_mse_against_rejects_a_reference_of_another_size():
    with pytest.raises(VrlclError, match="reference is 4x4"):
        cv.mse_against(np.zeros((8, 8, 3)), {"mean": np.zeros((4, 4, 3)), "var": np.zeros((4, 4, 3))})


def test_speedups_ratio_of_means_with_propagated_error():
    res = {"unclustered": {"c": [10.0, 12.0], "c_var": [], "wall": [], "wall_var": [],
                           "clusters_per_slice": [300, 300], "seconds": [5, 5], "pairs": [9, 9],
                           "clustering_share": [0, 0], "prep_share": [0, 0],
                           "stage_shares": [{"gather": 0.9}, {"gather": 0.8}]},
           "fixed:5": {"c": [2.0, 2.0], "c_var": [], "wall": [], "wall_var": [],
                       "clusters_per_slice": [60, 60], "seconds": [1, 1], "pairs": [2, 2],
                       "clustering_share": [0.1, 0.2], "prep_share": [0.2, 0.3],
                       "stage_shares": [{"gather": 0.5, "matrix": 0.1}, {"gather": 0.7}]},
           "fixed:20": {"c": [1.0, 1.0], "c_var": [], "wall": [], "wall_var": [],
                        "clusters_per_slice": [15, 15], "seconds": [1, 1], "pairs": [1, 1],
                        "clustering_share": [0.1, 0.1], "prep_share": [0.2, 0.2],
                        "stage_shares": [{"gather": 0.5}, {"gather": 0.5}]}}
    rows = cv.speedups(res)
    m, e = rows["fixed:5"]["c"]
    assert m == pytest.approx(11.0 / 2.0)
    assert e == pytest.approx(5.5 * (np.std([10, 12], ddof=1) / np.sqrt(2) / 11))
    assert "c_var" not in rows["fixed:5"]           # no data, no column
    assert rows["fixed:5"]["prep_share"] == pytest.approx(0.25)
    assert rows["fixed:5"]["stage_shares"] == pytest.approx({"gather": 0.6, "matrix": 0.05})
    assert cv.best_fixed(rows)[0] == "fixed:20"
    table = cv.format_table(rows)
    assert "| fixed:20 | 11.00 ±" in table and "pairs × MSE" in table


def test_paired_speedup_cancels_what_a_seed_does_to_every_method():
    # seed 0's VRLs make both methods 8x worse: the ratio of means follows that seed, the
    # paired ratio is the per-seed ratio, here 3 in every seed with no spread
    base = [80.0, 10.0, 12.0, 9.0]
    fast = [x / 3.0 for x in base]
    g, e = cv.paired(base, fast)
    assert g == pytest.approx(3.0) and e == pytest.approx(0.0, abs=1e-12)
    # spread: the geometric mean of the ratios, its error from the logs' standard error
    g, e = cv.paired([4.0, 9.0], [1.0, 1.0])
    assert g == pytest.approx(6.0)
    assert e == pytest.approx(6.0 * np.std(np.log([4.0, 9.0]), ddof=1) / np.sqrt(2))
    assert cv.paired([1.0], [1.0]) is None and cv.paired([1.0, 2.0], [1.0]) is None
    res = {m: {"c": list(c), "c_var": [], "wall": [], "wall_var": [], "clusters_per_slice": [1],
               "seconds": [1], "pairs": [1], "clustering_share": [0], "prep_share": [0],
               "stage_shares": [{}]} for m, c in (("unclustered", base), ("adaptive", fast))}
    rows = cv.speedups(res)
    assert rows["adaptive"]["paired_c"][0] == pytest.approx(3.0)
    assert "pairs × MSE, paired" in cv.format_table(rows)


def test_unknown_method_is_a_clear_error():
    with pytest.raises(VrlclError, match="fixed:BETA"):
        cv.convergence(_scene(), ["fixd:5"], passes=1, repeats=1)


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "vrlcl", *args], capture_output=True, text=True,
                          timeout=300)


def test_cli_reference_then_bench_against_it(tmp_path):
    ref = tmp_path / "ref.exr"
    common = ["-D", "res=16", "--alpha", "16"]
    p = _cli("reference", SCENE, "--vrl", "-o", str(ref), "--passes", "3", "-q", *common)
    assert p.returncode == 0, p.stderr
    assert "3 passes" in p.stderr and ref.with_name("ref.exr.state.npz").is_file()
    p = _cli("reference", SCENE, "--vrl", "-o", str(ref), "--passes", "5", "-q", *common)
    assert p.returncode == 0 and "5 passes" in p.stderr, p.stderr
    out = tmp_path / "bench"
    p = _cli("bench", "convergence", SCENE, *common, "--vrls", "60", "--slices", "12",
             "--passes", "2", "--repeats", "2", "--betas", "4", "--reference", str(ref),
             "--methods", "adaptive,adaptive@defensive=0@near_field=0", "--out", str(out))
    assert p.returncode == 0, p.stderr
    assert "fixed:4" in p.stdout and "(5 passes)" in p.stdout
    data = json.loads((out / "results.json").read_text())
    assert set(data["speedups"]) == {"adaptive", "adaptive@defensive=0@near_field=0", "unclustered",
                                     "fixed:4"}
    for spec, raw in data["raw"].items():
        assert len(raw["c"]) == len(raw["c_var"]) == 2 and all(np.isfinite(raw["c"]))
    assert (out / "table.md").is_file() and (out / "speedups.png").stat().st_size > 5000


def test_method_specs_carry_settings_into_the_renders():
    assert cv.parse_method("adaptive@defensive=0.1@near_field=auto") == (
        "adaptive", None, {"defensive": 0.1, "near_field": "auto"})
    assert cv.parse_method("fixed:8@gather_k=2") == ("fixed", 8.0, {"gather_k": 2})
    assert cv.parse_method("adaptive@vrls=600") == ("adaptive", None, {"vrls": 600})
    res = cv.convergence(_scene(), ["adaptive@near_field=0"], passes=1, repeats=1, vrls=40)
    assert list(res) == ["adaptive@near_field=0"]


def test_cli_bench_variance_reports_the_expected_speed_up(tmp_path):
    """vrlcl bench variance on a small scene: one row per ε, finite expected convergence
    constants, and the unclustered baseline; the JSON has every pass' terms."""
    out = tmp_path / "v.json"
    p = _cli("bench", "variance", SCENE, "-D", "res=16", "--eps", "0,0.2", "--passes", "1",
             "--seeds", "1", "--json", str(out))
    assert p.returncode == 0, p.stderr
    assert "speed-up pairs" in p.stdout and "unclustered V" in p.stdout
    data = json.loads(out.read_text())
    assert [r["eps"] for r in data["rows"]] == [0.0, 0.2]
    assert all(np.isfinite(r["c_pairs"]) and r["c_pairs"] > 0 for r in data["rows"])
    assert data["unclustered"]["work"] > 0


@pytest.mark.parametrize("args, needle", [
    (["reference", SCENE, "-o", "x.exr"], "--spp"),
    (["reference", SCENE, "--vrl", "--spp", "4", "-o", "x.exr"], "--passes"),
    (["reference", SCENE, "--vrl", "-o", "x.png"], ".exr"),
    (["bench", "convergence", SCENE, "--reference", "nope.exr"], "nope.exr"),
    (["bench", "convergence", SCENE, "--betas", "five"], "fixed:five"),
    (["bench", "convergence", SCENE, "--methods", "adaptive@bogus=1"], "unknown setting 'bogus'"),
    (["bench", "convergence", SCENE, "--methods", "adaptive@defensive=x"], "bad value"),
    (["bench", "variance", SCENE, "--eps", "0,1.5"], "--eps"),
])
def test_bad_experiment_input_is_one_line_exit_2(args, needle):
    p = _cli(*args)
    assert p.returncode == 2, (p.returncode, p.stderr)
    lines = [l for l in p.stderr.splitlines() if l.strip()]
    assert len(lines) == 1 and lines[0].startswith("vrlcl: error: ") and needle in lines[0], p.stderr
