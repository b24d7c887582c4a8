"""Running the entry points of kernels/tests/surface_test.cl from the BSDF tests: one row of
float32 inputs per work-item against a Bsdf table, ``width`` float32 outputs per work-item."""
import numpy as np
import pyopencl as cl


def run_rows(dctx, kernel, table, rows, width):
    rows = np.ascontiguousarray(rows, np.float32)
    out = np.empty((len(rows), width), np.float32)
    mf = cl.mem_flags
    tb = cl.Buffer(dctx.ctx, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=table)
    ib = cl.Buffer(dctx.ctx, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=rows)
    ob = cl.Buffer(dctx.ctx, mf.WRITE_ONLY, out.nbytes)
    kernel(dctx.queue, (len(rows),), None, tb, ib, np.int32(len(rows)), ob)
    cl.enqueue_copy(dctx.queue, out, ob)
    return out
