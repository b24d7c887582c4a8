"""Stage: the gather, host side of gather.cl: every pixel sums weight × F̂ over the CSR list of
its slice (a clustering's representatives, or every VRL with weight 1 when unclustered)."""
import numpy as np
import pyopencl as cl

from .stage import PixelStage


class Gather(PixelStage):
    def __init__(self, dctx, dscene, eye):
        super().__init__(dctx, dscene, eye, "gather.cl", "gather")

    def render(self, vrl_buf, pixel_list, offsets, list_vrl, list_weight, seed, pass_index, kvv, kvs):
        """The VRL image (H, W, 3) float32 of one pass and its NaN/Inf pair count."""
        mf = cl.mem_flags

        def buf(a, dt):
            a = np.ascontiguousarray(a, dt)
            if a.size == 0:
                a = np.zeros(1, dt)
            return cl.Buffer(self.dctx.ctx, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=a)

        eye = self.eye
        return self._run(vrl_buf, eye.segments, eye.hits, np.int32(eye.max_segments),
                         np.int32(eye.num_pixels), buf(pixel_list, np.int32), buf(offsets, np.int32),
                         buf(list_vrl, np.int32), buf(list_weight, np.float32), np.uint32(seed),
                         np.uint32(pass_index), np.int32(kvv), np.int32(kvs))
