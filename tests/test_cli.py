"""The command line as a user meets it: renders, one-line errors with exit 2, Ctrl-C, --resume."""
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from vrlcl.imageio import read_exr

SCENE = str(Path(__file__).resolve().parents[1] / "scenes" / "cornell-fog.xml")


def vrlcl_cmd(*args, **kw):
    return subprocess.run([sys.executable, "-m", "vrlcl", *args], capture_output=True, text=True,
                          timeout=300, **kw)


def test_render_writes_exr_png_and_sidecar(tmp_path):
    out = tmp_path / "c.exr"
    p = vrlcl_cmd("render", SCENE, "-D", "res=16", "--passes", "2", "--vrls", "50", "-o", str(out), "--aux")
    assert p.returncode == 0, p.stderr
    assert out.is_file() and out.with_suffix(".png").is_file()
    layers = read_exr(out)
    assert {"beauty", "variance", "vrl", "vrl.variance", "slice_id", "clusters"} <= set(layers)
    assert layers["beauty"].shape == (16, 16, 3) and np.isfinite(layers["beauty"]).all()
    side = json.loads(out.with_suffix(".json").read_text())
    assert side["passes"] == 2 and side["pair_evaluations"]["total"] > 0
    assert "matrix" in side["seconds"]["stages"]
    assert "Traceback" not in p.stderr


@pytest.mark.parametrize("args, needle", [
    (["render", "does-not-exist.xml"], "does-not-exist.xml"),
    (["render", SCENE, "-D", "nosuchdefine=3"], "nosuchdefine"),
    (["render", SCENE, "--method", "fixed"], "--beta"),
    (["render", SCENE, "--size", "abc"], "--size"),
    (["render", SCENE, "--device", "no-such-device-xyz"], "no-such-device-xyz"),
    (["bench", "transport", "scenes/tests/no-such-scene.xml"], "'no-such-scene' (known: "),
])
def test_bad_input_is_one_line_exit_2(args, needle):
    p = vrlcl_cmd(*args)
    assert p.returncode == 2, (p.returncode, p.stderr)
    lines = [l for l in p.stderr.splitlines() if l.strip()]
    assert len(lines) == 1 and lines[0].startswith("vrlcl: error: "), p.stderr
    assert needle in lines[0]


def test_malformed_scene_names_file_and_line(tmp_path):
    bad = tmp_path / "bad.xml"
    bad.write_text('<scene version="3.0.0">\n  <shape type="sphere">\n    <float name="radius" value="nan"/>\n  </shape>\n</scene>\n')
    p = vrlcl_cmd("render", str(bad))
    assert p.returncode == 2
    assert f"{bad}:3" in p.stderr and "Traceback" not in p.stderr


def test_interrupt_keeps_what_was_rendered_and_resume_continues(tmp_path):
    out = tmp_path / "i.exr"
    proc = subprocess.Popen([sys.executable, "-m", "vrlcl", "render", SCENE, "-D", "res=32",
                             "--passes", "10000", "--vrls", "50", "-o", str(out)],
                            stderr=subprocess.PIPE, text=True)
    state = tmp_path / "i.exr.state.npz"
    # wait until a few passes exist: the renderer is up once kernels are built
    time.sleep(8)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert out.is_file() and state.is_file(), err
    first = json.loads(out.with_suffix(".json").read_text())["passes"]
    assert first >= 1, err
    p = vrlcl_cmd("render", SCENE, "-D", "res=32", "--passes", str(first + 2), "--vrls", "50",
                  "-o", str(out), "--resume")
    assert p.returncode == 0, p.stderr
    assert json.loads(out.with_suffix(".json").read_text())["passes"] == first + 2


def test_devices_lists_pocl_and_marks_one_default():
    p = vrlcl_cmd("devices")
    assert p.returncode == 0 and "Portable Computing Language" in p.stdout
    assert sum(line.startswith("*") for line in p.stdout.splitlines()) == 1, p.stdout


def test_exposure_darkens_only_the_png(tmp_path):
    from matplotlib.image import imread
    outs = {}
    for ev in ("0", "-3"):
        out = tmp_path / f"e{ev}.exr"
        p = vrlcl_cmd("render", SCENE, "-D", "res=16", "--passes", "1", "--vrls", "50", "--seed", "5",
                      "--exposure", ev, "-o", str(out), "-q")
        assert p.returncode == 0, p.stderr
        outs[ev] = (imread(out.with_suffix(".png"))[..., :3].mean(), read_exr(out)["beauty"])
    assert outs["-3"][0] < 0.6 * outs["0"][0]
    np.testing.assert_array_equal(outs["-3"][1], outs["0"][1])      # the EXR is not scaled


def test_bench_transport_refuses_another_file_of_a_test_scenes_name(tmp_path):
    other = tmp_path / "fog-ball.xml"
    other.write_text('<scene version="3.0.0"/>')
    p = vrlcl_cmd("bench", "transport", str(other))
    assert p.returncode == 2 and "is not scenes/tests/fog-ball.xml" in p.stderr, p.stderr
    assert "Traceback" not in p.stderr
