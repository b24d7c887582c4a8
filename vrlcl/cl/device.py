"""Device choice.

Default: the PoCL CPU device (from ``pocl-binary-distribution``) where it can compile for this
CPU, else Intel's OpenCL CPU runtime (vrlcl/runtimes.py says why PoCL may not, and how the
runtime is registered). ``--device`` or the ``VRLCL_DEVICE`` environment variable picks
another: an index from ``vrlcl devices`` or a case-insensitive substring of "platform name /
device name".
"""
import logging
import os
import warnings

import numpy as np
import pyopencl as cl

from ..errors import VrlclError


log = logging.getLogger("vrlcl.device")      # (vrlcl/__init__ registered the pip runtimes)


def _all_devices():
    out = []
    try:
        platforms = cl.get_platforms()
    except cl.Error as e:  # no ICD at all
        raise VrlclError(f"no OpenCL platform found ({e}); install pocl-binary-distribution")
    for p in platforms:
        try:
            devs = p.get_devices()
        except cl.Error:
            continue
        for d in devs:
            out.append((p, d))
    return out


def describe(platform, device):
    return f"{platform.name.strip()} / {device.name.strip()} ({device.version.strip()})"


def list_devices():
    """Return ``[(index, description)]`` of every OpenCL device."""
    return [(i, describe(p, d)) for i, (p, d) in enumerate(_all_devices())]


def worker_device(spec, index):
    """The device spec of worker ``index`` of a cluster (vrlcl.workers) from ``--device``:
    ``gpu`` gives worker i the (i mod n)-th of the n OpenCL GPUs, a comma-separated list gives it
    the (i mod n)-th entry, anything else (or None, the default) is the same for every worker."""
    if spec is None or str(spec).strip() == "":
        return None
    spec = str(spec).strip()
    if spec.lower() == "gpu":
        gpus = [i for i, (p, d) in enumerate(_all_devices()) if d.type & cl.device_type.GPU]
        if not gpus:
            raise VrlclError("--device gpu: no OpenCL GPU on this machine (see `vrlcl devices`)")
        return str(gpus[index % len(gpus)])
    parts = [p.strip() for p in spec.split(",") if p.strip()]
    return parts[index % len(parts)] if parts else None


def choose_device(spec=None):
    """Return the ``pyopencl.Device`` named by ``spec`` (index or substring), ``VRLCL_DEVICE``,
    or the PoCL CPU device by default. ``gpu`` and lists are read as for worker 0
    (:func:`worker_device`)."""
    spec = spec if spec is not None else os.environ.get("VRLCL_DEVICE")
    if spec is not None and (str(spec).strip().lower() == "gpu" or "," in str(spec)):
        spec = worker_device(spec, 0)
    devs = _all_devices()
    if not devs:
        raise VrlclError("no OpenCL device found; install pocl-binary-distribution")
    if spec is None or str(spec).strip() == "":
        return _default_device(devs)
    spec = str(spec).strip()
    if spec.isdigit():
        i = int(spec)
        if i >= len(devs):
            raise VrlclError(f"device index {i} out of range (found {len(devs)} devices; see `vrlcl devices`)")
        return devs[i][1]
    matches = [d for p, d in devs if spec.lower() in describe(p, d).lower()]
    if not matches:
        raise VrlclError(f"no OpenCL device matches '{spec}' (see `vrlcl devices`)")
    return matches[0]


_PROBE = "__kernel void probe(__global float *a) { a[get_global_id(0)] = 1.0f; }"
_DEFAULT = []
CANNOT_COMPILE = []         # descriptions of the devices the default's probe found unusable


def _compiles(device):
    """Whether ``device`` builds a trivial kernel (PoCL's on a CPU its LLVM does not know
    fails; it answers from PoCL's own cache after the first time)."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            cl.Program(cl.Context([device]), _PROBE).build()
        return True
    except (cl.Error, cl.RuntimeError) as e:
        first = next((line for line in str(e).splitlines()
                      if "error" in line.lower() and "clBuildProgram" not in line), str(e))
        log.info("%s cannot compile here: %s", describe(device.platform, device), first.strip())
        CANNOT_COMPILE.append(describe(device.platform, device))
        return False


def _default_device(devs):
    """PoCL's CPU device where it compiles, else the Intel CPU runtime, else the first device
    that compiles (chosen once per process)."""
    if _DEFAULT:
        return _DEFAULT[0]
    rank = {"portable computing language": 0, "pocl": 0, "intel(r) opencl": 1}
    order = sorted(devs, key=lambda pd: min((r for k, r in rank.items()
                                             if k in pd[0].name.lower()), default=2))
    for p, d in order:
        if _compiles(d):            # (one that cannot is logged and listed by _compiles)
            _DEFAULT.append(d)
            return d
    raise VrlclError("no OpenCL device here can compile a kernel (PoCL's LLVM does not know "
                     "this CPU, and Intel's CPU runtime, intel-opencl-rt, is not installed, or "
                     "this process made its first OpenCL call before importing vrlcl); "
                     "see `vrlcl devices`")


_SHARED = {}


class DeviceContext:
    """A context and in-order queue on one device, shared by every stage of a renderer."""

    def __init__(self, device=None):
        if not isinstance(device, cl.Device):
            device = choose_device(device)
        self.device = device
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            self.ctx = cl.Context([device])
        # profiling on: stage times come from the kernels' events, not from draining the queue
        self.queue = cl.CommandQueue(self.ctx, properties=cl.command_queue_properties.PROFILING_ENABLE)
        self.description = f"{device.platform.name.strip()} / {device.name.strip()}"
        self._programs = {}

    @classmethod
    def shared(cls, device=None):
        """The context of ``device`` (a spec as for :func:`choose_device`) that every caller
        passing the same spec shares, so renderers made one after another (notebooks,
        benchmarks) build their kernels once per process."""
        key = device if isinstance(device, cl.Device) else choose_device(device)
        if key not in _SHARED:
            _SHARED[key] = cls(key)
        return _SHARED[key]

    @property
    def is_cpu(self):
        return bool(self.device.type & cl.device_type.CPU)

    def program(self, entry, options=()):
        """The built program of kernel file ``entry`` (e.g. ``"trace_eye.cl"``), built once."""
        from .program import build_program
        key = (entry, tuple(options))
        if key not in self._programs:
            self._programs[key] = build_program(self, entry, options)
        return self._programs[key]


LOCAL_SIZE = 64


def launch(queue, kernel, n, *args, local_size=LOCAL_SIZE):
    """Enqueue a 1-D ``kernel`` over ``n`` work-items (kernels bounds-check their id).

    The global size is rounded up to a multiple of a fixed local size: PoCL specialises and
    compiles a kernel per work-group size, so letting it choose one per launch size would
    recompile (~0.4 s) whenever the size changes, e.g. for every pass' sample matrix. A kernel
    whose work-item is several pixels (the gather's) takes a smaller one, so that a work-group
    stays LOCAL_SIZE pixels and the image is shared among the cores as evenly."""
    n = max(1, int(n))
    g = -(-n // local_size) * local_size
    return kernel(queue, (g,), (local_size,), *args)


def read_only_buffer(ctx, a, dtype):
    """A read-only device copy of ``a`` as ``dtype`` (at least one element: OpenCL has no empty
    buffers)."""
    a = np.ascontiguousarray(a, dtype)
    if a.size == 0:
        a = np.zeros(1, dtype)
    return cl.Buffer(ctx, cl.mem_flags.READ_ONLY | cl.mem_flags.COPY_HOST_PTR, hostbuf=a)
