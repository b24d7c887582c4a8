"""The common shape of the per-pixel image stages (gather, direct, residual): an entry kernel
that takes the scene, its own arguments, an RGB output buffer of one float3 per pixel and four
counters, counts[0] the NaN/Inf samples it left out, counts[1] what the kernel counts of its
work (the gather: pair evaluations), counts[2] the shadow rays it cast (the gather; 0 elsewhere),
counts[3] the gather's near-field pairs (part of counts[1]; vrl/near.h).

:meth:`PixelStage._launch` (each stage's ``enqueue``) returns at once with a :class:`Pending` result, so that the host can
work (cluster) while the device renders; :meth:`Pending.result` waits for it."""
import numpy as np
import pyopencl as cl

from .cl.device import LOCAL_SIZE, launch


class Pending:
    """A launched stage: ``result()`` waits for its copies and returns its value (a pixel
    stage's (H, W, 3) float32 image; the matrix's (A, xi2)), after ``finish(value)`` if given;
    ``nonfinite``, ``work``, ``rays`` and ``near`` are the kernel's counts[0] … [3] (waiting too);
    ``event`` is the kernel's (for profiling). The owner's lifetime NaN/Inf count grows once."""

    def __init__(self, owner, event, copies, value, counts, finish=None):
        self.owner, self.event, self._copies = owner, event, copies
        self._value, self._counts, self._finish = value, counts, finish
        self._done = False

    def result(self):
        if not self._done:
            cl.wait_for_events(self._copies)
            self.owner.nonfinite += int(self._counts[0])
            if self._finish is not None:
                self._value = self._finish(self._value)
            self._done = True
        return self._value

    @property
    def nonfinite(self):
        self.result()
        return int(self._counts[0])

    @property
    def work(self):
        self.result()
        return int(self._counts[1])

    @property
    def rays(self):
        self.result()
        return int(self._counts[2])

    @property
    def near(self):
        self.result()
        return int(self._counts[3]) if len(self._counts) > 3 else 0


class Black:
    """A layer with nothing to render (a pass without VRLs, a scene where R has no path), shaped
    like a launched :class:`Pending`: a black image, no kernel, no counts."""
    nonfinite = work = rays = near = 0
    event = None

    def __init__(self, h, w):
        self.img = np.zeros((h, w, 3), np.float32)

    def result(self):
        return self.img


class PixelStage:
    def __init__(self, dctx, dscene, eye, entry, kernel, options=()):
        self.dctx, self.dscene, self.eye = dctx, dscene, eye
        self.kernel = dctx.program(entry, options).kernel(kernel)
        self._out = cl.Buffer(dctx.ctx, cl.mem_flags.WRITE_ONLY, eye.num_pixels * 3 * 4)
        self._counts = cl.Buffer(dctx.ctx, cl.mem_flags.READ_WRITE, 16)
        self.nonfinite = 0          # NaN/Inf samples left out, over the stage's lifetime

    def _launch(self, *args, finish=None, items=None, pixels_per_item=1):
        """Launch over every pixel (or ``items`` work-items of ``pixels_per_item`` pixels) with
        ``args`` between the scene and the outputs."""
        q = self.dctx.queue
        cl.enqueue_fill_buffer(q, self._counts, np.int32(0), 0, 16)
        ev = launch(q, self.kernel, self.eye.num_pixels if items is None else items,
                    *self.dscene.args(), *args, self._out, self._counts,
                    local_size=max(1, LOCAL_SIZE // pixels_per_item))
        img = np.empty((self.eye.height, self.eye.width, 3), np.float32)
        counts = np.zeros(4, np.int32)
        copies = [cl.enqueue_copy(q, img, self._out, is_blocking=False),
                  cl.enqueue_copy(q, counts, self._counts, is_blocking=False)]
        return Pending(self, ev, copies, img, counts, finish)

    @staticmethod
    def wait(pending):
        """(image (H, W, 3) float32, NaN/Inf count) of a launched pixel stage."""
        return pending.result(), pending.nonfinite
