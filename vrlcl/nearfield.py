"""The near field of clustered passes (issue 11; kernels/vrl/near.h): the VRLs within r mean free
paths of a pixel's eye chain are evaluated for it exactly, outside the clusters.

Per pass, :class:`NearField` holds the VRLs' geometry on the device (read by the sample matrix,
which reports each row's nearness, and by the gather) and launches ``kernels/near_tiles.cl``, which
marks per tile of NEAR_TILE × NEAR_TILE pixels the VRLs that may be near it, so that the gather's
sweep tests those only.
"""
import numpy as np
import pyopencl as cl

from .cl.device import launch, read_only_buffer
from .cl.dtypes import ENUMS, PAIR_LANES

TILE = ENUMS["NEAR_TILE"]


def near_geometry(vrls, sigma_t_max):
    """The VRLs' geometry for the near-field test (kernels/vrl/near.h), structure of arrays:
    (NEAR_ROWS, stride) float32, rows sx, sy, sz, dx, dy, dz, length, σt,max² of its medium,
    medium (as a float); stride = len(vrls) rounded up to PAIR_LANES (padding: medium -1, never
    near). ``sigma_t_max``: per medium index, the largest channel of its σt."""
    n = len(vrls)
    stride = max(PAIR_LANES, -(-n // PAIR_LANES) * PAIR_LANES)
    geo = np.zeros((ENUMS["NEAR_ROWS"], stride), np.float32)
    geo[8] = -1.0
    if n:
        for k, f in enumerate(("sx", "sy", "sz", "dx", "dy", "dz", "length")):
            geo[k, :n] = vrls[f]
        med = vrls["medium"]
        st = np.asarray(sigma_t_max, np.float64)[np.maximum(med, 0)]
        geo[7, :n] = np.where(med >= 0, st ** 2, 0.0)
        geo[8, :n] = med
    return geo, stride


class NearField:
    """One pass' near field on the device: ``set_vrls`` uploads the VRLs' geometry (``geometry``
    is then (buffer, stride) for the matrix), ``enqueue_tiles(r)`` marks the tiles' candidates
    and returns the kernel's event; ``gather_args()`` are then the gather kernel's near-field
    arguments."""

    def __init__(self, dctx, eye, sigma_t_max):
        self.dctx, self.eye = dctx, eye
        self.sigma_t_max = [float(s) for s in sigma_t_max]
        self.kernel = dctx.program("near_tiles.cl").kernel("near_tiles")
        self.tiles = (-(-eye.width // TILE)) * (-(-eye.height // TILE))
        self._none = cl.Buffer(dctx.ctx, cl.mem_flags.READ_ONLY, 4)
        self._mask, self._mask_words = None, 0
        self.radius, self.num_vrls, self.geometry = 0.0, 0, (self._none, 0)

    def set_vrls(self, vrls):
        geo, stride = near_geometry(vrls, self.sigma_t_max)
        self.num_vrls = len(vrls)
        self.geometry = (read_only_buffer(self.dctx.ctx, geo, np.float32), stride)
        self.radius = 0.0

    def enqueue_tiles(self, radius):
        """Launch the tile masks of the current VRLs for a near field of ``radius`` MFP > 0."""
        words = -(-self.num_vrls // 32)
        if words > self._mask_words:
            self._mask = cl.Buffer(self.dctx.ctx, cl.mem_flags.READ_WRITE, 4 * self.tiles * words)
            self._mask_words = words
        self.radius = float(radius)
        eye = self.eye
        return launch(self.dctx.queue, self.kernel, self.tiles, eye.segments, eye.hits,
                      np.int32(eye.max_segments), np.int32(eye.width), np.int32(eye.height),
                      self.geometry[0], np.int32(self.geometry[1]), np.int32(self.num_vrls),
                      np.float32(self.radius), self._mask)

    def gather_args(self):
        """near2, num_vrls, geometry, stride, mask, words, width for gather.cl (after
        enqueue_tiles; with no near field the gather takes its own)."""
        return (np.float32(self.radius) ** 2, np.int32(self.num_vrls), self.geometry[0],
                np.int32(self.geometry[1]), self._mask, np.int32(-(-self.num_vrls // 32)),
                np.int32(self.eye.width))

    def read_masks(self):
        """The last tile masks, (tiles, words) uint32 (for the tests)."""
        words = -(-self.num_vrls // 32)
        out = np.empty((self.tiles, max(words, 1)), np.uint32)
        if words:
            cl.enqueue_copy(self.dctx.queue, out, self._mask)
        return out[:, :words]
