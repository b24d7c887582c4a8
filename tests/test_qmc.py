"""The stratified samples of a pass (kernels/common/qmc.h): D's and R's n samples of a pixel in a
pass take randomised (0,2)-sequence points. Unbiasedness needs each sample, alone, uniform on its
whole domain (every pair, and the pairs jointly); stratification needs the n points of a pixel to
form a (0, m, 2)-net when n = 2^m. Both are tested here on the kernel's own output; the renders
that use them are tested against Mitsuba 3 in test_transport.py and test_allocation.py."""
import numpy as np
import pyopencl as cl
import pytest
from scipy import stats

from vrlcl.cl import DeviceContext

ALPHA = 1e-3


@pytest.fixture(scope="module")
def dev():
    d = DeviceContext()
    return d, d.program("tests/qmc_test.cl")


def points(dev, pixels, n, pair, identity=False, seed=11, pass_=3):
    """(pixels, n, 2) points and (pixels, n) permuted indices."""
    d, prg = dev
    pts = np.empty(pixels * n * 2, np.float32)
    idx = np.empty(pixels * n, np.uint32)
    bp = cl.Buffer(d.ctx, cl.mem_flags.WRITE_ONLY, pts.nbytes)
    bi = cl.Buffer(d.ctx, cl.mem_flags.WRITE_ONLY, idx.nbytes)
    prg.qmc_points(d.queue, (pixels * n,), None, np.uint32(seed), np.uint32(pass_), np.uint32(pair),
                   np.uint32(n), np.int32(1 if identity else 0), bp, bi)
    cl.enqueue_copy(d.queue, pts, bp)
    cl.enqueue_copy(d.queue, idx, bi)
    return pts.reshape(pixels, n, 2).astype(np.float64), idx.reshape(pixels, n)


@pytest.mark.parametrize("n", [1, 2, 3, 5, 8, 13, 16, 31, 64])
def test_the_index_permutation_is_a_permutation(dev, n):
    """A permutation of 0 … n − 1 for any n, and one that depends on the pixel's key: over
    pixels, where sample k lands is uniform on 0 … n − 1 for every k (χ², Bonferroni over k), so
    the strata of two pairs are paired at random, not in lockstep."""
    _, idx = points(dev, 4096, n, pair=1)
    assert np.array_equal(np.sort(idx, 1), np.broadcast_to(np.arange(n), idx.shape))
    if n > 1:
        p = [stats.chisquare(np.bincount(idx[:, k], minlength=n)).pvalue for k in range(n)]
        assert min(p) * n > ALPHA, min(p)


@pytest.mark.parametrize("m", range(7))
@pytest.mark.parametrize("identity", [True, False])
def test_a_pixels_points_form_a_net(dev, m, identity):
    """n = 2^m points: exactly one in every elementary box 2^-a × 2^-(m−a), a = 0 … m."""
    n = 1 << m
    pts, _ = points(dev, 64, n, pair=0 if identity else 2, identity=identity)
    assert pts.min() >= 0 and pts.max() < 1
    for a in range(m + 1):
        cell = np.floor(pts[..., 0] * (1 << a)).astype(int) * (1 << (m - a)) \
            + np.floor(pts[..., 1] * (1 << (m - a))).astype(int)
        assert np.array_equal(np.sort(cell, 1), np.broadcast_to(np.arange(n), cell.shape)), a


def _uniform_p(x, y, bins=8):
    obs = np.histogram2d(x, y, bins=bins, range=[[0, 1], [0, 1]])[0].ravel()
    return stats.chisquare(obs).pvalue


@pytest.mark.parametrize("n", [4, 16, 6])
def test_every_sample_alone_is_uniform(dev, n):
    """Over pixels (independent shifts), sample k's point is uniform on [0,1)² for every k, in
    the permuted pairs as in the camera's (χ² on 8 × 8 cells, Bonferroni over k and pairs)."""
    pixels = 1 << 14
    tests = []
    for pair, identity in ((0, True), (1, False)):
        pts, _ = points(dev, pixels, n, pair, identity)
        tests += [_uniform_p(pts[:, k, 0], pts[:, k, 1]) for k in range(n)]
    assert min(tests) * len(tests) > ALPHA, min(tests)


def test_the_pairs_of_one_sample_are_independent(dev):
    """A sample's numbers in two pairs are jointly uniform (what unbiasedness needs of a sample
    whose estimate multiplies functions of both): χ² of (camera x, light x) and (camera y,
    BSDF y) of the same sample over pixels, for every sample index."""
    pixels, n = 1 << 14, 8
    cam, _ = points(dev, pixels, n, 0, identity=True)
    nee, _ = points(dev, pixels, n, 1)
    bsdf, _ = points(dev, pixels, n, 2)
    tests = [_uniform_p(cam[:, k, 0], nee[:, k, 0]) for k in range(n)]
    tests += [_uniform_p(cam[:, k, 1], bsdf[:, k, 1]) for k in range(n)]
    assert min(tests) * len(tests) > ALPHA, min(tests)


def test_a_stratified_mean_beats_independent_samples(dev):
    """The point of it: the mean of a step function (a lamp's edge across the pixel) over a
    pixel's 16 points has a variance far below 1/16 of one sample's, and the same mean."""
    pts, _ = points(dev, 1 << 12, 16, pair=1)
    f = (pts[..., 0] + 0.37 * pts[..., 1] < 0.61).astype(float)      # an edge at a slant
    truth = 0.61 - 0.37 / 2
    est = f.mean(1)
    iid = truth * (1 - truth) / 16
    assert abs(est.mean() - truth) < 4 * np.sqrt(est.var() / len(est) + 1e-12)
    assert est.var() < iid / 4, (est.var(), iid)
