"""Stage: R, the residual path tracer (ALGORITHM.md Part A.2, "residual"), host side of
``kernels/residual.cl``.

R traces its own jittered camera ray per pixel (RNG stream 5, independent of the eye pass) and
renders every path that E, D and V do not: v2 a surface joined straight to v1, or v1 and v2
separated by delta events. See the kernel's top comment for the exact rules. It does not read the
eye pass' buffers; ``eye`` supplies the camera buffer and the image size.
"""
import numpy as np
import pyopencl as cl

from .cl.device import launch


class Residual:
    """``Residual(dctx, dscene, eye, samples=1)``; ``render(seed, pass_index)`` ->
    ``(image (H, W, 3) float32, nonfinite_count)``. ``samples``: paths per pixel and pass
    (averaged); R costs little next to V, and its caustic paths are noisy, so several per pass
    pay off."""

    def __init__(self, dctx, dscene, eye, samples=1):
        self.dctx, self.dscene, self.eye = dctx, dscene, eye
        self.samples = int(samples)
        if self.samples < 1:
            raise ValueError("Residual: samples must be at least 1")
        self.kernel = dctx.program("residual.cl").kernel("residual")
        mf = cl.mem_flags
        self._out = cl.Buffer(dctx.ctx, mf.WRITE_ONLY, eye.num_pixels * 3 * 4)
        self._nonfinite = cl.Buffer(dctx.ctx, mf.READ_WRITE, 4)
        self.nonfinite = 0

    def render(self, seed, pass_index, samples=None):
        """The R image of pass ``pass_index`` and the number of NaN/Inf paths left out."""
        q = self.dctx.queue
        n = self.samples if samples is None else int(samples)
        cl.enqueue_fill_buffer(q, self._nonfinite, np.int32(0), 0, 4)
        launch(q, self.kernel, self.eye.num_pixels, *self.dscene.args(), self.eye.camera,
               np.uint32(seed), np.uint32(pass_index), np.int32(n), self._out, self._nonfinite)
        img = np.empty((self.eye.height, self.eye.width, 3), np.float32)
        cl.enqueue_copy(q, img, self._out)
        nf = np.empty(1, np.int32)
        cl.enqueue_copy(q, nf, self._nonfinite)
        self.nonfinite += int(nf[0])
        return img, int(nf[0])
