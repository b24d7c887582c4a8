"""OpenCL runtimes installed by pip, made visible to the ICD loader (vrlcl/cl/device.py chooses
among the devices).

PyPI's PoCL 3.0 (LLVM 14) cannot compile for CPUs its LLVM does not know, e.g. AMD Zen 5, so
vrlcl also depends on Intel's OpenCL CPU runtime (``intel-opencl-rt``, x86-64 Linux). A pip
package registers no ICD file, so :func:`register_pip_runtimes` adds its library to
``OCL_ICD_FILENAMES``, which the loader reads on the process' first OpenCL call and which adds
libraries without hiding ``/etc/OpenCL/vendors``. ``import vrlcl`` calls it, so that a notebook
may import pyopencl before vrlcl's renderer. It imports nothing of OpenCL itself.
"""
import importlib.metadata
import os

INTEL_VECTORIZER = "CL_CONFIG_CPU_VECTORIZER_MODE"    # 1: the Intel runtime's vectoriser off


def intel_cpu_runtime():
    """The path of the pip-installed Intel OpenCL CPU runtime's library, or None."""
    try:
        files = importlib.metadata.files("intel-opencl-rt") or ()
    except importlib.metadata.PackageNotFoundError:
        return None
    for f in files:
        if f.name == "libintelocl.so":
            path = f.locate().resolve()
            return str(path) if path.is_file() else None
    return None


_registered = False


def register_pip_runtimes():
    """Add the Intel runtime to ``OCL_ICD_FILENAMES`` (once per process; a no-op without it)."""
    global _registered
    if _registered:
        return
    _registered = True
    lib = intel_cpu_runtime()
    if lib is None:
        return
    # Its vectoriser packs 16 work-items into AVX-512 lanes. vrlcl's kernels vectorise within a
    # work-item (common/lanes.h) and diverge across them: packed, 10 passes of cornell-fog at
    # 128² (VRL and direct) took 16.3 s against 0.35 s unpacked, the gather 80× slower, and
    # the residual kernel did not finish a 16² pass within a minute.
    os.environ.setdefault(INTEL_VECTORIZER, "1")
    names = [n for n in os.environ.get("OCL_ICD_FILENAMES", "").split(":") if n]
    if lib not in names:
        os.environ["OCL_ICD_FILENAMES"] = ":".join(names + [lib])
