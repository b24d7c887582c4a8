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

from .stage import PixelStage


class DirectLighting(PixelStage):
    """``DirectLighting(dctx, dscene, eye, samples=1)``; ``render(seed, pass_index)`` ->
    ``(image (H, W, 3) float32, nonfinite_count)``."""

    def __init__(self, dctx, dscene, eye, samples=1):
        super().__init__(dctx, dscene, eye, "direct.cl", "direct")
        self.samples = int(samples)
        if self.samples < 1:
            raise ValueError("DirectLighting: samples must be at least 1")

    def render(self, seed, pass_index, emission=True, samples=None):
        """The E + D image of the pass whose eye chains are in ``eye`` (D only with
        ``emission=False``) and the number of NaN/Inf light samples left out."""
        return self.wait(self.enqueue(seed, pass_index, emission, samples))

    def enqueue(self, seed, pass_index, emission=True, samples=None):
        """render() without waiting: a stage.Pending. The eye pass' emission is read now, before
        a later pass can overwrite it."""
        n = self.samples if samples is None else int(samples)
        eye = self.eye
        emitted = eye.read_emitted() if emission else None
        return self._launch(eye.segments, eye.hits, np.int32(eye.max_segments),
                            np.int32(eye.num_pixels), np.uint32(seed), np.uint32(pass_index),
                            np.int32(n), finish=None if emitted is None else (lambda img: img + emitted))
