"""Stage: D, direct lighting at the first non-delta vertex (ALGORITHM.md Part A.2, "direct"),
host side of ``kernels/direct.cl``.

Per pass and pixel: single scattering by equi-angular sampling towards a light point on every eye
segment, and direct surface lighting at the chain end x_s. It reads an eye pass' device buffers
(``segments``, ``hits``), so :meth:`EyePass.trace` must have run for the same pass first.

``samples`` n is the number of independent samples of E + D per pixel and pass, each with its
own camera ray (as Mitsuba's samples per pixel): the first on the pass' own eye chains (``eye``,
shared with the VRL layer), the others each on a fresh eye pass of their own (key (seed, pass,
sub), sub = 1 … n − 1, traced into a second set of eye buffers); the layer is their mean. So
more samples also average the pixel's jitter and E, which light samples at one chain end cannot.

The film layer ``"direct"`` is E + D. :meth:`DirectLighting.render` returns that complete layer
(it adds each eye pass' E term) unless ``emission=False``, which returns D alone.
"""
import numpy as np

from .eyepass import EyePass
from .stage import PixelStage


class MeanPending:
    """The mean of several launched samples of one stage (stage.Pending's interface): ``events``
    are every kernel's of them, for the profile."""

    def __init__(self, parts, events):
        self.parts, self.events, self.event = parts, events, parts[-1].event

    def result(self):
        acc = np.zeros(self.parts[0].result().shape, np.float64)
        for p in self.parts:
            acc += p.result()
        return (acc / len(self.parts)).astype(np.float32)

    @property
    def nonfinite(self):
        return sum(p.nonfinite for p in self.parts)


class DirectLighting(PixelStage):
    """``DirectLighting(dctx, dscene, eye, samples=1)``; ``render(seed, pass_index)`` ->
    ``(image (H, W, 3) float32, nonfinite_count)``."""

    def __init__(self, dctx, dscene, eye, samples=1):
        super().__init__(dctx, dscene, eye, "direct.cl", "direct")
        self.samples = int(samples)
        if self.samples < 1:
            raise ValueError("DirectLighting: samples must be at least 1")
        self._own_eye = None        # the further samples' eye buffers, made when first needed

    @property
    def dropped_segments(self):
        """Eye segments beyond max_segments in the further samples' eye passes (the first
        sample's are the shared eye pass')."""
        return self._own_eye.dropped_segments if self._own_eye is not None else 0

    def render(self, seed, pass_index, emission=True, samples=None):
        """The E + D image of the pass whose eye chains are in ``eye`` (D only with
        ``emission=False``) and the number of NaN/Inf light samples left out."""
        return self.wait(self.enqueue(seed, pass_index, emission, samples))

    def _sample(self, eye, seed, pass_index, sub, emission):
        # the eye pass' emission is read now, before a later pass can overwrite it
        emitted = eye.read_emitted() if emission else None
        return self._launch(eye.segments, eye.hits, np.int32(eye.max_segments),
                            np.int32(eye.num_pixels), np.uint32(seed), np.uint32(pass_index),
                            np.uint32(sub),
                            finish=None if emitted is None else (lambda img: img + emitted))

    def enqueue(self, seed, pass_index, emission=True, samples=None):
        """render() without waiting: a stage.Pending (a MeanPending for several samples)."""
        n = self.samples if samples is None else int(samples)
        first = self._sample(self.eye, seed, pass_index, 0, emission)
        if n <= 1:
            return first
        if self._own_eye is None:
            self._own_eye = EyePass(self.dctx, self.dscene, self.eye.max_segments)
        parts, events = [first], [first.event]
        for sub in range(1, n):
            events.append(self._own_eye.trace(seed, pass_index, sub=sub))
            parts.append(self._sample(self._own_eye, seed, pass_index, sub, emission))
            events.append(parts[-1].event)
        return MeanPending(parts, events)
