"""``vrlcl bench``: performance measured side by side in one run, medians over repeats.

    vrlcl bench convergence SCENE [-D k=v] [--size WxH] [--passes P] [--repeats R]
                            [--methods adaptive,unclustered,fixed:8,...] [--betas 5,10,20]
                            [--reference REF.exr] [--out DIR]
        the paper's convergence constant c = pair evaluations × MSE against a converged VRL
        reference, per method, and its wall-clock analogue, each method run in the same process
        on the same device, repeated over seeds; speed-ups over unclustered with error bars, a
        Markdown table, JSON and the Fig. 2 plot (see vrlcl.experiments.convergence).
    vrlcl bench pairs SCENE [...]    VRL pair evaluations per second (with visibility) on SCENE and
                                     on a 20k-triangle fog scene, each over Embree's shadow-ray rate
                                     (Mitsuba 3 llvm_ad_rgb) on its largest mesh: the headline ratio
    vrlcl bench rays                 BVH closest-hit and shadow-ray rates beside Embree's on the
                                     same incoherent rays, BVH build time
    vrlcl bench roulette SCENE       the gather's visibility roulette: rays per pair, wall x var
    vrlcl bench variance SCENE       the clustered pass' expected variance per defensive epsilon,
                                     computed from a matrix of every pixel (heavy tails included),
                                     and its convergence constant against unclustered
    vrlcl bench transport [NAMES]    test scenes vs Mitsuba 3: mean difference, efficiency
    vrlcl bench workers SCENE        passes/s here and on local Dask clusters of 1, 2, ... workers,
                                     with the scatter, worker setup and per-pass merge costs

Without a reference, c falls back to the per-pixel variance of one pass: passes use independent
random numbers, so for an unbiased estimator the sample variance over P passes estimates the MSE
of one pass (the tests check separately that all methods converge to the same image). The
measurements are in :mod:`vrlcl.experiments` (``convergence``, ``pairs``, ``geometry``,
``transport``, ``scaling``, ``tails``); this module parses the arguments and prints the results. The Mitsuba 3 comparisons
run in ``$VRLCL_MITSUBA_PYTHON`` (see :mod:`vrlcl.experiments.pairs`); without Mitsuba they are
skipped with a one-line note.
"""
import json
import os
import sys
from pathlib import Path

from ..errors import VrlclError
from ..experiments import convergence as cv, pairs, transport
from .args import add_cluster_args, auto_or, define, positive, size

NAME = "bench"


def add_parser(sub):
    b = sub.add_parser(NAME, help="benchmarks (ratios measured side by side in one run)")
    bs = b.add_subparsers(dest="bench", required=True, parser_class=type(b))
    c = bs.add_parser("convergence", help="convergence constant per method, speed-ups")
    _scene_args(c)
    c.add_argument("--passes", type=int, default=8, help="passes per repeat (default 8)")
    c.add_argument("--repeats", type=int, default=3, help="seeds per method (default 3)")
    c.add_argument("--vrls", type=int, default=300)
    c.add_argument("--alpha", default="auto",
                   help="pixel undersampling: a number, auto (default, the renderer's rule) or "
                        "paper (the paper's for its scenes: 100 box, 50 glass and brain; else 64)")
    c.add_argument("--slices", type=auto_or(int), default="auto")
    c.add_argument("--gather-k", type=positive(int), default=1,
                   help="samples per pair and part in the gather (default 1, the renderer's)")
    c.add_argument("--defensive", type=float, default=None, metavar="EPS",
                   help="the representatives' defensive mixture (default: the renderer's)")
    c.add_argument("--near-field", type=auto_or(float, zero=True), default=None, metavar="MFP",
                   help="the gather's near field (default: the renderer's, auto)")
    c.add_argument("--methods", default="adaptive,unclustered",
                   help="comma list of adaptive, unclustered, fixed:BETA, each optionally with "
                        "@NAME=VALUE settings, e.g. adaptive@defensive=0 (names: "
                        + ", ".join(cv.SPEC_SETTINGS) + ")")
    c.add_argument("--betas", help="comma list of fixed betas to sweep (Fig. 2), e.g. 5,10,20,50")
    c.add_argument("--reference", metavar="REF.exr",
                   help="converged VRL reference (`vrlcl reference SCENE --vrl`): c = pairs x MSE")
    c.add_argument("--out", metavar="DIR", help="write table.md, results.json and speedups.png here")
    c.add_argument("--device")
    add_cluster_args(c, "renders (one task per method and seed)")
    p = bs.add_parser("pairs", help="VRL pair evaluations per second, with visibility, on SCENE "
                      "and on a 20k-triangle fog scene beside Mitsuba 3's Embree ray rates")
    _scene_args(p, optional=True)
    p.add_argument("--passes", type=int, default=3)
    p.add_argument("--rays", type=positive(int), default=1 << 21,
                   help="shadow rays Embree traces on the mesh (default 2^21)")
    p.add_argument("--visibility-rr", type=float, default=None, metavar="TAU",
                   help="the gather's visibility roulette (default: the renderer's; 0 = off)")
    p.add_argument("--gather-k", type=positive(int), default=2,
                   help="samples per pair and part (default 2, as in the earlier figures; the "
                   "render's default is 1)")
    _mitsuba_args(p)
    p.add_argument("--device")
    o = bs.add_parser("roulette", help="the gather's visibility roulette: rays per pair and "
                      "wall x variance per threshold, renders interleaved pass by pass")
    _scene_args(o)
    o.add_argument("--taus", default="0,0.5,1,2", help="thresholds, comma-separated; the first is "
                   "the baseline (default 0,0.5,1,2)")
    o.add_argument("--passes", type=positive(int), default=12)
    o.add_argument("--method", default="adaptive", choices=["adaptive", "fixed", "unclustered"])
    d = bs.add_parser("variance", help="the clustered pass' expected variance per defensive "
                      "epsilon (a sample matrix of every pixel per pass) and its convergence "
                      "constant against unclustered")
    _scene_args(d)
    d.add_argument("--eps", default="0,0.05,0.1,0.2,0.3", help="epsilons, comma-separated; the "
                   "first is the baseline (default 0,0.05,0.1,0.2,0.3)")
    d.add_argument("--near-field", type=auto_or(float, zero=True), default="auto", metavar="MFP")
    d.add_argument("--lane-cost", type=auto_or(float, zero=True), default=0.0, metavar="X")
    d.add_argument("--alpha", default="auto", help="a number, auto (default) or paper")
    d.add_argument("--slices", type=auto_or(int), default="auto")
    d.add_argument("--gather-k", type=positive(int), default=1)
    d.add_argument("--passes", type=positive(int), default=3, help="passes per seed (default 3)")
    d.add_argument("--seeds", type=positive(int), default=2, help="renders (default 2)")
    d.add_argument("--method", default="adaptive", choices=["adaptive", "fixed"])
    d.add_argument("--beta", type=positive(float), help="VRL undersampling for --method fixed")
    d.add_argument("--json")
    d.add_argument("--device")
    t = bs.add_parser("transport", help="test scenes vs their Mitsuba references: mean difference "
                      "and equal-time efficiency against Mitsuba 3 volpath")
    t.add_argument("scenes", nargs="*", help="names in scenes/tests, or their paths (default: all "
                   "with references)")
    t.add_argument("--seconds", type=float, default=20.0, help="render time per scene and renderer")
    t.add_argument("--repeats", type=positive(int), default=1, help="runs per scene, other seeds "
                   "(the table shows medians)")
    t.add_argument("--direct-samples", type=auto_or(int), default="auto",
                   help="vrlcl's direct samples per pixel and pass, each with its own camera ray "
                        "(default auto, the render's)")
    t.add_argument("--residual-samples", type=auto_or(int), default="auto",
                   help="vrlcl's residual paths per pixel and pass (default auto, the render's)")
    t.add_argument("--json")
    t.add_argument("--device")
    w = bs.add_parser("workers", help="passes/s in this process and on local Dask clusters of "
                      "N workers, with the scatter, worker setup and per-pass merge costs")
    _scene_args(w)
    w.add_argument("--counts", default="1,2", help="worker counts, comma-separated (default 1,2)")
    w.add_argument("--passes", type=positive(int), default=8, help="timed passes per run (default 8)")
    w.add_argument("--repeats", type=positive(int), default=3)
    w.add_argument("--json")
    r = bs.add_parser("rays", help="BVH ray rates on a 20k-triangle mesh beside Mitsuba 3's Embree "
                      "on the same rays, and the 1M build time")
    r.add_argument("--rays", type=positive(int), default=1 << 20)
    r.add_argument("--build-triangles", type=int, default=1_000_000)
    _mitsuba_args(r)
    r.add_argument("--device")


def _scene_args(p, optional=False):
    """SCENE, -D NAME=VALUE and --size, as every scene benchmark takes them."""
    p.add_argument("scene", nargs="?" if optional else None)
    p.add_argument("-D", dest="defines", action="append", type=define, default=[],
                   metavar="NAME=VALUE")
    p.add_argument("--size", type=size, metavar="WxH", help="film override")


def _mitsuba_args(p):
    p.add_argument("--no-mitsuba", action="store_true", help="skip the Mitsuba 3 comparison")


def _load(args):
    from ..scene import load_scene
    defines = dict(args.defines)
    scene = load_scene(args.scene, defines)
    if args.size:
        scene.camera.width, scene.camera.height = args.size
    return scene


def _cmd_convergence(args):
    scene = _load(args)
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    methods += [f"fixed:{b.strip()}" for b in (args.betas or "").split(",") if b.strip()]
    for m in methods:
        cv.parse_method(m)
    methods = list(dict.fromkeys(methods + ["unclustered"]))
    alpha = _alpha(args)
    ref = cv.read_reference(args.reference) if args.reference else None
    from ..workers import client_from_args
    with client_from_args(args) as client:
        res = cv.convergence(scene, methods, passes=args.passes, repeats=args.repeats,
                             reference=ref, device=args.device, progress=False, client=client,
                             vrls=args.vrls, alpha=alpha, slices=args.slices,
                             gather_k=args.gather_k,
                             **{k: v for k, v in (("defensive", args.defensive),
                                                  ("near_field", args.near_field)) if v is not None})
    rows = cv.speedups(res)
    w, h = scene.camera.width, scene.camera.height
    chosen = res["adaptive"]["slicing"][0] if res.get("adaptive", {}).get("slicing") else {}
    shown = (f"alpha = {alpha}" + (f" ({chosen['chosen_alpha']:.0f})" if alpha == "auto" and chosen else "")
             + f", slices = {args.slices}" + (f" ({chosen['chosen_slices']})" if args.slices == "auto" and chosen else "")
             + f", gather K = {args.gather_k}")
    head = (f"{args.scene} {w}x{h}, N = {args.vrls} VRLs, {shown}; "
            f"{args.passes} passes x {args.repeats} seeds per method"
            + (f"; reference {args.reference} ({ref['passes']} passes)" if ref else
               "; no reference: c from the per-pass variance only"))
    table = cv.format_table(rows)
    paper = cv.PAPER.get(Path(args.scene).stem)
    lines = [f"# {head}", table]
    if paper:
        lines.append(f"paper (adaptive over unclustered): {paper['speedup'][0]} ± {paper['speedup'][1]}; "
                     f"against the best fixed beta: {paper['best_fixed']}")
    best = cv.best_fixed(rows, "c" if ref else "c_var")
    if best and "adaptive" in rows:
        key = "c" if ref else "c_var"
        pr = cv.paired(res[best[0]][key], res["adaptive"][key])
        lines.append(f"adaptive / best fixed ({best[0]}) in {key}: "
                     f"{rows['adaptive'][key][0] / best[1][0]:.3f}" +
                     (f"; paired by seed {pr[0]:.3f} ± {pr[1]:.3f} (above 1: adaptive better)"
                      if pr else ""))
    print("\n".join(lines))
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "table.md").write_text("\n\n".join(lines) + "\n")
        with open(out / "results.json", "w") as f:
            json.dump({"scene": args.scene, "size": [w, h], "vrls": args.vrls, "alpha": alpha,
                       "slices": args.slices, "passes": args.passes, "repeats": args.repeats,
                       "reference": args.reference, "raw": res, "speedups": rows}, f, indent=1)
        try:
            import matplotlib
            matplotlib.use("Agg")
            ax = cv.plot_speedups(rows, metric="c" if ref else "c_var", title=Path(args.scene).stem,
                                  paper=paper["speedup"] if paper else None)
            ax.figure.savefig(out / "speedups.png", dpi=120, bbox_inches="tight")
        except (ImportError, VrlclError):
            print("vrlcl: note: no plot written (needs matplotlib: pip install 'vrlcl[notebooks]')",
                  file=sys.stderr)
        print(f"vrlcl: wrote {out / 'table.md'}, {out / 'results.json'}", file=sys.stderr)
    return 0


def _mitsuba(args, ply, closest, shadow):
    """Mitsuba's Embree rates on these rays, or None with a one-line note where there is no
    Mitsuba or its llvm variant cannot run."""
    if args.no_mitsuba:
        return None
    try:
        return pairs.mitsuba_ray_rates(ply, closest, shadow)
    except VrlclError as e:
        print(f"vrlcl: note: no Mitsuba 3 comparison: {e}", file=sys.stderr)
        return None


def _median_rate(n, seconds):
    import numpy as np
    return n / float(np.median(seconds))


def _main_mesh(scene):
    """(T, 3, 3) world-space triangles of the scene's largest mesh (the brain, the bumpy sphere):
    Embree's mesh for the comparison, traced between random points of its own bounding box."""
    import numpy as np
    meshes = [s for s in scene.shapes if s.kind == "mesh" and s.num_triangles]
    if not meshes:
        return np.zeros((0, 3, 3))
    s = max(meshes, key=lambda s: s.num_triangles)
    return np.asarray(s.vertices, float)[np.asarray(s.faces, np.int64)]


def _cmd_pairs(args):
    """Per scene (SCENE if given, then the mesh-fog scene): our unclustered pair rate, and
    Embree's shadow-ray rate on the same triangles in the same run; the ratio is the headline."""
    import tempfile
    from ..experiments import geometry as bg
    from ..scene import load_scene
    with tempfile.TemporaryDirectory() as tmp:
        xml, ntri = pairs.mesh_fog_scene(tmp)
        scenes = ([(args.scene, _load(args))] if args.scene else []) + \
                 [(f"mesh-fog ({ntri} triangles)", load_scene(xml))]
        for i, (name, scene) in enumerate(scenes):
            r = pairs.pair_rate(scene, args.passes, args.device, args.visibility_rr, args.gather_k)
            per = r["shadow_rays_per_pair"]
            k = args.gather_k
            print(f"{name}: {r['pairs_per_s'] / 1e6:.3f} M VRL pair evaluations/s (K = {k}+{k}, with "
                  f"visibility, roulette tau {r['visibility_rr']:g}; median of {args.passes} passes) "
                  f"on {r['device']}; {per:.2f} shadow rays per pair", flush=True)
            tris = _main_mesh(scene)
            if args.no_mitsuba or len(tris) == 0:
                continue
            ply = Path(tmp) / f"scene{i}.ply"
            pairs.write_ply(tris, ply)
            closest, shadow = bg.mesh_rays(tris, args.rays)
            mi = _mitsuba(args, ply, closest, shadow)
            if mi is None:
                continue
            sh = mi["shadow_rays_per_s"]
            print(f"  Embree ({pairs.describe_mitsuba(mi)}) on the scene's largest mesh ({len(tris)} "
                  f"triangles), {mi['rays']} incoherent shadow segments between uniform points of its "
                  f"bounding box (occluded {mi['occluded_fraction']:.3f}): {sh / 1e6:.3f} M shadow rays/s; closest hit "
                  f"{mi['closest_rays_per_s'] / 1e6:.3f} M rays/s")
            print(f"  headline: vrlcl pairs/s / Embree shadow rays/s = {r['pairs_per_s'] / sh:.3f}; "
                  f"vrlcl gather shadow rays/s / Embree shadow rays/s = {r['pairs_per_s'] * per / sh:.3f}"
                  f" ({mi['variant']})", flush=True)
    return 0


def _cmd_rays(args):
    import tempfile
    from ..cl import DeviceContext
    from ..experiments import geometry as bg
    dctx = DeviceContext(args.device)
    tris = bg.bumpy_sphere_triangles()
    closest, shadow = bg.mesh_rays(tris, args.rays)
    res = bg.benchmark_rays(dctx, tris, rays=(closest, shadow))
    print(json.dumps(res, indent=1, default=float))
    with tempfile.TemporaryDirectory() as tmp:
        ply = Path(tmp) / "mesh.ply"
        if not args.no_mitsuba:
            pairs.write_ply(tris, ply)
        mi = _mitsuba(args, ply, closest, shadow)
    if mi:
        n = res["rays"]
        ours = {"closest": _median_rate(n, res["seconds"]["closest"]),
                "shadow": _median_rate(n, res["seconds"]["shadow"])}
        print(f"the same {n} rays, medians of 3 launches; Embree: {pairs.describe_mitsuba(mi)}")
        print(f"{'':>24} {'vrlcl M rays/s':>15} {'Embree M rays/s':>16} {'vrlcl/Embree':>13} "
              f"{'hit fraction vrlcl / Embree':>28}")
        table = [("closest hit", ours["closest"], mi["closest_rays_per_s"], "hit_fraction"),
                 ("closest hit, Mitsuba SI", ours["closest"], mi["closest_si_rays_per_s"], None),
                 ("shadow", ours["shadow"], mi["shadow_rays_per_s"], "occluded_fraction")]
        for label, a, b, frac in table:
            fr = "" if frac is None else f"{res[frac]:.4f} / {mi[frac]:.4f}"
            print(f"{label:>24} {a / 1e6:15.3f} {b / 1e6:16.3f} {a / b:13.3f} {fr:>28}")
    print(json.dumps(bg.benchmark_build(args.build_triangles), indent=1, default=float))
    return 0


def _cmd_roulette(args):
    try:
        taus = [float(x) for x in args.taus.split(",") if x.strip()]
    except ValueError:
        raise VrlclError(f"--taus: not a list of numbers: '{args.taus}'") from None
    rows = pairs.roulette(lambda: _load(args), taus, passes=args.passes, method=args.method)
    print(f"{args.scene}, {args.method}, VRL layer, {args.passes} passes per tau, interleaved; "
          f"ratios over tau = {taus[0]:g} (above 1: better)")
    print(f"{'tau':>6} {'rays/pair':>10} {'var/pass':>11} {'gather s':>9} {'wall s':>7} "
          f"{'gather x var':>13} {'wall x var':>11}")
    for r in rows:
        print(f"{r['tau']:6g} {r['rays_per_pair']:10.2f} {r['var']:11.4g} {r['gather_seconds']:9.2f} "
              f"{r['wall_seconds']:7.2f} {r['gather_x_var']:13.2f} {r['wall_x_var']:11.2f}")
    return 0


def _alpha(args):
    """--alpha: a number, auto, or paper (the paper's for its scenes)."""
    return (cv.paper_alpha(args.scene) if args.alpha == "paper" else
            auto_or(float)(args.alpha) if isinstance(args.alpha, str) else args.alpha)


def _cmd_variance(args):
    from ..experiments import tails
    try:
        eps = [float(x) for x in args.eps.split(",") if x.strip()]
    except ValueError:
        raise VrlclError(f"--eps: not a list of numbers: '{args.eps}'") from None
    if not eps or not all(0 <= e < 1 for e in eps):
        raise VrlclError("--eps: every epsilon must be in [0, 1)")
    res = tails.expected_efficiency(lambda: _load(args), eps, passes=args.passes, seeds=args.seeds,
                                    device=args.device, method=args.method, beta=args.beta,
                                    near_field=args.near_field, lane_cost=args.lane_cost,
                                    alpha=_alpha(args),
                                    slices=args.slices, gather_k=args.gather_k)
    u = res["unclustered"]
    sl = ", ".join(f"{i['chosen_slices']} slices / near {i['chosen_near_field']:g}" for i in res["slicing"])
    print(f"{args.scene}, {args.method}, VRL layer, {args.seeds} seed(s) x {args.passes} passes "
          f"({sl}); expected per-pass variance, image mean: V_trace {res['v_trace']:.4g}; "
          f"unclustered V {u['v_pass']:.4g}, {u['work'] / 1e6:.3f} M pairs, {u['wall']:.3f} s")
    print(f"{'eps':>6} {'V_draw':>11} {'V_pass':>11} {'gain':>6} {'pairs x V':>11} {'wall x V':>11} "
          f"{'speed-up pairs':>15} {'speed-up wall':>14}   (gain: V_pass at eps = {eps[0]:g} / "
          "here; speed-ups over unclustered)")
    for row in res["rows"]:
        print(f"{row['eps']:6g} {row['v_draw']:11.4g} {row['v_pass']:11.4g} "
              f"{res['rows'][0]['v_pass'] / row['v_pass']:6.2f} {row['c_pairs']:11.4g} "
              f"{row['c_wall']:11.4g} {row['speedup_pairs']:15.2f} {row['speedup_wall']:14.2f}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"scene": args.scene, **res}, f, indent=1, default=_jsonable)
    return 0


def _efficiency(row):
    """A transport row's or repeat's efficiency: the number, a lower bound (">x") or n/a."""
    e = row["efficiency_vs_mitsuba"]
    if e is not None:
        return f"{e:.2f}"
    return f">{row['efficiency_at_least']:.2f}" if "efficiency_at_least" in row else "n/a"


def _jsonable(x):
    import numpy as np
    return x.tolist() if isinstance(x, np.ndarray) else float(x)


def _cmd_transport(args):
    known = transport.reference_scene_names()
    # a name, or the scene's path (scenes/tests/NAME.xml), as users type it
    names = [os.path.splitext(os.path.basename(n))[0] for n in args.scenes] or known
    bad = [n for n in names if n not in known]
    if bad:
        raise VrlclError(f"bench transport: no test scene with a Mitsuba reference named "
                         f"'{bad[0]}' (known: {', '.join(known)})")
    for arg, n in zip(args.scenes, names):      # a path must be the test scene itself
        if os.path.exists(arg) and not os.path.samefile(arg, transport.SCENE_DIR / f"{n}.xml"):
            raise VrlclError(f"bench transport: '{arg}' is not scenes/tests/{n}.xml; it compares "
                             "only the test scenes, against their stored Mitsuba references")
    res = transport.transport(names, seconds=args.seconds, device=args.device, repeats=args.repeats,
                              direct_samples=args.direct_samples,
                              residual_samples=args.residual_samples)
    print(f"medians over {args.repeats} repeat(s); efficiency = (MSE x s of Mitsuba) / (MSE x s of "
          f"vrlcl), above 1: vrlcl wins")
    print(f"{'scene':>14} {'mean diff R/G/B (%)':>24} {'vrlcl MSE':>10} {'s':>6} "
          f"{'largest layer':>14} {'Mitsuba MSE':>11} {'s':>6} {'variant':>12} {'efficiency':>10}  "
          f"each repeat")
    for name, r in res.items():
        d = "/".join(f"{100 * x:+.2f}" for x in r["mean_rel_diff"])
        top = max(r["layer_share"], key=r["layer_share"].get)
        top = f"{top} {100 * r['layer_share'][top]:.0f} %"
        mi = (f"{r['mitsuba_mse']:11.3e} {r['mitsuba_seconds']:6.1f} {r['mitsuba_variant']:>12} "
              f"{_efficiency(r):>10}  " + " ".join(_efficiency(x) for x in r["repeats"])
              if "mitsuba_mse" in r else f"{'(no Mitsuba)':>42}")
        print(f"{name:>14} {d:>24} {r['vrlcl_mse']:10.3e} {r['vrlcl_seconds']:6.1f} {top:>14} {mi}",
              flush=True)
    if any(x.get("efficiency_vs_mitsuba", 0) is None for r in res.values() for x in r["repeats"]):
        print(f"n/a, >x: that repeat's MSE, less the reference's own variance, is not "
              f"{transport.RESOLVED:g} standard errors above 0: the reference's noise hides it "
              "(a longer reference resolves it); >x bounds vrlcl's MSE by its squared "
              "difference from the reference")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(res, f, indent=1)
    return 0


def _cmd_workers(args):
    from ..experiments import scaling
    try:
        counts = [int(c) for c in args.counts.split(",") if c.strip()]
    except ValueError:
        raise VrlclError(f"--counts wants worker counts like 1,2, not '{args.counts}'") from None
    if not counts or min(counts) < 1:
        raise VrlclError("--counts: every worker count must be at least 1")
    scene = _load(args)
    res = scaling.benchmark_workers(scene, counts, passes=args.passes, repeats=args.repeats)
    w, h = scene.camera.width, scene.camera.height
    print(f"# {args.scene} {w}x{h}, defaults, {args.passes} timed passes, medians over "
          f"{args.repeats} repeats")
    print(scaling.format_workers(res))
    if args.json:
        with open(args.json, "w") as f:
            json.dump({str(k): v for k, v in res.items()}, f, indent=1)
    return 0


def run(args):
    return {"convergence": _cmd_convergence, "pairs": _cmd_pairs, "rays": _cmd_rays,
            "roulette": _cmd_roulette, "transport": _cmd_transport, "variance": _cmd_variance,
            "workers": _cmd_workers}[args.bench](args)
