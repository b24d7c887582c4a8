"""``vrlcl compare A.exr B.exr``: a statistical comparison of two renders of one scene (image
means per channel, a per-pixel or per-block Z test with a Bonferroni verdict, optionally a
false-colour Z map), by :func:`vrlcl.experiments.reference.compare`. Exit status 0 when the
images agree at the given level, 1 when they differ.
"""
import json
import os

from ..errors import VrlclError
from ..experiments.reference import compare, format_report
from .args import positive, significance

NAME = "compare"


def add_parser(sub):
    c = sub.add_parser(NAME, help="compare two EXRs (means, per-pixel Z test)")
    c.add_argument("a", help="first EXR (beauty + variance)")
    c.add_argument("b", help="second EXR")
    c.add_argument("--png", help="write a false-colour map of the per-pixel Z")
    c.add_argument("--alpha", type=significance, default=0.01,
                   help="significance level (default 0.01)")
    c.add_argument("--block", type=positive(int), default=1,
                   help="test BxB pixel blocks instead of pixels (default 1)")
    c.add_argument("--json", action="store_true", help="print the result as JSON")


def run(args):
    """Run ``compare``; returns 0 when the images agree, 1 when they differ."""
    for p in (args.a, args.b):
        if not os.path.isfile(p):
            raise VrlclError(f"{p}: no such file")
    r = compare(args.a, args.b, png=args.png, alpha=args.alpha, block=args.block)
    print(json.dumps(r, indent=2) if args.json else format_report(r))
    return 0 if r["agree"] else 1
