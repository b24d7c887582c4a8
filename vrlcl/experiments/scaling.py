"""``vrlcl bench workers``: passes per second in this process and on local Dask clusters of N
workers, side by side in one run, and what a cluster costs (vrlcl.workers).

Per worker count N a local cluster is started, and two renderers of the scene (same seed) are
made: one renders here, one on the cluster. Both first render ``warm`` passes that are not timed
(on the cluster they make every worker's renderer: scene upload, kernels from the cache). Then,
``repeats`` times, each renders ``passes`` passes, one after the other, so that the two are timed
in the same minute of this shared machine; the ratio of their wall times is taken per repeat.
Reported per configuration, medians over repeats:

* ``passes_per_second`` and ``seconds_per_pass``; ``vs_local``: the cluster's wall time over
  this process' for the same passes (paired per repeat); with one worker, less 1, it is the
  ``overhead`` of handing a pass to a worker and its image back;
* ``scatter``: seconds to send the scene model, settings and plan to every worker (the first
  one includes the workers' ``import vrlcl``);
* ``worker_setup``: seconds a worker took to make its renderer (median over workers);
* ``merge``: seconds per pass this process spent adding a pass to the film;
* ``client_cpu``: CPU seconds per pass of this process (every thread: Dask's scheduler, comms
  and client in its IO loop, and the merge), which on one machine come out of the passes;
* ``passes_per_task``: passes per Dask task (vrlcl.workers.passes_per_task).

On one machine each PoCL worker already uses every core, so no gain is expected from more
workers here; the figures are the costs a real cluster would pay.
"""
import time

import numpy as np

__all__ = ["benchmark_workers", "format_workers"]


def _timed(renderer, passes, client=None):
    """(wall seconds, this process' CPU seconds, Dask tasks) of ``passes`` more passes."""
    t0, c0, k0 = time.perf_counter(), time.process_time(), renderer.cluster_tasks
    renderer.run(passes=passes, progress=False, client=client)
    return (time.perf_counter() - t0, time.process_time() - c0, renderer.cluster_tasks - k0)


def benchmark_workers(scene, counts=(1, 2), passes=8, repeats=3, warm=2, seed=0, **settings):
    """{"local": {...}, N: {...}} of the figures in the module docstring, medians over repeats
    (with every repeat's value under "runs")."""
    from ..integrator import Renderer, Settings
    from ..workers import connect
    runs = {"local": []}
    for n in counts:
        with connect(workers=n) as client:
            here = Renderer(scene, Settings(seed=seed, **settings))
            there = Renderer(scene, Settings(seed=seed, **settings))
            here.run(passes=warm, progress=False)
            there.run(passes=max(warm, n), progress=False, client=client)
            merge0 = there.cluster_seconds.get("merge", 0.0)
            for rep in range(repeats):
                (local, _, _), (cluster, cpu, tasks) = (_timed(here, passes),
                                                        _timed(there, passes, client))
                runs["local"].append({"seconds": local, "vs_local": 1.0})
                runs.setdefault(n, []).append({"seconds": cluster, "vs_local": cluster / local,
                                               "client_cpu": cpu / passes,
                                               "passes_per_task": passes / max(tasks, 1)})
            row = runs[n]
            merge = (there.cluster_seconds["merge"] - merge0) / (repeats * passes)
            setup = float(np.median(list(there.worker_setup.values()) or [0.0]))
            for r in row:
                r.update(scatter=there.cluster_seconds.get("scatter", 0.0), worker_setup=setup,
                         merge=merge, workers=len(there.worker_passes))
    out = {}
    for key, rs in runs.items():
        row = {k: float(np.median([x[k] for x in rs])) for k in rs[0]}
        row["passes_per_second"] = passes / row["seconds"]
        row["seconds_per_pass"] = row["seconds"] / passes
        row["overhead"] = row["vs_local"] - 1.0      # median over repeats of the paired ratio
        row["runs"] = rs
        out[key] = row
    return out


def format_workers(res):
    """A Markdown table of :func:`benchmark_workers`' result."""
    lines = ["| configuration | passes/s | s/pass | wall / this process' | scatter s | "
             "worker setup s | merge ms/pass | client CPU ms/pass | passes/task |",
             "|---|---|---|---|---|---|---|---|---|"]
    for key, row in res.items():
        name = "this process" if key == "local" else f"{key} worker{'s' if key != 1 else ''}"
        extra = ("| – | – | – | – | – |" if key == "local" else
                 f"| {row['scatter']:.2f} | {row['worker_setup']:.2f} | {1e3 * row['merge']:.1f} "
                 f"| {1e3 * row['client_cpu']:.1f} | {row['passes_per_task']:.1f} |")
        lines.append(f"| {name} | {row['passes_per_second']:.3f} | {row['seconds_per_pass']:.3f} "
                     f"| {row['vs_local']:.3f} " + extra)
    if 1 in res:
        lines.append(f"\nper-pass overhead of one worker over this process: "
                     f"{100 * res[1]['overhead']:+.1f} % of a pass")
    return "\n".join(lines)
