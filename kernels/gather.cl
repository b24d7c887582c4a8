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
 * RNG stream (seed, pass | pixel, STREAM_GATHER, vrl). */
#include "vrl/pair.h"

#define STREAM_GATHER 4u

__kernel void gather(SCENE_ARGS, __global const Vrl* vrls, __global const EyeSegment* segs,
                     __global const EyeHit* hits, int max_seg, int num_pixels,
                     __global const int* pixel_list, __global const int* offsets,
                     __global const int* list_vrl, __global const float* list_weight,
                     uint seed, uint pass, int kvv, int kvs, float rr_tau, __global float* rgb,
                     __global int* counts)
{
    int pix = get_global_id(0);
    if (pix >= num_pixels) return;
    SCENE_INIT(s);
    EyeHit eh = hits[pix];
    float3 L = (float3)(0.0f);
    if (eh.nseg > 0 || eh.shape >= 0) {
        int list = pixel_list[pix];
        int a = offsets[list], b = offsets[list + 1];
        if (b > a) atomic_add(counts + 1, b - a);
        __global const EyeSegment* mysegs = segs + (size_t)pix * max_seg;
        VisBudget vb = vis_budget(rr_tau);
        for (int e = a; e < b; e += PAIR_LANES) {
            int n = b - e < PAIR_LANES ? b - e : PAIR_LANES;
            int idx[PAIR_LANES];
            float w[PAIR_LANES];
            LaneI c;
            for (int i = 0; i < PAIR_LANES; ++i) {
                int k = i < n ? e + i : e;
                idx[i] = list_vrl[k];
                w[i] = list_weight[k];
                c.a[i] = idx[i];
            }
            RngLanes rng = rng_lanes_init(seed, pass, (uint)pix, STREAM_GATHER, as_uint8(c.v));
            PairLanes pl = pair_estimate_lanes(&s, vrls, idx, w, n, mysegs, &eh, kvv, kvs, &vb, &rng);
            for (int i = 0; i < n; ++i) {
                float3 rgb = (float3)(pl.r.a[i], pl.g.a[i], pl.b.a[i]) * w[i];
                if (isfinite(rgb.x) && isfinite(rgb.y) && isfinite(rgb.z)) L += rgb;
                else atomic_inc(counts);
            }
        }
        if (vb.rays > 0) atomic_add(counts + 2, vb.rays);
    }
    rgb[3 * pix + 0] = L.x;
    rgb[3 * pix + 1] = L.y;
    rgb[3 * pix + 2] = L.z;
}
