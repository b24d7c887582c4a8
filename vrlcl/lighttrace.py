"""Stage: light tracing → VRLs (ALGORITHM.md Part B §2), host side of ``kernels/trace_lights.cl``.

The number of light paths N_p per pass is fixed for a render (A.5: a random N_p is only
consistent); :meth:`LightTracer.calibrate` picks it from a pilot pass so that a pass yields about
the requested number of VRLs.
"""
import logging

import numpy as np
import pyopencl as cl

from .cl.device import launch
from .cl.dtypes import VRL

log = logging.getLogger("vrlcl")
PILOT_SEED_OFFSET = 0x9E3779B9


class LightTracer:
    def __init__(self, dctx, dscene):
        self.dctx, self.dscene = dctx, dscene
        self.kernel = dctx.program("trace_lights.cl").kernel("trace_lights")
        self.max_vrls = 64          # per path; doubled (and the pass retraced) if a path overflows
        self._nonfinite = cl.Buffer(dctx.ctx, cl.mem_flags.READ_WRITE, 4)
        self.nonfinite_paths = 0
        self._bufs = (0, None, None)    # (slots, VRL buffer, counts buffer), kept between passes
        self.longest = 0                # most VRLs of one path in the last trace

    def _buffers(self, num_paths):
        slots = max(1, int(num_paths) * self.max_vrls)
        if self._bufs[0] != slots:
            ctx = self.dctx.ctx
            self._bufs = (slots, cl.Buffer(ctx, cl.mem_flags.READ_WRITE, slots * VRL.itemsize),
                          cl.Buffer(ctx, cl.mem_flags.READ_WRITE, max(1, num_paths) * 4))
        return self._bufs[1], self._bufs[2]

    def trace(self, seed, pass_index, num_paths):
        """Trace ``num_paths`` light paths of pass ``pass_index``; return the VRLs (numpy
        structured array of dtype VRL, powers already divided by ``num_paths``) in
        :func:`spatial_order`."""
        q = self.dctx.queue
        while True:
            n = int(num_paths) * self.max_vrls
            vbuf, cbuf = self._buffers(num_paths)
            cl.enqueue_fill_buffer(q, self._nonfinite, np.int32(0), 0, 4)
            launch(q, self.kernel, num_paths, *self.dscene.args(), np.uint32(seed),
                        np.uint32(pass_index), np.int32(num_paths), np.int32(self.max_vrls),
                        np.float32(1.0 / num_paths), vbuf, cbuf, self._nonfinite)
            counts = np.empty(num_paths, np.int32)
            cl.enqueue_copy(q, counts, cbuf)
            if counts.max(initial=0) < self.max_vrls:
                break
            self.max_vrls *= 2      # deterministic RNG: retracing gives the same paths, now whole
            log.debug("light paths overflowed; retracing with %d VRLs per path", self.max_vrls)
        self.longest = int(counts.max(initial=0))
        allv = np.empty(n, VRL)
        cl.enqueue_copy(q, allv, vbuf)
        nf = np.empty(1, np.int32)
        cl.enqueue_copy(q, nf, self._nonfinite)
        self.nonfinite_paths += int(nf[0])
        slots = (np.arange(self.max_vrls)[None, :] < counts[:, None]).reshape(-1)
        return spatial_order(allv[slots])

    def calibrate(self, seed, target_vrls, pilot_paths=2048):
        """N_p such that a pass gives about ``target_vrls`` VRLs, from a pilot pass. The VRL slots
        per path become the power of two at or above 1.5 × the pilot's longest path (at least 8),
        so that a pass allocates and reads back little more than its VRLs; a longer path later
        only costs that pass a retrace (same paths, more slots)."""
        v = self.trace(seed ^ PILOT_SEED_OFFSET, 0, pilot_paths)
        self.max_vrls = max(8, 1 << (self.longest + self.longest // 2 - 1).bit_length())
        per_path = len(v) / pilot_paths
        if per_path == 0:
            return 0
        return max(1, int(round(target_vrls / per_path)))


def spatial_order(vrls):
    """The VRLs sorted along a Morton curve of their midpoints (deterministic), so that groups of
    PAIR_LANES consecutive VRLs are compact for the near-field sweep (vrlcl/nearfield.py). The
    order changes which random numbers a VRL gets, not what a pass estimates."""
    if len(vrls) < 2:
        return vrls
    mid = np.stack([vrls[a] + 0.5 * vrls["length"] * vrls[d]
                    for a, d in (("sx", "dx"), ("sy", "dy"), ("sz", "dz"))], 1).astype(np.float64)
    lo, hi = mid.min(0), mid.max(0)
    q = np.clip(((mid - lo) / np.maximum(hi - lo, 1e-30) * 1023.0).astype(np.int64), 0, 1023)
    code = np.zeros(len(vrls), np.int64)
    for bit in range(10):
        for axis in range(3):
            code |= ((q[:, axis] >> bit) & 1) << (3 * bit + axis)
    return vrls[np.argsort(code, kind="stable")]
