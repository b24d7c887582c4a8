/* Stage: the sample matrix (ALGORITHM.md Part B §5, §7).
 *
 * Work-item g = i * num_vrls + l: VRL l < num_vrls against representative row i < num_rows,
 * whose pixel is rows[i] (a 1-D range: PoCL schedules it far better than a 2-D one); the row uses that pixel's eye chain of this pass. Outputs (row-major, R × N float32):
 * A[i*N + l] = Â_il (luminance, W/(m² sr)) and XI2[i*N + l] = ξ̂²_il. Non-finite entries are
 * written as 0 and counted in counts[0]; counts[1] += 1 per row whose pixel has an eye segment in a
 * medium or a surface end (the rows that cost pair evaluations); counts[2] += the shadow rays
 * cast (every connection traced: no roulette, so ξ̂² is the estimator's own).
 * RNG stream (seed, pass | pixel, STREAM_MATRIX, l). */
#include "vrl/pair.h"

#define STREAM_MATRIX 3u

__kernel void eval_matrix(SCENE_ARGS, __global const Vrl* vrls, int num_vrls,
                          __global const EyeSegment* segs, __global const EyeHit* hits, int max_seg,
                          __global const int* rows, int num_rows, uint seed, uint pass,
                          int kvv, int kvs, __global float* A, __global float* XI2,
                          __global int* counts)
{
    int g = get_global_id(0);
    if (g >= num_vrls * num_rows) return;
    int i = g / num_vrls, l = g - i * num_vrls;
    SCENE_INIT(s);
    int pix = rows[i];
    EyeHit eh = hits[pix];
    if (l == 0 && (eh.nseg > 0 || eh.shape >= 0)) atomic_inc(counts + 1);
    Rng rng = rng_init(seed, pass, (uint)pix, STREAM_MATRIX, (uint)l);
    VisBudget vb = vis_budget(0.0f);
    PairEstimate pe = pair_estimate(&s, vrls[l], segs + (size_t)pix * max_seg, &eh, kvv, kvs, 1.0f,
                                    &vb, &rng);
    if (vb.rays > 0) atomic_add(counts + 2, vb.rays);
    if (!(isfinite(pe.mean) && isfinite(pe.xi2))) {
        atomic_inc(counts);
        pe.mean = 0.0f;
        pe.xi2 = 0.0f;
    }
    A[(size_t)i * num_vrls + l] = pe.mean;
    XI2[(size_t)i * num_vrls + l] = pe.xi2;
}
