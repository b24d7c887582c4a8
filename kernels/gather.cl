/* Stage: the gather (ALGORITHM.md Part B §12): every pixel sums its slice's representatives.
 *
 * Work-item = pixel. list = pixel_list[pixel] selects a CSR range [offsets[list],
 * offsets[list+1]) of (VRL index, weight W_C / w_rep) entries: a slice's clustering, the fallback
 * clustering, or (unclustered) every VRL with weight 1; the pixel takes them PAIR_LANES at a time
 * (vrl/pair.h pair_estimate_lanes). Output: rgb[3*pixel + c], the VRL term
 * L_j = Σ weight · F̂(j, rep) (W/(m² sr)), with fresh K_vv + K_vs samples per pair (§4.3).
 * Non-finite pair estimates are left out and counted in counts[0]; counts[1] += the pairs
 * evaluated (list entries of pixels with an eye segment in a medium or a surface end);
 * counts[2] += the shadow rays cast. rr_tau: the visibility roulette's threshold (vrl/pair.h
 * VisBudget; 0 = every connection traced), one budget per pixel over its list.
 * near2 > 0 (clustered passes with a near field, vrl/near.h): the list's entries whose VRL is near
 * the pixel count 0, and the pixel adds every near VRL of the pass' num_vrls with weight 1;
 * counts[1] counts both, counts[3] += the near pairs. near_geo: the VRLs' geometry for the test
 * (vrl/near.h), rows of near_stride floats; near_mask: per NEAR_TILE² tile of the width-wide
 * image, near_words words whose bits name the VRLs that may be near it (near_tiles.cl), the only
 * ones the sweep tests. near2 = 0: the list alone (unclustered lists hold every VRL already).
 * RNG stream (seed, pass | pixel, STREAM_GATHER, vrl): one pair per VRL and pixel either way. */
#include "vrl/near.h"
#include "vrl/pair.h"

#define STREAM_GATHER 4u

/* Σ weight · F̂ over the n ≤ PAIR_LANES pairs (idx, w) of pixel pix; idle lanes copy lane 0. */
ALWAYS_INLINE float3 gather_lanes(const Scene* s, __global const Vrl* vrls, int* idx, float* w, int n,
                                  __global const EyeSegment* segs, const EyeHit* eh, int kvv, int kvs,
                                  VisBudget* vb, uint seed, uint pass, int pix, __global int* counts)
{
    LaneI c;
    for (int i = 0; i < PAIR_LANES; ++i) {
        if (i >= n) {
            idx[i] = idx[0];
            w[i] = w[0];
        }
        c.a[i] = idx[i];
    }
    RngLanes rng = rng_lanes_init(seed, pass, (uint)pix, STREAM_GATHER, as_uint8(c.v));
    PairLanes pl = pair_estimate_lanes(s, vrls, idx, w, n, segs, eh, kvv, kvs, vb, &rng);
    float3 L = (float3)(0.0f);
    for (int i = 0; i < n; ++i) {
        float3 rgb = (float3)(pl.r.a[i], pl.g.a[i], pl.b.a[i]) * w[i];
        if (isfinite(rgb.x) && isfinite(rgb.y) && isfinite(rgb.z)) L += rgb;
        else atomic_inc(counts);
    }
    return L;
}

__kernel void gather(SCENE_ARGS, __global const Vrl* vrls, __global const EyeSegment* segs,
                     __global const EyeHit* hits, int max_seg, int num_pixels,
                     __global const int* pixel_list, __global const int* offsets,
                     __global const int* list_vrl, __global const float* list_weight,
                     uint seed, uint pass, int kvv, int kvs, float rr_tau, float near2,
                     int num_vrls, __global const float* near_geo, int near_stride,
                     __global const uint* near_mask, int near_words, int width,
                     __global float* rgb, __global int* counts)
{
    int pix = get_global_id(0);
    if (pix >= num_pixels) return;
    SCENE_INIT(s);
    EyeHit eh = hits[pix];
    float3 L = (float3)(0.0f);
    if (eh.nseg > 0 || eh.shape >= 0) {
        int list = pixel_list[pix];
        int a = offsets[list], m = offsets[list + 1] - a;
        __global const EyeSegment* mysegs = segs + (size_t)pix * max_seg;
        VisBudget vb = vis_budget(rr_tau);
        int idx[PAIR_LANES], cand[PAIR_LANES];
        float w[PAIR_LANES];
        int n = 0, pairs = 0, near = 0;
        LaneI nm;
/* queue one pair for the lanes; evaluate the queue when it is full */
#define TAKE(vrl_index, weight, is_near) do {                                                 \
            idx[n] = (vrl_index); w[n] = (weight); near += (is_near);                        \
            if (++n == PAIR_LANES) {                                                          \
                L += gather_lanes(&s, vrls, idx, w, n, mysegs, &eh, kvv, kvs, &vb, seed, pass,\
                                  pix, counts);                                               \
                pairs += n;                                                                   \
                n = 0;                                                                        \
            }                                                                                 \
        } while (0)
        /* the list's entries, tested PAIR_LANES at a time: the far ones (all when near2 = 0) */
        for (int j0 = 0; j0 < m; j0 += PAIR_LANES) {
            int c = m - j0 < PAIR_LANES ? m - j0 : PAIR_LANES;
            for (int i = 0; i < PAIR_LANES; ++i) cand[i] = list_vrl[a + j0 + (i < c ? i : 0)];
            nm.v = near2 > 0.0f ? near_lanes(near_geo, near_stride, cand, mysegs, &eh, near2)
                                : (lint)(0);
            for (int i = 0; i < c; ++i)
                if (!nm.a[i]) TAKE(cand[i], list_weight[a + j0 + i], 0);
        }
        /* the near VRLs, weight 1: the groups of PAIR_LANES VRLs that the pixel's tile may be
         * near, tested exactly */
        if (near2 > 0.0f) {
            int tile = (pix / width) / NEAR_TILE * ((width + NEAR_TILE - 1) / NEAR_TILE)
                       + (pix % width) / NEAR_TILE;
            __global const uint* tm = near_mask + (size_t)tile * near_words;
            for (int wd = 0; wd < near_words; ++wd) {
                uint bits = tm[wd];
                for (int l0 = wd * 32; bits != 0u; l0 += PAIR_LANES, bits >>= PAIR_LANES) {
                    if (!(bits & ((1u << PAIR_LANES) - 1u))) continue;
                    nm.v = nearness_of(near_load(near_geo, near_stride, l0), mysegs, &eh) < lane_f(near2);
                    for (int i = 0; i < PAIR_LANES; ++i)
                        if (nm.a[i] && l0 + i < num_vrls) TAKE(l0 + i, 1.0f, 1);
                }
            }
        }
#undef TAKE
        if (n > 0) {
            L += gather_lanes(&s, vrls, idx, w, n, mysegs, &eh, kvv, kvs, &vb, seed, pass, pix, counts);
            pairs += n;
        }
        if (pairs > 0) atomic_add(counts + 1, pairs);
        if (near > 0) atomic_add(counts + 3, near);
        if (vb.rays > 0) atomic_add(counts + 2, vb.rays);
    }
    rgb[3 * pix + 0] = L.x;
    rgb[3 * pix + 1] = L.y;
    rgb[3 * pix + 2] = L.z;
}
