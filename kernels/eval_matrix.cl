/* Stage: the sample matrix (ALGORITHM.md Part B §5, §7).
 *
 * Work-item g = i * chunks + c: the PAIR_LANES VRLs l = 8c … 8c + 7 (< num_vrls) against
 * representative row i < num_rows, whose pixel is rows[i], in lanes (vrl/pair.h; a 1-D range:
 * PoCL schedules it far better than a 2-D one); the row uses that pixel's eye chain of this
 * pass. Outputs (row-major, R × N float32):
 * A[i*N + l] = Â_il (luminance, W/(m² sr)) and XI2[i*N + l] = ξ̂²_il. Non-finite entries are
 * written as 0 and counted in counts[0]; counts[1] += 1 per row whose pixel has an eye segment in a
 * medium or a surface end (the rows that cost pair evaluations); counts[2] += the shadow rays
 * cast (every connection traced: no roulette, so ξ̂² is the estimator's own).
 * NEAR[i*N + l] = the pair's nearness (vrl/near.h: (σt,max · distance)² to the pixel's closest
 * anchor, INFINITY for none; near_geo: the VRLs' geometry for it, rows of near_stride floats);
 * the host takes the near pairs out of the clustering.
 * RNG stream (seed, pass | pixel, STREAM_MATRIX, l). */
#include "vrl/near.h"
#include "vrl/pair.h"

#define STREAM_MATRIX 3u

__kernel void eval_matrix(SCENE_ARGS, __global const Vrl* vrls, int num_vrls,
                          __global const EyeSegment* segs, __global const EyeHit* hits, int max_seg,
                          __global const int* rows, int num_rows, uint seed, uint pass,
                          int kvv, int kvs, __global float* A, __global float* XI2,
                          __global float* NEAR, __global const float* near_geo, int near_stride,
                          __global int* counts)
{
    int chunks = (num_vrls + PAIR_LANES - 1) / PAIR_LANES;
    int g = get_global_id(0);
    if (g >= chunks * num_rows) return;
    int i = g / chunks, l0 = (g - i * chunks) * PAIR_LANES;
    int n = num_vrls - l0 < PAIR_LANES ? num_vrls - l0 : PAIR_LANES;
    SCENE_INIT(s);
    int pix = rows[i];
    EyeHit eh = hits[pix];
    if (l0 == 0 && (eh.nseg > 0 || eh.shape >= 0)) atomic_inc(counts + 1);
    int idx[PAIR_LANES];
    float w[PAIR_LANES];
    LaneI c;
    for (int k = 0; k < PAIR_LANES; ++k) {
        idx[k] = l0 + (k < n ? k : 0);
        w[k] = 1.0f;
        c.a[k] = idx[k];
    }
    RngLanes rng = rng_lanes_init(seed, pass, (luint)((uint)pix), STREAM_MATRIX, as_uint8(c.v));
    VisBudget vb = vis_budget(0.0f);
    __global const EyeSegment* mysegs = segs + (size_t)pix * max_seg;
    PairLanes pl = pair_estimate_pixel(&s, vrls, idx, w, n, mysegs, &eh, kvv, kvs, &vb, &rng);
    if (vb.rays > 0) atomic_add(counts + 2, vb.rays);
    LaneF nr;
    nr.v = nearness_lanes(near_geo, near_stride, idx, mysegs, &eh);
    for (int k = 0; k < n; ++k) {
        float mean = pl.mean.a[k], xi2 = pl.xi2.a[k];
        if (!(isfinite(mean) && isfinite(xi2))) {
            atomic_inc(counts);
            mean = 0.0f;
            xi2 = 0.0f;
        }
        A[(size_t)i * num_vrls + l0 + k] = mean;
        XI2[(size_t)i * num_vrls + l0 + k] = xi2;
        NEAR[(size_t)i * num_vrls + l0 + k] = nr.a[k];
    }
}
