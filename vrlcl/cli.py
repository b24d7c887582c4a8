"""``vrlcl`` command line: a thin layer over the Python API (:mod:`vrlcl.integrator`).

    vrlcl render SCENE.xml [-o OUT.exr] [-D k=v] [--passes N | --time S] [--size WxH] [--vrls N]
                 [--method adaptive|fixed|unclustered] [--beta B] [--slices S] [--alpha A]
                 [--seed S] [--device D] [--resume] [--aux] [--exposure STOPS] [--quiet]
    vrlcl devices
    vrlcl reference SCENE.xml -o REF.exr --spp N     (Mitsuba 3 reference, needs vrlcl[reference])
    vrlcl compare A.exr B.exr [--png diff.png]       (means, per-pixel Z test)
    vrlcl bench ...

Bad input gives one line ``vrlcl: error: ...`` (file and line where there is one) and exit
status 2; Ctrl-C writes what has been rendered and exits 130.
"""
import argparse
import logging
import os
import sys
from pathlib import Path

from .errors import VrlclError

EXIT_USAGE = 2
EXIT_INTERRUPTED = 130


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise VrlclError(message)


def _size(text):
    try:
        w, h = text.lower().split("x")
        w, h = int(w), int(h)
        if w < 1 or h < 1:
            raise ValueError
        return w, h
    except ValueError:
        raise argparse.ArgumentTypeError(f"--size wants WIDTHxHEIGHT, e.g. 256x256, not '{text}'")


def _define(text):
    if "=" not in text:
        raise argparse.ArgumentTypeError(f"-D wants name=value, not '{text}'")
    k, v = text.split("=", 1)
    return k.strip(), v


def _positive(kind):
    def conv(text):
        try:
            v = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a number: '{text}'")
        if v <= 0:
            raise argparse.ArgumentTypeError(f"must be positive: '{text}'")
        return v
    return conv


def _auto_or(kind):
    """'auto' or a positive number."""
    positive = _positive(kind)

    def conv(text):
        return "auto" if text.strip().lower() == "auto" else positive(text)
    return conv


def build_parser():
    p = _Parser(prog="vrlcl", description="OpenCL Virtual Ray Light renderer with adaptive "
                "LightSlice clustering, for Mitsuba 3 scenes with participating media.")
    p.add_argument("-v", "--verbose", action="count", default=0, help="log compile times and stages")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    r = sub.add_parser("render", help="render a Mitsuba 3 XML scene to EXR + PNG + JSON sidecar")
    r.add_argument("scene", help="Mitsuba 3 XML scene file")
    r.add_argument("-o", "--output", help="output EXR (default: SCENE name in the current folder)")
    r.add_argument("-D", dest="defines", action="append", type=_define, default=[],
                   metavar="NAME=VALUE", help="override a <default> of the scene (as in Mitsuba)")
    g = r.add_mutually_exclusive_group()
    g.add_argument("--passes", type=_positive(int), help="number of passes (default 16)")
    g.add_argument("--time", type=_positive(float), metavar="SECONDS", help="render for this long")
    r.add_argument("--size", type=_size, metavar="WxH", help="override the film resolution")
    r.add_argument("--method", default="adaptive", choices=["adaptive", "fixed", "unclustered"])
    r.add_argument("--beta", type=_positive(float), help="VRL undersampling for --method fixed")
    r.add_argument("--vrls", type=_positive(int), default=300, help="VRLs per pass (default 300)")
    r.add_argument("--slices", type=_auto_or(int), default="auto",
                   help="pixel slices, or auto (default: from the resolution and a pilot pass)")
    r.add_argument("--alpha", type=_auto_or(float), default="auto",
                   help="pixel undersampling of the sample matrix, or auto (default: from the "
                        "resolution, the VRLs and a pilot pass)")
    r.add_argument("--gather-k", type=_positive(int), default=1,
                   help="samples per pixel-VRL pair and part in the gather (default 1; the "
                        "matrix uses 2)")
    r.add_argument("--components", default="direct,vrl,residual",
                   help="terms to render, comma-separated (default direct,vrl,residual; "
                        "e.g. vrl for the convergence experiments)")
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--device", help="OpenCL device: index or name substring (see `vrlcl devices`)")
    r.add_argument("--resume", action="store_true", help="continue an interrupted render of OUT")
    r.add_argument("--aux", action="store_true",
                   help="also write inspection layers (slices, clusters, V_trace/V_clust/V_int)")
    r.add_argument("--exposure", type=float, default=0.0, metavar="STOPS",
                   help="brightness of the PNG preview in stops (default 0; the EXR is unscaled)")
    r.add_argument("-q", "--quiet", action="store_true", help="no progress display")

    sub.add_parser("devices", help="list OpenCL devices")

    from . import bench, reference
    reference.add_parsers(sub)
    bench.add_parser(sub)
    return p


def cmd_render(args):
    from . import integrator, scene as scene_mod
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
                                   gather_k=args.gather_k,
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
        renderer.run(passes=passes if not args.time else None, seconds=args.time,
                     progress=False if args.quiet else None)
    except KeyboardInterrupt:
        interrupted = True
    written = renderer.save(out, aux=args.aux, exposure=args.exposure)
    if interrupted or renderer.film.passes:
        renderer.save_state(state_path)
    msg = f"vrlcl: {renderer.film.passes} passes -> " + ", ".join(str(w) for w in written)
    if interrupted:
        msg += f" (interrupted; continue with --resume)"
    print(msg, file=sys.stderr)
    nf = renderer.film.stats().get("nonfinite_total", 0) + renderer.nonfinite_paths
    if nf:
        print(f"vrlcl: warning: {nf} NaN/Inf samples were counted and left out (see the sidecar)",
              file=sys.stderr)
    if renderer.eye.dropped_segments:
        print(f"vrlcl: warning: {renderer.eye.dropped_segments} eye segments beyond the "
              f"{renderer.settings.max_segments} kept per pixel were left out of the vrl and direct "
              "terms (long delta chains through media)", file=sys.stderr)
    return EXIT_INTERRUPTED if interrupted else 0


def cmd_devices(args):
    from .cl import list_devices, choose_device
    default = choose_device(None)
    for i, desc in list_devices():
        mark = "*" if default.name in desc else " "
        print(f"{mark} {i}: {desc}")
    return 0


def main(argv=None):
    try:
        args = build_parser().parse_args(argv)
        logging.basicConfig(level=logging.WARNING - 10 * min(args.verbose, 2),
                            format="vrlcl: %(message)s")
        if args.command == "render":
            return cmd_render(args)
        if args.command == "devices":
            return cmd_devices(args)
        if args.command in ("reference", "compare"):
            from . import reference
            return reference.run(args)
        from . import bench
        return bench.run(args)
    except VrlclError as e:
        print(f"vrlcl: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("vrlcl: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        return 0


if __name__ == "__main__":
    sys.exit(main())
