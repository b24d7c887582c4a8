"""The paper's experiments (§5): converged VRL references, convergence constants measured
against them, the fixed-β sweep of Fig. 2 and the equal-work renders of Fig. 1.

    from vrlcl.experiments import convergence as cv
    ref = cv.vrl_reference(scene, "out/box.ref.exr", passes=400)   # resumable
    res = cv.convergence(scene, ["adaptive", "unclustered", "fixed:10"], reference=ref)
    rows = cv.speedups(res)                  # speed-up over unclustered, mean ± s.e. over seeds

The convergence constant (paper §3, §5) of a method is c = W × MSE: W the pair evaluations of
a render (preprocessing + rendering, N_prep + N_rend) and MSE the mean squared pixel deviation
of that render's vrl layer from a converged reference. For an unbiased estimator MSE ∝ 1/W, so
c does not depend on how long one renders and 1/c is the efficiency; the speed-up of a method
is c_unclustered / c_method. The reference's own noise adds its variance of the mean to every
squared deviation (E[(a − r)²] = MSE(a) + Var(r) for independent a, r): it is subtracted.

Two cross-checks go with it: ``c_var`` replaces the reference by the per-pixel sample variance
of one pass over the render's passes (no reference needed, blind to bias), and ``wall`` /
``wall_var`` replace W by the render's seconds (what a user waits for).
"""
import logging
import time
from pathlib import Path

import numpy as np

from ..errors import VrlclError

log = logging.getLogger("vrlcl")

# the paper's per-scene settings (§4) and its speed-ups of adaptive over unclustered (§5)
PAPER = {
    "cornell-fog": {"alpha": 100.0, "speedup": (16.45, 0.06), "best_fixed": "adaptive better"},
    "grapefruit-glass": {"alpha": 50.0, "speedup": (13.42, 0.03), "best_fixed": "within 3 % of it"},
    "brain-marble": {"alpha": 50.0, "speedup": (15.0, 0.1), "best_fixed": "on par"},
}
REFERENCE_SEED = 900_001        # seeds of references and of measured renders never overlap
METRICS = ("c", "c_var", "wall", "wall_var")
PAIRED_KEY = "paired_"            # speedups() rows: "paired_c" etc., paired by seed


# settings a method spec may change with "@NAME=VALUE" (the ones a comparison varies per method)
SPEC_SETTINGS = {"defensive": float, "near_field": lambda v: v if v == "auto" else float(v),
                 "lane_cost": lambda v: v if v == "auto" else float(v),
                 "visibility_rr": float, "gather_k": int, "vrls": int,
                 "debiased_cost": lambda v: {"1": True, "true": True, "0": False, "false": False}[v.lower()]}


def parse_method(spec):
    """'adaptive' | 'unclustered' | 'fixed:BETA', each optionally followed by '@NAME=VALUE'
    settings (e.g. 'adaptive@defensive=0.1', names from SPEC_SETTINGS) ->
    (method, beta, {name: value})."""
    base, *extra = spec.split("@")
    overrides = {}
    for item in extra:
        name, _, value = item.partition("=")
        name = name.strip().replace("-", "_")
        if name not in SPEC_SETTINGS:
            raise VrlclError(f"method '{spec}': unknown setting '{name}' (choose from "
                             f"{', '.join(SPEC_SETTINGS)})")
        try:
            overrides[name] = SPEC_SETTINGS[name](value.strip())
        except (KeyError, ValueError):
            raise VrlclError(f"method '{spec}': bad value for {name}: '{value}'") from None
    if base.startswith("fixed:"):
        try:
            beta = float(base.split(":", 1)[1])
        except ValueError:
            raise VrlclError(f"method '{spec}': fixed:BETA wants a number") from None
        return "fixed", beta, overrides
    if base in ("adaptive", "unclustered"):
        return base, None, overrides
    raise VrlclError(f"unknown method '{spec}' (adaptive, unclustered or fixed:BETA, "
                     f"optionally with @NAME=VALUE)")


def paper_alpha(scene_path):
    """The paper's α for its three scenes (by file name), else the renderer's default."""
    from ..integrator import Settings
    return PAPER.get(Path(scene_path).stem, {}).get("alpha", Settings.alpha)


# --- converged reference -------------------------------------------------------------------------
def vrl_reference(scene, path, passes=None, seconds=None, method="adaptive", seed=REFERENCE_SEED,
                  device=None, progress=None, checkpoint=60.0, scene_info=None, client=None,
                  **settings):
    """Render the vrl layer of ``scene`` into ``path`` (EXR with ``vrl`` and ``vrl.variance``)
    until it holds ``passes`` passes (a total: an existing render at ``path`` is continued, not
    restarted) or for ``seconds`` more seconds. The state is saved every ``checkpoint`` seconds
    and on Ctrl-C, so a long reference can be stopped and resumed at any time. With a
    ``distributed.Client`` the passes are rendered on its workers (:mod:`vrlcl.workers`).

    ``method`` defaults to adaptive: it is unbiased (the test suite checks it against the
    unclustered estimator and Mitsuba) and about 15× faster to converge; ``unclustered`` gives a
    reference independent of the clustering. Returns :func:`read_reference` of the result."""
    from ..integrator import Renderer, Settings, state_path_for
    path = Path(path)
    if path.suffix.lower() != ".exr":
        raise VrlclError(f"reference must be an .exr file, not '{path}'")
    path.parent.mkdir(parents=True, exist_ok=True)
    state = state_path_for(path)
    if state.is_file():
        r = Renderer.resume(state, scene, device=device)
        if "vrl" not in r.layers:
            raise VrlclError(f"{state}: saved render has no vrl layer; delete it to start over")
        log.info("reference: continuing %s from %d passes", path, r.film.passes)
    else:
        r = Renderer(scene, Settings(method=method, seed=seed, components=("vrl",), **settings),
                     device=device, scene_info=scene_info)
    todo = None if passes is None else max(0, passes - r.film.passes)
    last = [time.perf_counter()]

    def save(renderer, _st=None):
        if _st is None or time.perf_counter() - last[0] >= checkpoint:
            renderer.save(path)
            renderer.save_state(state)
            last[0] = time.perf_counter()
    try:
        if todo != 0:
            r.run(passes=todo, seconds=seconds, progress=progress, callback=save, client=client,
                  worker_device=device)
    finally:                                   # Ctrl-C included: keep every finished pass
        if r.film.passes:
            save(r)
    return read_reference(path)


def read_reference(path):
    """A VRL reference EXR -> dict(mean (H, W, 3), var (variance of the mean), passes, path)."""
    from .. import imageio
    path = Path(path)
    if not path.is_file():
        raise VrlclError(f"{path}: no such reference (make one with `vrlcl reference SCENE --vrl -o "
                         f"{path}`)")
    layers, header = imageio.read_exr(path, with_header=True)
    if "vrl" not in layers or "vrl.variance" not in layers:
        raise VrlclError(f"{path}: not a VRL reference (needs the layers vrl and vrl.variance, as "
                         "`vrlcl reference --vrl` writes them)")
    passes = header.get("vrlcl.passes")
    return {"mean": layers["vrl"].astype(np.float64), "var": layers["vrl.variance"].astype(np.float64),
            "passes": int(passes) if passes is not None else None, "path": str(path)}


def mse_against(img, reference):
    """Mean squared deviation of ``img`` from the reference mean, less the reference's own
    variance of the mean (so it estimates the MSE against the true image)."""
    ref = reference["mean"]
    if img.shape != ref.shape:
        raise VrlclError(f"{reference.get('path', 'reference')}: reference is "
                         f"{ref.shape[1]}x{ref.shape[0]}, the render {img.shape[1]}x{img.shape[0]}")
    return float(np.mean((img - ref) ** 2) - np.mean(reference["var"]))


# --- convergence constants ------------------------------------------------------------------------
def convergence(scene, methods, passes=8, repeats=3, reference=None, device=None, progress=None,
                seed=1000, callback=None, warmup=True, client=None, **settings):
    """Render the vrl layer with every method in ``methods`` ('adaptive', 'unclustered',
    'fixed:BETA') for ``passes`` passes, ``repeats`` times with different seeds, all in this
    process on one device (so the wall-clock numbers compare side by side), or, with a
    ``distributed.Client``, each render as one task on its workers (the image metrics are those
    of one process; wall seconds are the workers', which compare side by side only where the
    workers do not share a machine's cores).

    Returns {spec: {metric: [value per repeat], ...}} with the metrics of the module docstring
    (``c`` and ``wall`` only with a ``reference``) and per repeat: ``pairs`` (W), ``seconds``,
    ``mse``, ``variance`` (of one pass, pixel mean), ``clusters_per_slice``, ``clustering_share``
    (host clustering and representative sampling over the passes' wall seconds), ``prep_share``
    (that and the matrix), ``stage_shares`` (seconds per stage over the passes' wall; device
    stages from profiling events, which overlap the host's), ``slicing`` (the renderer's
    slicing_info: α and slices chosen). ``seconds`` (the "wall" metrics) is the passes' wall time,
    ``setup`` the render's one-time slicing pilot. ``callback(spec,
    rep, renderer)`` runs after each render (not with a client). ``warmup`` renders one uncounted
    pass first, so the first render's seconds do not include kernel compiles (only its seconds
    depend on it)."""
    parsed = [(spec, *parse_method(spec)) for spec in methods]
    runs = [(spec, method, beta, seed + rep, {**settings, **extra})
            for spec, method, beta, extra in parsed for rep in range(repeats)]
    if client is not None:
        if callback is not None:
            raise VrlclError("convergence: a callback needs the renders in this process (no client)")
        scene_f, ref_f = client.scatter([scene, reference], broadcast=True, hash=False)
        futures = [client.submit(measure_render, scene_f, method, beta, s, passes, ref_f, device,
                                 warmup, st, pure=False) for _, method, beta, s, st in runs]
        measured = client.gather(futures)
    else:
        from ..cl import DeviceContext
        dctx = device if isinstance(device, DeviceContext) else DeviceContext.shared(device)
        measured = []
        for spec, method, beta, s, st in runs:
            m, r = measure_render(scene, method, beta, s, passes, reference, dctx, warmup,
                                  st, progress=progress, keep=True)
            measured.append(m)
            if callback is not None:
                callback(spec, s - seed, r)
    out = {}
    for (spec, *_), m in zip(runs, measured):
        res = out.setdefault(spec, {k: [] for k in (*METRICS, "pairs", "seconds", "setup", "mse",
                                                    "variance", "clusters_per_slice",
                                                    "clustering_share", "prep_share",
                                                    "stage_shares", "slicing")})
        for k, v in m.items():
            res[k].append(v)
    return out


def measure_render(scene, method, beta, seed, passes, reference, device, warmup, settings,
                   progress=False, keep=False):
    """One render of :func:`convergence` and its metrics (a dict of one value each); with
    ``keep`` returns (metrics, renderer). A Dask task when :func:`convergence` has a client."""
    from ..integrator import Renderer, Settings
    from ..workers import this_worker_device
    r = Renderer(scene, Settings(method=method, beta=beta, seed=seed, components=("vrl",),
                                 **settings), device=this_worker_device(device))
    if warmup:
        r.render_pass()             # warm-up pass: first-launch kernel compiles
        r.film = type(r.film)(r.width, r.height, layers=r.layers)
        r.history.clear()
    r.run(passes=passes, progress=progress)
    t = r.totals()
    work = t["n_prep"] + t["n_rend"]
    # the render's wall seconds: its passes, host and device; the once-per-render setup
    # (the slicing pilot, kernel builds) is reported apart as "setup"
    secs = t["wall"]
    var1 = float(r.film.variance("vrl").mean())      # one pass' variance
    m = {"pairs": work, "seconds": secs, "setup": r.setup_seconds.get("slices", 0.0),
         "variance": var1, "c_var": work / passes * var1, "wall_var": secs / passes * var1}
    if reference is not None:
        mse = mse_against(r.film.mean("vrl"), reference)
        m.update(mse=mse, c=work * mse, wall=secs * mse)
    m["clusters_per_slice"] = float(np.mean([h.mean_clusters for h in r.history]))
    host = t["seconds"].get("clustering", 0.0) + t["seconds"].get("representatives", 0.0)
    m["clustering_share"] = host / max(t["wall"], 1e-12)
    m["prep_share"] = (host + t["seconds"].get("matrix", 0.0)) / max(t["wall"], 1e-12)
    m["stage_shares"] = {k: v / max(t["wall"], 1e-12) for k, v in t["seconds"].items()}
    m["slicing"] = r.slicing_info
    return (m, r) if keep else m


def _ratio(a, b):
    """mean(a)/mean(b) with its standard error by first-order propagation."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    ra = a.mean() / b.mean()
    ea = a.std(ddof=1) / np.sqrt(len(a)) / a.mean() if len(a) > 1 else 0.0
    eb = b.std(ddof=1) / np.sqrt(len(b)) / b.mean() if len(b) > 1 else 0.0
    return float(ra), float(abs(ra) * np.hypot(ea, eb))


def paired(a, b):
    """The geometric mean over repeats of a[k]/b[k], with its standard error (first order in
    the logs): the repeats of every method render the same seeds, hence the same VRLs, so the
    ratio of two methods' figures per seed cancels what the seed's VRLs do to both. A seed
    whose VRLs give every method a large error (the box's first seed has 7-9x the others' c at
    the paper's settings) then weighs as much as any other, where it dominates a ratio of
    means. Repeats where either figure is not positive (an MSE below the reference's own
    noise) are left out; None with fewer than two left."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    ok = (a > 0) & (b > 0)
    if len(a) != len(b) or ok.sum() < 2:
        return None
    lg = np.log(a[ok] / b[ok])
    g = float(np.exp(lg.mean()))
    return g, g * float(lg.std(ddof=1) / np.sqrt(len(lg)))


def speedups(results, baseline="unclustered"):
    """Speed-up of each method over ``baseline`` per metric, (mean, standard error) over repeats
    (ratio of means), the same paired by seed (``PAIRED_KEY``, :func:`paired`), plus medians of
    the per-render figures."""
    base = results[baseline]
    rows = {}
    for spec, r in results.items():
        row = {}
        for key in METRICS:
            if r[key] and base[key]:
                row[key] = _ratio(base[key], r[key])
                pr = paired(base[key], r[key])
                if pr is not None:
                    row[PAIRED_KEY + key] = pr
        row["clusters_per_slice"] = float(np.mean(r["clusters_per_slice"]))
        for key in ("seconds", "pairs", "clustering_share", "prep_share", "setup"):
            row[key] = float(np.median(r[key])) if r.get(key) else 0.0
        stages = {k for d in r["stage_shares"] for k in d}
        row["stage_shares"] = {k: float(np.median([d.get(k, 0.0) for d in r["stage_shares"]]))
                               for k in sorted(stages)}
        rows[spec] = row
    return rows


def best_fixed(rows, metric="c"):
    """The fixed-β method with the highest speed-up in ``metric``: (spec, (mean, s.e.)), or None."""
    fixed = [(s, row[metric]) for s, row in rows.items() if s.startswith("fixed:") and metric in row]
    return max(fixed, key=lambda x: x[1][0]) if fixed else None


def format_table(rows, metric_names=None):
    """A Markdown table of :func:`speedups` rows."""
    keys = [k for k in METRICS if any(k in row for row in rows.values())]
    names = metric_names or {"c": "pairs × MSE", "c_var": "pairs × var", "wall": "wall × MSE",
                             "wall_var": "wall × var"}
    # the paired figures of the first two metrics there are (with a reference: c and wall)
    pk = [k for k in (("c", "wall") if "c" in keys else ("c_var", "wall_var"))
          if any(PAIRED_KEY + k in row for row in rows.values())]
    names = {**names, **{PAIRED_KEY + k: f"{names[k]}, paired" for k in pk}}
    keys += [PAIRED_KEY + k for k in pk]
    head = "| method | " + " | ".join(f"speed-up {names[k]}" for k in keys) + \
           " | clusters/slice | s/render | Mpairs/render | host share | prep share | setup s |"
    lines = [head, "|" + "---|" * (len(keys) + 7)]
    for spec, row in rows.items():
        cells = [f"{row[k][0]:.2f} ± {row[k][1]:.2f}" if k in row else "" for k in keys]
        lines.append(f"| {spec} | " + " | ".join(cells) + f" | {row['clusters_per_slice']:.1f} | "
                     f"{row['seconds']:.2f} | {row['pairs'] / 1e6:.2f} | "
                     f"{100 * row['clustering_share']:.1f} % | {100 * row['prep_share']:.1f} % | "
                     f"{row['setup']:.1f} |")
    return "\n".join(lines)


def plot_speedups(rows, ax=None, metric="c", title=None, paper=None):
    """Fig. 2: the speed-up of each fixed β (points with error bars, log β axis) and of the
    adaptive method (a horizontal line with its error band); ``paper`` = (mean, s.e.) adds the
    paper's adaptive speed-up as a dashed line. Needs matplotlib; returns the axes."""
    try:
        import matplotlib.pyplot as plt
    except ImportError:
        raise VrlclError("plots need matplotlib: pip install 'vrlcl[notebooks]'") from None
    if ax is None:
        _, ax = plt.subplots(figsize=(5, 3.5))
    fixed = sorted((float(s.split(":", 1)[1]), row[metric]) for s, row in rows.items()
                   if s.startswith("fixed:") and metric in row)
    if fixed:
        b, v = zip(*fixed)
        ax.errorbar(b, [x[0] for x in v], yerr=[x[1] for x in v], fmt="o", color="C0",
                    capsize=3, label="fixed β")
    if "adaptive" in rows and metric in rows["adaptive"]:
        m, e = rows["adaptive"][metric]
        ax.axhline(m, color="C3", label=f"adaptive {m:.2f} ± {e:.2f}")
        ax.axhspan(m - e, m + e, color="C3", alpha=0.2, lw=0)
    if paper is not None:
        ax.axhline(paper[0], color="0.4", ls="--", label=f"paper's adaptive {paper[0]:g}")
    ax.set_xscale("log")
    if fixed:
        ax.set_xticks(b, [f"{x:g}" for x in b])
        ax.minorticks_off()
    lo, hi = ax.get_ylim()
    if lo > 0 and hi / lo > 20 or (lo <= 0 < hi and any(v[0] < 0.2 * hi for _, v in fixed)):
        from matplotlib.ticker import FormatStrFormatter
        ax.set_yscale("log")          # speed-ups below 1 and above 10 in one panel
        ax.yaxis.set_major_formatter(FormatStrFormatter("%g"))
        ax.yaxis.set_minor_formatter(FormatStrFormatter("%g"))
    ax.set_xlabel("fixed VRL undersampling β")
    ax.set_ylabel("speed-up over unclustered" + (" (pairs × MSE)" if metric == "c" else f" ({metric})"))
    if title:
        ax.set_title(title)
    ax.legend(fontsize="small")
    return ax


# --- Fig. 1: equal-work renders -------------------------------------------------------------------
def render_to_work(scene, method, works, device=None, progress=None, seed=2000, **settings):
    """Render the vrl layer with ``method`` until its pair evaluations reach each budget in
    ``works`` (ascending), and return [(pairs used, passes, vrl image (H, W, 3))] per budget:
    the paper's Fig. 1 columns ("the same total number of evaluated VRLs, including
    preprocessing"). A budget ends at the first pass that reaches it, so the work used can
    exceed it by up to one pass; the returned counts are exact."""
    from ..integrator import Renderer, Settings
    m, beta, extra = parse_method(method)
    r = Renderer(scene, Settings(method=m, beta=beta, seed=seed, components=("vrl",),
                                 **{**settings, **extra}),
                 device=device)
    out, done = [], 0
    for w in sorted(works):
        while done < w:
            st = r.render_pass()
            if st.n_prep + st.n_rend == 0:
                raise VrlclError("render_to_work: this scene's passes evaluate no VRL pairs")
            done += st.n_prep + st.n_rend
        out.append((done, r.film.passes, r.film.mean("vrl")))
    return out

