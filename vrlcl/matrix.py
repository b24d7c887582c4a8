"""Stage: the sample matrix Â, ξ̂² of the representative rows (host side of eval_matrix.cl)."""
import numpy as np
import pyopencl as cl

from .cl.dtypes import PAIR_LANES
from .cl.device import launch, read_only_buffer
from .stage import Pending


class SampleMatrix:
    def __init__(self, dctx, dscene, eye):
        self.dctx, self.dscene, self.eye = dctx, dscene, eye
        self.kernel = dctx.program("eval_matrix.cl").kernel("eval_matrix")
        self._counts = cl.Buffer(dctx.ctx, cl.mem_flags.READ_WRITE, 12)
        self.nonfinite = 0

    def enqueue(self, vrl_buf, num_vrls, rows, seed, pass_index, kvv, kvs, near_geo):
        """Launch the matrix of the pixels ``rows`` against the pass' VRLs: a stage.Pending whose
        result() is (A, xi2, nearness), float32 (R, N) (nearness: vrl/near.h, the pair's distance
        to the pixel in mean free paths, squared), whose ``work`` is the rows whose pixel has
        gather work (N_prep = N × work) and whose ``rays`` are the shadow rays it cast.
        ``near_geo``: (buffer, stride) of nearfield.near_geometry for the pass' VRLs
        (NearField.geometry)."""
        ctx, q = self.dctx.ctx, self.dctx.queue
        R, N = len(rows), int(num_vrls)
        A = np.zeros((R, N), np.float32)
        xi2 = np.zeros((R, N), np.float32)
        near = np.full((R, N), np.inf, np.float32)
        counts = np.zeros(3, np.int32)
        if R == 0 or N == 0:
            return Pending(self, None, [], (A, xi2, near), counts)
        a_buf = cl.Buffer(ctx, cl.mem_flags.WRITE_ONLY, A.nbytes)
        x_buf = cl.Buffer(ctx, cl.mem_flags.WRITE_ONLY, xi2.nbytes)
        n_buf = cl.Buffer(ctx, cl.mem_flags.WRITE_ONLY, near.nbytes)
        cl.enqueue_fill_buffer(q, self._counts, np.int32(0), 0, 12)
        ev = launch(q, self.kernel, -(-N // PAIR_LANES) * R, *self.dscene.args(), vrl_buf, np.int32(N),
                    self.eye.segments, self.eye.hits, np.int32(self.eye.max_segments),
                    read_only_buffer(ctx, rows, np.int32), np.int32(R), np.uint32(seed),
                    np.uint32(pass_index), np.int32(kvv), np.int32(kvs), a_buf, x_buf, n_buf,
                    near_geo[0], np.int32(near_geo[1]), self._counts)
        copies = [cl.enqueue_copy(q, A, a_buf, is_blocking=False),
                  cl.enqueue_copy(q, xi2, x_buf, is_blocking=False),
                  cl.enqueue_copy(q, near, n_buf, is_blocking=False),
                  cl.enqueue_copy(q, counts, self._counts, is_blocking=False)]
        return Pending(self, ev, copies, (A, xi2, near), counts)

    def evaluate(self, vrl_buf, num_vrls, rows, seed, pass_index, kvv, kvs, near_geo):
        """(A, xi2, nearness), float32 (R, N), for the pixels ``rows`` against the pass' VRLs."""
        return self.enqueue(vrl_buf, num_vrls, rows, seed, pass_index, kvv, kvs, near_geo).result()
