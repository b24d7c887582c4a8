"""``vrlcl bench workers``: passes per second in this process and on local Dask clusters of N
workers, side by side in one run, and what a cluster costs (vrlcl.workers).

Per repeat and configuration, a fresh renderer of the scene (same seed) renders ``warm`` passes
that are not timed (on a cluster they make every worker's renderer: scene upload, kernels from
the cache), then ``passes`` timed passes; the rate is passes over the wall time of that run.
Per cluster it also reports:

* ``scatter``: seconds to send the scene model, settings and plan to every worker (the first
  one includes the workers' ``import vrlcl``);
* ``worker_setup``: seconds a worker took to make its renderer (median over workers);
* ``merge``: seconds per pass this process spent adding a pass to the film;
* ``overhead``: the cluster's wall seconds per pass with one worker less this process' own,
  over this process' own: what handing a pass to a worker and its image back costs.

Medians over ``repeats``. On one machine each PoCL worker already uses every core, so no gain
is expected from more workers here; the figures are the costs a real cluster would pay.
"""
import time

import numpy as np

__all__ = ["benchmark_workers", "format_workers"]


def _timed(renderer, passes, warm, client=None):
    renderer.run(passes=warm, progress=False, client=client)
    t0 = time.perf_counter()
    renderer.run(passes=passes, progress=False, client=client)
    return time.perf_counter() - t0


def benchmark_workers(scene, counts=(1, 2), passes=8, repeats=3, warm=2, seed=0, **settings):
    """{"local": {...}, N: {...}} of the figures in the module docstring, medians over repeats
    (with every repeat's value under "runs")."""
    from ..integrator import Renderer, Settings
    from ..workers import connect
    runs = {"local": []}
    for rep in range(repeats):
        r = Renderer(scene, Settings(seed=seed + rep, **settings))
        runs["local"].append({"seconds": _timed(r, passes, warm)})
        for n in counts:
            with connect(workers=n) as client:
                r = Renderer(scene, Settings(seed=seed + rep, **settings))
                secs = _timed(r, passes, max(warm, n), client)
                cs = r.cluster_seconds
                runs.setdefault(n, []).append({
                    "seconds": secs, "scatter": cs.get("scatter", 0.0),
                    "worker_setup": float(np.median(list(r.worker_setup.values()) or [0.0])),
                    "merge": cs.get("merge", 0.0) / max(r.film.passes, 1),
                    "workers": len(r.worker_passes)})
    out = {}
    local = float(np.median([x["seconds"] for x in runs["local"]])) / passes
    for key, rs in runs.items():
        row = {k: float(np.median([x[k] for x in rs])) for k in rs[0]}
        row["passes_per_second"] = passes / row["seconds"]
        row["seconds_per_pass"] = row["seconds"] / passes
        if key != "local":
            row["overhead"] = row["seconds_per_pass"] / local - 1.0
        row["runs"] = rs
        out[key] = row
    return out


def format_workers(res):
    """A Markdown table of :func:`benchmark_workers`' result."""
    lines = ["| configuration | passes/s | s/pass | vs this process | scatter s | worker setup s | "
             "merge ms/pass |", "|---|---|---|---|---|---|---|"]
    local = res["local"]["passes_per_second"]
    for key, row in res.items():
        name = "this process" if key == "local" else f"{key} worker{'s' if key != 1 else ''}"
        extra = ("| – | – | – |" if key == "local" else
                 f"| {row['scatter']:.2f} | {row['worker_setup']:.2f} | {1e3 * row['merge']:.1f} |")
        lines.append(f"| {name} | {row['passes_per_second']:.3f} | {row['seconds_per_pass']:.3f} "
                     f"| {row['passes_per_second'] / local:.3f} " + extra)
    if 1 in res:
        lines.append(f"\nper-pass overhead of one worker over this process: "
                     f"{100 * res[1]['overhead']:+.1f} % of a pass")
    return "\n".join(lines)
