"""Bounding volume hierarchy: a binned-SAH binary tree built level by level (compiled with
numba), collapsed into an 8-wide BVH whose node tests are float8 SIMD on the device, with
triangles in blocks of 4 (float4 SIMD). The device layout is documented in
``kernels/geometry/bvh.h``; this module is the only writer of it.

Build (``build_bvh``)
    1. Binary tree, one level at a time (``_build_levels``): every node of the level is binned
       (up to ``NBINS`` bins per axis on the centroid bounds, fewer on levels of small nodes;
       nodes over ``SAMPLE`` elements binned from a strided sample), the SAH cost of every split
       plane is a sweep over the bins, and the elements are partitioned stably into the next
       level's array. Leaf costs count *blocks of 4* (``ceil(n/4)``), so the SAH prefers leaves
       that fill their blocks. A node becomes a leaf when ``n <= 4``, or when ``n <= LEAF_MAX``
       and its leaf cost is no higher than the best split; nodes whose centroids coincide are
       split at the object median. (The float32 arithmetic is that of the numpy builder this
       replaced, so the trees are the same bit for bit.)
    2. Collapse to 8-wide, one wide level at a time: starting from the two children of a binary
       node, the inner child of largest surface area is replaced by its two children until there
       are 8 children or only leaves.
    3. Leaves are padded to whole blocks of 4 (padding slots have ``tri_index == -1`` and
       degenerate, zero-edge triangles that never hit).

Spheres are *not* in the BVH: scenes hold a handful of analytic spheres (a mirror ball, a glass
ball, a spherical light), which the device tests in a short linear loop after traversal
(``kernels/geometry/intersect.h``). A scene with many spheres should tessellate them.

Measured on this 2-core machine: 20k triangles in 0.03-0.07 s, 1M in about 2 s (more under load
from other processes); ``vrlcl.experiments.geometry.benchmark_build``. The numba code compiles
once (about 5 s, cached on disk afterwards): ``warm_up``.

The winding of every triangle is kept (p0, e1 = p1 - p0, e2 = p2 - p0 in the original vertex
order), so the geometric normal cross(e1, e2) is the one of the input mesh.
"""
import logging
import time
from dataclasses import dataclass, field

import numpy as np
from numba import njit

log = logging.getLogger("vrlcl.bvh")

WIDTH = 8                # children per wide node (float8 node tests)
NODE_FLOATS = 64         # floats per wide node (256 bytes): see kernels/geometry/bvh.h
BLOCK = 4                # triangles per block
BLOCK_FLOATS = 36        # floats per block: p0, e1, e2 (x, y, z) x 4 lanes
LEAF_MAX = 16            # most triangles in one leaf (4 blocks); the encoding allows 32
NBINS = 16               # SAH bins per axis
STACK_SIZE = 64          # traversal stack entries on the device (BVH_STACK_SIZE in bvh.h)
COST_TRAVERSAL = 0.5     # SAH: one binary split's share of a wide node test, in block tests
SAMPLE = 1024            # nodes larger than this are binned from a strided sample of it
EMPTY_LO, EMPTY_HI = 1e30, -1e30   # box of an empty child slot: never hit


@dataclass
class Bvh:
    nodes: np.ndarray          # float32, num_nodes * 64 (child codes stored as int32 bits)
    tris: np.ndarray           # float32, num_blocks * 36
    tri_index: np.ndarray      # int32, num_blocks * 4: input triangle per slot, -1 = padding
    spheres: np.ndarray        # float32, S * 4: cx, cy, cz, r (r < 0: flipped normal)
    sphere_index: np.ndarray   # int32, S: input sphere per stored sphere (identity)
    num_nodes: int
    num_blocks: int
    max_stack: int             # worst-case traversal stack occupancy (warned if > STACK_SIZE - 8)
    build_seconds: float
    stats: dict = field(default_factory=dict)

    @property
    def num_slots(self):
        return self.num_blocks * BLOCK


def _area(lo, hi):
    """Surface areas of boxes (lo, hi) (..., 3); empty boxes give 0."""
    d = np.maximum(hi - lo, 0.0)
    return 2.0 * (d[..., 0] * d[..., 1] + d[..., 1] * d[..., 2] + d[..., 2] * d[..., 0])


def _blocks(n):
    """Blocks of 4 that n triangles fill."""
    return (n + (BLOCK - 1)) // BLOCK


@njit(cache=True)
def _build_levels(eb, eid, nxt_b, nxt_id, go_right, ranges, out_lo, out_hi, kids, leaves, order,
                  nbins, leaf_max, ct, sample, bin_div):
    """Fill the binary tree's arrays (see ``_build_binary``), one level at a time: bin every node
    of the level, pick its SAH split plane or make it a leaf, and partition its elements stably
    into the next level. eb (N, 6) float32 boxes (lo xyz, hi xyz) and eid (N,) primitive ids are
    the level's elements grouped by node, nodes in id order; nxt_b, nxt_id the next level's;
    go_right (N,) scratch; ranges (2, N, 2) (start, count) per node of this and the next level.
    Returns (nodes, levels)."""
    bins = np.empty((3, nbins, 6), np.float32)   # per (binned axis, bin): box lo xyz, hi xyz
    cnt = np.empty((3, nbins), np.int64)
    r_area = np.empty(nbins, np.float32)         # per plane: area and count of the right side
    r_cnt = np.empty(nbins, np.int64)
    run = np.empty(6, np.float32)                # running box of a sweep over the bins
    cmin, scale = np.empty(3, np.float32), np.empty(3, np.float32)
    ranges[0, 0, 0], ranges[0, 0, 1] = 0, len(eid)
    base, n_act, n_out, levels = 0, 1, 0, 0
    while n_act > 0:
        cur, nxt = ranges[levels % 2], ranges[(levels + 1) % 2]
        levels += 1
        m = 0
        for k in range(n_act):
            m += cur[k, 1]
        nb = min(nbins, max(4, m // (bin_div * n_act)))     # fewer bins on levels of small nodes
        child_base = base + n_act
        n_child, pos = 0, 0
        for k in range(n_act):
            node, s, n = base + k, cur[k, 0], cur[k, 1]
            # node box and bounds of the (doubled) centroids lo + hi, in registers
            lx = ly = lz = cx0 = cy0 = cz0 = np.float32(np.inf)
            hx = hy = hz = cx1 = cy1 = cz1 = np.float32(-np.inf)
            for i in range(s, s + n):
                lx, ly, lz = min(lx, eb[i, 0]), min(ly, eb[i, 1]), min(lz, eb[i, 2])
                hx, hy, hz = max(hx, eb[i, 3]), max(hy, eb[i, 4]), max(hz, eb[i, 5])
                x, y, z = eb[i, 0] + eb[i, 3], eb[i, 1] + eb[i, 4], eb[i, 2] + eb[i, 5]
                cx0, cy0, cz0 = min(cx0, x), min(cy0, y), min(cz0, z)
                cx1, cy1, cz1 = max(cx1, x), max(cy1, y), max(cz1, z)
            out_lo[node, 0], out_lo[node, 1], out_lo[node, 2] = lx, ly, lz
            out_hi[node, 0], out_hi[node, 1], out_hi[node, 2] = hx, hy, hz
            dx, dy, dz = (max(np.float64(hx) - lx, 0.0), max(np.float64(hy) - ly, 0.0),
                          max(np.float64(hz) - lz, 0.0))
            node_area = 2.0 * (dx * dy + dy * dz + dz * dx)
            cmin[0], cmin[1], cmin[2] = cx0, cy0, cz0
            scale[0], scale[1], scale[2] = (_bin_scale(nb, cx0, cx1), _bin_scale(nb, cy0, cy1),
                                            _bin_scale(nb, cz0, cz1))

            # SAH over centroid bins; nodes over `sample` elements binned from a strided sample
            best_cost, best_axis, best_split = np.inf, 0, 0
            if n > BLOCK:
                stride = max(1, n // sample) if sample > 0 else 1
                for a in range(3):
                    for j in range(nb):
                        cnt[a, j] = 0
                        for c in range(3):
                            bins[a, j, c], bins[a, j, 3 + c] = np.inf, -np.inf
                for i in range(s, s + n, stride):
                    for a in range(3):
                        j = min(max(int((eb[i, a] + eb[i, 3 + a] - cmin[a]) * scale[a]), 0), nb - 1)
                        cnt[a, j] += stride
                        for c in range(3):
                            bins[a, j, c] = min(bins[a, j, c], eb[i, c])
                            bins[a, j, 3 + c] = max(bins[a, j, 3 + c], eb[i, 3 + c])
                for a in range(3):
                    # sweep right to left for the right sides, then left to right over the planes
                    # (plane j: bins ..j left, j + 1.. right); first minimum: lowest axis, plane
                    nr = 0
                    for j in range(nb - 1, 0, -1):
                        nr += cnt[a, j]
                        r_area[j - 1], r_cnt[j - 1] = _grow(run, bins[a, j], j == nb - 1), nr
                    nl = 0
                    for j in range(nb - 1):
                        nl += cnt[a, j]
                        a_l = _grow(run, bins[a, j], j == 0)
                        if nl > 0 and r_cnt[j] > 0:
                            cost = (np.float64(a_l) * ((nl + BLOCK - 1) // BLOCK)
                                    + np.float64(r_area[j]) * ((r_cnt[j] + BLOCK - 1) // BLOCK))
                            if cost < best_cost:
                                best_cost, best_axis, best_split = cost, a, j

            # leaf (costs count blocks of 4), or split (at the object median if no plane separates)
            has_split = best_cost < np.inf
            leaf_cost = node_area * ((n + BLOCK - 1) // BLOCK)
            if n <= BLOCK or (n <= leaf_max and (not has_split
                                                 or leaf_cost <= ct * node_area + best_cost)):
                leaves[node, 0], leaves[node, 1] = n_out, n
                kids[node, 0], kids[node, 1] = -1, -1
                for i in range(s, s + n):
                    order[n_out] = eid[i]
                    n_out += 1
                continue
            n_left = 0
            a, c_a, s_a = best_axis, cmin[best_axis], scale[best_axis]
            for i in range(s, s + n):
                if has_split:
                    r = int((eb[i, a] + eb[i, 3 + a] - c_a) * s_a) > best_split
                else:
                    r = i - s >= n // 2
                go_right[i] = r
                n_left += not r
            # stable partition into the next level: the left child's elements, then the right's
            pl, pr = pos, pos + n_left
            for i in range(s, s + n):
                if go_right[i]:
                    t, pr = pr, pr + 1
                else:
                    t, pl = pl, pl + 1
                for c in range(6):
                    nxt_b[t, c] = eb[i, c]
                nxt_id[t] = eid[i]
            kids[node, 0], kids[node, 1] = child_base + n_child, child_base + n_child + 1
            leaves[node, 0], leaves[node, 1] = -1, 0
            nxt[n_child, 0], nxt[n_child, 1] = pos, n_left
            nxt[n_child + 1, 0], nxt[n_child + 1, 1] = pos + n_left, n - n_left
            n_child += 2
            pos += n
        eb, nxt_b = nxt_b, eb
        eid, nxt_id = nxt_id, eid
        base, n_act = child_base, n_child
    return base, levels


@njit(cache=True)
def _bin_scale(nb, c0, c1):
    """Bins per unit of centroid extent [c0, c1] for ``nb`` bins (0 where the extent is 0)."""
    ext = np.float64(c1 - c0)
    return np.float32(nb * (1.0 - 1e-6) / ext) if ext > 0 else np.float32(0)


@njit(cache=True)
def _grow(run, box, reset):
    """Grow the running box ``run`` (6,) by ``box`` (after resetting it to ``box`` if ``reset``);
    returns its surface area, in float32 arithmetic (as numpy on float32; empty: 0)."""
    for c in range(3):
        run[c] = box[c] if reset else min(run[c], box[c])
        run[3 + c] = box[3 + c] if reset else max(run[3 + c], box[3 + c])
    dx = max(run[3] - run[0], np.float32(0))
    dy = max(run[4] - run[1], np.float32(0))
    dz = max(run[5] - run[2], np.float32(0))
    return np.float32(2) * (dx * dy + dy * dz + dz * dx)


def _build_binary(tri, nbins=NBINS, leaf_max=LEAF_MAX, ct=COST_TRAVERSAL, sample=None, bin_div=2):
    """Binary binned-SAH tree over the boxes of triangles ``tri`` (N, 3, 3) float32 (built by
    ``_build_levels``).

    Returns a dict of per-node arrays (node ids in creation order, root 0): ``lo``, ``hi`` (n, 3),
    ``left``, ``right`` (-1 for leaves), ``leaf_start``, ``leaf_count`` (into ``order``), and
    ``order`` (primitive ids, leaves contiguous in creation order)."""
    n = len(tri)
    box = np.empty((n, 6), np.float32)                         # (tri.min(axis=1) is slower)
    np.minimum(np.minimum(tri[:, 0], tri[:, 1]), tri[:, 2], out=box[:, :3])
    np.maximum(np.maximum(tri[:, 0], tri[:, 1]), tri[:, 2], out=box[:, 3:])
    out_lo, out_hi = np.empty((2 * n, 3), np.float32), np.empty((2 * n, 3), np.float32)
    kids = np.empty((2 * n, 2), np.int64)                      # 2n - 1 nodes at most
    leaves = np.empty((2 * n, 2), np.int64)                    # (leaf_start, leaf_count)
    order = np.empty(n, np.int32)
    m, levels = _build_levels(box, np.arange(n, dtype=np.int32), np.empty_like(box),
                              np.empty(n, np.int32), np.empty(n, np.bool_),
                              np.empty((2, n, 2), np.int64), out_lo, out_hi, kids, leaves, order,
                              int(nbins), int(leaf_max), float(ct), int(sample or 0), int(bin_div))
    return {"lo": out_lo[:m], "hi": out_hi[:m], "left": kids[:m, 0], "right": kids[:m, 1],
            "leaf_start": leaves[:m, 0], "leaf_count": leaves[:m, 1], "order": order, "levels": levels}


def _collapse(bt):
    """Collapse the binary tree into 8-wide nodes. Returns (slots (W, 8) of binary node ids
    (-1 empty), child wide-node id per slot (-1 for leaves/empty), stack bound)."""
    left, right = bt["left"], bt["right"]
    area = _area(bt["lo"].astype(np.float64), bt["hi"].astype(np.float64))
    inner = left >= 0
    all_slots, all_child = [], []
    n_wide = 0
    # the root as a wide node: children = the root's two children, or the root itself if a leaf
    roots = np.array([0])
    depth_need = np.zeros(1, dtype=np.int64)   # stack entries pending above this node
    max_stack = 1
    while len(roots):
        w = len(roots)
        slots = np.full((w, WIDTH), -1, dtype=np.int64)
        r_inner = inner[roots]
        slots[:, 0] = np.where(r_inner, left[roots], roots)
        slots[:, 1] = np.where(r_inner, right[roots], -1)
        nfill = np.where(r_inner, 2, 1)
        rows = np.arange(w)
        for _ in range(WIDTH - 2):
            cand = np.where((slots >= 0) & inner[np.maximum(slots, 0)],
                            area[np.maximum(slots, 0)], -1.0)
            k = np.argmax(cand, axis=1)
            ok = cand[rows, k] >= 0
            if not ok.any():
                break
            r = rows[ok]
            x = slots[r, k[ok]]
            slots[r, k[ok]] = left[x]
            slots[r, nfill[r]] = right[x]
            nfill[r] += 1
        nchild = (slots >= 0).sum(axis=1)
        need = depth_need + nchild
        max_stack = max(max_stack, int(need.max()))
        is_in = (slots >= 0) & inner[np.maximum(slots, 0)]
        nin = is_in.sum()
        child = np.full((w, WIDTH), -1, dtype=np.int64)
        child[is_in] = n_wide + w + np.arange(nin)
        all_slots.append(slots)
        all_child.append(child)
        n_wide += w
        roots = slots[is_in]
        depth_need = np.repeat(need - 1, is_in.sum(axis=1))
    return np.concatenate(all_slots), np.concatenate(all_child), max_stack


def build_bvh(triangles, spheres=None, nbins=NBINS, leaf_max=LEAF_MAX, cost_traversal=COST_TRAVERSAL,
              sample=SAMPLE):
    """Build the device BVH over ``triangles`` (T, 3, 3) and keep ``spheres`` (S, 4) =
    (cx, cy, cz, r; r < 0 = flipped normal) for the linear sphere loop."""
    t0 = time.perf_counter()
    tri = np.ascontiguousarray(np.asarray(triangles, dtype=np.float32).reshape(-1, 3, 3))
    sph = np.asarray(spheres if spheres is not None else np.zeros((0, 4)), dtype=np.float32).reshape(-1, 4)
    n = len(tri)
    stats = {}
    if n == 0:
        nodes = np.zeros((1, NODE_FLOATS), dtype=np.float32)
        for a in range(3):
            nodes[0, 16 * a:16 * a + 8] = EMPTY_LO
            nodes[0, 16 * a + 8:16 * a + 16] = EMPTY_HI
        nodes[0, 48:56] = np.zeros(8, np.int32).view(np.float32)
        return Bvh(nodes.ravel(), np.zeros(BLOCK_FLOATS, np.float32), np.zeros(0, np.int32),
                   sph.ravel().copy(), np.arange(len(sph), dtype=np.int32), 1, 0, 1,
                   time.perf_counter() - t0, stats)
    bt = _build_binary(tri, nbins=nbins, leaf_max=leaf_max, ct=cost_traversal, sample=sample)
    t1 = time.perf_counter()
    slots, child, max_stack = _collapse(bt)
    if max_stack + WIDTH > STACK_SIZE:
        # a ray would have to hit every child box along a deep path to get there; the device
        # clamps the stack pointer (BVH_STACK_GUARD), so this is a warning, not an error
        log.warning("BVH worst-case traversal stack %d exceeds the device stack (%d - %d); "
                    "raise STACK_SIZE here and in kernels/geometry/bvh.h if hits go missing",
                    max_stack, STACK_SIZE, WIDTH)

    # leaves -> blocks of 4, in the order leaves appear in the wide nodes (depth-first-ish
    # locality: siblings' blocks are adjacent)
    is_leaf_slot = (slots >= 0) & (child < 0)
    leaf_nodes = slots[is_leaf_slot]
    lcount = bt["leaf_count"][leaf_nodes]
    lstart = bt["leaf_start"][leaf_nodes]
    nblk = _blocks(lcount)
    first_block = np.cumsum(nblk) - nblk
    num_blocks = int(nblk.sum())
    tri_index = np.full(num_blocks * BLOCK, -1, dtype=np.int64)
    tot = int(lcount.sum())
    within = np.arange(tot) - np.repeat(np.cumsum(lcount) - lcount, lcount)
    dst = np.repeat(first_block * BLOCK, lcount) + within
    src = np.repeat(lstart, lcount) + within
    tri_index[dst] = bt["order"][src]

    # triangle blocks: [p0x p0y p0z e1x e1y e1z e2x e2y e2z] x 4 lanes
    v = tri[np.maximum(tri_index, 0)]
    v[tri_index < 0] = 0.0
    blk = np.ascontiguousarray(v.reshape(num_blocks, BLOCK, 3, 3).transpose(0, 2, 3, 1))
    blk[:, 1:] -= blk[:, :1]                             # (block, p0 / e1 / e2, xyz, lane)
    tris_out = blk.ravel()

    # wide nodes
    w = len(slots)
    nodes = np.zeros((w, NODE_FLOATS), dtype=np.float32)
    occ = slots >= 0
    sl = np.maximum(slots, 0)
    blo, bhi = bt["lo"][sl], bt["hi"][sl]
    blo[~occ], bhi[~occ] = EMPTY_LO, EMPTY_HI
    for a in range(3):
        nodes[:, 16 * a:16 * a + 8] = blo[..., a]
        nodes[:, 16 * a + 8:16 * a + 16] = bhi[..., a]
    code = np.zeros((w, WIDTH), dtype=np.int64)
    code[child >= 0] = child[child >= 0]
    code[is_leaf_slot] = ~((first_block << 3) | (nblk - 1))
    nodes[:, 48:56] = code.astype(np.int32).view(np.float32)
    t2 = time.perf_counter()
    stats.update(binary_seconds=t1 - t0, collapse_seconds=t2 - t1, levels=bt["levels"],
                 leaves=len(leaf_nodes), fill=n / max(1, num_blocks * BLOCK),
                 sah=float(sah_cost(nodes, blo, bhi, is_leaf_slot, nblk, child, occ)))
    return Bvh(nodes.ravel(), tris_out, tri_index.astype(np.int32), sph.ravel().copy(),
               np.arange(len(sph), dtype=np.int32), w, num_blocks, max_stack,
               time.perf_counter() - t0, stats)


def warm_up():
    """Compile (or load from numba's cache) the builder's numba code on a tiny input; returns the
    seconds it took (about 5 s to compile on 2 cores, well under 1 s from the cache)."""
    t0 = time.perf_counter()
    build_bvh(np.random.default_rng(0).random((50, 3, 3)))
    return time.perf_counter() - t0


def sah_cost(nodes, blo, bhi, is_leaf_slot, nblk, child, occ):
    """SAH cost of the wide tree relative to its root box: expected wide-node tests plus block
    tests per ray (a diagnostic for comparing builds)."""
    lo, hi = blo[0][occ[0]].min(axis=0), bhi[0][occ[0]].max(axis=0)     # the root's children
    root = _area(lo, hi)
    if root <= 0:
        return 0.0
    a = _area(blo.astype(np.float64), bhi.astype(np.float64)) * occ
    inner = (a * (child >= 0)).sum()
    leaf = (a[is_leaf_slot] * nblk).sum()
    return (root + inner + leaf) / root


def flatten_nodes_debug(bvh):
    """(lo (W,8,3), hi (W,8,3), code (W,8) int32) views of the node array, for tests."""
    nd = bvh.nodes.reshape(-1, NODE_FLOATS)
    lo = np.stack([nd[:, 16 * a:16 * a + 8] for a in range(3)], axis=-1)
    hi = np.stack([nd[:, 16 * a + 8:16 * a + 16] for a in range(3)], axis=-1)
    return lo, hi, nd[:, 48:56].view(np.int32)
