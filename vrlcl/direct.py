"""Stage: D, direct lighting at the first non-delta vertex (ALGORITHM.md Part A.2, "direct"),
host side of ``kernels/direct.cl``.

Per pass and pixel: single scattering by equi-angular sampling towards a light point on every eye
segment, and direct surface lighting at the chain end x_s. It reads an eye pass' device buffers
(``segments``, ``hits``), so :meth:`EyePass.trace` must have run for the same pass first.

``samples`` n is the number of independent samples of E + D per pixel and pass, each with its
own camera ray (as Mitsuba's samples per pixel): the first on the pass' own eye chains (``eye``,
shared with the VRL layer), the others on eye chains of their own (key (seed, pass, sub), sub =
1 … n − 1), traced and lit a batch of samples per launch (``BATCH_ITEMS`` pixel samples at most:
one eye launch and one direct launch per batch, not per sample); the layer is their mean. So
more samples also average the pixel's jitter and E, which light samples at one chain end cannot.

The film layer ``"direct"`` is E + D. :meth:`DirectLighting.render` returns that complete layer
(the kernel adds each chain's E term) unless ``emission=False``, which returns D alone.
"""
import numpy as np

from .eyepass import EyePass
from .stage import PixelStage


BATCH_ITEMS = 1 << 18     # pixel samples per launch of the further samples (their eye buffers)


class MeanPending:
    """The mean of several launched parts of one stage (stage.Pending's interface), part i the
    mean of ``counts[i]`` samples; ``events`` are every kernel's of them, for the profile."""

    def __init__(self, parts, counts, events):
        self.parts, self.counts, self.events, self.event = parts, counts, events, parts[-1].event

    def result(self):
        acc = np.zeros(self.parts[0].result().shape, np.float64)
        for p, n in zip(self.parts, self.counts):
            acc += n * p.result().astype(np.float64)
        return (acc / sum(self.counts)).astype(np.float32)

    @property
    def nonfinite(self):
        return sum(p.nonfinite for p in self.parts)

    @property
    def rays(self):
        return sum(p.rays for p in self.parts)


class DirectLighting(PixelStage):
    """``DirectLighting(dctx, dscene, eye, samples=1)``; ``render(seed, pass_index)`` ->
    ``(image (H, W, 3) float32, nonfinite_count)``."""

    def __init__(self, dctx, dscene, eye, samples=1):
        super().__init__(dctx, dscene, eye, "direct.cl", "direct")
        self.samples = int(samples)
        if self.samples < 1:
            raise ValueError("DirectLighting: samples must be at least 1")
        self._own_eye = None        # the further samples' eye buffers, made when first needed
        self._rays_before = 0
        self._batch = max(1, BATCH_ITEMS // eye.num_pixels)    # further samples per launch

    @property
    def eye_rays(self):
        """Ray queries of the further samples' eye chains so far (the first's are the shared
        eye pass')."""
        return self._rays_before + (self._own_eye.rays if self._own_eye is not None else 0)

    @property
    def thinned_segments(self):
        """Eye segments beyond max_segments in the further samples' eye passes (the first
        sample's are the shared eye pass')."""
        return self._own_eye.thinned_segments if self._own_eye is not None else 0

    @thinned_segments.setter
    def thinned_segments(self, value):
        if self._own_eye is not None:
            self._own_eye.thinned_segments = value

    def render(self, seed, pass_index, emission=True, samples=None):
        """The E + D image of the pass whose eye chains are in ``eye`` (D only with
        ``emission=False``) and the number of NaN/Inf light samples left out."""
        return self.wait(self.enqueue(seed, pass_index, emission, samples))

    def _sample(self, eye, seed, pass_index, sub, nsub, ntotal, emission):
        return self._launch(eye.segments, eye.hits, eye.emitted, np.int32(1 if emission else 0),
                            np.int32(eye.max_segments), np.int32(eye.num_pixels),
                            np.uint32(seed), np.uint32(pass_index), np.uint32(sub), np.int32(nsub),
                            np.int32(ntotal))

    def enqueue(self, seed, pass_index, emission=True, samples=None):
        """render() without waiting: a stage.Pending (a MeanPending for several samples)."""
        n = self.samples if samples is None else int(samples)
        first = self._sample(self.eye, seed, pass_index, 0, 1, n, emission)
        if n <= 1:
            return first
        if self._own_eye is None or self._own_eye.samples < min(n - 1, self._batch):
            grown = EyePass(self.dctx, self.dscene, self.eye.max_segments,
                            samples=min(n - 1, self._batch))
            grown.thinned_segments = self.thinned_segments
            self._rays_before = self.eye_rays       # the smaller buffers' chains
            self._own_eye = grown
        parts, counts, events = [first], [1], [first.event]
        for sub in range(1, n, self._batch):
            m = min(self._batch, n - sub)
            events.append(self._own_eye.trace(seed, pass_index, sub=sub, samples=m))
            parts.append(self._sample(self._own_eye, seed, pass_index, sub, m, n, emission))
            counts.append(m)
            events.append(parts[-1].event)
        return MeanPending(parts, counts, events)
