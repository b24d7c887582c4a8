/* One (pixel, VRL) pair: the matrix entry Â_il and its variance ξ̂²_il (ALGORITHM.md Part B §5),
 * and the RGB estimate the gather sums. Shared by eval_matrix.cl and gather.cl, so that the
 * sample matrix and the render use the same estimator and the same K (§5, §15.8).
 *
 * A pixel's eye chain (trace_eye.cl) has nseg eye segments in media and maybe a surface end x_s.
 * Sample k (k < K_vv) takes one medium→medium sample on *every* segment and sums them (§4.1),
 * giving one iid estimate of the pair's whole vv contribution; likewise K_vs samples of the
 * medium→surface term at x_s (§4.2). Â = mean_vv + mean_vs, ξ̂² = xi2_vv + xi2_vs, on luminance
 * (§5, Mitsuba's luminance weights); the RGB estimate is the same mean in RGB.
 * Connections: shadow_transmittance from the VRL point (in the VRL's medium) to the eye point;
 * from x_s (offset to y's side, in the medium on that side) to y. A sample whose unoccluded
 * factor is 0 casts no shadow ray, nor does a connection inside a clear medium
 * (geometry/visibility.h); the others may be rouletted (VisBudget). Units: radiance W/(m² sr). */
#pragma once
#include "common/scene.h"
#include "common/rng.h"
#include "geometry/visibility.h"
#include "surface/bsdf.h"
#include "vrl/estimator.h"

typedef struct {
    float3 rgb;     /* the pair's RGB estimate (mean over samples, vv + vs) */
    float mean;     /* Â: luminance of rgb */
    float xi2;      /* ξ̂²: unbiased variance of the mean, on luminance (§5) */
} PairEstimate;

/* Russian roulette on a connection's visibility (issue 10). A connection whose unoccluded
 * contribution to the pixel, c = weight · luminance(f) / K, lies below tau × the mean c of the
 * pixel's connections so far (sum / n) casts its shadow ray with probability
 * q = c n / (tau · sum) and weighs the result by 1/q; otherwise it contributes 0. The decision
 * uses only unoccluded values and a fresh uniform, so E[V·1{ξ<q}/q] = V given everything else:
 * unbiased. It adds at most tau · (sum/n) · c of variance per connection, a share of about tau/n
 * of the pixel's squared estimate. tau = 0 (the sample matrix) traces every connection. `rays`
 * counts the traversal queries made. */
typedef struct {
    float tau;      /* roulette threshold relative to the running mean (0: off) */
    float weight;   /* the pair's weight in the pixel (W_C / w_rep), times 1/K */
    float sum;      /* Σ c of the pixel's connections so far */
    float n;        /* their number */
    int rays;       /* shadow-ray traversal queries cast */
} VisBudget;

ALWAYS_INLINE VisBudget vis_budget(float tau)
{
    VisBudget b;
    b.tau = tau;
    b.weight = 1.0f;
    b.sum = 0.0f;
    b.n = 0.0f;
    b.rays = 0;
    return b;
}

/* T_conn·V of a connection from `from` (in medium mf) to `to` (in medium mt) of unoccluded
 * contribution f and length dist, under the budget's roulette. */
ALWAYS_INLINE float3 pair_visibility(const Scene* s, float3 from, float3 to, int mf, int mt,
                                     float dist, float3 f, VisBudget* b, Rng* rng)
{
    float c = b->weight * luminance(f);
    float mean_tau = b->tau * b->sum;           /* tau · mean · n */
    b->sum += c;
    b->n += 1.0f;
    if (vis_clear_medium(s, mf, mt)) return vis_free_transmittance(s, mf, dist);
    float inv_q = 1.0f;
    if (c > 0.0f && c * (b->n - 1.0f) < mean_tau) {
        float q = c * (b->n - 1.0f) / mean_tau;
        if (rng_next(rng) >= q) return (float3)(0.0f);
        inv_q = 1.0f / q;
    }
    return shadow_transmittance_counted(s, from, to, mf, &b->rays) * inv_q;
}

ALWAYS_INLINE float3 pair_vv_sample(const Scene* s, Vrl vrl, Medium mv, __global const EyeSegment* segs,
                             int nseg, float h_min, VisBudget* b, Rng* rng)
{
    float3 sum = (float3)(0.0f);
    for (int k = 0; k < nseg; ++k) {
        EyeSegment seg = segs[k];
        Medium me = s->media[seg.medium];
        float3 x, y;
        float dist;
        float xi1 = rng_next(rng), xi2 = rng_next(rng);
        float3 f = vrl_vv_unoccluded_factor(vrl, mv, seg, me, h_min, xi1, xi2, &x, &y, &dist);
        if (f.x > 0.0f || f.y > 0.0f || f.z > 0.0f)
            sum += f * pair_visibility(s, y, x, vrl.medium, seg.medium, dist, f, b, rng);
    }
    return sum;
}

ALWAYS_INLINE float3 pair_vs_sample(const Scene* s, Vrl vrl, Medium mv, const EyeHit* eh, float h_min,
                                    VisBudget* b, Rng* rng)
{
    float3 y;
    float dist;
    float xi = rng_next(rng);
    /* f_s needs the direction to y, which the sampler picks: evaluate the diffuse lobe after it */
    float3 f = vrl_vs_unoccluded_factor(vrl, mv, *eh, (float3)(1.0f), h_min, xi, &y, &dist);
    if (!(f.x > 0.0f || f.y > 0.0f || f.z > 0.0f)) return (float3)(0.0f);
    float3 xs = (float3)(eh->px, eh->py, eh->pz), n = (float3)(eh->nx, eh->ny, eh->nz);
    float3 wo = (float3)(eh->wox, eh->woy, eh->woz);
    float3 wi = (y - xs) / dist;
    __global const Shape* sh = &s->shapes[eh->shape];
    float3 fs = diffuse_eval(&s->bsdfs[sh->bsdf], n, wi, wo);
    if (!(fs.x > 0.0f || fs.y > 0.0f || fs.z > 0.0f)) return (float3)(0.0f);
    int medium = medium_after(sh, n, wi, eh->medium);
    f *= fs;
    return f * pair_visibility(s, offset_ray(xs, n, wi), y, medium, vrl.medium, dist, f, b, rng);
}

/* Â, ξ̂² and the RGB estimate of pair (pixel's chain, vrl) from K_vv + K_vs fresh samples; weight
 * is the pair's weight in the pixel's sum (for the budget's roulette). */
ALWAYS_INLINE PairEstimate pair_estimate(const Scene* s, Vrl vrl, __global const EyeSegment* segs,
                                  const EyeHit* eh, int kvv, int kvs, float weight, VisBudget* b,
                                  Rng* rng)
{
    PairEstimate pe;
    Medium mv = s->media[vrl.medium];
    float h_min = vrl_h_min(s->info);
    float3 rgb = (float3)(0.0f);
    float xi2 = 0.0f;
    if (eh->nseg > 0) {
        b->weight = weight / (float)kvv;
        PairStats st = pair_stats_init();
        float3 acc = (float3)(0.0f);
        for (int k = 0; k < kvv; ++k) {
            float3 f = pair_vv_sample(s, vrl, mv, segs, eh->nseg, h_min, b, rng);
            acc += f;
            pair_stats_add(&st, luminance(f));
        }
        rgb += acc / (float)kvv;
        xi2 += pair_stats_xi2(st);
    }
    if (eh->shape >= 0) {
        b->weight = weight / (float)kvs;
        PairStats st = pair_stats_init();
        float3 acc = (float3)(0.0f);
        for (int k = 0; k < kvs; ++k) {
            float3 f = pair_vs_sample(s, vrl, mv, eh, h_min, b, rng);
            acc += f;
            pair_stats_add(&st, luminance(f));
        }
        rgb += acc / (float)kvs;
        xi2 += pair_stats_xi2(st);
    }
    pe.rgb = rgb;
    pe.mean = luminance(rgb);
    pe.xi2 = xi2;
    return pe;
}
