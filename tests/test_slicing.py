"""Unit tests of vrlcl.slicing (numpy only): slice count, coverage, invalid pixels, separation,
representative rows. Statistical tolerances are 5 standard errors measured from the samples."""
import numpy as np
import pytest

from vrlcl.slicing import (RowSampler, build_slice_levels, build_slices, pick_representatives,
                           slice_features, slicing_candidates, slicing_cost)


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


def test_slicing_512_squared():
    """A full 512² film (timing is for benchmarks, not tested here)."""
    rng = np.random.default_rng(4)
    P = 512 * 512
    pos, nrm = random_hits(rng, P)
    valid = rng.random(P) < 0.9
    sid = build_slices(pos, nrm, valid, np.sqrt(3.0), target=100)
    assert sid.max() + 1 == 100
    assert np.all((sid >= 0) == valid)                 # every valid pixel sliced, no invalid one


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


def test_slice_levels_are_nested_and_match_build_slices():
    rng = np.random.default_rng(7)
    pos = rng.random((3000, 3))
    nrm = rng.normal(size=(3000, 3))
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    valid = rng.random(3000) > 0.1
    levels = build_slice_levels(pos, nrm, valid, np.sqrt(3.0), [1, 4, 16, 64])
    for t, sid in levels.items():
        assert np.array_equal(sid, build_slices(pos, nrm, valid, np.sqrt(3.0), target=t))
        assert sid.max() + 1 == t and np.all((sid >= 0) == valid)
    fine, coarse = levels[64], levels[16]
    for f in range(64):                                # every fine slice lies in one coarse slice
        assert np.unique(coarse[fine == f]).size == 1
    assert slicing_candidates(65536) == [1, 2, 4, 8, 16, 32, 64, 128]
    assert slicing_candidates(1000) == [1, 2, 4, 8] and slicing_candidates(10) == [1]


def test_slicing_cost_prefers_slices_that_separate_the_light():
    """Two halves of the image, each lit by its own family of VRLs: one slice must mix them
    (its clusters serve both halves), two slices do not. The model's c is lower for two, and
    lower still than for one slice whose matrix is as cheap."""
    rng = np.random.default_rng(8)
    P, N = 2000, 60
    half = np.arange(P) >= P // 2
    pos = np.stack([half + 0.01 * rng.random(P), rng.random(P), rng.random(P)], 1)
    nrm = np.tile([0.0, 0.0, 1.0], (P, 1))
    levels = build_slice_levels(pos, nrm, np.ones(P, bool), 2.0, [1, 2])
    assert np.array_equal(levels[2], half.astype(np.int32)) or np.array_equal(levels[2], 1 - half)
    rows, _, _ = RowSampler(levels[2]).pick(50.0, rng)
    fam = np.arange(N) % 2
    A = np.where(fam[None, :] == half[rows, None], 1.0, 0.0) * rng.lognormal(0, 0.5, (rows.size, N))
    xi2 = (0.2 * A) ** 2
    c1, k1 = slicing_cost(A, xi2, rows, levels[1], N, np.random.default_rng(1))
    c2, k2 = slicing_cost(A, xi2, rows, levels[2], N, np.random.default_rng(1))
    assert c2 < c1, (c1, c2)
    assert 1 <= k2 <= N and 1 <= k1 <= N
