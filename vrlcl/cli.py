"""``vrlcl`` command line: the entry point over the sub-commands in :mod:`vrlcl.commands`.

    vrlcl render SCENE.xml [-o OUT.exr] [-D k=v] [--passes N | --time S] [--size WxH] [--vrls N]
                 [--method adaptive|fixed|unclustered] [--beta B] [--slices auto|S] [--alpha auto|A]
                 [--gather-k K] [--visibility-rr TAU] [--defensive EPS] [--near-field auto|MFP]
                 [--seed S] [--device D] [--resume] [--aux] [--exposure STOPS] [--quiet]
                 [--workers N | --scheduler ADDRESS]       (passes on Dask workers)
    vrlcl devices
    vrlcl reference SCENE.xml -o REF.exr --spp N     (Mitsuba 3 reference, needs vrlcl[reference])
    vrlcl compare A.exr B.exr [--png diff.png]       (means, per-pixel Z test)
    vrlcl bench ...

Bad input gives one line ``vrlcl: error: ...`` (file and line where there is one) and exit
status 2; Ctrl-C writes what has been rendered and exits 130.
"""
import logging
import sys

from .commands import EXIT_INTERRUPTED, EXIT_USAGE, bench, compare, devices, reference, render
from .commands.args import Parser
from .errors import VrlclError

COMMANDS = {m.NAME: m for m in (render, devices, reference, compare, bench)}   # in --help order


def build_parser():
    p = Parser(prog="vrlcl", description="OpenCL Virtual Ray Light renderer with adaptive "
               "LightSlice clustering, for Mitsuba 3 scenes with participating media.")
    p.add_argument("-v", "--verbose", action="count", default=0, help="log compile times and stages")
    sub = p.add_subparsers(dest="command", required=True, parser_class=Parser)
    for command in COMMANDS.values():
        command.add_parser(sub)
    return p


def main(argv=None):
    try:
        args = build_parser().parse_args(argv)
        logging.basicConfig(level=logging.WARNING - 10 * min(args.verbose, 2),
                            format="vrlcl: %(message)s")
        return COMMANDS[args.command].run(args)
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
