"""Stage: the eye pass, host side of ``kernels/trace_eye.cl`` (ALGORITHM.md Part A.1).

Per pass every pixel gets one jittered camera ray followed through delta events; the eye segments
and chain ends stay on the device for the matrix and gather stages. A pixel-centre pass (no
jitter) gives the first surface hits from which the slices are built (§6).
"""
import numpy as np
import pyopencl as cl

from .cl.device import launch

from .cl.dtypes import EYE_HIT, EYE_SEGMENT

STREAM_CENTRE_PASS = 0xFFFFFFFF


class EyePass:
    """The device buffers of ``samples`` sets of eye chains (camera rays) of every pixel: the
    shared eye pass holds one, the direct layer's further samples several (:meth:`trace`'s
    ``samples``); sample j of pixel p is entry j·P + p of ``segments`` (times max_segments),
    ``hits`` and ``emitted``."""

    def __init__(self, dctx, dscene, max_segments=8, samples=1):
        self.dctx, self.dscene = dctx, dscene
        cam = dscene.camera
        self.width, self.height = int(cam["width"]), int(cam["height"])
        self.num_pixels = self.width * self.height
        self.max_segments = max_segments
        self.samples = int(samples)
        mf = cl.mem_flags
        n = self.num_pixels * self.samples
        self.camera = cl.Buffer(dctx.ctx, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=np.atleast_1d(cam))
        self.segments = cl.Buffer(dctx.ctx, mf.READ_WRITE, n * max_segments * EYE_SEGMENT.itemsize)
        self.hits = cl.Buffer(dctx.ctx, mf.READ_WRITE, n * EYE_HIT.itemsize)
        self.emitted = cl.Buffer(dctx.ctx, mf.READ_WRITE, n * 3 * 4)
        self.kernel = dctx.program("trace_eye.cl").kernel("trace_eye")
        self._counts = cl.Buffer(dctx.ctx, mf.READ_WRITE, 12)
        self.set_slices(np.zeros(self.num_pixels, np.int32))
        self._thinned = 0           # eye segments beyond max_segments (thinned), over all passes
        self._pending, self._last_counts = [], np.zeros(3, np.int32)   # counts not yet read
        self._rays = 0              # ray queries of every chain traced

    def set_slices(self, slice_id):
        """The slice of every pixel (-1: none), uploaded once per render: the eye pass counts
        the pixels without a slice that have gather work (they need the fallback)."""
        self.slice_of = cl.Buffer(self.dctx.ctx, cl.mem_flags.READ_ONLY | cl.mem_flags.COPY_HOST_PTR,
                                  hostbuf=np.ascontiguousarray(slice_id, np.int32))

    def trace(self, seed, pass_index, centre=False, sub=0, samples=1):
        """Enqueue the eye chains of one pass into the device buffers, in one launch; returns
        the kernel's event. :meth:`unsliced_work` waits for its counts. ``sub`` > 0 keys
        further, independent sets of camera rays of the same pass (the direct layer's samples):
        ``samples`` of them, keyed sub … sub + samples − 1 (at most the buffers' ``samples``)."""
        if not 1 <= samples <= self.samples:
            raise ValueError(f"EyePass: {samples} samples for buffers of {self.samples}")
        q = self.dctx.queue
        cl.enqueue_fill_buffer(q, self._counts, np.int32(0), 0, 12)
        ev = launch(q, self.kernel, self.num_pixels * samples, *self.dscene.args(), self.camera,
                    np.uint32(seed), np.uint32(STREAM_CENTRE_PASS if centre else pass_index),
                    np.uint32(sub), np.int32(samples), np.int32(1 if centre else 0),
                    np.int32(self.max_segments),
                    self.segments, self.hits, self.emitted, self.slice_of, self._counts)
        if len(self._pending) >= 32:        # read long-finished counts, so the list stays short
            self._collect()
        counts = np.zeros(3, np.int32)
        self._pending.append((cl.enqueue_copy(q, counts, self._counts, is_blocking=False), counts))
        self.event = ev
        return ev

    def _collect(self):
        for copy, counts in self._pending:
            copy.wait()
            self._thinned += int(counts[0])
            self._rays += int(counts[2])
            self._last_counts = counts
        self._pending = []
        return self._last_counts

    @property
    def thinned_segments(self):
        """Eye segments beyond max_segments, over all passes traced (waits for the last); a
        chain with more keeps a random max_segments of them, reweighted (trace_eye.cl)."""
        self._collect()
        return self._thinned

    @thinned_segments.setter
    def thinned_segments(self, value):
        self._collect()
        self._thinned = int(value)

    @property
    def rays(self):
        """Ray queries of every chain traced so far (waits for the last)."""
        self._collect()
        return self._rays

    def unsliced_work(self):
        """Pixels of the last pass without a slice that have gather work (waits for the pass)."""
        return int(self._collect()[1])

    def read_hits(self):
        h = np.empty(self.num_pixels, EYE_HIT)      # the first sample's
        cl.enqueue_copy(self.dctx.queue, h, self.hits)
        return h

    def read_first_segments(self):
        """(P,) EYE_SEGMENT: every pixel's first eye segment of the first sample (meaningful
        where its hit's nseg > 0), read without the others."""
        seg = np.empty(self.num_pixels, EYE_SEGMENT)
        size = EYE_SEGMENT.itemsize
        cl.enqueue_copy(self.dctx.queue, seg, self.segments, buffer_origin=(0, 0),
                        host_origin=(0, 0), region=(size, self.num_pixels),
                        buffer_pitches=(size * self.max_segments,), host_pitches=(size,))
        return seg

    def gather_mask(self):
        """(P,) bool: the pixels of this pass that the gather and the matrix evaluate, those
        with an eye segment in a medium or a surface end x_s (gather.cl's test); the others
        cost no pair evaluations."""
        h = self.read_hits()
        return (h["nseg"] > 0) | (h["shape"] >= 0)

    def read_emitted(self):
        """The emission term E of the first sample's chains, (H, W, 3) float32."""
        e = np.empty((self.height, self.width, 3), np.float32)
        cl.enqueue_copy(self.dctx.queue, e, self.emitted)
        return e

