"""The default device: PoCL's CPU device where it compiles, else Intel's CPU runtime (PoCL 3.0's
LLVM 14 refuses CPUs it does not know, e.g. AMD Zen 5; vrlcl/cl/device.py)."""
from types import SimpleNamespace

import pytest

from vrlcl.cl import device
from vrlcl.errors import VrlclError


def _dev(platform, name="cpu"):
    p = SimpleNamespace(name=platform)
    return p, SimpleNamespace(name=name, version="OpenCL 1.2", platform=p)


@pytest.fixture
def fresh(monkeypatch):
    monkeypatch.setattr(device, "_DEFAULT", [])
    monkeypatch.setattr(device, "CANNOT_COMPILE", [])


def _compiles_unless(*broken):
    def compiles(d):
        ok = d.platform.name not in broken
        if not ok:
            device.CANNOT_COMPILE.append(device.describe(d.platform, d))
        return ok
    return compiles


DEVS = [_dev("NVIDIA CUDA", "gpu"), _dev("Intel(R) OpenCL"), _dev("Portable Computing Language")]


def test_pocl_first_when_it_compiles(fresh, monkeypatch):
    monkeypatch.setattr(device, "_compiles", _compiles_unless())
    assert device._default_device(DEVS).platform.name == "Portable Computing Language"


def test_intel_runtime_when_pocl_cannot_compile(fresh, monkeypatch):
    monkeypatch.setattr(device, "_compiles", _compiles_unless("Portable Computing Language"))
    assert device._default_device(DEVS).platform.name == "Intel(R) OpenCL"
    assert device.CANNOT_COMPILE == ["Portable Computing Language / cpu (OpenCL 1.2)"]


def test_no_device_that_compiles_is_a_clear_error(fresh, monkeypatch):
    monkeypatch.setattr(device, "_compiles", _compiles_unless(*(p.name for p, _ in DEVS)))
    with pytest.raises(VrlclError, match="can compile"):
        device._default_device(DEVS)


def test_the_default_device_here_compiles_a_kernel():
    """On this machine, whichever runtime the default is builds and runs a kernel."""
    import numpy as np
    import pyopencl as cl
    d = device.choose_device(None)
    assert device._compiles(d)
    ctx = cl.Context([d])
    q = cl.CommandQueue(ctx)
    a = np.zeros(64, np.float32)
    buf = cl.Buffer(ctx, cl.mem_flags.READ_WRITE | cl.mem_flags.COPY_HOST_PTR, hostbuf=a)
    cl.Program(ctx, device._PROBE).build().probe(q, (64,), None, buf)
    cl.enqueue_copy(q, a, buf)
    assert np.all(a == 1.0)


def test_import_vrlcl_registers_the_intel_runtime_before_opencl_starts():
    """A notebook that imports pyopencl first still gets the runtime, as long as its first
    OpenCL call comes after ``import vrlcl``."""
    import subprocess
    import sys
    from vrlcl.runtimes import intel_cpu_runtime
    if intel_cpu_runtime() is None:
        pytest.skip("intel-opencl-rt is not installed here")
    code = ("import pyopencl as cl, vrlcl; "
            "print('|'.join(p.name for p in cl.get_platforms()))")
    env = {k: v for k, v in __import__("os").environ.items() if k != "OCL_ICD_FILENAMES"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert out.returncode == 0, out.stderr
    assert "Intel(R) OpenCL" in out.stdout, out.stdout
