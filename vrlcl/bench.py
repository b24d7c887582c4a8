"""``vrlcl bench``: performance measured side by side in one run, medians over repeats.

    vrlcl bench convergence SCENE [-D k=v] [--size WxH] [--passes P] [--repeats R]
                            [--methods adaptive,unclustered,fixed:8,...]
        convergence constant c = (pair evaluations per pass) × (mean per-pixel variance of one
        pass of the vrl layer) per method, and wall-clock efficiency (seconds per pass ×
        variance), each method run in the same process on the same device, repeated over seeds;
        prints speed-ups over unclustered with error bars.
    vrlcl bench pairs SCENE [...]    VRL pair evaluations per second (with visibility)
    vrlcl bench rays                 BVH closest-hit and shadow-ray rates, BVH build time

Why the variance of one pass is an honest MSE here: passes use independent random numbers, so
for an unbiased estimator the per-pixel sample variance over P passes estimates the MSE of one
pass; the tests check separately that all methods converge to the same image (Z tests).
"""
import json
import sys
import time

import numpy as np

from .errors import VrlclError


def add_parser(sub):
    b = sub.add_parser("bench", help="benchmarks (ratios measured side by side in one run)")
    bs = b.add_subparsers(dest="bench", required=True, parser_class=type(b))
    c = bs.add_parser("convergence", help="convergence constant per method, speed-ups")
    c.add_argument("scene")
    c.add_argument("-D", dest="defines", action="append", default=[], metavar="NAME=VALUE")
    c.add_argument("--size", help="WxH film override")
    c.add_argument("--passes", type=int, default=8, help="passes per repeat (default 8)")
    c.add_argument("--repeats", type=int, default=3, help="seeds per method (default 3)")
    c.add_argument("--vrls", type=int, default=300)
    c.add_argument("--alpha", type=float, default=64.0)
    c.add_argument("--slices", type=int, default=100)
    c.add_argument("--methods", default="adaptive,unclustered",
                   help="comma list of adaptive, unclustered, fixed:BETA")
    c.add_argument("--json", help="also write the results as JSON here")
    c.add_argument("--device")
    p = bs.add_parser("pairs", help="VRL pair evaluations per second, with visibility")
    p.add_argument("scene")
    p.add_argument("-D", dest="defines", action="append", default=[], metavar="NAME=VALUE")
    p.add_argument("--size", help="WxH film override")
    p.add_argument("--passes", type=int, default=3)
    p.add_argument("--device")
    r = bs.add_parser("rays", help="BVH ray rates on a 20k-triangle mesh and the 1M build time")
    r.add_argument("--rays", type=int, default=1 << 20)
    r.add_argument("--build-triangles", type=int, default=1_000_000)
    r.add_argument("--device")


def _load(args):
    from .scene import load_scene
    defines = dict(d.split("=", 1) for d in args.defines)
    scene = load_scene(args.scene, defines)
    if args.size:
        w, h = (int(x) for x in args.size.lower().split("x"))
        scene.camera.width, scene.camera.height = w, h
    return scene


def _method(spec):
    if spec.startswith("fixed:"):
        return "fixed", float(spec.split(":", 1)[1])
    if spec in ("adaptive", "unclustered"):
        return spec, None
    raise VrlclError(f"unknown method '{spec}' in --methods")


def convergence(scene, methods, passes=8, repeats=3, device=None, progress=None, **settings):
    """Per method and seed: c = work per pass × mean pixel variance of one pass (vrl layer), and
    the wall-clock analogue. Returns {method: {"c": [...], "wall": [...], ...}}."""
    from .cl import DeviceContext
    from .integrator import Renderer, Settings
    dctx = device if isinstance(device, DeviceContext) else DeviceContext(device)
    out = {}
    for spec in methods:
        method, beta = _method(spec)
        res = {"c": [], "wall": [], "pairs_per_pass": [], "seconds_per_pass": [],
               "variance": [], "clusters_per_slice": [], "clustering_share": []}
        for rep in range(repeats):
            r = Renderer(scene, Settings(method=method, beta=beta, seed=1000 + rep, components=("vrl",),
                                         **settings),
                         device=dctx)
            r.render_pass()                 # warm-up pass: first-launch kernel compiles
            r.film = type(r.film)(r.width, r.height, layers=r.layers)
            r.history.clear()
            r.run(passes=passes, progress=progress)
            t = r.totals()
            var = float(r.film.variance("vrl").mean())
            work = (t["n_prep"] + t["n_rend"]) / passes
            secs = sum(t["seconds"].values()) / passes
            res["c"].append(work * var)
            res["wall"].append(secs * var)
            res["pairs_per_pass"].append(work)
            res["seconds_per_pass"].append(secs)
            res["variance"].append(var)
            res["clusters_per_slice"].append(float(np.mean([h.mean_clusters for h in r.history])))
            host = t["seconds"].get("clustering", 0.0) + t["seconds"].get("representatives", 0.0)
            res["clustering_share"].append(host / max(sum(t["seconds"].values()), 1e-12))
        out[spec] = res
    return out


def speedups(results, baseline="unclustered"):
    """Speed-up of each method over ``baseline`` in c and in wall-clock, mean ± standard error
    over repeats (ratio of means, error by first-order propagation)."""
    base = results[baseline]
    rows = {}
    for spec, r in results.items():
        row = {}
        for key in ("c", "wall"):
            a, b = np.asarray(base[key]), np.asarray(r[key])
            ra = a.mean() / b.mean()
            ea = a.std(ddof=1) / np.sqrt(len(a)) / a.mean() if len(a) > 1 else 0.0
            eb = b.std(ddof=1) / np.sqrt(len(b)) / b.mean() if len(b) > 1 else 0.0
            row[key] = (ra, ra * float(np.hypot(ea, eb)))
        row["clusters_per_slice"] = float(np.mean(r["clusters_per_slice"]))
        row["seconds_per_pass"] = float(np.median(r["seconds_per_pass"]))
        row["pairs_per_pass"] = float(np.median(r["pairs_per_pass"]))
        row["clustering_share"] = float(np.median(r["clustering_share"]))
        rows[spec] = row
    return rows


def _cmd_convergence(args):
    scene = _load(args)
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    if "unclustered" not in methods:
        methods.append("unclustered")
    res = convergence(scene, methods, passes=args.passes, repeats=args.repeats, device=args.device,
                      vrls=args.vrls, alpha=args.alpha, slices=args.slices)
    rows = speedups(res)
    w, h = scene.camera.width, scene.camera.height
    print(f"# {args.scene} {w}x{h}, {args.passes} passes x {args.repeats} seeds per method")
    print(f"{'method':>14} {'speed-up c':>18} {'speed-up wall':>18} {'clusters':>9} "
          f"{'s/pass':>8} {'Mpairs/pass':>11} {'host share':>10}")
    for spec, row in rows.items():
        print(f"{spec:>14} {row['c'][0]:10.2f} ± {row['c'][1]:5.2f} {row['wall'][0]:10.2f} ± "
              f"{row['wall'][1]:5.2f} {row['clusters_per_slice']:9.1f} {row['seconds_per_pass']:8.3f} "
              f"{row['pairs_per_pass'] / 1e6:11.3f} {100 * row['clustering_share']:9.1f}%")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"raw": res, "speedups": rows}, f, indent=1)
    return 0


def _cmd_pairs(args):
    from .integrator import Renderer, Settings
    scene = _load(args)
    r = Renderer(scene, Settings(method="unclustered", components=("vrl",)), device=args.device)
    r.render_pass()                         # warm-up (first-launch compiles)
    rates = []
    for _ in range(args.passes):
        st = r.render_pass()
        rates.append(st.n_rend / st.seconds["gather"])
    print(f"{args.scene}: {np.median(rates) / 1e6:.3f} M pair evaluations/s (median of {args.passes}, "
          f"K = 2+2 samples per pair, with visibility) on {r.dctx.description}")
    return 0


def _cmd_rays(args):
    from . import bench_geometry as bg
    from .cl import DeviceContext
    dctx = DeviceContext(args.device)
    tris = bg.bumpy_sphere_triangles()
    res = bg.benchmark_rays(dctx, tris, n_rays=args.rays)
    print(json.dumps(res, indent=1, default=float))
    print(json.dumps(bg.benchmark_build(args.build_triangles), indent=1, default=float))
    return 0


def run(args):
    return {"convergence": _cmd_convergence, "pairs": _cmd_pairs, "rays": _cmd_rays}[args.bench](args)
