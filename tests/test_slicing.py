"""Unit tests of vrlcl.slicing (numpy only): slice count, coverage, invalid pixels, separation,
representative rows. Statistical tolerances are 5 standard errors measured from the samples."""
import time

import numpy as np
import pytest

from vrlcl.slicing import build_slices, fallback_rows, pick_representatives, slice_features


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
    assert np.array_equal(fallback_rows(row_slice), np.arange(rows.size))
    # optional rows for the pixels without a slice, marked -1, appended last
    rows2, rs2, _ = pick_representatives(sid, alpha, rng, fallback_alpha=10)
    assert np.sum(rs2 == -1) == 5 and np.all(sid[rows2[rs2 == -1]] == -1)
    assert np.all(rs2[-5:] == -1)


def test_pick_representatives_is_uniform():
    rng = np.random.default_rng(6)
    sid = np.zeros(40, np.int32)                       # one slice of 40 pixels, 4 rows
    M = 20_000
    counts = np.zeros(40)
    for _ in range(M):
        rows, _, _ = pick_representatives(sid, 10, rng)
        counts[rows] += 1
    p = 4 / 40
    se = np.sqrt(p * (1 - p) / M)
    assert np.all(np.abs(counts / M - p) < 5 * se)     # 5 standard errors
