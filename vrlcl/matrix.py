"""Stage: the sample matrix Â, ξ̂² of the representative rows (host side of eval_matrix.cl)."""
import numpy as np
import pyopencl as cl

from .cl.device import launch


class SampleMatrix:
    def __init__(self, dctx, dscene, eye):
        self.dctx, self.dscene, self.eye = dctx, dscene, eye
        self.kernel = dctx.program("eval_matrix.cl").kernel("eval_matrix")
        self._nonfinite = cl.Buffer(dctx.ctx, cl.mem_flags.READ_WRITE, 4)
        self.nonfinite = 0

    def evaluate(self, vrl_buf, num_vrls, rows, seed, pass_index, kvv, kvs):
        """Return (A, xi2), float32 (R, N), for the pixels ``rows`` against the pass' VRLs."""
        ctx, q = self.dctx.ctx, self.dctx.queue
        R, N = len(rows), int(num_vrls)
        A = np.zeros((R, N), np.float32)
        xi2 = np.zeros((R, N), np.float32)
        if R == 0 or N == 0:
            return A, xi2
        mf = cl.mem_flags
        rows_buf = cl.Buffer(ctx, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=np.ascontiguousarray(rows, np.int32))
        a_buf = cl.Buffer(ctx, mf.WRITE_ONLY, A.nbytes)
        x_buf = cl.Buffer(ctx, mf.WRITE_ONLY, xi2.nbytes)
        cl.enqueue_fill_buffer(q, self._nonfinite, np.int32(0), 0, 4)
        launch(q, self.kernel, N * R, *self.dscene.args(), vrl_buf, np.int32(N),
                    self.eye.segments, self.eye.hits, np.int32(self.eye.max_segments),
                    rows_buf, np.int32(R), np.uint32(seed), np.uint32(pass_index),
                    np.int32(kvv), np.int32(kvs), a_buf, x_buf, self._nonfinite)
        cl.enqueue_copy(q, A, a_buf)
        cl.enqueue_copy(q, xi2, x_buf)
        nf = np.empty(1, np.int32)
        cl.enqueue_copy(q, nf, self._nonfinite)
        self.nonfinite += int(nf[0])
        return A, xi2
