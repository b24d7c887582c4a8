/* Next-event estimation helpers shared by the D (direct.cl) and R (residual.cl) stages.
 * ALGORITHM.md Part A.2 ("direct" and "residual" rows), A.4 (media and connections).
 *
 *   NeeLight nee_sample_light(const Scene* s, float3 x, Rng* rng)
 *       A point on an emitter, chosen by power (lights/emitters.h sample_emitter_point), seen from
 *       the shading point x: unit direction wi (x -> light), distance dist, and
 *       le_g = Le · G / pdf, the emitted radiance converted to a solid-angle estimate at x:
 *         area:  Le · cos_l / (dist² · pdf_area)   (cos_l = n_l·(−wi); one-sided: 0 from the back)
 *         point: I / (dist² · pdf_choice)
 *         directional: E / pdf_choice (wi against its direction; p beyond the scene)
 *         constant: L / (pdf_choice / 4π) (wi uniform on the sphere; p beyond the scene)
 *         envmap: L(wi) / pdf_sa (wi by the image, lights/emitters.h env_sample; p beyond)
 *       so that  ∫ f(wi) L_direct(wi) dω ≈ f(wi) · le_g · T_shadow  (unbiased for any f).
 *       Three uniform numbers are drawn from rng. It is nee_connect(nee_pick(rng), x): D picks
 *       the point first and the shading point after it (equi-angular sampling towards it).
 *   float3 nee_medium(s, x, d, medium, g, mis, rng, rays)
 *       f_p(d·wi) · le_g · T_shadow(x -> light) for a medium point x reached along propagation
 *       direction d; σs is NOT included (the caller's free-flight event weight or its own
 *       equi-angular weight carries σs).
 *   float3 nee_surface(s, shape, col, x, n, wo, medium, mis, rng, rays)
 *       f_s(wi, wo) · |n·wi| · le_g · T_shadow at a non-delta surface point x (its BSDF's
 *       parameters col there, surface/texture.h surf_color; geometric normal n, wo towards the
 *       viewer, `medium` the medium the path arrived in; a smooth plastic's diffuse lobe). The
 *       shadow ray starts at x offset to the side of wi, in the medium on that side (bsdf.h
 *       medium_after, Mitsuba's rule). Returns 0 for delta BSDFs (they cannot do
 *       NEE).
 *   EmitterSample nee_pick(s, rng) / NeeLight nee_connect(s, es, x): the two halves above;
 *   nee_pick_u(s, u0, u1, u2) and nee_surface_at(..., es) take the light point's uniforms, or the
 *   point, from the caller (D's stratified samples, common/qmc.h).
 *   A direction that leaves the scene sees the environment (lights/emitters.h
 *   env_radiance; its light-sampling pdf env_pdf_sa), as an area light's front side is seen.
 *   float nee_pdf_sa(s, e, x, y, n_y): the solid-angle pdf with which NEE at x picks point y
 *       (normal n_y) of area emitter e; nee_mis(a, b) = a²/(a² + b²) (Mitsuba's power heuristic).
 *   mis != 0 multiplies both by the power-heuristic weight nee_mis(pdf_light, pdf_dir) against
 *   the caller's phase / BSDF sampling (pdf_dir = f_p, resp. bsdf.h bsdf_pdf), for a caller that
 *   also counts, with the complementary weight, the light its sampled direction hits straight
 *   (R at v_k, k ≥ 2; D at x_s, direct.cl direct_bsdf_hit). Point lights (a delta) always get
 *   weight 1.
 * Shadow rays (geometry/visibility.h shadow_transmittance_counted) cross null interfaces and
 * multiply the transmittance of every medium crossed; any other surface blocks them. *rays +=
 * the ray queries they cast: one per traversal, each null crossing one more, none where the light
 * sample is 0 (the cost that vrlcl/allocation.py weighs samples by). Units: radiance
 * W/(m² sr) (le_g), f_p and f_s in 1/sr. */
#pragma once
#include "common/scene.h"
#include "common/rng.h"
#include "lights/emitters.h"
#include "geometry/visibility.h"
#include "surface/texture.h"
#include "vrl/media.h"

typedef struct {
    float3 p;        /* the light point */
    float3 wi;       /* unit direction from the shading point to p */
    float dist;      /* |p − x| */
    float3 le_g;     /* Le · G / pdf (see above); 0 when the sample carries nothing */
    float pdf_sa;    /* the sample's pdf per solid angle at x (0 for a point light: a delta) */
} NeeLight;

/* An emitter point from three uniforms: u0 chooses the emitter, (u1, u2) the point on it
 * (pdf_area = 0 when the scene has no emitter). nee_pick draws them from rng. */
inline EmitterSample nee_pick_u(const Scene* s, float u0, float u1, float u2)
{
    EmitterSample es;
    if (s->info.num_emitters <= 0) {
        es.p = es.n = es.le = (float3)(0.0f);
        es.pdf_area = 0.0f; es.emitter = -1; es.medium = NO_MEDIUM;
        return es;
    }
    return sample_emitter_point(s, u0, u1, u2);
}

inline EmitterSample nee_pick(const Scene* s, Rng* rng)
{
    float u0 = rng_next(rng), u1 = rng_next(rng), u2 = rng_next(rng);
    return nee_pick_u(s, u0, u1, u2);
}

/* The connection of shading point x to the emitter point es (see the top comment). */
inline NeeLight nee_connect(const Scene* s, EmitterSample es, float3 x)
{
    NeeLight nl;
    nl.le_g = (float3)(0.0f);
    nl.wi = (float3)(0.0f, 0.0f, 1.0f);
    nl.dist = 0.0f;
    nl.pdf_sa = 0.0f;
    nl.p = es.p;
    if (!(es.pdf_area > 0.0f)) return nl;
    __global const Emitter* em = &s->emitters[es.emitter];
    if (em->type == EMITTER_DIRECTIONAL) {
        /* from infinitely far along a: E / pdf_choice, no distance falloff; the shadow ray
         * ends beyond the bounding sphere (centre es.p, radius sqrt(area/π)) */
        nl.wi = -(float3)(em->ax, em->ay, em->az);
        nl.dist = length(x - es.p) + 2.0f * sqrt(em->area * INV_PI_F);
        nl.p = x + nl.dist * nl.wi;
        nl.le_g = es.le / es.pdf_area;
        return nl;
    }
    if (emitter_is_env(em->type)) {
        /* from the environment along es.n: L / pdf_sa, the shadow ray ends beyond the bound */
        nl.wi = es.n;
        nl.dist = length(x - es.p) + 2.0f * sqrt(em->area * INV_PI_F);
        nl.p = x + nl.dist * nl.wi;
        nl.le_g = es.le / es.pdf_area;
        nl.pdf_sa = es.pdf_area;
        return nl;
    }
    float3 v = es.p - x;
    float d2 = dot(v, v);
    if (!(d2 > 0.0f)) return nl;
    float dist = sqrt(d2);
    float3 wi = v / dist;
    nl.wi = wi;
    nl.dist = dist;
    if (emitter_is_delta(em->type)) {
        nl.le_g = es.le * (emitter_falloff(em, -wi) / (d2 * es.pdf_area));
    } else {
        float cos_l = -dot(es.n, wi);
        if (cos_l > 0.0f) {
            nl.le_g = es.le * (cos_l / (d2 * es.pdf_area));
            nl.pdf_sa = es.pdf_area * d2 / cos_l;
        }
    }
    return nl;
}

/* The pdf per solid angle with which nee_sample_light, called at x, picks the point y of area
 * emitter e whose emitting-side normal is n_y (0 when y faces away from x). Area emitters are
 * sampled uniformly by area after the choice by power (lights/emitters.h). */
inline float nee_pdf_sa(const Scene* s, int e, float3 x, float3 y, float3 n_y)
{
    __global const Emitter* em = &s->emitters[e];
    if (emitter_is_delta(em->type) || !(em->area > 0.0f)) return 0.0f;
    float pe = s->emitter_cdf[e] - (e > 0 ? s->emitter_cdf[e - 1] : 0.0f);
    float3 v = x - y;
    float d2 = dot(v, v);
    float c = dot(n_y, v) / sqrt(d2);
    return c > 0.0f ? (pe / em->area) * d2 / c : 0.0f;
}

/* Mitsuba 3's MIS weight (power heuristic) of a strategy with pdf a against one with pdf b. */
inline float nee_mis(float a, float b)
{
    float a2 = a * a, b2 = b * b;
    return a2 > 0.0f ? a2 / (a2 + b2) : 0.0f;
}

inline NeeLight nee_sample_light(const Scene* s, float3 x, Rng* rng)
{
    return nee_connect(s, nee_pick(s, rng), x);
}

inline int nee_nonzero(float3 c) { return c.x > 0.0f || c.y > 0.0f || c.z > 0.0f; }

inline float3 nee_medium(const Scene* s, float3 x, float3 d, int medium, float g, int mis, Rng* rng,
                         int* rays)
{
    NeeLight nl = nee_sample_light(s, x, rng);
    if (!nee_nonzero(nl.le_g)) return (float3)(0.0f);
    float fp = phase_eval(g, dot(d, nl.wi));
    /* the phase sampler's pdf: f_p (sample_hg is exact; isotropic below |g| = 1e-3) */
    float pdf_dir = fabs(g) < 1e-3f ? INV_4PI_F : fp;
    float w = (mis && nl.pdf_sa > 0.0f) ? nee_mis(nl.pdf_sa, pdf_dir) : 1.0f;
    return nl.le_g * (fp * w) * shadow_transmittance_counted(s, x, nl.p, medium, rays);
}

/* nee_surface with its light point given (es, from nee_pick or nee_pick_u). */
inline float3 nee_surface_at(const Scene* s, int shape, SurfColor col, float3 x, float3 n, float3 wo,
                             int medium, int mis, EmitterSample es, int* rays)
{
    __global const Shape* sh = &s->shapes[shape];
    __global const Bsdf* b = &s->bsdfs[sh->bsdf];
    NeeLight nl = nee_connect(s, es, x);
    if (bsdf_is_delta(b->type) || !nee_nonzero(nl.le_g)) return (float3)(0.0f);
    float3 f = bsdf_eval(b, col, n, nl.wi, wo);
    if (!nee_nonzero(f)) return (float3)(0.0f);
    float c = fabs(dot(n, nl.wi));
    float w = (mis && nl.pdf_sa > 0.0f) ? nee_mis(nl.pdf_sa, bsdf_pdf(b, n, nl.wi, wo)) : 1.0f;
    int m = medium_after(sh, n, nl.wi, medium);
    return f * (c * w) * nl.le_g * shadow_transmittance_counted(s, offset_ray(x, n, nl.wi), nl.p, m, rays);
}

inline float3 nee_surface(const Scene* s, int shape, SurfColor col, float3 x, float3 n, float3 wo,
                          int medium, int mis, Rng* rng, int* rays)
{
    EmitterSample es = nee_pick(s, rng);            /* always draw: fixed RNG use per vertex */
    return nee_surface_at(s, shape, col, x, n, wo, medium, mis, es, rays);
}
