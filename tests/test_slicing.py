"""Unit tests of vrlcl.slicing (numpy only): slice count, coverage, invalid pixels, separation,
representative rows. Statistical tolerances are 5 standard errors measured from the samples."""
import time

import numpy as np
import pytest

from vrlcl.slicing import (RowSampler, auto_alpha_slices, build_slices, pick_representatives,
                           slice_features)


def random_hits(rng, P):
    pos = rng.random((P, 3))
    n = rng.normal(size=(P, 3))
    return pos, n / np.linalg.norm(n, axis=1, keepdims=True)


@pytest.mark.parametrize("target", [1, 2, 7, 100])
def test_number_of_slices_and_coverage(target):
    rng = np.random.default_rng(1)
    P = 64 * 64
    pos, nrm = random_hits(rng, P)
    valid = rng.random(P) < 0.8
    pos[~valid] = np.nan                               # what the eye pass gives for misses
    sid = build_slices(pos, nrm, valid, np.sqrt(3.0), target=target)
    assert sid.dtype == np.int32 and sid.shape == (P,)
    assert np.all(sid[~valid] == -1)                   # invalid → -1
    assert np.all(sid[valid] >= 0)                     # every valid pixel in exactly one slice
    assert sid.max() + 1 == target                     # distinct features: exactly the target
    assert np.all(np.bincount(sid[valid], minlength=target) > 0)   # no empty slice


def test_no_valid_pixel_and_identical_features():
    P = 100
    pos, nrm = np.zeros((P, 3)), np.tile([0.0, 0.0, 1.0], (P, 1))
    assert np.all(build_slices(pos, nrm, np.zeros(P, bool), 1.0) == -1)
    # all features identical: the largest diagonal is 0 at once, one slice
    assert np.all(build_slices(pos, nrm, np.ones(P, bool), 1.0, target=10) == 0)
    # two distinct features: two slices, then the diagonal is 0
    pos[:30, 0] = 1.0
    sid = build_slices(pos, nrm, np.ones(P, bool), 1.0, target=10)
    assert sid.max() == 1 and len(set(sid[:30])) == 1 and len(set(sid[30:])) == 1
    assert sid[0] != sid[30]


def test_separated_groups_never_share_a_slice():
    rng = np.random.default_rng(2)
    centres = np.array([[0, 0, 0], [10, 0, 0], [0, 10, 0], [0, 0, 10], [10, 10, 10.0]])
    group = rng.integers(0, len(centres), 5000)
    pos = centres[group] + rng.random((5000, 3))       # unit-size groups, gaps ≥ 9
    nrm = np.tile([0.0, 1.0, 0.0], (5000, 1))
    sid = build_slices(pos, nrm, np.ones(5000, bool), scene_diagonal=20.0, target=20)
    assert sid.max() + 1 == 20
    for s in range(20):
        assert len(set(group[sid == s])) == 1


def test_normals_split_coincident_positions():
    # the same small patch seen with two normals (a corner): τ·Δn dominates, two slices
    rng = np.random.default_rng(3)
    P = 2000
    pos = 0.01 * rng.random((P, 3))
    up = rng.random(P) < 0.5
    nrm = np.where(up[:, None], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0])
    sid = build_slices(pos, nrm, np.ones(P, bool), scene_diagonal=2.0, target=2)
    assert set(sid[up]) != set(sid[~up]) and len(set(sid[up])) == 1 and len(set(sid[~up])) == 1
    q = slice_features(pos, nrm, 2.0, 0.5)
    assert np.allclose(q[:, 3:], 2.0 / 8 * 0.5 * nrm)   # τ = diag/8 · curvature


def test_slicing_512_squared_is_fast():
    rng = np.random.default_rng(4)
    P = 512 * 512
    pos, nrm = random_hits(rng, P)
    valid = rng.random(P) < 0.9
    t = time.perf_counter()
    sid = build_slices(pos, nrm, valid, np.sqrt(3.0), target=100)
    elapsed = time.perf_counter() - t
    assert sid.max() + 1 == 100
    assert elapsed < 2.0, elapsed                      # ~0.2 s on the 2-core dev machine


def test_pick_representatives_counts_and_membership():
    rng = np.random.default_rng(5)
    sid = np.repeat(np.arange(6), [1, 2, 3, 130, 640, 1000]).astype(np.int32)
    sid = np.concatenate([sid, np.full(50, -1, np.int32)])
    rng.shuffle(sid)
    alpha = 64
    rows, row_slice, sizes = pick_representatives(sid, alpha, rng)
    assert rows.dtype == np.int32 and row_slice.dtype == np.int32
    assert sizes.tolist() == [1, 2, 3, 130, 640, 1000]
    expect = [1, 2, 2, 2, 10, 16]                      # max(2, round(P/α)) capped at P
    assert np.bincount(row_slice, minlength=6).tolist() == expect
    assert np.all(sid[rows] == row_slice)              # each row lies in its slice
    assert len(set(rows.tolist())) == rows.size        # without replacement
    assert np.all(np.diff(row_slice) >= 0)             # concatenated slice by slice
    for s in range(6):                                 # ascending inside a slice
        assert np.all(np.diff(rows[row_slice == s]) > 0)


def test_pick_representatives_is_uniform():
    """Every pixel, and every pair of pixels, of a slice is drawn equally often (uniform
    without replacement), whatever the slice's place in the layout."""
    rng = np.random.default_rng(6)
    sid = np.repeat([1, 0], [7, 40]).astype(np.int32)  # slice 0: 40 pixels, 4 rows
    sampler = RowSampler(sid)
    M = 20_000
    counts, pairs = np.zeros(47), np.zeros((47, 47))
    for _ in range(M):
        rows, rs, _ = sampler.pick(10, rng)
        r0 = rows[rs == 0]
        counts[r0] += 1
        pairs[np.ix_(r0, r0)] += 1
    p = 4 / 40
    se = np.sqrt(p * (1 - p) / M)
    assert np.all(np.abs(counts[7:] / M - p) < 5 * se)     # 5 standard errors
    q = 4 * 3 / (40 * 39)                                    # a given pair, both drawn
    off = pairs[7:, 7:][~np.eye(40, dtype=bool)] / M
    assert np.all(np.abs(off - q) < 5 * np.sqrt(q * (1 - q) / M))
    assert counts[:7].sum() == 0


def test_auto_alpha_and_slices_follow_the_rule():
    # matrix pairs 2x a gather pair, 6 clusters per pixel, N = 300, 65536 pixels
    alpha, S = auto_alpha_slices(65536, 300, 6.0, 2.0)
    assert np.isclose(alpha, 300 * 2.0 / (0.15 * 6.0))     # N_prep·ratio = 0.15·N_rend
    assert S == round(65536 / (alpha * 8))                   # 8 rows per slice
    n_prep, n_rend = 65536 * 300 / alpha, 65536 * 6.0
    assert np.isclose(n_prep * 2.0, 0.15 * n_rend)
    # explicit slices: α shrinks so that each slice keeps its 8 rows; explicit α is kept
    a2, S2 = auto_alpha_slices(65536, 300, 6.0, 2.0, slices=100)
    assert S2 == 100 and np.isclose(a2, 65536 / 800)
    a3, S3 = auto_alpha_slices(65536, 300, 6.0, 2.0, alpha=64.0)
    assert a3 == 64.0 and S3 == 128
    # tiny images: at least one slice, α at least 1
    assert auto_alpha_slices(10, 300, 5.0, 2.0)[1] == 1
    assert auto_alpha_slices(100, 10, 50.0, 0.5)[0] == 1.0
