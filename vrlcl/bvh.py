"""Bounding volume hierarchy: a binned-SAH binary tree built level by level with vectorised numpy,
collapsed into an 8-wide BVH whose node tests are float8 SIMD on the device, with triangles in
blocks of 4 (float4 SIMD). The device layout is documented in ``kernels/geometry/bvh.h``; this
module is the only writer of it.

Build (``build_bvh``)
    1. Binary tree, one level at a time: every open node of the level is binned at once (up to
       ``NBINS`` bins per axis on the centroid bounds, fewer on levels of small nodes; bin boxes by
       ``np.minimum.at``; nodes over ``SAMPLE`` elements binned from a strided sample), the SAH
       cost of every split plane of every node is a prefix scan over the bins, and the elements
       are partitioned in place with cumulative sums (no sort, no per-primitive Python loop).
       Leaf costs count *blocks of 4* (``ceil(n/4)``), so the SAH prefers leaves that fill their
       blocks. A node becomes a leaf when ``n <= 4``, or when ``n <= LEAF_MAX`` and its leaf cost
       is no higher than the best split; nodes whose centroids coincide are split at the object
       median.
    2. Collapse to 8-wide, one wide level at a time: starting from the two children of a binary
       node, the inner child of largest surface area is replaced by its two children until there
       are 8 children or only leaves.
    3. Leaves are padded to whole blocks of 4 (padding slots have ``tri_index == -1`` and
       degenerate, zero-edge triangles that never hit).

Spheres are *not* in the BVH: scenes hold a handful of analytic spheres (a mirror ball, a glass
ball, a spherical light), which the device tests in a short linear loop after traversal
(``kernels/geometry/intersect.h``). A scene with many spheres should tessellate them.

Measured on this 2-core machine (PoCL): 20k triangles in 0.1 s, 1M in about 6-8 s (the
higher figure under load from other processes); ``vrlcl.experiments.geometry.benchmark_build``.

The winding of every triangle is kept (p0, e1 = p1 - p0, e2 = p2 - p0 in the original vertex
order), so the geometric normal cross(e1, e2) is the one of the input mesh.
"""
import logging
import time
from dataclasses import dataclass, field

import numpy as np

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
    d = np.maximum(hi - lo, 0.0)
    return 2.0 * (d[..., 0] * d[..., 1] + d[..., 1] * d[..., 2] + d[..., 2] * d[..., 0])


def _area3(lo, hi):
    """Surface area from per-component arrays (lists of 3), float32; empty boxes give 0."""
    dx = np.maximum(hi[0] - lo[0], 0.0)
    dy = np.maximum(hi[1] - lo[1], 0.0)
    dz = np.maximum(hi[2] - lo[2], 0.0)
    return 2.0 * (dx * dy + dy * dz + dz * dx)


def _blocks(n):
    return (n + (BLOCK - 1)) // BLOCK


def _build_binary(lo, hi, nbins=NBINS, leaf_max=LEAF_MAX, ct=COST_TRAVERSAL, sample=None, bin_div=2):
    """Binary binned-SAH tree over boxes (lo, hi) (N, 3) float32.

    Returns a dict of per-node arrays (node ids in creation order, root 0): ``lo``, ``hi`` (n, 3),
    ``left``, ``right`` (-1 for leaves), ``leaf_start``, ``leaf_count`` (into ``order``), and
    ``order`` (primitive ids, leaves contiguous in creation order)."""
    n_prim = len(lo)
    # active elements, grouped by node (contiguous, nodes in id order within the level);
    # per element: primitive id and box (rows lo x, y, z, hi x, y, z); centroid*2 = lo + hi
    idx = np.arange(n_prim, dtype=np.int32)
    box = np.ascontiguousarray(np.concatenate([lo.T, hi.T]).astype(np.float32))
    node_of = np.zeros(n_prim, dtype=np.int32)
    starts = np.zeros(1, dtype=np.int64)
    counts = np.array([n_prim], dtype=np.int64)
    base = 0
    rec = {k: [] for k in ("lo", "hi", "left", "right", "leaf_start", "leaf_count")}
    order, n_out = [], 0
    nlev = 0
    while len(counts):
        nlev += 1
        n_act = len(counts)
        m = len(idx)
        cen = box[0:3] + box[3:6]
        nbox = np.concatenate([np.minimum.reduceat(box[0:3], starts, axis=1),
                               np.maximum.reduceat(box[3:6], starts, axis=1)])   # (6, n_act)
        cmin = np.minimum.reduceat(cen, starts, axis=1)
        cmax = np.maximum.reduceat(cen, starts, axis=1)
        ext = (cmax - cmin).astype(np.float64)
        node_area = _area3(nbox[0:3].astype(np.float64), nbox[3:6].astype(np.float64))

        # bin every element on every axis (centroid bins). Bins per axis: NBINS, fewer when the
        # level's nodes are small (the per-bin work then stays proportional to the elements).
        # Large nodes are binned from a strided sample of about `sample` elements (counts
        # weighted by the stride); the partition below still bins every element.
        nb = int(min(nbins, max(4, m // (bin_div * n_act))))
        scale = np.where(ext > 0, nb * (1.0 - 1e-6) / np.where(ext > 0, ext, 1.0), 0.0).astype(np.float32)
        ncol = 3 * n_act                                   # bin table columns: (axis, node)
        nk = nb * ncol
        rank = np.arange(m) - starts[node_of]
        stride = np.maximum(1, counts // sample) if sample else np.ones_like(counts)
        if stride.max() > 1:
            sel_s = np.flatnonzero(rank % stride[node_of] == 0)
            s_node, s_cen, s_box = node_of[sel_s], cen[:, sel_s], box[:, sel_s]
            s_w = stride[s_node].astype(np.float64)
        else:
            s_node, s_cen, s_box, s_w = node_of, cen, box, None
        blo = np.full((3, nk), np.inf, dtype=np.float32)
        bhi = np.full((3, nk), -np.inf, dtype=np.float32)
        cnt = np.zeros(nk, dtype=np.float64)
        for a in range(3):
            b = ((s_cen[a] - cmin[a][s_node]) * scale[a][s_node]).astype(np.int32)
            np.clip(b, 0, nb - 1, out=b)
            key = b * ncol + (s_node + a * n_act)
            cnt += np.bincount(key, weights=s_w, minlength=nk)
            for c in range(3):
                np.minimum.at(blo[c], key, s_box[c])
                np.maximum.at(bhi[c], key, s_box[3 + c])
        cnt = cnt.reshape(nb, ncol)
        blo = blo.reshape(3, nb, ncol)
        bhi = bhi.reshape(3, nb, ncol)
        cl = np.cumsum(cnt, axis=0)
        nL = cl[:-1]
        nR = cl[-1:] - nL
        aL = _area3(np.minimum.accumulate(blo, axis=1)[:, :-1], np.maximum.accumulate(bhi, axis=1)[:, :-1])
        aR = _area3(np.minimum.accumulate(blo[:, ::-1], axis=1)[:, ::-1][:, 1:],
                    np.maximum.accumulate(bhi[:, ::-1], axis=1)[:, ::-1][:, 1:])
        cost = aL * _blocks(nL) + aR * _blocks(nR)
        cost[(nL == 0) | (nR == 0)] = np.inf                # (nb-1, 3 * n_act)
        flat = cost.reshape(nb - 1, 3, n_act).transpose(2, 1, 0).reshape(n_act, 3 * (nb - 1))
        best = np.argmin(flat, axis=1)
        best_cost = flat[np.arange(n_act), best]
        best_axis = best // (nb - 1)
        best_split = best % (nb - 1)

        leaf_cost = node_area * _blocks(counts)
        split_cost = ct * node_area + best_cost
        has_split = np.isfinite(best_cost)
        is_leaf = (counts <= BLOCK) | ((counts <= leaf_max) & ((leaf_cost <= split_cost) | ~has_split))
        median = ~is_leaf & ~has_split

        # partition elements of split nodes: right = bin on the best axis above the split bin
        # (object median where every centroid falls in one bin); stable within each side
        e_axis = best_axis[node_of]
        ar = np.arange(m)
        b = ((cen[e_axis, ar] - cmin[e_axis, node_of]) * scale[e_axis, node_of]).astype(np.int32)
        go_right = b > best_split[node_of]                  # (b is clipped to nb - 1 in effect)
        if median.any():
            med = median[node_of]
            go_right = np.where(med, rank >= (counts // 2)[node_of], go_right)
        n_right = np.bincount(node_of, weights=go_right, minlength=n_act).astype(np.int64)
        n_left = counts - n_right
        cr = np.cumsum(go_right) - go_right                 # rights before this element (global)
        rank_r = cr - cr[starts][node_of]
        pos = starts[node_of] + np.where(go_right, n_left[node_of] + rank_r, rank - rank_r)

        split = ~is_leaf
        n_split = int(split.sum())
        child_base = base + n_act
        j = np.cumsum(split) - 1
        left = np.where(split, child_base + 2 * j, -1)
        right = np.where(split, child_base + 2 * j + 1, -1)

        # leaves: emit their elements in node order
        leaf_elem = is_leaf[node_of]
        lstart = np.full(n_act, -1, dtype=np.int64)
        if is_leaf.any():
            lc = counts * is_leaf
            lstart[is_leaf] = n_out + (np.cumsum(lc) - lc)[is_leaf]
            order.append(idx[leaf_elem])        # grouped by node already
            n_out += int(lc.sum())
        rec["lo"].append(nbox[0:3].T); rec["hi"].append(nbox[3:6].T)
        rec["left"].append(left); rec["right"].append(right)
        rec["leaf_start"].append(lstart)
        rec["leaf_count"].append(np.where(is_leaf, counts, 0))

        # next level: the partitioned order without the leaves' elements
        if n_split == 0:
            break
        inv = np.empty(m, dtype=np.int64)
        inv[pos] = np.arange(m)
        sel = inv[~leaf_elem[inv]]
        idx = idx[sel]
        box = box[:, sel]
        cc = np.stack([n_left[split], n_right[split]], axis=1).ravel()
        counts = cc
        starts = np.cumsum(cc) - cc
        node_of = np.repeat(np.arange(len(cc), dtype=np.int32), cc)
        base = child_base
    out = {k: np.concatenate(v) for k, v in rec.items()}
    out["order"] = np.concatenate(order) if order else np.zeros(0, dtype=np.int64)
    out["levels"] = nlev
    return out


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
    lo = tri.min(axis=1)
    hi = tri.max(axis=1)
    bt = _build_binary(lo, hi, nbins=nbins, leaf_max=leaf_max, ct=cost_traversal, sample=sample)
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
    valid = tri_index >= 0
    v = np.zeros((num_blocks * BLOCK, 3, 3), dtype=np.float32)
    v[valid] = tri[tri_index[valid]]
    p0 = v[:, 0]
    e1 = np.where(valid[:, None], v[:, 1] - v[:, 0], 0.0).astype(np.float32)
    e2 = np.where(valid[:, None], v[:, 2] - v[:, 0], 0.0).astype(np.float32)
    comp = np.concatenate([p0, e1, e2], axis=1)          # (slots, 9)
    tris_out = np.ascontiguousarray(comp.reshape(num_blocks, BLOCK, 9).transpose(0, 2, 1)).ravel()

    # wide nodes
    w = len(slots)
    nodes = np.zeros((w, NODE_FLOATS), dtype=np.float32)
    occ = slots >= 0
    sl = np.maximum(slots, 0)
    blo = np.where(occ[..., None], bt["lo"][sl], EMPTY_LO).astype(np.float32)
    bhi = np.where(occ[..., None], bt["hi"][sl], EMPTY_HI).astype(np.float32)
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


def sah_cost(nodes, blo, bhi, is_leaf_slot, nblk, child, occ):
    """SAH cost of the wide tree relative to its root box: expected wide-node tests plus block
    tests per ray (a diagnostic for comparing builds)."""
    lo = np.where(occ[..., None], blo, np.inf).min(axis=(0, 1))
    hi = np.where(occ[..., None], bhi, -np.inf).max(axis=(0, 1))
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
