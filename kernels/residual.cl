/* Stage: R, the residual path tracer (ALGORITHM.md Part A.2, row "residual").
 *
 * R owns every path that E, D and V do not: with v1 the first non-delta vertex from the eye and v2
 * the next non-delta vertex (or the light), R takes the path when
 *   (a) v2 is a surface vertex reached from v1 by a straight connection (null interfaces allowed),
 *   (b) v1 and v2 are separated by at least one delta event (mirror, dielectric, a smooth
 *       plastic's coat: its lobe is chosen first at each of its vertices), whatever v2 is
 *       (a medium point: single scattering inside a refractive object; a surface; the light:
 *       caustics),
 * and leaves the others: v2 = the light joined straight (D's) and v2 = a medium point joined
 * straight (V's), except (c) v2 a medium point behind a non-delta surface v1 that the path
 * crosses (rough glass bounding a medium), which R takes: the VRL-to-surface estimator's 1/distance
 * term is heavy-tailed where light enters the medium right under x_s, BSDF sampling is not.
 *
 * One work-item per pixel, one path per pass:
 *  1. Eye chain (own jittered camera ray, own RNG stream): follow delta events as trace_eye.cl
 *     does; in each scattering medium draw a free-flight distance with the channel mixture
 *     (vrl/media.h ff_sample; weights ff_event_weight / ff_pass_weight; absorbing-only media are
 *     crossed with T). The first medium event, or else the first non-delta surface x_s, is v1.
 *     Emitters met on the chain are E's: not counted here.
 *  2. At v1: NO next-event estimation (that is D). Sample the phase function (medium) or the BSDF
 *     (surface) and trace on, with the flag `delta` = "a delta event happened since the last
 *     non-delta vertex" (cleared at every non-delta vertex; null interfaces leave it alone).
 *  3. Partition rules, applied at each event of the path after v1:
 *       - medium event while on the first connection (v1 -> v2) and !delta: the path is V's:
 *         DROP it (terminate, contribute nothing); unless v1 is a surface the path crossed (the
 *         transmission of a rough dielectric): V connects x_s only to VRL points on the viewer's
 *         side (vrl/pair.h lane_vs_unoccluded_factor), so such a v2 is R's, a v_k below;
 *       - emitter surface hit (one-sided, front), or the path leaves the scene towards the
 *         environment (constant or envmap):
 *           after a delta event since the last non-delta vertex: add β·Le (no other strategy
 *             can reach the light through a delta event);
 *           straight from v1: skip, the path is D's;
 *           straight from v_k, k ≥ 2: add β·Le·w_b, the power-heuristic MIS weight of the
 *             phase/BSDF direction pdf against v_k's light-sampling pdf (solid angle);
 *       - any other vertex v_k, k ≥ 2 (medium point, or non-delta surface): it is R's; do NEE
 *         there (lights/nee.h, weighted w_l = 1 − w_b for area lights, 1 for point lights),
 *         then sample the phase function / BSDF and go on.
 *     The straight v_k -> light paths (k ≥ 2) are thus shared by two strategies whose weights
 *     sum to 1 (as in Mitsuba's volpath; without MIS, NEE at medium points next to an area light
 *     has unbounded variance), every other R path is reached by exactly one. Nothing at or
 *     straight from v1 is counted: those are D's and V's.
 *  4. Depth (Mitsuba 3 volpath counting): every medium event and every non-null surface
 *     event (delta or not) is a vertex; null interfaces are not. With max_depth = M ≥ 0 a path
 *     contributes when its vertex count n (the light excluded) is ≤ M − 1: an emission hit
 *     after n vertices needs n < M, NEE at the n-th vertex needs n < M. M = −1: unlimited.
 *  5. Russian roulette after rr_depth vertices: q = min(max_c β_c, 0.95).
 * `samples` paths per pixel and pass are averaged. Output rgb[3·pixel + c] (W/(m² sr)); a
 * non-finite path is left out and counted in counts[0] (the mean still divides by `samples`);
 * counts[2] += the ray queries cast (closest hits, and NEE's as lights/nee.h counts them), the
 * cost that vrlcl/allocation.py weighs the layer's samples by.
 * RNG stream (seed, pass | pixel, STREAM_RESIDUAL, j) for path j < samples; the camera jitter and
 * the direction sampled at v1 are stratified over the pass' paths (common/qmc.h). Rays leaving the scene inside an unbounded
 * medium are cut at the scene's bounding sphere (A.4), as in the other stages. */
#include "common/scene.h"
#include "common/rng.h"
#include "common/qmc.h"
#include "common/camera.h"
#include "common/sampling.h"
#include "geometry/intersect.h"
#include "surface/texture.h"
#include "vrl/media.h"
#include "lights/nee.h"

#define STREAM_RESIDUAL 5u
#define RES_MAX_EVENTS 4096      /* hard stop on events per path (RR ends paths long before) */

inline int res_scatters(Medium m) { return m.sigma_s[0] > 0.0f || m.sigma_s[1] > 0.0f || m.sigma_s[2] > 0.0f; }

inline float3 res_sample_phase(Medium m, float3 d, float u1, float u2)
{
    return m.phase == PHASE_HG ? sample_hg(d, m.g, u1, u2) : sample_uniform_sphere(u1, u2);
}

/* Russian roulette; returns 0 when the path is terminated. */
inline int res_roulette(float3* beta, int vertices, int rr_depth, Rng* rng)
{
    if (vertices < rr_depth) return 1;
    float q = max3(*beta);
    q = q < 0.95f ? q : 0.95f;
    if (!(rng_next(rng) < q)) return 0;
    *beta /= q;
    return 1;
}

/* One residual path through pixel pix (see the top comment); strat: its stratified numbers
 * (common/qmc.h), the camera jitter (x, y) and v1's direction (z, w, with u3 from rng). */
inline float3 residual_path(const Scene* sp, Camera cam, int pix, float4 strat, Rng* rngp, int* rays)
{
    Scene s = *sp;
    Rng rng = *rngp;
    float jx = strat.x, jy = strat.y;
    float3 o = (float3)(cam.ox, cam.oy, cam.oz);
    float3 d = camera_ray_dir(&cam, pix, jx, jy);
    int medium = cam.medium;
    float3 beta = (float3)(1.0f), L = (float3)(0.0f);
    const int max_depth = s.info.max_depth < 0 ? 0x3fffffff : s.info.max_depth;
    const int rr_depth = s.info.rr_depth;
    int vertices = 0;        /* non-null scattering vertices so far (Mitsuba's depth) */
    int have_v1 = 0;         /* past v1 */
    int first_conn = 0;      /* on the connection v1 -> v2 */
    int delta = 0;           /* a delta event since the last non-delta vertex */
    int mis_vertex = 0;      /* the last non-delta vertex is a v_k, k >= 2 (not v1) */
    int through = 0;         /* v1 is a surface that the path crossed (rough glass's transmission) */
    float3 last_x = o;       /* that vertex ... */
    float last_pdf = 0.0f;   /* ... and the pdf per solid angle of the direction sampled there */

    for (int ev = 0; ev < RES_MAX_EVENTS; ++ev) {
        Hit hit;
        int found = scene_intersect(&s, o, d, INFINITY, &hit);
        ++*rays;
        float t_surf = found ? hit.t : (medium != NO_MEDIUM ? scene_exit_distance(&s, o, d) : 0.0f);
        if (!found && medium == NO_MEDIUM) {                         /* escaped */
            /* the environment, by the same rules as an emitter surface hit (below) */
            if (s.info.env >= 0 && have_v1 && (delta || mis_vertex))
                L += beta * env_radiance(&s, d) * (delta ? 1.0f : nee_mis(last_pdf, env_pdf_sa(&s, d)));
            break;
        }

        /* ---- medium: free flight (channel mixture) ---- */
        if (medium != NO_MEDIUM) {
            Medium m = s.media[medium];
            float3 st = medium_sigma_t(m);
            if (res_scatters(m)) {
                float xc = rng_next(&rng), xt = rng_next(&rng);   /* in this order (not as arguments) */
                float t = ff_sample(st, xc, xt);
                if (t < t_surf) {
                    /* a medium vertex */
                    if (have_v1 && first_conn && !delta && !through) break;   /* straight v2: V's */
                    beta *= ff_event_weight(st, medium_sigma_s(m), t);
                    float3 x = o + t * d;
                    if (++vertices >= max_depth) break;
                    float g = medium_g(m);
                    if (have_v1) {                                   /* v_k, k >= 2: NEE */
                        L += beta * nee_medium(&s, x, d, medium, g, 1, &rng, rays);
                    }
                    mis_vertex = have_v1;
                    first_conn = !have_v1;                           /* v1 here: v1 -> v2 next */
                    have_v1 = 1;
                    delta = 0;
                    float u1 = mis_vertex ? rng_next(&rng) : strat.z;    /* v1: stratified */
                    float u2 = mis_vertex ? rng_next(&rng) : strat.w;
                    float3 d_new = res_sample_phase(m, d, u1, u2);
                    /* the pdf of res_sample_phase (sample_hg draws isotropically for |g| < 1e-3) */
                    last_pdf = fabs(g) < 1e-3f ? INV_4PI_F : phase_eval(g, dot(d, d_new));
                    last_x = x;
                    o = x;
                    d = d_new;
                    if (!res_roulette(&beta, vertices, rr_depth, &rng)) break;
                    continue;
                }
                beta *= ff_pass_weight(st, t_surf);
            } else {
                beta *= hom_transmittance(st, t_surf);
            }
        }
        if (!found) break;                                           /* cut at the bound */

        /* ---- surface ---- */
        __global const Shape* sh = &s.shapes[hit.shape];
        __global const Bsdf* b = &s.bsdfs[sh->bsdf];
        float3 x = o + hit.t * d;
        if (have_v1 && (delta || mis_vertex) && sh->emitter >= 0 && dot(hit.n, d) < 0.0f) {
            /* after a delta event: only this strategy reaches the light (weight 1); straight
             * from v_k, k >= 2: MIS against that vertex's NEE; straight from v1: D's (skipped) */
            __global const Emitter* em = &s.emitters[sh->emitter];
            float w = delta ? 1.0f : nee_mis(last_pdf, nee_pdf_sa(&s, sh->emitter, last_x, x, hit.n));
            L += beta * (float3)(em->radiance[0], em->radiance[1], em->radiance[2]) * w;
        }
        SurfColor c = surf_color(&s, b, hit.shape, hit.prim, x);
        float3 d_spec, w_lobe;                  /* smooth plastic: its lobe first */
        int spec = b->type == BSDF_PLASTIC
            && plastic_lobe(b, c, hit.n, d, rng_next(&rng), &d_spec, &w_lobe);
        if (b->type == BSDF_PLASTIC) {
            beta *= w_lobe;
            if (!(max3(beta) > 0.0f)) break;
        }
        if (spec) {                             /* a delta event, as a mirror's */
            medium = medium_after(sh, hit.n, d_spec, medium);
            o = offset_ray(x, hit.n, d_spec);
            d = d_spec;
            delta = 1;
            if (++vertices >= max_depth) break;
            if (!res_roulette(&beta, vertices, rr_depth, &rng)) break;
            continue;
        }
        if (bsdf_is_delta(b->type)) {
            if (!surface_continue(sh, b, c, hit.n, x, 1, &rng, &o, &d, &beta, &medium)) break;
            if (b->type != BSDF_NULL) {
                delta = 1;
                if (++vertices >= max_depth) break;
                if (!res_roulette(&beta, vertices, rr_depth, &rng)) break;
            }
            continue;
        }
        /* a non-delta surface vertex: x_s (= v1) or v_k, k >= 2 */
        if (++vertices >= max_depth) break;
        float3 wo = -d;
        if (have_v1) {
            L += beta * nee_surface(&s, hit.shape, c, x, hit.n, wo, medium, 1, &rng, rays);
        }
        mis_vertex = have_v1;
        first_conn = !have_v1;
        delta = 0;
        float3 ub;
        ub.x = have_v1 ? rng_next(&rng) : strat.z;
        ub.y = have_v1 ? rng_next(&rng) : strat.w;
        ub.z = bsdf_wants_u3(b) ? rng_next(&rng) : 0.0f;
        int at_v1 = !have_v1;
        have_v1 = 1;
        if (!surface_continue_u(sh, b, c, hit.n, x, 1, ub, &o, &d, &beta, &medium)) break;
        through = at_v1 && dot(hit.n, d) * dot(hit.n, wo) < 0.0f;
        last_pdf = bsdf_pdf(b, hit.n, d, wo);                         /* bsdf_sample's pdf */
        last_x = x;
        if (!res_roulette(&beta, vertices, rr_depth, &rng)) break;
    }
    *rngp = rng;
    return L;
}

__kernel void residual(SCENE_ARGS, __global const Camera* cam_in, uint seed, uint pass, int samples,
                       __global float* rgb, __global int* counts)
{
    int pix = get_global_id(0);
    SCENE_INIT(s);
    Camera cam = *cam_in;
    if (pix >= cam.width * cam.height) return;
    float3 L = (float3)(0.0f);
    int bad = 0, rays = 0;
    QmcPair q_cam = qmc_pair(seed, pass, (uint)pix, QMC_R_CAMERA, (uint)samples);
    QmcPair q_v1 = qmc_pair(seed, pass, (uint)pix, QMC_R_V1, (uint)samples);
    for (int j = 0; j < samples; ++j) {
        Rng rng = rng_init(seed, pass, (uint)pix, STREAM_RESIDUAL, (uint)j);
        float2 jit = qmc_sample(q_cam, (uint)j, 1), u = qmc_sample(q_v1, (uint)j, 0);
        float3 c = residual_path(&s, cam, pix, (float4)(jit.x, jit.y, u.x, u.y), &rng, &rays);
        if (isfinite(c.x) && isfinite(c.y) && isfinite(c.z)) L += c; else ++bad;
    }
    L /= (float)(samples > 0 ? samples : 1);
    if (bad) atomic_add(counts, bad);
    if (rays > 0) atomic_add(counts + 2, rays);
    rgb[3 * pix + 0] = L.x;
    rgb[3 * pix + 1] = L.y;
    rgb[3 * pix + 2] = L.z;
}
