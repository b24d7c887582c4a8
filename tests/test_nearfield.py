"""The near field's tile filter (kernels/near_tiles.cl): the gather's sweep tests only the VRLs
that the tile masks name, so a near pair whose bit is missing would be counted neither in the
clusters nor in the near field, a bias. Every near pair, computed on the host in float64 from
the same eye chains and VRLs, must have its bit set, and the filter must leave most bits clear
(else it filters nothing)."""
from pathlib import Path

import numpy as np
import pyopencl as cl
import pytest

import vrlcl
from vrlcl.cl.dtypes import EYE_SEGMENT
from vrlcl.integrator import Renderer, Settings
from vrlcl.nearfield import TILE

SCENES = Path(__file__).resolve().parents[1] / "scenes"


def _host_nearness(r, vrls):
    """(P, N) float64: (σt,max · distance from VRL l's segment to pixel p's nearest anchor in
    the VRL's medium)², inf where no anchor is in it (vrl/near.h, in float64)."""
    eye = r.eye
    hits = eye.read_hits()
    segs = np.empty(eye.num_pixels * eye.max_segments, EYE_SEGMENT)
    cl.enqueue_copy(r.dctx.queue, segs, eye.segments)
    segs = segs.reshape(eye.num_pixels, eye.max_segments)
    o = np.stack([vrls["sx"], vrls["sy"], vrls["sz"]], 1).astype(np.float64)
    d = np.stack([vrls["dx"], vrls["dy"], vrls["dz"]], 1).astype(np.float64)
    length = vrls["length"].astype(np.float64)
    st2 = np.array([m.sigma_t.max() for m in r.scene.media], np.float64)[vrls["medium"]] ** 2
    best = np.full((eye.num_pixels, len(vrls)), np.inf)

    def anchor(p, medium, pix):                     # p (M, 3), medium (M,), pix (M,)
        rel = p[:, None, :] - o[None]
        t = np.clip(np.einsum("mnk,nk->mn", rel, d), 0.0, length[None])
        d2 = ((rel - t[..., None] * d[None]) ** 2).sum(-1) * st2[None]
        d2[medium[:, None] != vrls["medium"][None]] = np.inf
        np.minimum.at(best, pix, d2)

    for j in range(eye.max_segments):
        pix = np.nonzero(hits["nseg"] > j)[0]
        sg = segs[pix, j]
        anchor(np.stack([sg["ox"], sg["oy"], sg["oz"]], 1).astype(np.float64), sg["medium"], pix)
    pix = np.nonzero((hits["shape"] >= 0) & (hits["medium"] >= 0))[0]
    h = hits[pix]
    anchor(np.stack([h["px"], h["py"], h["pz"]], 1).astype(np.float64), h["medium"], pix)
    return best


@pytest.mark.parametrize("scene, size, radius", [("cornell-fog.xml", (40, 36), 0.25),
                                                 ("cornell-fog.xml", (24, 24), 2.0),
                                                 ("grapefruit-glass.xml", (24, 36), 3.0)])
def test_every_near_pair_is_in_its_tiles_mask(dctx, scene, size, radius):
    sc = vrlcl.load_scene(str(SCENES / scene))
    sc.camera.width, sc.camera.height = size
    r = Renderer(sc, Settings(method="adaptive", vrls=120, alpha=8, slices=4, near_field=radius,
                              components=("vrl",)), device=dctx)
    r.render_pass()
    vrls = r.last_vrls
    W, H = size
    masks = r.near.read_masks()
    bits = np.unpackbits(masks.view(np.uint8), axis=1, bitorder="little")[:, :len(vrls)].astype(bool)
    y, x = np.divmod(np.arange(W * H), W)
    tile = (y // TILE) * (-(-W // TILE)) + x // TILE
    near = _host_nearness(r, vrls) < radius ** 2
    assert near.sum() > 20                          # the test sees near pairs
    missed = near & ~bits[tile]
    assert not missed.any(), f"{missed.sum()} near pairs outside their tile's mask"
    # the gather found the same near pairs (up to float32 rounding at the threshold)
    assert abs(r.history[-1].n_near - near.sum()) <= max(3, 0.01 * near.sum())
    # and the filter filters: most (tile, VRL) bits stay clear where few pairs are near
    if radius < 1.0:
        assert bits.mean() < 0.5, bits.mean()
