"""Stage: the gather, host side of gather.cl: every pixel sums weight × F̂ over the CSR list of
its slice (a clustering's representatives, or every VRL with weight 1 when unclustered)."""
import numpy as np
import pyopencl as cl

from .cl.device import read_only_buffer
from .stage import PixelStage


class Gather(PixelStage):
    def __init__(self, dctx, dscene, eye):
        super().__init__(dctx, dscene, eye, "gather.cl", "gather")
        self._none = cl.Buffer(dctx.ctx, cl.mem_flags.READ_ONLY, 4)       # near field off

    def enqueue(self, vrl_buf, pixel_list, offsets, list_vrl, list_weight, seed, pass_index,
                kvv, kvs, rr_tau=0.0, near=None):
        """Launch the VRL image of one pass: a stage.Pending whose result() is (image (H, W, 3)
        float32, NaN/Inf pair count), whose ``work`` is the pairs evaluated and whose ``rays``
        the shadow rays cast. ``pixel_list`` (the list of each pixel) may be a device buffer,
        uploaded once per render. ``rr_tau``: the visibility roulette's threshold (vrl/pair.h).
        ``near`` (clustered lists only): a nearfield.NearField whose tiles were enqueued; the
        pass' VRLs within its radius (mean free paths) of a pixel are evaluated for it exactly,
        and its list's draws of them count 0 (vrl/near.h)."""
        ctx, eye = self.dctx.ctx, self.eye
        if not isinstance(pixel_list, cl.Buffer):
            pixel_list = read_only_buffer(ctx, pixel_list, np.int32)
        if near is None:
            near_args = (np.float32(0.0), np.int32(0), self._none, np.int32(0),
                         self._none, np.int32(0), np.int32(eye.width))
        else:
            near_args = near.gather_args()
        return self._launch(vrl_buf, eye.segments, eye.hits, np.int32(eye.max_segments),
                            np.int32(eye.num_pixels), pixel_list, read_only_buffer(ctx, offsets, np.int32),
                            read_only_buffer(ctx, list_vrl, np.int32),
                            read_only_buffer(ctx, list_weight, np.float32), np.uint32(seed),
                            np.uint32(pass_index), np.int32(kvv), np.int32(kvs),
                            np.float32(rr_tau), *near_args)

    def render(self, *args, **kwargs):
        """enqueue() and wait: (image, NaN/Inf pair count)."""
        return self.wait(self.enqueue(*args, **kwargs))
