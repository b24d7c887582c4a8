"""``vrlcl bench``: performance measured side by side in one run, medians over repeats.

    vrlcl bench convergence SCENE [-D k=v] [--size WxH] [--passes P] [--repeats R]
                            [--methods adaptive,unclustered,fixed:8,...] [--betas 5,10,20]
                            [--reference REF.exr] [--out DIR]
        the paper's convergence constant c = pair evaluations × MSE against a converged VRL
        reference, per method, and its wall-clock analogue, each method run in the same process
        on the same device, repeated over seeds; speed-ups over unclustered with error bars, a
        Markdown table, JSON and the Fig. 2 plot (see vrlcl.convergence).
    vrlcl bench pairs SCENE [...]    VRL pair evaluations per second (with visibility)
    vrlcl bench rays                 BVH closest-hit and shadow-ray rates, BVH build time
    vrlcl bench transport [NAMES]    test scenes vs Mitsuba 3: mean difference, efficiency

Without a reference, c falls back to the per-pixel variance of one pass: passes use independent
random numbers, so for an unbiased estimator the sample variance over P passes estimates the MSE
of one pass (the tests check separately that all methods converge to the same image).
"""
import json
import sys
import time

import numpy as np

from .errors import VrlclError


def add_parser(sub):
    from .cli import _auto_or, _positive, _size
    b = sub.add_parser("bench", help="benchmarks (ratios measured side by side in one run)")
    bs = b.add_subparsers(dest="bench", required=True, parser_class=type(b))
    c = bs.add_parser("convergence", help="convergence constant per method, speed-ups")
    c.add_argument("scene")
    c.add_argument("-D", dest="defines", action="append", default=[], metavar="NAME=VALUE")
    c.add_argument("--size", type=_size, metavar="WxH", help="film override")
    c.add_argument("--passes", type=int, default=8, help="passes per repeat (default 8)")
    c.add_argument("--repeats", type=int, default=3, help="seeds per method (default 3)")
    c.add_argument("--vrls", type=int, default=300)
    c.add_argument("--alpha", default="auto",
                   help="pixel undersampling: a number, auto (default, the renderer's rule) or "
                        "paper (the paper's for its scenes: 100 box, 50 glass and brain; else 64)")
    c.add_argument("--slices", type=_auto_or(int), default="auto")
    c.add_argument("--gather-k", type=_positive(int), default=1,
                   help="samples per pair and part in the gather (default 1, the renderer's)")
    c.add_argument("--methods", default="adaptive,unclustered",
                   help="comma list of adaptive, unclustered, fixed:BETA")
    c.add_argument("--betas", help="comma list of fixed betas to sweep (Fig. 2), e.g. 5,10,20,50")
    c.add_argument("--reference", metavar="REF.exr",
                   help="converged VRL reference (`vrlcl reference SCENE --vrl`): c = pairs x MSE")
    c.add_argument("--out", metavar="DIR", help="write table.md, results.json and speedups.png here")
    c.add_argument("--device")
    p = bs.add_parser("pairs", help="VRL pair evaluations per second, with visibility, on SCENE "
                      "and on a 20k-triangle fog scene beside Mitsuba 3's Embree ray rates")
    p.add_argument("scene", nargs="?")
    p.add_argument("--no-mitsuba", action="store_true", help="skip the Mitsuba 3 comparison")
    p.add_argument("-D", dest="defines", action="append", default=[], metavar="NAME=VALUE")
    p.add_argument("--size", type=_size, metavar="WxH", help="film override")
    p.add_argument("--passes", type=int, default=3)
    p.add_argument("--device")
    t = bs.add_parser("transport", help="test scenes vs their Mitsuba references: mean difference "
                      "and equal-time efficiency against Mitsuba 3 volpath")
    t.add_argument("scenes", nargs="*", help="names in scenes/tests (default: all with references)")
    t.add_argument("--seconds", type=float, default=20.0, help="render time per scene and renderer")
    t.add_argument("--json")
    t.add_argument("--device")
    r = bs.add_parser("rays", help="BVH ray rates on a 20k-triangle mesh and the 1M build time")
    r.add_argument("--rays", type=int, default=1 << 20)
    r.add_argument("--build-triangles", type=int, default=1_000_000)
    r.add_argument("--device")


def _load(args):
    from .scene import load_scene
    defines = dict(d.split("=", 1) for d in args.defines)
    scene = load_scene(args.scene, defines)
    if args.size:
        scene.camera.width, scene.camera.height = args.size
    return scene


def _cmd_convergence(args):
    from pathlib import Path
    from . import convergence as cv
    from .cli import _auto_or
    scene = _load(args)
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    methods += [f"fixed:{b.strip()}" for b in (args.betas or "").split(",") if b.strip()]
    for m in methods:
        cv.parse_method(m)
    methods = list(dict.fromkeys(methods + ["unclustered"]))
    alpha = (cv.paper_alpha(args.scene) if args.alpha == "paper" else
             _auto_or(float)(args.alpha) if isinstance(args.alpha, str) else args.alpha)
    ref = cv.read_reference(args.reference) if args.reference else None
    res = cv.convergence(scene, methods, passes=args.passes, repeats=args.repeats, reference=ref,
                         device=args.device, progress=False,
                         vrls=args.vrls, alpha=alpha, slices=args.slices, gather_k=args.gather_k)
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
        lines.append(f"adaptive / best fixed ({best[0]}) in {key}: "
                     f"{rows['adaptive'][key][0] / best[1][0]:.3f}")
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


MESH_FOG_XML = """<scene version="3.0.0">
    <medium type="homogeneous" id="fog">
        <float name="sigma_t" value="2.2"/><float name="albedo" value="0.909"/>
    </medium>
    <sensor type="perspective">
        <float name="fov" value="50"/>
        <transform name="to_world"><lookat origin="0, 0, 2.9" target="0, 0, 0" up="0, 1, 0"/></transform>
        <ref id="fog"/>
        <film type="hdrfilm"><integer name="width" value="{res}"/><integer name="height" value="{res}"/></film>
    </sensor>
    <shape type="cube">
        <transform name="to_world"><scale value="3"/></transform>
        <bsdf type="diffuse"/><ref name="interior" id="fog"/>
    </shape>
    <shape type="ply">
        <string name="filename" value="mesh.ply"/>
        <bsdf type="diffuse"/><ref name="exterior" id="fog"/>
    </shape>
    <emitter type="point">
        <point name="position" x="1.5" y="2.0" z="1.5"/><rgb name="intensity" value="1, 1, 1"/>
        <ref id="fog"/>
    </emitter>
</scene>
"""


def mesh_fog_scene(folder, res=96):
    """A fog-filled box around a 20k-triangle bumpy sphere (written as PLY), lit by a point light:
    the pair-rate benchmark's geometry-heavy scene. Returns the XML path."""
    import trimesh
    from .bench_geometry import bumpy_sphere_triangles
    from pathlib import Path
    tris = bumpy_sphere_triangles()
    mesh = trimesh.Trimesh(vertices=tris.reshape(-1, 3), faces=np.arange(len(tris) * 3).reshape(-1, 3),
                           process=True)
    folder = Path(folder)
    mesh.export(folder / "mesh.ply")
    xml = folder / "mesh-fog.xml"
    xml.write_text(MESH_FOG_XML.format(res=res))
    return xml, len(mesh.faces)


def pair_rate(scene, passes=3, device=None):
    """Median VRL pair evaluations per second of the unclustered gather (K = 2+2 samples per
    pair, every sample with its shadow ray), after a warm-up pass."""
    from .integrator import Renderer, Settings
    r = Renderer(scene, Settings(method="unclustered", components=("vrl",)), device=device)
    r.render_pass()
    rates = [st.n_rend / st.seconds["gather"] for st in (r.render_pass() for _ in range(passes))]
    return float(np.median(rates)), r.dctx.description


MITSUBA_RATES = r"""
import json, sys, time
import mitsuba as mi
mi.set_variant("scalar_rgb")
ply, spp, res = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
def scene(integrator):
    return mi.load_dict({"type": "scene", "integrator": integrator,
        "sensor": {"type": "perspective", "fov": 50,
                   "to_world": mi.ScalarTransform4f().look_at([0, 0, 2.9], [0, 0, 0], [0, 1, 0]),
                   "film": {"type": "hdrfilm", "width": res, "height": res, "rfilter": {"type": "box"}},
                   "sampler": {"type": "independent", "sample_count": spp}},
        "mesh": {"type": "ply", "filename": ply, "bsdf": {"type": "diffuse"}},
        "light": {"type": "point", "position": [1.5, 2.0, 1.5]}})
def timed(sc):
    mi.render(sc, spp=1)
    best = 1e30
    for _ in range(3):
        t = time.perf_counter(); mi.render(sc, spp=spp); best = min(best, time.perf_counter() - t)
    return best
import numpy as np
sd = scene({"type": "aov", "aovs": "d:depth"})
hit = float((np.array(mi.render(sd, spp=4))[..., 0] > 0).mean())   # only hits cast shadow rays
t_depth = timed(sd)
t1 = timed(scene({"type": "direct", "emitter_samples": 1, "bsdf_samples": 0}))
t9 = timed(scene({"type": "direct", "emitter_samples": 9, "bsdf_samples": 0}))
n = res * res * spp
print(json.dumps({"closest_rays_per_s": n / t_depth, "shadow_rays_per_s": 8 * n * hit / max(t9 - t1, 1e-9),
                  "hit_fraction": hit,
                  "t_depth": t_depth, "t_direct1": t1, "t_direct9": t9, "rays": n}))
"""


def mitsuba_ray_rates(ply, spp=64, res=256):
    """Mitsuba 3 (scalar_rgb, Embree inside) on the same mesh: closest-hit rays/s from an `aov`
    depth render, shadow rays/s from the extra time of a `direct` render with 9 emitter samples
    over one with 1 (8 more shadow rays per sample, each with its light sample and BSDF
    evaluation). The closest-hit rate includes Mitsuba's per-sample overhead (sampler, film), so
    Embree's raw rate is higher. None if no Mitsuba."""
    import subprocess
    from .reference import mitsuba_python
    try:
        py = mitsuba_python()
    except VrlclError:
        return None
    p = subprocess.run([py, "-c", MITSUBA_RATES, str(ply), str(spp), str(res)],
                       capture_output=True, text=True, timeout=600)
    if p.returncode != 0:
        raise VrlclError(f"Mitsuba ray-rate run failed: {p.stderr.strip().splitlines()[-1:]}")
    return json.loads(p.stdout.strip().splitlines()[-1])


def _cmd_pairs(args):
    import tempfile
    from .scene import load_scene
    rows = []
    if args.scene:
        rows.append((args.scene, *pair_rate(_load(args), args.passes, args.device), None))
    with tempfile.TemporaryDirectory() as tmp:
        xml, ntri = mesh_fog_scene(tmp)
        rate, dev = pair_rate(load_scene(xml), args.passes, args.device)
        mi = mitsuba_ray_rates(xml.parent / "mesh.ply") if not args.no_mitsuba else None
        rows.append((f"mesh-fog ({ntri} triangles)", rate, dev, mi))
    for name, rate, dev, mi in rows:
        line = f"{name}: {rate / 1e6:.3f} M VRL pair evaluations/s (K = 2+2, with visibility) on {dev}"
        if mi:
            line += (f"; Mitsuba 3 Embree on the same mesh: {mi['shadow_rays_per_s'] / 1e6:.2f} M shadow "
                     f"rays/s, {mi['closest_rays_per_s'] / 1e6:.2f} M closest-hit rays/s; "
                     f"ratio pairs/shadow rays = {rate / mi['shadow_rays_per_s']:.2f}")
        print(line)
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


def _mse(img, ref, ref_var):
    """MSE of ``img`` against a reference mean, less the reference's own variance of the mean
    (E[(a − r)²] = MSE(a) + Var(r) for an independent reference)."""
    return float(np.mean((img - ref) ** 2) - np.mean(ref_var))


def transport(names, seconds=20.0, device=None):
    """Per test scene (scenes/tests with a stored Mitsuba reference): vrlcl's image-mean
    difference from the reference per channel, and the equal-time efficiency 1/(MSE × seconds)
    of vrlcl (adaptive, every layer) against Mitsuba 3 volpath, both rendered now in one run."""
    import tempfile
    from pathlib import Path
    from . import imageio, reference
    from .integrator import Renderer, Settings
    from .scene import load_scene
    root = Path(__file__).resolve().parent.parent
    refdir = root / "tests" / "data" / "reference"
    out = {}
    for name in names:
        xml = root / "scenes" / "tests" / f"{name}.xml"
        ref = imageio.read_exr(refdir / f"{name}.exr")
        r = Renderer(load_scene(xml), Settings(method="adaptive", vrls=150, seed=77), device=device)
        r.render_pass()                              # warm-up: first-launch compiles
        r.film = type(r.film)(r.width, r.height, layers=r.layers)
        r.history.clear()
        r.run(seconds=seconds, progress=False)
        t_v = sum(r.totals()["seconds"].values())
        img = r.film.beauty()
        row = {"vrlcl_seconds": t_v, "vrlcl_passes": r.film.passes,
               "vrlcl_mse": _mse(img, ref["beauty"], ref["variance"]),
               "mean_rel_diff": (img.reshape(-1, 3).mean(0) / ref["beauty"].reshape(-1, 3).mean(0) - 1).tolist()}
        try:
            py_ok = reference.mitsuba_python()
        except VrlclError:
            py_ok = None
        if py_ok:
            with tempfile.TemporaryDirectory() as tmp:
                probe = reference.render_mitsuba(xml, Path(tmp) / "p.exr", 64, passes=2, seed=901)
                spp = max(2, int(64 * seconds / max(probe["seconds"], 1e-3)) // 2 * 2)
                info = reference.render_mitsuba(xml, Path(tmp) / "m.exr", spp, passes=2, seed=902)
                m = imageio.read_exr(Path(tmp) / "m.exr")
            row.update({"mitsuba_seconds": info["seconds"], "mitsuba_spp": info["spp"],
                        "mitsuba_mse": _mse(m["beauty"], ref["beauty"], ref["variance"])})
            row["efficiency_vs_mitsuba"] = ((row["mitsuba_mse"] * row["mitsuba_seconds"])
                                            / (row["vrlcl_mse"] * row["vrlcl_seconds"]))
        out[name] = row
    return out


def _cmd_transport(args):
    from pathlib import Path
    names = args.scenes or sorted(p.stem for p in (Path(__file__).resolve().parent.parent / "tests" /
                                                   "data" / "reference").glob("*.exr")
                                  if (Path(__file__).resolve().parent.parent / "scenes" / "tests" /
                                      f"{p.stem}.xml").is_file())
    res = transport(names, seconds=args.seconds, device=args.device)
    print(f"{'scene':>14} {'mean diff R/G/B (%)':>24} {'vrlcl MSE':>10} {'s':>6} "
          f"{'Mitsuba MSE':>11} {'s':>6} {'efficiency':>10}")
    for name, r in res.items():
        d = "/".join(f"{100 * x:+.2f}" for x in r["mean_rel_diff"])
        mi = (f"{r['mitsuba_mse']:11.3e} {r['mitsuba_seconds']:6.1f} {r['efficiency_vs_mitsuba']:10.2f}"
              if "mitsuba_mse" in r else f"{'(no Mitsuba)':>29}")
        print(f"{name:>14} {d:>24} {r['vrlcl_mse']:10.3e} {r['vrlcl_seconds']:6.1f} {mi}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(res, f, indent=1)
    return 0


def run(args):
    return {"convergence": _cmd_convergence, "pairs": _cmd_pairs, "rays": _cmd_rays,
            "transport": _cmd_transport}[args.bench](args)
