"""Program building: include inliner with ``#line`` markers, a persistent binary cache keyed on
the fully expanded source + build options + device, compile times logged, kernels fetched once.

``#include "x.h"`` is resolved against ``kernels/``, then pyopencl's bundled ``cl/`` folder (for
random123's Philox). Every file is inlined at most once (``#pragma once`` semantics). The virtual
header ``"types.h"`` is generated from the numpy dtypes in :mod:`vrlcl.cl.dtypes`, the single
source of every struct shared with the host.
"""
import hashlib
import logging
import os
import re
import time
import warnings
from pathlib import Path

import pyopencl as cl

from ..errors import VrlclError
from ..runtimes import INTEL_VECTORIZER

log = logging.getLogger("vrlcl.cl")
_INCLUDE = re.compile(r'^\s*#\s*include\s*"([^"]+)"\s*$')
CACHE_VERSION = "1"


def kernel_dir():
    """The folder of the OpenCL sources: ``kernels/`` in a checkout, ``vrlcl/kernels`` in a wheel."""
    here = Path(__file__).resolve().parent.parent
    for cand in (here.parent / "kernels", here / "kernels"):
        if (cand / "common").is_dir():
            return cand
    raise VrlclError("cannot find the OpenCL kernel sources (kernels/); is vrlcl installed correctly?")


def _search_path():
    import pyopencl
    return [kernel_dir(), Path(pyopencl.__file__).resolve().parent / "cl"]


def _virtual_headers():
    from .dtypes import c_declarations
    return {"types.h": c_declarations()}


def expand_source(entry, defines=None):
    """Return the entry file with every include inlined, with ``#line`` markers."""
    paths = _search_path()
    virtual = _virtual_headers()
    seen = set()
    out = []
    for k, v in (defines or {}).items():
        out.append(f"#define {k} {v}")

    def emit(name, text, folder):
        out.append(f'#line 1 "{name}"')
        for n, line in enumerate(text.splitlines(), 1):
            m = _INCLUDE.match(line)
            if m:
                include(m.group(1), name, n, folder)
                out.append(f'#line {n + 1} "{name}"')
            elif line.strip() == "#pragma once":
                out.append("")
            else:
                out.append(line)

    def include(inc, parent, lineno, folder):
        if inc in virtual:
            if inc not in seen:
                seen.add(inc)
                emit(inc, virtual[inc], None)
            return
        # relative to the including file first, then the search path
        for d in ([folder] if folder else []) + paths:
            p = (d / inc).resolve()
            if p.is_file():
                if p not in seen:
                    seen.add(p)
                    emit(inc, p.read_text(), p.parent)
                return
        raise VrlclError(f"{parent}:{lineno}: cannot find included file '{inc}'")

    include(entry, None, 0, None)
    return "\n".join(out) + "\n"


def _cache_dir():
    root = os.environ.get("VRLCL_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME", os.path.expanduser("~/.cache")), "vrlcl")
    d = Path(root) / "kernels"
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None
    return d


class Program:
    """A built program whose kernels are fetched once and reused."""

    def __init__(self, prg, name, compile_seconds, cached):
        self.prg = prg
        self.name = name
        self.compile_seconds = compile_seconds
        self.cached = cached
        self._kernels = {}

    def kernel(self, name):
        k = self._kernels.get(name)
        if k is None:
            k = self._kernels[name] = getattr(self.prg, name)
        return k

    __getattr__ = kernel


def _build(prg, options):
    """``prg.build``, without pyopencl's warning for a non-empty log of a build that succeeded
    (Intel's runtime always writes one: "Compilation started", instruction counts)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", cl.CompilerWarning)
        return prg.build(options=options)


def build_program(dctx, entry, options=()):
    """Build ``kernels/<entry>`` for ``dctx`` (a :class:`DeviceContext`), via the binary cache."""
    source = expand_source(entry)
    options = ["-cl-std=CL1.2"] + list(options)
    dev = dctx.device
    if "intel" in dev.platform.name.lower() and os.environ.get(INTEL_VECTORIZER):
        # the vectoriser setting changes Intel's binaries, so it keys this cache and pyopencl's
        options.append(f"-D{INTEL_VECTORIZER}={os.environ[INTEL_VECTORIZER]}")
    ident = "|".join([CACHE_VERSION, dev.platform.name, dev.platform.version, dev.name, dev.version,
                      dev.driver_version, " ".join(options)])
    key = hashlib.sha256((ident + "\0" + source).encode()).hexdigest()
    cdir = _cache_dir()
    cfile = cdir / f"{Path(entry).stem}-{key[:32]}.bin" if cdir else None
    t0 = time.perf_counter()
    if cfile is not None and cfile.is_file():
        try:
            prg = _build(cl.Program(dctx.ctx, [dev], [cfile.read_bytes()]), options)
            dt = time.perf_counter() - t0
            log.info("kernel %s: loaded from cache in %.2f s", entry, dt)
            return Program(prg, entry, dt, True)
        except (cl.Error, cl.RuntimeError) as e:  # stale or foreign binary: rebuild
            log.info("kernel %s: cached binary rejected (%s); rebuilding", entry, e)
    try:
        prg = _build(cl.Program(dctx.ctx, source), options)
    except cl.RuntimeError as e:
        raise RuntimeError(f"OpenCL build of {entry} failed:\n{e}") from None
    dt = time.perf_counter() - t0
    log.info("kernel %s: compiled in %.2f s on %s", entry, dt, dctx.description)
    if cfile is not None:
        try:
            binary = prg.get_info(cl.program_info.BINARIES)[0]
            tmp = cfile.with_suffix(".tmp%d" % os.getpid())
            tmp.write_bytes(binary)
            tmp.replace(cfile)
        except (OSError, cl.Error):
            pass
    return Program(prg, entry, dt, False)
