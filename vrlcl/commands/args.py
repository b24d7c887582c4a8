"""Argument types and the parser class shared by the sub-commands: ``WIDTHxHEIGHT`` sizes,
``-D name=value`` defines, positive numbers, ``auto`` or a positive number, and a significance
level in (0, 1); and the cluster options (:func:`add_cluster_args`). A bad value raises ``argparse.ArgumentTypeError``, which :class:`Parser` turns,
like every other usage error, into a :class:`~vrlcl.errors.VrlclError` (one line, exit status 2).
A leaf module: it imports nothing from vrlcl but :mod:`vrlcl.errors`.
"""
import argparse

from ..errors import VrlclError


class Parser(argparse.ArgumentParser):
    def error(self, message):
        raise VrlclError(message)


def size(text):
    try:
        w, h = text.lower().split("x")
        w, h = int(w), int(h)
        if w < 1 or h < 1:
            raise ValueError
        return w, h
    except ValueError:
        raise argparse.ArgumentTypeError(f"--size wants WIDTHxHEIGHT, e.g. 256x256, not '{text}'")


def define(text):
    if "=" not in text:
        raise argparse.ArgumentTypeError(f"-D wants name=value, not '{text}'")
    k, v = text.split("=", 1)
    return k.strip(), v


def positive(kind, zero=False):
    """A number > 0 (``zero``: >= 0)."""
    def conv(text):
        try:
            v = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a number: '{text}'")
        if not (v >= 0 if zero else v > 0) or v != v or v in (float("inf"), float("-inf")):
            raise argparse.ArgumentTypeError(f"must be {'0 or more' if zero else 'positive'}: '{text}'")
        return v
    return conv


def auto_or(kind, zero=False):
    """'auto' or a positive number (``zero``: or 0)."""
    conv_number = positive(kind, zero)

    def conv(text):
        return "auto" if text.strip().lower() == "auto" else conv_number(text)
    return conv


def significance(text):
    """A significance level (``compare --alpha``): a number in (0, 1)."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: '{text}'")
    if not 0.0 < v < 1.0:
        raise argparse.ArgumentTypeError(f"--alpha must lie in (0, 1), not '{text}'")
    return v


def add_cluster_args(p, what="passes"):
    """``--workers N`` / ``--scheduler ADDRESS`` (vrlcl.workers), for commands that spread work
    over Dask workers."""
    g = p.add_mutually_exclusive_group()
    g.add_argument("--workers", type=positive(int), metavar="N",
                   help=f"render the {what} on a local Dask cluster of N worker processes")
    g.add_argument("--scheduler", metavar="ADDRESS",
                   help=f"render the {what} on the Dask cluster at ADDRESS (e.g. tcp://host:8786)")
