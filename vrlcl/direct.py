"""Stage: D, direct lighting at the first non-delta vertex (ALGORITHM.md Part A.2, "direct"),
host side of ``kernels/direct.cl``.

Per pass and pixel: single scattering by equi-angular sampling towards a light point on every eye
segment, and direct surface lighting at the chain end x_s, ``samples`` light samples each. It
reads the eye pass' device buffers (``eye.segments``, ``eye.hits``), so :meth:`EyePass.trace`
must have run for the same pass first.

The film layer ``"direct"`` is E + D. :meth:`DirectLighting.render` returns that complete layer
(it adds ``eye.read_emitted()``, the eye pass' E term) unless ``emission=False``, which returns D
alone.
"""
import numpy as np
import pyopencl as cl

from .cl.device import launch


class DirectLighting:
    """``DirectLighting(dctx, dscene, eye, samples=1)``; ``render(seed, pass_index)`` ->
    ``(image (H, W, 3) float32, nonfinite_count)``."""

    def __init__(self, dctx, dscene, eye, samples=1):
        self.dctx, self.dscene, self.eye = dctx, dscene, eye
        self.samples = int(samples)
        if self.samples < 1:
            raise ValueError("DirectLighting: samples must be at least 1")
        self.kernel = dctx.program("direct.cl").kernel("direct")
        mf = cl.mem_flags
        self._out = cl.Buffer(dctx.ctx, mf.WRITE_ONLY, eye.num_pixels * 3 * 4)
        self._nonfinite = cl.Buffer(dctx.ctx, mf.READ_WRITE, 4)
        self.nonfinite = 0

    def render(self, seed, pass_index, emission=True, samples=None):
        """The E + D image of the pass whose eye chains are in ``eye`` (D only with
        ``emission=False``) and the number of NaN/Inf light samples left out."""
        q = self.dctx.queue
        n = self.samples if samples is None else int(samples)
        cl.enqueue_fill_buffer(q, self._nonfinite, np.int32(0), 0, 4)
        launch(q, self.kernel, self.eye.num_pixels, *self.dscene.args(), self.eye.segments,
               self.eye.hits, np.int32(self.eye.max_segments), np.int32(self.eye.num_pixels),
               np.uint32(seed), np.uint32(pass_index), np.int32(n), self._out, self._nonfinite)
        img = np.empty((self.eye.height, self.eye.width, 3), np.float32)
        cl.enqueue_copy(q, img, self._out)
        nf = np.empty(1, np.int32)
        cl.enqueue_copy(q, nf, self._nonfinite)
        self.nonfinite += int(nf[0])
        if emission:
            img += self.eye.read_emitted()
        return img, int(nf[0])
