"""``vrlcl render SCENE.xml``: render a Mitsuba 3 scene to an EXR (every layer and its variance),
a PNG preview and a JSON sidecar, for a number of passes or a time; Ctrl-C writes what was
rendered and saves the render state, which ``--resume`` continues. ``--workers N`` or
``--scheduler ADDRESS`` render the passes on Dask workers (:mod:`vrlcl.workers`). A thin layer
over :class:`vrlcl.integrator.Renderer`.
"""
import sys
from pathlib import Path

from ..errors import VrlclError
from . import EXIT_INTERRUPTED
from .args import add_cluster_args, auto_or, define, positive, size

NAME = "render"


def add_parser(sub):
    r = sub.add_parser(NAME, help="render a Mitsuba 3 XML scene to EXR + PNG + JSON sidecar")
    r.add_argument("scene", help="Mitsuba 3 XML scene file")
    r.add_argument("-o", "--output", help="output EXR (default: SCENE name in the current folder)")
    r.add_argument("-D", dest="defines", action="append", type=define, default=[],
                   metavar="NAME=VALUE", help="override a <default> of the scene (as in Mitsuba)")
    g = r.add_mutually_exclusive_group()
    g.add_argument("--passes", type=positive(int), help="number of passes (default 16)")
    g.add_argument("--time", type=positive(float), metavar="SECONDS", help="render for this long")
    r.add_argument("--size", type=size, metavar="WxH", help="override the film resolution")
    r.add_argument("--method", default="adaptive", choices=["adaptive", "fixed", "unclustered"])
    r.add_argument("--beta", type=positive(float), help="VRL undersampling for --method fixed")
    r.add_argument("--vrls", type=positive(int), default=300, help="VRLs per pass (default 300)")
    r.add_argument("--slices", type=auto_or(int), default="auto",
                   help="pixel slices, or auto (default: from the resolution and a pilot pass)")
    r.add_argument("--alpha", type=auto_or(float), default="auto",
                   help="pixel undersampling of the sample matrix, or auto (default: from the "
                        "resolution, the VRLs and a pilot pass)")
    r.add_argument("--gather-k", type=positive(int), default=1,
                   help="samples per pixel-VRL pair and part in the gather (default 1; the "
                        "matrix uses 2)")
    r.add_argument("--visibility-rr", type=float, default=0.5, metavar="TAU",
                   help="gather: Russian roulette on the shadow ray of a connection whose "
                        "unoccluded contribution is below TAU x the pixel's mean (default 0.5; "
                        "0 traces every one; unbiased either way)")
    r.add_argument("--defensive", type=float, default=0.2, metavar="EPS",
                   help="draw each cluster's representative from the defensive mixture (1 - EPS) x "
                        "column weights + EPS x uniform, so that no weight exceeds cluster size / "
                        "EPS (default %(default)s; 0: the paper's draw; unbiased either way)")
    r.add_argument("--near-field", type=auto_or(float, zero=True), default="auto", metavar="MFP",
                   help="evaluate the VRLs within MFP mean free paths of a pixel's eye chain "
                        "exactly, outside the clusters (default auto: chosen with the slices by "
                        "the pilot; 0: none; unbiased either way)")
    r.add_argument("--lane-cost", type=auto_or(float, zero=True), default=0.0, metavar="X",
                   help="the gather's cost of a batch of 8 lanes beyond its pairs' own work, per 8 "
                        "pairs, in the clusters' stopping rule, for pixels whose batches are their "
                        "own (default 0: cost in pairs, the paper's, and the gather's where it "
                        "fills lanes across a slice's pixels; auto: timed at setup, so that the "
                        "image depends on the timing)")
    r.add_argument("--direct-samples", type=auto_or(int), default="auto",
                   help="samples per pixel and pass in the direct layer, each with its own "
                        "camera ray; default auto: chosen for the render by pilot passes from "
                        "each layer's measured variance and ray cost (reproducible, at least 1)")
    r.add_argument("--residual-samples", type=auto_or(int), default="auto",
                   help="residual paths per pixel and pass; default auto (as above, at least 4)")
    r.add_argument("--components", default="direct,vrl,residual",
                   help="terms to render, comma-separated (default direct,vrl,residual; "
                        "e.g. vrl for the convergence experiments)")
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--device", help="OpenCL device: index or name substring (see `vrlcl devices`); "
                   "with workers also gpu (one GPU per worker) or a comma list, one per worker")
    add_cluster_args(r)
    r.add_argument("--resume", action="store_true", help="continue an interrupted render of OUT")
    r.add_argument("--aux", action="store_true",
                   help="also write inspection layers (slices, clusters, V_trace/V_clust/V_int)")
    r.add_argument("--exposure", type=float, default=0.0, metavar="STOPS",
                   help="brightness of the PNG preview in stops (default 0; the EXR is unscaled)")
    r.add_argument("-q", "--quiet", action="store_true", help="no progress display")


def run(args):
    from .. import integrator, scene as scene_mod
    from ..workers import client_from_args
    defines = dict(args.defines)
    scene = scene_mod.load_scene(args.scene, defines)
    if args.size:
        scene.camera.width, scene.camera.height = args.size
    out = Path(args.output) if args.output else Path(Path(args.scene).stem + ".exr")
    if out.suffix.lower() != ".exr":
        raise VrlclError(f"output must be an .exr file, not '{out}'")
    out.parent.mkdir(parents=True, exist_ok=True)
    settings = integrator.Settings(method=args.method, vrls=args.vrls, slices=args.slices,
                                   alpha=args.alpha, beta=args.beta, seed=args.seed,
                                   gather_k=args.gather_k, visibility_rr=args.visibility_rr,
                                   defensive=args.defensive, near_field=args.near_field,
                                   lane_cost=args.lane_cost,
                                   direct_samples=args.direct_samples,
                                   residual_samples=args.residual_samples,
                                   components=tuple(c.strip() for c in args.components.split(",") if c.strip()))
    state_path = integrator.state_path_for(out)
    if args.resume:
        if not state_path.is_file():
            raise VrlclError(f"{state_path}: no saved render state to resume")
        renderer = integrator.Renderer.resume(state_path, scene, device=args.device)
    else:
        renderer = integrator.Renderer(scene, settings, device=args.device,
                                       scene_info={"path": args.scene, "defines": defines})
    passes = args.passes if (args.passes or args.time) else 16
    if args.resume and args.passes:
        passes = max(0, args.passes - renderer.film.passes)
    interrupted = False
    try:
        with client_from_args(args) as client:
            renderer.run(passes=passes if not args.time else None, seconds=args.time,
                         progress=False if args.quiet else None, client=client,
                         worker_device=args.device)
    except KeyboardInterrupt:
        interrupted = True
    except Exception:                   # a failed pass or a lost cluster: keep what is finished
        if renderer.film.passes:
            renderer.save(out, aux=args.aux, exposure=args.exposure)
            renderer.save_state(state_path)
            print(f"vrlcl: {renderer.film.passes} finished passes kept in {out} (continue with "
                  "--resume)", file=sys.stderr)
        raise
    written = renderer.save(out, aux=args.aux, exposure=args.exposure)
    if interrupted or renderer.film.passes:
        renderer.save_state(state_path)
    msg = f"vrlcl: {renderer.film.passes} passes -> " + ", ".join(str(w) for w in written)
    if interrupted:
        msg += " (interrupted; continue with --resume)"
    print(msg, file=sys.stderr)
    nf = renderer.film.stats().get("nonfinite_total", 0) + renderer.nonfinite_paths
    if nf:
        print(f"vrlcl: warning: {nf} NaN/Inf samples were counted and left out (see the sidecar)",
              file=sys.stderr)
    if renderer.thinned_segments:
        print(f"vrlcl: note: {renderer.thinned_segments} eye segments beyond the "
              f"{renderer.settings.max_segments} kept per pixel (long delta chains through media) "
              "were thinned at random and reweighted: unbiased, a little noisier there",
              file=sys.stderr)
    return EXIT_INTERRUPTED if interrupted else 0
