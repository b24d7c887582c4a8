"""The gather's lanes across pixels (kernels/gather.cl, vrlcl/gather.py): its work-items, and its
image against an independent estimate of the same pairs, the sample matrix (eval_matrix.cl, one
pixel per work-item, lanes across VRLs)."""
from pathlib import Path

import numpy as np
import pyopencl as cl
import pytest
from scipy import stats

import vrlcl
from vrlcl.cl.device import read_only_buffer
from vrlcl.cl.dtypes import PAIR_LANES, STRUCTS
from vrlcl.gather import pixel_groups
from vrlcl.integrator import Renderer, Settings
from vrlcl.matrix import SampleMatrix
from vrlcl.nearfield import NearField

GLASS_MEDIUM = Path(__file__).resolve().parents[1] / "scenes" / "tests" / "glass-medium.xml"
LUMINANCE = np.array([0.212671, 0.715160, 0.072169])     # the kernels' (vrl/pair.h)


def test_pixel_groups_hold_every_pixel_once_with_the_pixels_of_one_list():
    rng = np.random.default_rng(5)
    lists = rng.integers(0, 7, 1000).astype(np.int32)
    lists[rng.random(1000) < 0.3] = 3
    groups = pixel_groups(lists)
    assert groups.dtype == np.int32 and groups.shape[1] == PAIR_LANES
    assert np.array_equal(np.sort(groups[groups >= 0]), np.arange(1000))
    for g in groups:
        px = g[g >= 0]
        assert len(px) >= 1 and np.array_equal(g[:len(px)], px)     # padding last
        assert len(set(lists[px])) == 1 and np.all(np.diff(px) > 0)   # one list, image order
    for lst in np.unique(lists):                                      # only a list's last is short
        sizes = [int((g >= 0).sum()) for g in groups if lists[g[0]] == lst]
        assert sum(sizes) == int((lists == lst).sum())
        assert all(s == PAIR_LANES for s in sizes[:-1])


def _chain_kinds(renderer, lists):
    """Per gather work-item of ``lists``: do its working lanes' chains differ (segment count,
    surface end)? The kernel evaluates alike and unlike groups differently."""
    hits = np.empty(renderer.eye.num_pixels, STRUCTS["EyeHit"])
    cl.enqueue_copy(renderer.dctx.queue, hits, renderer.eye.hits)
    work = (hits["nseg"] > 0) | (hits["shape"] >= 0)
    key = 2 * hits["nseg"] + (hits["shape"] >= 0)
    unlike = []
    for g in pixel_groups(lists):
        px = g[g >= 0]
        unlike.append(len(set(key[px[work[px]]])) > 1)
    return np.array(unlike)


def _paired_test(diff, alpha=0.01, image_se=None):
    """Per pixel, the passes' paired differences (passes, pixels) have mean 0: Student's t over
    the passes, Bonferroni over the pixels that vary; and their image mean, the same way, or
    within ``image_se`` standard errors (a skewed difference, whose mean over a few dozen passes
    lies below 0 more often than a t quantile allows)."""
    P = diff.shape[0]
    sd = diff.std(axis=0, ddof=1)
    live = sd > 0
    t = diff[:, live].mean(axis=0) / (sd[live] / np.sqrt(P))
    crit = stats.t.ppf(1 - alpha / (2 * live.sum()), P - 1)
    assert np.all(np.abs(t) < crit), (np.abs(t).max(), crit)
    img = diff.mean(axis=1)
    k = stats.t.ppf(1 - alpha / 2, P - 1) if image_se is None else image_se
    assert abs(img.mean()) < k * img.std(ddof=1) / np.sqrt(P)
    return live.sum()


def test_the_unclustered_gather_across_pixels_agrees_with_the_matrix():
    """glass-medium at 23 × 21 (the last group short), whose gather groups have alike chains and
    unlike ones (the sphere's edge): per pass, the luminance of the gather of every VRL with
    weight 1 (roulette on) and Σ_l Â_jl of the matrix of every pixel are independent estimates
    (other streams) of the same pixel value given the pass' VRLs and eye chains, so their paired
    difference has mean 0."""
    scene = vrlcl.load_scene(str(GLASS_MEDIUM))
    scene.camera.width, scene.camera.height = 23, 21
    r = Renderer(scene, Settings(method="unclustered", seed=2, vrls=48, components=("vrl",)))
    matrix = SampleMatrix(r.dctx, r.dscene, r.eye)
    near = NearField(r.dctx, r.eye, [m.sigma_t.max() for m in scene.media])
    npix = r.eye.num_pixels
    lists = r.gather.pixel_lists(np.zeros(npix, np.int32))
    diffs = []
    for p in range(40):
        vrls = r.lights.trace(2, p, r.num_paths)
        r.eye.trace(2, p)
        if p == 0:
            kinds = _chain_kinds(r, np.zeros(npix, np.int32))
            assert kinds.any() and not kinds.all()
        N = len(vrls)
        buf = read_only_buffer(r.dctx.ctx, vrls, vrls.dtype)
        img = r.gather.enqueue(buf, lists, np.array([0, N], np.int32), np.arange(N, dtype=np.int32),
                               np.ones(N, np.float32), 2, p, 1, 1, 0.5).result()
        near.set_vrls(vrls)
        A, _xi2, _near = matrix.evaluate(buf, N, np.arange(npix, dtype=np.int32), 2, p, 2, 2,
                                         near.geometry)
        diffs.append(img.reshape(npix, 3) @ LUMINANCE - A.astype(np.float64).sum(axis=1))
    assert _paired_test(np.array(diffs)) > npix // 4


@pytest.mark.parametrize("scene_path", [GLASS_MEDIUM])
def test_the_clustered_gather_with_its_near_field_agrees_with_the_matrix(scene_path):
    """As above, for the adaptive render's own passes with a near field: each pass' VRL image
    (clusters, defensive draws, near pairs; alike and unlike groups) against Σ_l Â_jl of a
    matrix of every pixel on streams of its own (pass index + 1000), given the same VRLs and eye
    chains. The clustered image is heavy-tailed: the skewness of the image-mean difference was
    2.7 over 320 such passes (8 seeds), whose mean was −0.6 standard errors from 0, so the
    image mean is held to the suite's 4 standard errors for clustered images."""
    scene = vrlcl.load_scene(str(scene_path))
    scene.camera.width = scene.camera.height = 24
    r = Renderer(scene, Settings(method="adaptive", seed=3, vrls=48, alpha=8, slices=8,
                                 near_field=1.0, components=("vrl",)))
    npix = r.eye.num_pixels
    diffs, near_pairs = [], 0

    def check(rr, st):
        nonlocal near_pairs
        if not diffs:
            kinds = _chain_kinds(rr, np.where(rr.slice_id >= 0, rr.slice_id, rr.num_slices))
            assert kinds.any() and not kinds.all()
        img = rr.last_pass_images["vrl"].reshape(npix, 3) @ LUMINANCE
        N = rr.near.num_vrls
        A, _xi2, _near = rr.matrix.evaluate(rr._vrl_buf, N, np.arange(npix, dtype=np.int32), 3,
                                            len(diffs) + 1000, 2, 2, rr.near.geometry)
        diffs.append(img - A.astype(np.float64).sum(axis=1))
        near_pairs += st.n_near

    r.run(passes=40, progress=False, callback=check)
    assert near_pairs > 0
    assert _paired_test(np.array(diffs), image_se=4.0) > npix // 4
