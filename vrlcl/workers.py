"""Passes on Dask workers: one render spread over many processes or machines (issue 14).

    import vrlcl
    from vrlcl import workers
    scene = vrlcl.load_scene("scenes/cornell-fog.xml")
    r = vrlcl.Renderer(scene, seed=1)
    with workers.connect(workers=2) as client:       # or connect(scheduler="tcp://host:8786")
        r.run(passes=64, client=client)              # any distributed.Client will do
    r.save("cornell.exr")                            # sidecar: "workers", "passes_per_worker"

How it works. A pass depends only on the seed, its index k and the render's *plan* (N_p light
paths per pass and the slicing, :meth:`Renderer.plan`), and the film is a sum over passes. So the
renderer in this process does the one-time setup (the pilots), and then hands passes out as
Dask tasks. Each worker process keeps a :class:`~vrlcl.integrator.Renderer` of its own (its
OpenCL context, kernels built through its own kernel cache, the scene on its device), made on
its first pass from a :class:`RenderJob`: the loaded scene model (triangles, materials, camera),
the settings and the plan, scattered once to every worker. A task renders passes k, k + 1, ...
with :meth:`Renderer.render_images` and returns their layer images; this process adds them to
the film in pass order, so N workers give the image of one process (the same float64 sums in the
same order, on the same kind of device). A task holds about TASK_SECONDS of passes
(:func:`passes_per_task`, from the passes' times measured by then; the first tasks hold one):
Dask costs milliseconds of CPU per task on the client and the worker, which on a machine whose
OpenCL device is its own CPU come out of the passes.

* ``passes`` and ``seconds`` hold for the whole cluster: passes are handed out while fewer than
  ``passes`` are out and the time is not up; those already out are then waited for, as one
  process finishes its pass. At most T + max(1, T // 2) tasks (T: the workers' threads) are
  out at once; near the end of ``passes`` or ``seconds`` they hold fewer passes.
* A worker that dies costs its task's passes, not the render: the scheduler gives the task to
  another worker (Dask's ``distributed.scheduler.allowed-failures``, 3 by default), or, where
  the scheduler lost the scattered scene with the worker and cancels the task, it is shipped
  again and the task handed out again. A pass rendered twice is the same pass, so the image
  stays unbiased and unchanged.
* Ctrl-C cancels the tasks that are out and keeps every finished pass up to the first missing
  one; ``--resume`` then continues on any number of workers.
* Direct and residual sample counts (``auto`` included) are the render's, chosen once at setup
  and sent with the plan, so every worker renders the passes one process would.

What a cluster needs: the same vrlcl version (and its dependencies) in every worker's Python,
an OpenCL device per worker (PoCL comes with vrlcl). Start the scheduler and workers with the
settings of LOCAL_CLUSTER_CONFIG, as the local cluster does:

    DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED=False
    DASK_DISTRIBUTED__ADMIN__TICK__INTERVAL=1s
    DASK_DISTRIBUTED__ADMIN__SYSTEM_MONITOR__INTERVAL=5s

The profiler samples the worker threads every 10 ms, and the tick and monitors wake every
process many times a second, in time taken from the passes. A fresh machine compiles the
kernels once (about 50 s on 2 cores with PoCL's and vrlcl's caches empty). The scene does not
need a shared folder: it travels as its loaded model. Only ``vrlcl reference --workers``
(Mitsuba) needs the scene file at the same path on every worker, since Mitsuba reads it there.

``--device`` per worker: ``gpu`` gives worker i the (i mod n)-th GPU, ``0,2,3`` the (i mod 3)-th
entry; the index i is the number at the end of the worker's name (LocalCluster names its workers
0, 1, ...; ``dask worker --name host-3``).
"""
import contextlib
import logging
import re
import signal
import threading
import time
import uuid
from collections import OrderedDict
from concurrent.futures import CancelledError

import numpy as np

from .errors import VrlclError

log = logging.getLogger("vrlcl")

__all__ = ["connect", "client_from_args", "RenderJob", "run_on_cluster", "render_pass_task",
           "worker_name", "this_worker_device"]


# Dask settings of the local cluster (BENCHMARKS.md, "Passes on Dask workers"). On a 2-core
# machine whose OpenCL device is those same cores, every millisecond Dask spends is taken from
# the passes:
# * the statistical profiler samples every worker thread's stack every 10 ms;
# * the event-loop tick (every 20 ms) and the system and memory monitors (every 0.5 s) of the
#   scheduler, the nannies and the client cost this process 40 ms of CPU a second while idle,
#   6 ms at these intervals;
# * the scheduler sends a worker its next task while it renders one (no queuing on the
#   scheduler, which cost a round trip per task).
LOCAL_CLUSTER_CONFIG = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "5s",
    "distributed.worker.memory.monitor-interval": "5s",
    "distributed.scheduler.worker-saturation": "inf",
}


@contextlib.contextmanager
def connect(workers=None, scheduler=None, quiet=True):
    """A ``distributed.Client`` for the with-block: on the running scheduler at ``scheduler``
    (e.g. ``tcp://host:8786``), or on a local cluster of ``workers`` processes with one thread
    each (started here and stopped at the end of the block)."""
    import distributed
    if scheduler and workers:
        raise VrlclError("give --workers N (a local cluster) or --scheduler ADDRESS, not both")
    silence = logging.ERROR if quiet else logging.INFO
    logging.getLogger("distributed").setLevel(silence)      # Dask logs at INFO by default
    if scheduler:
        try:
            client = distributed.Client(scheduler, timeout="10s")
        except (OSError, TimeoutError, ValueError) as e:
            raise VrlclError(f"cannot reach the Dask scheduler at {scheduler}: {e}") from None
        cluster = None
    else:
        n = int(workers or 1)
        if n < 1:
            raise VrlclError("--workers must be at least 1")
        import dask
        with dask.config.set(LOCAL_CLUSTER_CONFIG), _sigint_ignored():
            # the worker processes start with Ctrl-C ignored (inherited): a terminal's Ctrl-C
            # reaches the whole process group, and only this process should stop
            cluster = distributed.LocalCluster(n_workers=n, threads_per_worker=1,
                                               processes=True, dashboard_address=":0",
                                               silence_logs=silence)
            client = distributed.Client(cluster)
            client.wait_for_workers(n)
    try:
        yield client
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def client_from_args(args):
    """The commands' ``--workers N`` / ``--scheduler ADDRESS``: a :func:`connect` context, or one
    that gives None (render in this process) when neither is given."""
    if not (getattr(args, "workers", None) or getattr(args, "scheduler", None)):
        return contextlib.nullcontext()
    return connect(workers=args.workers, scheduler=args.scheduler)


def this_worker_device(spec):
    """``--device`` as this process should read it: per worker on a Dask worker
    (:func:`vrlcl.cl.device.worker_device`), as given elsewhere."""
    name = worker_name()
    if name == "this process" or not isinstance(spec, (str, type(None))):
        return spec
    from .cl.device import worker_device
    return worker_device(spec, _worker_index(name))


@contextlib.contextmanager
def _sigint_ignored():
    """SIGINT ignored in this process (and so in the processes it starts) for the block."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


_CODE = None


def code_version():
    """A hash of this installation's vrlcl sources and kernels: a worker whose code differs
    from the client's would unpickle the scene model and render the passes differently."""
    global _CODE
    if _CODE is None:
        import hashlib
        from pathlib import Path
        from .cl.program import kernel_dir
        h = hashlib.sha1()
        for root in (Path(__file__).resolve().parent, kernel_dir()):
            for p in sorted(root.rglob("*")):
                if p.suffix in (".py", ".cl", ".h") and "__pycache__" not in p.parts:
                    h.update(p.name.encode() + p.read_bytes())
        _CODE = h.hexdigest()[:16]
    return _CODE


class RenderJob:
    """What a worker needs to render passes of one render; pickled and sent once per worker."""

    def __init__(self, scene, settings, plan, device=None, scene_info=None):
        self.scene, self.settings, self.plan = scene, settings, plan
        self.device, self.scene_info = device, scene_info
        self.key = uuid.uuid4().hex             # names the render in task keys and worker caches
        self.code = code_version()


def worker_name():
    """This worker's name ("0", "1", ... in a LocalCluster), or "this process" outside Dask."""
    try:
        import distributed
        w = distributed.get_worker()
    except ValueError:
        return "this process"
    return str(w.name) if w.name is not None else str(w.address)


def _worker_index(name):
    m = re.search(r"(\d+)$", name)
    return int(m.group(1)) if m else 0


MAX_TRIES = 4                   # renders of one pass lost with its workers before giving up
_RENDERERS = OrderedDict()      # per worker process: job key -> Renderer (the last few renders)
_KEEP = 2


def _renderer_for(job):
    """The worker's renderer of ``job`` (made on its first pass); returns (renderer, seconds it
    took to make, or None when it was already there)."""
    r = _RENDERERS.get(job.key)
    if r is not None:
        _RENDERERS.move_to_end(job.key)
        return r, None
    if job.code != code_version():
        raise VrlclError(f"worker {worker_name()} runs other vrlcl code ({code_version()}) than "
                         f"the client ({job.code}): install the same vrlcl on every worker")
    from .integrator import Renderer
    t0 = time.perf_counter()
    r = Renderer(job.scene, job.settings, device=this_worker_device(job.device),
                 scene_info=job.scene_info, plan=job.plan)
    _RENDERERS[job.key] = r
    while len(_RENDERERS) > _KEEP:
        _RENDERERS.popitem(last=False)
    return r, time.perf_counter() - t0


def render_pass_task(job, k, m):
    """A Dask task: render the ``m`` passes ``k, k + 1, ...`` of ``job`` on this worker, with the
    render's direct/residual sample counts (from its plan). Returns a list with a dict per pass: pass,
    images, nonfinite, stats (PassStats), counters (what the pass added to the renderer's
    NaN/thinned-segment counts), worker, setup (seconds to make the worker's renderer, on its
    first pass only)."""
    r, setup = _renderer_for(job)
    out = []
    counts = r.allocator.counts()
    for i in range(m):
        before = r.counters()
        images, nonfinite, st = r.render_images(k + i, counts)
        after = r.counters()
        out.append({"pass": k + i, "images": images, "nonfinite": nonfinite, "stats": st,
                    "counters": {n: after[n] - before[n] for n in after},
                    "worker": worker_name(), "setup": setup if i == 0 else None})
    return out


TASK_SECONDS = 1.0      # a task renders about this long: Dask's ~20 ms per task is then ~2 %
MAX_PASSES_PER_TASK = 64


def passes_per_task(pass_seconds, remaining=None, seconds_left=None, window=1):
    """How many consecutive passes the next task renders: about TASK_SECONDS of passes, given a
    pass' measured seconds on a worker (None before one is measured: 1). Fewer where
    ``remaining`` passes would otherwise leave the ``window`` of tasks unequal at the end, or
    where a task would run past ``seconds_left`` of the time limit."""
    if not pass_seconds or pass_seconds <= 0:
        return 1
    m = int(TASK_SECONDS / pass_seconds)
    if remaining is not None:
        m = min(m, remaining // max(1, window))
    if seconds_left is not None:
        m = min(m, int(seconds_left / pass_seconds))
    return max(1, min(m, MAX_PASSES_PER_TASK))


def _shipped_job(renderer, client, device, again=False):
    """The renderer's RenderJob and its future on ``client``'s workers, scattered on the first
    run with this client and device (later runs reuse the workers' renderers); ``again``
    scatters the same job anew (its copies were lost with the workers that held them)."""
    cached = getattr(renderer, "_cluster_job", None)
    if cached is not None and cached[0] == (client.id, device) and not again:
        return cached[1], cached[2]
    job = (cached[1] if again and cached is not None else
           RenderJob(renderer.scene, renderer.settings, renderer.plan(), device,
                     renderer.scene_info))
    t = time.perf_counter()
    try:
        [future] = client.scatter([job], broadcast=True, hash=False)
    except TimeoutError:
        raise VrlclError("the Dask cluster has no workers left to send the scene to") from None
    renderer.cluster_seconds["scatter"] = (renderer.cluster_seconds.get("scatter", 0.0)
                                           + time.perf_counter() - t)
    renderer._cluster_job = ((client.id, device), job, future)
    return job, future


def run_on_cluster(renderer, client, passes=None, seconds=None, progress=None, callback=None,
                   device=None):
    """Render passes of ``renderer`` on the workers of ``client`` and add them to its film in
    pass order (see the module docstring); the arguments are :meth:`Renderer.run`'s.
    ``device`` is the ``--device`` spec of the workers (default: each worker's default device)."""
    import distributed
    from .progress import Progress
    if passes is None and seconds is None:
        passes = 1
    threads = sum(client.nthreads().values())
    if threads == 0:
        raise VrlclError("the Dask cluster has no workers (start some with `dask worker "
                         "ADDRESS`)")
    job, job_future = _shipped_job(renderer, client, device)
    window = threads + max(1, threads // 2)  # tasks out at once: each thread has the next queued
    start, end = renderer.film.passes, (None if passes is None else renderer.film.passes + passes)
    out, done = {}, {}              # first pass -> (future, passes) handed out; pass -> result
    pending = distributed.as_completed()
    t0 = time.perf_counter()
    bar = Progress(total=passes, seconds=seconds, desc="render", work_unit="pairs",
                   enable=None if progress is None else bool(progress))
    nxt = start
    tries, shipped_with, walls = {}, {}, []
    run_id = uuid.uuid4().hex[:8]            # task keys never repeat across runs

    def submit(k, m):
        tries[k] = tries.get(k, 0) + 1
        f = client.submit(render_pass_task, job_future, k, m, pure=False,
                          key=f"vrlcl-pass-{k}-{tries[k]}-{m}-{run_id}-{job.key}")
        out[k] = (f, m)
        shipped_with[k] = job_future
        pending.add(f)

    def hand_out():
        nonlocal nxt
        while (len(out) < window and (end is None or nxt < end)
               and (seconds is None or time.perf_counter() - t0 < seconds)):
            pass_s = float(np.median(walls)) if walls else None
            m = passes_per_task(pass_s, None if end is None else end - nxt,
                                None if seconds is None else seconds - (time.perf_counter() - t0),
                                window)
            submit(nxt, m)
            nxt += m

    def merge(res, call=True):
        t = time.perf_counter()
        renderer.add_counters(res["counters"])
        walls.append(res["stats"].wall)      # the worker's own pass time, before the film
        st = renderer.add_pass(res["images"], res["nonfinite"], res["stats"], worker=res["worker"])
        if res["setup"] is not None:
            renderer.worker_setup[res["worker"]] = res["setup"]
        renderer.cluster_seconds["merge"] = (renderer.cluster_seconds.get("merge", 0.0)
                                             + time.perf_counter() - t)
        bar.update(1, work=st.n_prep + st.n_rend, workers=len(renderer.worker_passes))
        if callback is not None and call:
            callback(renderer, st)

    def merge_ready():
        while renderer.film.passes in done:
            merge(done.pop(renderer.film.passes))

    def finished(k, results):
        del out[k]
        renderer.cluster_tasks += 1
        done.update((res["pass"], res) for res in results)

    try:
        with bar:
            hand_out()
            while out:
                f = next(pending)
                k = next(p for p, (g, _) in out.items() if g is f)
                try:
                    results = f.result()
                except distributed.KilledWorker:
                    raise VrlclError(f"pass {k}: the workers that took it died "
                                     "(distributed.scheduler.allowed-failures times)") from None
                except CancelledError:
                    # not by us: the scheduler lost the job's copies with dying workers; ship
                    # it again and render the passes again (the same passes: same seed, index)
                    if tries[k] >= MAX_TRIES:
                        raise VrlclError(f"pass {k}: lost {MAX_TRIES} times with its workers")
                    if shipped_with[k] is job_future:    # once per loss, not once per task
                        log.info("pass %d was lost with a worker; shipping the scene again", k)
                        job, job_future = _shipped_job(renderer, client, device, again=True)
                    submit(k, out[k][1])
                    continue
                finished(k, results)
                merge_ready()
                hand_out()
    except BaseException:                    # Ctrl-C or a failed pass: keep what is finished
        try:
            while True:                      # (without the callback, which may be what stopped)
                k = renderer.film.passes
                if k in done:
                    merge(done.pop(k), call=False)
                elif k in out and out[k][0].status == "finished":
                    finished(k, out[k][0].result(timeout=10))
                else:
                    break
        except Exception as e:               # workers gone too (a terminal's Ctrl-C reaches
            log.warning("kept %d passes; the next finished one could not be fetched (%s)",
                        renderer.film.passes, e)     # them as well): keep what is merged
        try:
            client.cancel([f for f, _ in out.values()])
        except Exception:
            pass
        raise
    finally:
        renderer.cluster_seconds["elapsed"] = (renderer.cluster_seconds.get("elapsed", 0.0)
                                               + time.perf_counter() - t0)
    return renderer
