"""The common shape of the per-pixel image stages (gather, direct, residual): an entry kernel
that takes the scene, its own arguments, an RGB output buffer of one float3 per pixel and two
counters, counts[0] the NaN/Inf samples it left out, counts[1] what the kernel counts of its
work (the gather: pair evaluations).

:meth:`PixelStage.enqueue` returns at once with a :class:`Pending` result, so that the host can
work (cluster) while the device renders; :meth:`Pending.result` waits for it."""
import numpy as np
import pyopencl as cl

from .cl.device import launch


class Pending:
    """A launched pixel stage: ``result()`` waits and returns (image (H, W, 3) float32, NaN/Inf
    count); ``event`` is the kernel's (for profiling) and ``work`` counts[1] once done."""

    def __init__(self, stage, event, copies, img, counts, finish=None):
        self.stage, self.event, self._copies = stage, event, copies
        self._img, self._counts, self._finish = img, counts, finish
        self._done = False

    def result(self):
        if not self._done:
            cl.wait_for_events(self._copies)
            self.stage.nonfinite += int(self._counts[0])
            if self._finish is not None:
                self._img = self._finish(self._img)
            self._done = True
        return self._img, int(self._counts[0])

    @property
    def work(self):
        self.result()
        return int(self._counts[1])


class PixelStage:
    def __init__(self, dctx, dscene, eye, entry, kernel):
        self.dctx, self.dscene, self.eye = dctx, dscene, eye
        self.kernel = dctx.program(entry).kernel(kernel)
        self._out = cl.Buffer(dctx.ctx, cl.mem_flags.WRITE_ONLY, eye.num_pixels * 3 * 4)
        self._counts = cl.Buffer(dctx.ctx, cl.mem_flags.READ_WRITE, 8)
        self.nonfinite = 0          # NaN/Inf samples left out, over the stage's lifetime

    def _launch(self, *args, finish=None):
        """Launch over every pixel with ``args`` between the scene and the outputs."""
        q = self.dctx.queue
        cl.enqueue_fill_buffer(q, self._counts, np.int32(0), 0, 8)
        ev = launch(q, self.kernel, self.eye.num_pixels, *self.dscene.args(), *args, self._out,
                    self._counts)
        img = np.empty((self.eye.height, self.eye.width, 3), np.float32)
        counts = np.zeros(2, np.int32)
        copies = [cl.enqueue_copy(q, img, self._out, is_blocking=False),
                  cl.enqueue_copy(q, counts, self._counts, is_blocking=False)]
        return Pending(self, ev, copies, img, counts, finish)

    def _run(self, *args, finish=None):
        """_launch and wait: the (H, W, 3) float32 image and this launch's NaN/Inf count."""
        return self._launch(*args, finish=finish).result()
