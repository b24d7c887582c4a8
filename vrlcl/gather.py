"""Stage: the gather, host side of gather.cl: every pixel sums weight × F̂ over the CSR list of
its slice (a clustering's representatives, or every VRL with weight 1 when unclustered)."""
import numpy as np
import pyopencl as cl

from .cl.device import read_only_buffer
from .cl.dtypes import PAIR_LANES
from .stage import PixelStage


def pixel_groups(lists):
    """The gather's work-items: the pixels of each list in image order, PAIR_LANES at a time
    (one per lane), as a (groups, PAIR_LANES) int32 array padded with -1; the groups in the image
    order of their first pixels, so that a run of work-groups covers a region of the image, not
    one slice (slices can differ in cost many times over, and the cores take runs)."""
    lists = np.asarray(lists, np.int32).ravel()
    order = np.argsort(lists, kind="stable")
    run = np.r_[0, np.cumsum(lists[order][1:] != lists[order][:-1])]       # list run per pixel
    starts = np.flatnonzero(np.r_[True, np.diff(run) != 0])
    pos = np.arange(lists.size) - starts[run]                               # place within its run
    size = np.diff(np.r_[starts, lists.size])
    first_group = np.r_[0, np.cumsum(-(-size // PAIR_LANES))]
    groups = np.full((first_group[-1], PAIR_LANES), -1, np.int32)
    groups[first_group[run] + pos // PAIR_LANES, pos % PAIR_LANES] = order
    return groups[np.argsort(groups[:, 0], kind="stable")]


class PixelLists:
    """Each pixel's list in the gather, and its work-items (:func:`pixel_groups`), on the device;
    made once per render."""

    def __init__(self, ctx, lists):
        lists = np.asarray(lists, np.int32).ravel()
        groups = pixel_groups(lists)
        self.num_groups = len(groups)
        self.lists = read_only_buffer(ctx, lists, np.int32)
        self.groups = read_only_buffer(ctx, groups, np.int32)


class Gather(PixelStage):
    def __init__(self, dctx, dscene, eye):
        super().__init__(dctx, dscene, eye, "gather.cl", "gather",
                         options=(f"-DEYE_SEGMENTS={eye.max_segments}",))
        self._none = cl.Buffer(dctx.ctx, cl.mem_flags.READ_ONLY, 4)       # near field off

    def pixel_lists(self, lists):
        """:class:`PixelLists` of ``lists`` (one list index per pixel, image order)."""
        return PixelLists(self.dctx.ctx, lists)

    def enqueue(self, vrl_buf, pixel_lists, offsets, list_vrl, list_weight, seed, pass_index,
                kvv, kvs, rr_tau=0.0, near=None):
        """Launch the VRL image of one pass: a stage.Pending whose result() is (image (H, W, 3)
        float32, NaN/Inf pair count), whose ``work`` is the pairs evaluated and whose ``rays``
        the shadow rays cast. ``pixel_lists``: the list of each pixel, a :class:`PixelLists`
        (made once per render) or an array. ``rr_tau``: the visibility roulette's threshold
        (vrl/pair.h). ``near`` (clustered lists only): a nearfield.NearField whose tiles were
        enqueued; the pass' VRLs within its radius (mean free paths) of a pixel are evaluated for
        it exactly, and its list's draws of them count 0 (vrl/near.h)."""
        ctx, eye = self.dctx.ctx, self.eye
        if not isinstance(pixel_lists, PixelLists):
            pixel_lists = self.pixel_lists(pixel_lists)
        if near is None:
            near_args = (np.float32(0.0), np.int32(0), self._none, np.int32(0),
                         self._none, np.int32(0), np.int32(eye.width))
        else:
            near_args = near.gather_args()
        return self._launch(vrl_buf, eye.segments, eye.hits, np.int32(eye.max_segments),
                            np.int32(pixel_lists.num_groups), pixel_lists.groups,
                            pixel_lists.lists, read_only_buffer(ctx, offsets, np.int32),
                            read_only_buffer(ctx, list_vrl, np.int32),
                            read_only_buffer(ctx, list_weight, np.float32), np.uint32(seed),
                            np.uint32(pass_index), np.int32(kvv), np.int32(kvs),
                            np.float32(rr_tau), *near_args, items=pixel_lists.num_groups,
                            pixels_per_item=PAIR_LANES)

    def render(self, *args, **kwargs):
        """enqueue() and wait: (image, NaN/Inf pair count)."""
        return self.wait(self.enqueue(*args, **kwargs))
