"""Every struct in vrlcl/cl/dtypes.py has the same size and field offsets on the device as in
numpy: a probe kernel, generated from the dtypes, writes sizeof and each field's offset."""
import numpy as np
import pyopencl as cl
import pytest

from vrlcl.cl import dtypes


def _probe_source():
    # types.h is a header (it says #pragma once, which vrlcl/cl/program.py drops when it inlines
    # it); pasted into this main file the pragma only earns a compiler warning, so drop it too
    decl = "\n".join(ln for ln in dtypes.c_declarations().splitlines() if ln.strip() != "#pragma once")
    lines = [decl, "__kernel void probe(__global int* out) {", "    int k = 0;"]
    for name, dt in dtypes.STRUCTS.items():
        lines.append(f"    {{ {name} v; out[k++] = (int)sizeof({name});")
        for f in dt.names:
            lines.append(f"      out[k++] = (int)((char*)&v.{f} - (char*)&v);")
        lines.append("    }")
    lines.append("}")
    return "\n".join(lines)


def _expected():
    out = []
    for dt in dtypes.STRUCTS.values():
        out.append(dt.itemsize)
        out += [dt.fields[f][1] for f in dt.names]
    return np.array(out, np.int32)


def test_struct_layouts_match_numpy(dctx):
    exp = _expected()
    prg = cl.Program(dctx.ctx, _probe_source()).build(options=["-cl-std=CL1.2"])
    buf = cl.Buffer(dctx.ctx, cl.mem_flags.WRITE_ONLY, exp.nbytes)
    prg.probe(dctx.queue, (1,), None, buf)
    got = np.empty_like(exp)
    cl.enqueue_copy(dctx.queue, got, buf)
    k = 0
    for name, dt in dtypes.STRUCTS.items():
        assert got[k] == dt.itemsize, f"sizeof({name}): device {got[k]}, numpy {dt.itemsize}"
        k += 1
        for f in dt.names:
            assert got[k] == dt.fields[f][1], f"{name}.{f}: device offset {got[k]}, numpy {dt.fields[f][1]}"
            k += 1


@pytest.mark.parametrize("name", list(dtypes.STRUCTS))
def test_structs_are_16_byte_multiples_of_4_byte_fields(name):
    dt = dtypes.STRUCTS[name]
    assert dt.itemsize % 16 == 0, f"{name} is {dt.itemsize} bytes: pad it to a multiple of 16"
    for f in dt.names:
        base = dt.fields[f][0].base
        assert base.itemsize == 4, f"{name}.{f} is not a 4-byte scalar"
