"""Passes on Dask workers (vrlcl.workers): a local cluster of 2 processes on the loopback gives
the image of one process, survives a killed worker, keeps every finished pass on Ctrl-C and
resumes on another number of workers."""
import json
import os
import signal

import numpy as np
import pytest

import vrlcl
from vrlcl import workers
from vrlcl.cl.device import worker_device
from vrlcl.errors import VrlclError

SCENE = "scenes/cornell-fog.xml"
LAYERS = ("beauty", "direct", "vrl", "residual")


def _scene(res=24):
    return vrlcl.load_scene(SCENE, {"res": str(res)})


def _single(passes, seed, res=24):
    r = vrlcl.Renderer(_scene(res), seed=seed)
    r.run(passes=passes, progress=False)
    return r


def _max_rel(a, b):
    """Largest difference between two renders' means and variances, relative to each layer's
    largest value."""
    out = 0.0
    for layer in LAYERS:
        for get in (a.film.mean, a.film.variance):
            x, y = get(layer), getattr(b.film, get.__name__)(layer)
            out = max(out, float(np.abs(x - y).max() / max(np.abs(x).max(), 1e-30)))
    return out


@pytest.fixture(scope="module")
def client():
    with workers.connect(workers=2) as c:
        yield c


def test_cluster_render_is_the_single_process_render(client):
    one = _single(16, seed=5)
    r = vrlcl.Renderer(_scene(), seed=5)
    r.run(passes=16, progress=False, client=client)
    assert r.film.passes == 16
    assert _max_rel(one, r) <= 1e-5
    side = r.sidecar()
    # a 24² pass is far shorter than a task's second: after the first passes, tasks of several
    assert side["cluster_tasks"] < 16
    assert side["passes_per_worker"] and sum(side["passes_per_worker"].values()) == 16
    assert side["workers"] == len(side["passes_per_worker"])
    assert {p["worker"] for p in side["per_pass"]} <= set(side["passes_per_worker"])
    assert side["seconds"]["cluster"]["merge"] >= 0


def test_cluster_render_with_auto_samples_is_the_single_process_render(client):
    """The pilots' choice of sample counts travels with the plan: the workers render the same
    passes with the same counts."""
    kw = dict(seed=6, direct_samples="auto", residual_samples="auto")
    one = vrlcl.Renderer(_scene(), **kw)
    one.run(passes=6, progress=False)
    r = vrlcl.Renderer(_scene(), **kw)
    r.run(passes=6, progress=False, client=client)
    assert r.allocator.chosen == one.allocator.chosen is not None
    assert {tuple(sorted(p["samples"].items())) for p in r.sidecar()["per_pass"]} == \
        {tuple(sorted(one.allocator.counts().items()))}
    assert _max_rel(one, r) <= 1e-5


def test_passes_per_task():
    assert workers.passes_per_task(None) == 1                  # nothing measured yet
    assert workers.passes_per_task(0.25) == 4                  # about TASK_SECONDS of passes
    assert workers.passes_per_task(3.0) == 1
    assert workers.passes_per_task(1e-6) == workers.MAX_PASSES_PER_TASK
    assert workers.passes_per_task(0.1, remaining=12, window=3) == 4   # the window stays even
    assert workers.passes_per_task(0.1, remaining=2, window=3) == 1
    assert workers.passes_per_task(0.1, seconds_left=0.35) == 3        # no task past the limit
    assert workers.passes_per_task(0.1, seconds_left=0.01) == 1


def test_time_limit_holds_across_the_cluster(client):
    import time
    r = vrlcl.Renderer(_scene(), seed=8)
    t0 = time.perf_counter()
    r.run(seconds=1.0, progress=False, client=client)
    took = time.perf_counter() - t0
    assert r.film.passes >= 1
    # the passes out at the deadline are finished, as one process finishes its pass: a few
    # pass times at most (a 24² pass takes well under 0.1 s)
    assert took < 1.0 + 5.0
    assert _max_rel(_single(r.film.passes, 8), r) <= 1e-5


def test_interrupted_cluster_render_keeps_its_passes_and_resumes_on_one_worker(client, tmp_path):
    seed = 6

    def stop(renderer, st):
        if renderer.film.passes == 3:
            raise KeyboardInterrupt

    r = vrlcl.Renderer(_scene(), seed=seed)
    with pytest.raises(KeyboardInterrupt):
        r.run(passes=8, progress=False, client=client, callback=stop)
    kept = r.film.passes
    assert kept >= 3                           # every finished pass up to the first missing one
    assert _max_rel(_single(kept, seed), r) <= 1e-5
    state = tmp_path / "r.exr.state.npz"
    r.save_state(state)
    resumed = vrlcl.Renderer.resume(state, _scene())
    with workers.connect(workers=1) as one_worker:
        resumed.run(passes=8 - kept, progress=False, client=one_worker)
    assert resumed.film.passes == 8
    assert _max_rel(_single(8, seed), resumed) <= 1e-5


def test_a_killed_worker_costs_its_pass_not_the_render(client):
    seed, passes, res = 7, 10, 64      # passes long enough to find a worker busy with one
    killed = []

    def kill_a_busy_worker(renderer, st):
        if killed:
            return
        busy = [(w, keys) for w, keys in client.processing().items() if keys]
        if not busy:
            return
        worker, keys = busy[0]
        pids = client.run(os.getpid, workers=[worker])
        os.kill(pids[worker], signal.SIGKILL)      # the nanny starts a new worker process
        killed.append(keys)                        # the passes it held

    r = vrlcl.Renderer(_scene(res), seed=seed)
    r.run(passes=passes, progress=False, client=client, callback=kill_a_busy_worker)
    assert killed and killed[0], "no worker was busy to kill"
    assert r.film.passes == passes
    assert _max_rel(_single(passes, seed, res), r) <= 1e-5


def test_a_pass_the_scheduler_cancels_is_rendered_again(client):
    """A pass cancelled by the cluster, not by us (its scene's copies lost with workers), is
    shipped and handed out again."""

    class CancelsPassTwo:                  # the client, but pass 2's first try is cancelled
        def __init__(self, c):
            self._c, self.cancelled = c, []

        def __getattr__(self, name):
            return getattr(self._c, name)

        def submit(self, fn, *args, **kw):
            f = self._c.submit(fn, *args, **kw)
            if not self.cancelled and str(kw.get("key", "")).startswith("vrlcl-pass-2-1-"):
                self._c.cancel([f])
                self.cancelled.append(f.key)
            return f

    seed, passes = 9, 5
    proxy = CancelsPassTwo(client)
    r = vrlcl.Renderer(_scene(), seed=seed)
    r.run(passes=passes, progress=False, client=proxy)
    assert proxy.cancelled
    assert r.film.passes == passes
    assert _max_rel(_single(passes, seed), r) <= 1e-5


def test_a_worker_with_other_code_is_a_clear_error(client, monkeypatch):
    monkeypatch.setattr(workers, "code_version", lambda: "0000000000000000")   # this side only
    r = vrlcl.Renderer(_scene(), seed=1)
    with pytest.raises(VrlclError, match="runs other vrlcl code .* than the client "
                                         "\\(0000000000000000\\)"):
        r.run(passes=2, progress=False, client=client)


def test_cli_render_with_workers(tmp_path, capsys):
    from vrlcl.cli import main
    from vrlcl import imageio
    out = tmp_path / "w.exr"
    assert main(["render", SCENE, "-D", "res=24", "--passes", "4", "--seed", "9", "--workers", "2",
                 "-q", "-o", str(out)]) == 0
    side = json.loads(out.with_suffix(".json").read_text())
    assert side["passes"] == 4 and sum(side["passes_per_worker"].values()) == 4
    layers = imageio.read_exr(out)
    one = _single(4, seed=9)
    for layer in ("vrl", "direct", "residual"):
        ref = one.film.mean(layer)
        assert np.abs(layers[layer] - ref).max() <= 1e-5 * max(np.abs(ref).max(), 1e-30)
    assert main(["render", SCENE, "--workers", "2", "--scheduler", "tcp://127.0.0.1:1",
                 "-o", str(out)]) == 2
    assert "not allowed with argument" in capsys.readouterr().err


def test_worker_device_specs():
    assert worker_device(None, 3) is None
    assert worker_device("0", 5) == "0"
    assert [worker_device("0, 1,2", i) for i in range(4)] == ["0", "1", "2", "0"]
    from vrlcl.cl.device import _all_devices
    import pyopencl as cl
    if not any(d.type & cl.device_type.GPU for _, d in _all_devices()):
        with pytest.raises(VrlclError, match="no OpenCL GPU"):
            worker_device("gpu", 0)


def test_unreachable_scheduler_is_one_line_error():
    with pytest.raises(VrlclError, match="cannot reach the Dask scheduler"):
        with workers.connect(scheduler="tcp://127.0.0.1:1"):
            pass


def test_convergence_renders_as_tasks_measure_what_one_process_measures(client):
    from vrlcl.experiments import convergence as cv
    scene = _scene()
    kw = dict(passes=2, repeats=1, seed=40, warmup=False)
    here = cv.convergence(scene, ["adaptive", "unclustered"], **kw)
    there = cv.convergence(scene, ["adaptive", "unclustered"], client=client, **kw)
    for spec in here:
        for metric in ("pairs", "variance", "c_var", "clusters_per_slice"):
            assert np.allclose(here[spec][metric], there[spec][metric], rtol=1e-5), (spec, metric)
    with pytest.raises(VrlclError, match="callback"):
        cv.convergence(scene, ["adaptive"], client=client, callback=lambda *a: None, **kw)


def test_vrl_reference_on_workers(client, tmp_path):
    from vrlcl.experiments import convergence as cv
    scene = _scene()
    a = cv.vrl_reference(scene, tmp_path / "a.exr", passes=3, progress=False, seed=41)
    b = cv.vrl_reference(scene, tmp_path / "b.exr", passes=3, progress=False, seed=41,
                         client=client)
    assert a["passes"] == b["passes"] == 3
    assert np.abs(a["mean"] - b["mean"]).max() <= 1e-5 * np.abs(a["mean"]).max()


@pytest.mark.skipif(not os.environ.get("VRLCL_MITSUBA_PYTHON"),
                    reason="needs Mitsuba 3 ($VRLCL_MITSUBA_PYTHON)")
def test_mitsuba_batches_split_over_workers_give_the_same_reference(client, tmp_path):
    from vrlcl import imageio
    from vrlcl.experiments import reference
    xml = "scenes/tests/fog-ball.xml"
    one = reference.render_mitsuba(xml, tmp_path / "one.exr", 16, variant="scalar_rgb", passes=4)
    two = reference.render_mitsuba(xml, tmp_path / "two.exr", 16, variant="scalar_rgb", passes=4,
                                   client=client)
    assert one["workers"] == 1 and two["workers"] == 2 and two["batches"] == 4
    a, b = imageio.read_exr(tmp_path / "one.exr"), imageio.read_exr(tmp_path / "two.exr")
    for layer in ("beauty", "variance"):
        assert np.abs(a[layer] - b[layer]).max() <= 1e-5 * np.abs(a[layer]).max()


def test_cli_render_on_a_running_scheduler(tmp_path):
    """`dask scheduler` and `dask worker` started as users start them, on the loopback."""
    import socket
    import subprocess
    import sys
    import time
    from pathlib import Path
    from vrlcl.cli import main
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    address = f"tcp://127.0.0.1:{port}"
    dask = str(Path(sys.executable).with_name("dask"))
    env = dict(os.environ, DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED="False")
    procs = [subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--no-dashboard"], env=env, stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL)]
    try:
        time.sleep(1.0)
        procs.append(subprocess.Popen([dask, "worker", address, "--nthreads", "1", "--name",
                                       "box-0", "--no-dashboard"], env=env,
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        from distributed import Client
        with Client(address, timeout="30s") as c:
            c.wait_for_workers(1, timeout=60)
        out = tmp_path / "s.exr"
        assert main(["render", SCENE, "-D", "res=24", "--passes", "3", "--seed", "4",
                     "--scheduler", address, "-q", "-o", str(out)]) == 0
        side = json.loads(out.with_suffix(".json").read_text())
        assert side["passes_per_worker"] == {"box-0": 3}
        from vrlcl import imageio
        ref = _single(3, seed=4).film.mean("vrl")
        assert np.abs(imageio.read_exr(out)["vrl"] - ref).max() <= 1e-5 * np.abs(ref).max()
    finally:
        for p in reversed(procs):
            p.terminate()
            p.wait(timeout=30)
