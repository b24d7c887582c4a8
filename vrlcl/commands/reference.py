"""``vrlcl reference SCENE.xml -o REF.exr``: a reference render (mean and variance of the mean in
one EXR), either with Mitsuba 3 ``volpath`` (``--spp``, :func:`vrlcl.experiments.reference.
render_mitsuba`, needs ``vrlcl[reference]``) or as vrlcl's converged VRL layer for ``bench
convergence --reference`` (``--vrl``, :func:`vrlcl.experiments.convergence.vrl_reference`:
progressive, and running it again continues the saved render). ``--workers N`` or
``--scheduler ADDRESS`` spread the passes or Mitsuba's batches over Dask workers.
"""
import sys
from pathlib import Path

import numpy as np

from ..errors import VrlclError
from ..experiments import convergence as cv
from ..experiments.reference import DEFAULT_BATCHES, render_mitsuba
from ..workers import client_from_args
from . import EXIT_INTERRUPTED
from .args import add_cluster_args, define, positive, size

NAME = "reference"


def add_parser(sub):
    r = sub.add_parser(NAME, help="render a reference (mean + variance EXR): with Mitsuba 3 "
                       "(--spp), or vrlcl's converged VRL layer (--vrl, progressive and resumable)")
    r.add_argument("scene", help="Mitsuba 3 XML scene file")
    r.add_argument("-o", "--output", required=True, help="output EXR")
    r.add_argument("--spp", type=positive(int), help="Mitsuba: samples per pixel in total")
    r.add_argument("--vrl", action="store_true",
                   help="vrlcl's vrl layer for `bench convergence --reference`; running it again "
                        "continues the saved render (OUT.state.npz) up to --passes")
    r.add_argument("--passes", type=positive(int), help="--vrl: total passes to reach (default 400)")
    r.add_argument("--time", type=float, metavar="SECONDS", help="--vrl: render this much longer")
    r.add_argument("--method", default="adaptive", choices=["adaptive", "unclustered"],
                   help="--vrl: estimator of the reference (default adaptive)")
    r.add_argument("--alpha", dest="pixel_alpha", type=float,
                   help="--vrl: pixel undersampling (default: the paper's for its scenes, else 64)")
    r.add_argument("--size", type=size, metavar="WxH", help="--vrl: film override")
    r.add_argument("--device", help="--vrl: OpenCL device")
    r.add_argument("-q", "--quiet", action="store_true", help="--vrl: no progress display")
    r.add_argument("--batches", type=positive(int), default=DEFAULT_BATCHES,
                   help=f"independent batches for the variance (default {DEFAULT_BATCHES})")
    r.add_argument("-D", dest="defines", action="append", type=define, default=[],
                   metavar="NAME=VALUE", help="override a <default> of the scene")
    r.add_argument("--variant", help="Mitsuba variant (default llvm_ad_rgb, else scalar_rgb)")
    r.add_argument("--seed", type=int, default=0)
    add_cluster_args(r, "passes (--vrl) or batches (Mitsuba, which needs the scene file at the "
                        "same path on every worker)")


def _vrl_reference(args):
    from ..scene import load_scene
    if args.spp is not None:
        raise VrlclError("reference: --spp is for Mitsuba references; --vrl takes --passes or --time")
    defines = dict(args.defines)
    scene = load_scene(args.scene, defines)
    if args.size:
        scene.camera.width, scene.camera.height = args.size
    alpha = args.pixel_alpha or cv.paper_alpha(args.scene)
    passes = args.passes if (args.passes or args.time) else 400
    try:
        with client_from_args(args) as client:
            ref = cv.vrl_reference(scene, args.output, passes=args.passes if args.time else passes,
                                   seconds=args.time, method=args.method, alpha=alpha,
                                   device=args.device, progress=False if args.quiet else None,
                                   scene_info={"path": args.scene, "defines": defines},
                                   client=client)
    except KeyboardInterrupt:
        print(f"vrlcl: interrupted; the passes so far are in {args.output} (run again to continue)",
              file=sys.stderr)
        return EXIT_INTERRUPTED
    rel = np.sqrt(np.mean(ref["var"])) / max(float(np.sqrt(np.mean(ref["mean"] ** 2))), 1e-30)
    err = (f"relative RMS standard error {100 * rel:.2f} %" if ref["passes"] > 1 else
           "one pass: no standard error yet")
    print(f"vrlcl: VRL reference with {ref['passes']} passes -> {args.output} ({err})", file=sys.stderr)
    return 0


def run(args):
    """Run ``reference``; returns the exit status."""
    if args.vrl:
        return _vrl_reference(args)
    out = Path(args.output)
    if out.suffix.lower() != ".exr":
        raise VrlclError(f"output must be an .exr file, not '{out}'")
    if args.spp is None:
        raise VrlclError("reference: give --spp N for a Mitsuba 3 reference, or --vrl for "
                         "vrlcl's converged VRL layer")
    with client_from_args(args) as client:
        info = render_mitsuba(args.scene, out, args.spp, variant=args.variant,
                              defines=dict(args.defines), passes=args.batches, seed=args.seed,
                              client=client)
    print(f"vrlcl: {info['spp']} spp ({info['batches']} batches, {info['variant']}, "
          f"{info['seconds']:.1f} s, rfilter {info['rfilter']}) -> {out}", file=sys.stderr)
    if info["rfilter"].lower().find("box") < 0:
        print("vrlcl: warning: Mitsuba used a non-box pixel filter; per-pixel comparisons with "
              "vrlcl need <rfilter type=\"box\"/> in the film", file=sys.stderr)
    return 0
