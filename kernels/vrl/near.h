/* The near field of a pixel (issue 11; ALGORITHM.md C.2's heavy tails).
 *
 * A VRL that passes close to where a pixel's eye chain enters a medium (an eye segment's origin)
 * or to its surface end x_s can carry most of that pixel's light, while the slice's
 * representative rows, elsewhere, barely see it: the clustered draw then picks it rarely with a
 * weight ~W_C/w_l, and the pass' images are heavy-tailed. Such pairs are taken out of the
 * clusters and evaluated exactly, every pass, with weight 1: a pixel sums its near VRLs (a
 * deterministic set) plus the clustered estimate over the others, whose draws of a near VRL count
 * 0. Both parts are unbiased, so the sum is.
 *
 * nearness = (σt,max · d)², d the distance from VRL l's segment to the pixel's closest anchor in
 * the VRL's medium (its eye segments' origins, x_s), σt,max the largest channel of that medium's
 * σt (1/scene unit): d in mean free paths, squared; INFINITY when no anchor lies in the medium.
 * A pair is near when nearness < near2 = (near_field)².
 *
 * Input: geo, the pass' VRLs in structure-of-arrays layout (vrlcl/nearfield.py near_geometry):
 * rows of `stride` floats sx, sy, sz, dx, dy, dz, length, σt,max², medium (as a float).
 *
 * Lanes: PAIR_LANES VRLs against one pixel (nearness_lanes, nearness_of: the sample matrix's NEAR
 * output, which takes near pairs out of the clustering, and the gather's pixels whose batches are
 * their own), or one VRL against PAIR_LANES pixels (near_px: the gather's groups of alike chains).
 * The gather's two tests of a pair, its list entry and its sweep over the VRLs that
 * near_tiles.cl found may be near the pixels' tiles (a conservative filter, so that every near
 * pair is found), go through the same function on the same values with float contraction off,
 * so a pair gets the same answer in both: counted once, never twice. */
#pragma once
#include "common/lanes.h"
#include "common/scene.h"
#include "vrl/eyelanes.h"

/* Squared distance per lane from point p to the segments o + t·d, t ∈ [0, len]. */
ALWAYS_INLINE lfloat near_dist2(float3 p, LVec o, LVec d, lfloat len)
{
#pragma OPENCL FP_CONTRACT OFF
    lfloat rx = (lfloat)(p.x) - o.x, ry = (lfloat)(p.y) - o.y, rz = (lfloat)(p.z) - o.z;
    lfloat t = rx * d.x + ry * d.y + rz * d.z;
    t = lane_min(lane_max(t, lane_f(0.0f)), len);
    rx = rx - t * d.x;
    ry = ry - t * d.y;
    rz = rz - t * d.z;
    return rx * rx + ry * ry + rz * rz;
}

/* PAIR_LANES VRLs' near-field geometry: segment o + t·d, t ∈ [0, len]; σt,max²; medium. */
typedef struct { LVec o, d; lfloat len, st2, medium; } NearLanes;

/* The geometry of VRLs idx[i] (any indices) ... */
ALWAYS_INLINE NearLanes near_gather(__global const float* geo, int stride, const int* idx)
{
    LaneF f[9];
    for (int k = 0; k < 9; ++k)
        for (int i = 0; i < PAIR_LANES; ++i) f[k].a[i] = geo[k * stride + idx[i]];
    NearLanes v = {{f[0].v, f[1].v, f[2].v}, {f[3].v, f[4].v, f[5].v}, f[6].v, f[7].v, f[8].v};
    return v;
}

/* ... and of VRLs l0 … l0 + PAIR_LANES − 1 (the same values, loaded as vectors). */
ALWAYS_INLINE NearLanes near_load(__global const float* geo, int stride, int l0)
{
    __global const float* p = geo + l0;
    NearLanes v = {{vload8(0, p), vload8(0, p + stride), vload8(0, p + 2 * stride)},
                   {vload8(0, p + 3 * stride), vload8(0, p + 4 * stride), vload8(0, p + 5 * stride)},
                   vload8(0, p + 6 * stride), vload8(0, p + 7 * stride), vload8(0, p + 8 * stride)};
    return v;
}

/* The nearness of each lane's VRL to the pixel (segs, eh). */
ALWAYS_INLINE lfloat nearness_of(NearLanes v, __global const EyeSegment* segs, const EyeHit* eh)
{
#pragma OPENCL FP_CONTRACT OFF
    lfloat best = lane_f(INFINITY);
    for (int j = 0; j < eh->nseg; ++j) {
        EyeSegment sg = segs[j];
        lfloat d2 = near_dist2((float3)(sg.ox, sg.oy, sg.oz), v.o, v.d, v.len);
        best = lane_sel((v.medium == lane_f((float)sg.medium)) & (d2 < best), d2, best);
    }
    if (eh->shape >= 0 && eh->medium >= 0) {
        lfloat d2 = near_dist2((float3)(eh->px, eh->py, eh->pz), v.o, v.d, v.len);
        best = lane_sel((v.medium == lane_f((float)eh->medium)) & (d2 < best), d2, best);
    }
    return best * v.st2;
}

/* The nearness of VRL idx[i] to the pixel, per lane. */
ALWAYS_INLINE lfloat nearness_lanes(__global const float* geo, int stride, const int* idx,
                                    __global const EyeSegment* segs, const EyeHit* eh)
{
    return nearness_of(near_gather(geo, stride, idx), segs, eh);
}

/* ---- Lanes = pixels (the gather, gather.cl): one VRL against PAIR_LANES pixels' anchors ---------- */

/* Squared distance per lane from the points p to the segment o + t·d, t ∈ [0, len]. */
ALWAYS_INLINE lfloat near_dist2_px(LVec p, float3 o, float3 d, float len)
{
#pragma OPENCL FP_CONTRACT OFF
    lfloat rx = p.x - o.x, ry = p.y - o.y, rz = p.z - o.z;
    lfloat t = rx * d.x + ry * d.y + rz * d.z;
    t = lane_min(lane_max(t, lane_f(0.0f)), lane_f(len));
    rx = rx - t * d.x;
    ry = ry - t * d.y;
    rz = rz - t * d.z;
    return rx * rx + ry * ry + rz * rz;
}

/* Mask (-1 / 0) per lane: is VRL l (geometry geo, rows of `stride`) near the lane's pixel, whose
 * anchors are its chain's segment origins (seg[j].e where seg[j].on, in medium seg[j].medium) and
 * surface end (hit.xs where hit.on, in medium eh[i]->medium)? Both of the gather's tests of a
 * pair (its list entry and the sweep) call this with the same values, so they agree. */
ALWAYS_INLINE lint near_px(__global const float* geo, int stride, int l, const SegLanes* seg,
                           int nseg, const HitLanes* hit, int surface, const EyeHit* eh, float near2)
{
    float3 o = (float3)(geo[l], geo[stride + l], geo[2 * stride + l]);
    float3 d = (float3)(geo[3 * stride + l], geo[4 * stride + l], geo[5 * stride + l]);
    float len = geo[6 * stride + l], st2 = geo[7 * stride + l], medium = geo[8 * stride + l];
    lfloat best = lane_f(INFINITY);
    for (int j = 0; j < nseg; ++j) {
        LaneF m;
        for (int i = 0; i < PAIR_LANES; ++i) m.a[i] = (float)seg[j].medium[i];
        lfloat d2 = near_dist2_px(seg[j].e, o, d, len);
        best = lane_sel(seg[j].on & (m.v == lane_f(medium)) & (d2 < best), d2, best);
    }
    if (surface) {
        LaneF m;
        for (int i = 0; i < PAIR_LANES; ++i) m.a[i] = (float)eh[i].medium;
        lfloat d2 = near_dist2_px(hit->xs, o, d, len);
        best = lane_sel(hit->on & (m.v == lane_f(medium)) & (d2 < best), d2, best);
    }
    return best * st2 < lane_f(near2);
}
