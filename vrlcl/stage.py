"""The common shape of the per-pixel image stages (gather, direct, residual): an entry kernel
that takes the scene, its own arguments, an RGB output buffer of one float3 per pixel and a
counter of the NaN/Inf samples it left out."""
import numpy as np
import pyopencl as cl

from .cl.device import launch


class PixelStage:
    def __init__(self, dctx, dscene, eye, entry, kernel):
        self.dctx, self.dscene, self.eye = dctx, dscene, eye
        self.kernel = dctx.program(entry).kernel(kernel)
        self._out = cl.Buffer(dctx.ctx, cl.mem_flags.WRITE_ONLY, eye.num_pixels * 3 * 4)
        self._nonfinite = cl.Buffer(dctx.ctx, cl.mem_flags.READ_WRITE, 4)
        self.nonfinite = 0          # NaN/Inf samples left out, over the stage's lifetime

    def _run(self, *args):
        """Launch over every pixel with ``args`` between the scene and the outputs; returns the
        (H, W, 3) float32 image and this launch's NaN/Inf count."""
        q = self.dctx.queue
        cl.enqueue_fill_buffer(q, self._nonfinite, np.int32(0), 0, 4)
        launch(q, self.kernel, self.eye.num_pixels, *self.dscene.args(), *args, self._out,
               self._nonfinite)
        img = np.empty((self.eye.height, self.eye.width, 3), np.float32)
        cl.enqueue_copy(q, img, self._out)
        nf = np.empty(1, np.int32)
        cl.enqueue_copy(q, nf, self._nonfinite)
        self.nonfinite += int(nf[0])
        return img, int(nf[0])
