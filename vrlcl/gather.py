"""Stage: the gather, host side of gather.cl: every pixel sums weight × F̂ over the CSR list of
its slice (a clustering's representatives, or every VRL with weight 1 when unclustered)."""
import numpy as np
import pyopencl as cl

from .cl.device import launch


class Gather:
    def __init__(self, dctx, dscene, eye):
        self.dctx, self.dscene, self.eye = dctx, dscene, eye
        self.kernel = dctx.program("gather.cl").kernel("gather")
        self._nonfinite = cl.Buffer(dctx.ctx, cl.mem_flags.READ_WRITE, 4)
        self._out = cl.Buffer(dctx.ctx, cl.mem_flags.WRITE_ONLY, eye.num_pixels * 3 * 4)
        self.nonfinite = 0

    def render(self, vrl_buf, pixel_list, offsets, list_vrl, list_weight, seed, pass_index, kvv, kvs):
        """The VRL image (H, W, 3) float32 of one pass."""
        ctx, q = self.dctx.ctx, self.dctx.queue
        mf = cl.mem_flags

        def buf(a, dt):
            a = np.ascontiguousarray(a, dt)
            if a.size == 0:
                a = np.zeros(1, dt)
            return cl.Buffer(ctx, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=a)

        cl.enqueue_fill_buffer(q, self._nonfinite, np.int32(0), 0, 4)
        P = self.eye.num_pixels
        launch(q, self.kernel, P, *self.dscene.args(), vrl_buf, self.eye.segments, self.eye.hits,
                    np.int32(self.eye.max_segments), np.int32(P), buf(pixel_list, np.int32),
                    buf(offsets, np.int32), buf(list_vrl, np.int32), buf(list_weight, np.float32),
                    np.uint32(seed), np.uint32(pass_index), np.int32(kvv), np.int32(kvs),
                    self._out, self._nonfinite)
        img = np.empty((self.eye.height, self.eye.width, 3), np.float32)
        cl.enqueue_copy(q, img, self._out)
        nf = np.empty(1, np.int32)
        cl.enqueue_copy(q, nf, self._nonfinite)
        self.nonfinite += int(nf[0])
        return img, int(nf[0])
