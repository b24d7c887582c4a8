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
 * factor is 0 casts no shadow ray. Units: radiance W/(m² sr). */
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

ALWAYS_INLINE float3 pair_vv_sample(const Scene* s, Vrl vrl, Medium mv, __global const EyeSegment* segs,
                             int nseg, float h_min, Rng* rng)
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
            sum += f * shadow_transmittance(s, y, x, vrl.medium);
    }
    return sum;
}

ALWAYS_INLINE float3 pair_vs_sample(const Scene* s, Vrl vrl, Medium mv, const EyeHit* eh, float h_min, Rng* rng)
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
    return f * fs * shadow_transmittance(s, offset_ray(xs, n, wi), y, medium);
}

/* Â, ξ̂² and the RGB estimate of pair (pixel's chain, vrl) from K_vv + K_vs fresh samples. */
ALWAYS_INLINE PairEstimate pair_estimate(const Scene* s, Vrl vrl, __global const EyeSegment* segs,
                                  const EyeHit* eh, int kvv, int kvs, Rng* rng)
{
    PairEstimate pe;
    Medium mv = s->media[vrl.medium];
    float h_min = vrl_h_min(s->info);
    float3 rgb = (float3)(0.0f);
    float xi2 = 0.0f;
    if (eh->nseg > 0) {
        PairStats st = pair_stats_init();
        float3 acc = (float3)(0.0f);
        for (int k = 0; k < kvv; ++k) {
            float3 f = pair_vv_sample(s, vrl, mv, segs, eh->nseg, h_min, rng);
            acc += f;
            pair_stats_add(&st, luminance(f));
        }
        rgb += acc / (float)kvv;
        xi2 += pair_stats_xi2(st);
    }
    if (eh->shape >= 0) {
        PairStats st = pair_stats_init();
        float3 acc = (float3)(0.0f);
        for (int k = 0; k < kvs; ++k) {
            float3 f = pair_vs_sample(s, vrl, mv, eh, h_min, rng);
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
