/* Stage: light tracing -> Virtual Ray Lights (ALGORITHM.md Part B §2).
 *
 * One work-item per light path p < num_paths. Inputs: the scene (SCENE_ARGS), seed and pass
 * (RNG key), the number of light paths N_p of the pass (every VRL power is divided by it, §2.5).
 * Outputs: vrls[p * max_vrls + k] for k < counts[p], the short VRLs of path p in order (start,
 * unit direction, length, medium, power Φ/N_p in W); counts[p]; nonfinite[0] += paths dropped
 * because their throughput became NaN/Inf. Units: scene units, W.
 * RNG: stream (seed, pass | path, STREAM_LIGHT); the emission and the first free flight are
 * stratified over the pass' paths (common/qmc.h). */
#include "common/scene.h"
#include "common/rng.h"
#include "common/qmc.h"
#include "common/sampling.h"
#include "geometry/intersect.h"
#include "vrl/media.h"
#include "surface/texture.h"
#include "lights/emitters.h"

#define STREAM_LIGHT 1u

inline void store_vrl(__global Vrl* out, float3 s, float3 d, float len, int medium, float3 power)
{
    out->sx = s.x; out->sy = s.y; out->sz = s.z;
    out->dx = d.x; out->dy = d.y; out->dz = d.z;
    out->length = len; out->medium = medium;
    out->pr = power.x; out->pg = power.y; out->pb = power.z;
    out->_pad = 0;
}

__kernel void trace_lights(SCENE_ARGS, uint seed, uint pass, int num_paths, int max_vrls,
                           float inv_num_paths, __global Vrl* vrls, __global int* counts,
                           __global int* nonfinite)
{
    int p = get_global_id(0);
    if (p >= num_paths) return;
    SCENE_INIT(s);
    Rng rng = rng_init(seed, pass, (uint)p, STREAM_LIGHT, 0u);
    __global Vrl* out = vrls + (size_t)p * max_vrls;
    int count = 0;

    /* emission (§2.1): Φ0 = Le·|cos| / (p_pos·p_dir): cosine-weighted from area lights, uniform
     * over a cone from point lights and spots (falloff / pdf), and from a uniform point of a
     * disk covering the scene along a directional light's direction (the environment's: a
     * uniform direction, then the disk across it) */
    /* the pass' paths are stratified (common/qmc.h, one point set per pass): the point on the
     * light, the direction, and the emitter choice with the first free flight's distance */
    QmcPair q_pos = qmc_pair(seed, pass, 0u, QMC_L_POS, (uint)num_paths);
    QmcPair q_dir = qmc_pair(seed, pass, 0u, QMC_L_DIR, (uint)num_paths);
    QmcPair q_pick = qmc_pair(seed, pass, 0u, QMC_L_PICK, (uint)num_paths);
    float2 up = qmc_sample(q_pos, (uint)p, 1), ud = qmc_sample(q_dir, (uint)p, 0);
    float2 uc = qmc_sample(q_pick, (uint)p, 0);
    EmitterSample es = sample_emitter_point(&s, uc.x, up.x, up.y);
    float3 o = es.p, d;
    float3 phi0;
    float v1 = ud.x, v2 = ud.y;
    int first_flight = 1;
    if (es.pdf_area <= 0.0f) { counts[p] = 0; return; }
    __global const Emitter* em = &s.emitters[es.emitter];
    if (em->type == EMITTER_POINT || em->type == EMITTER_SPOT) {
        /* uniform in a cone that holds every direction that can contribute, weight its solid
         * angle × falloff / pdf: the directions toward the shapes' bounding sphere (1 − cos θ <
         * bound_om about b; the others escape through vacuum: vrlcl/scene/device.py
         * emission_cone), or a spot's cutoff cone, whichever is narrower. A point light away from
         * the shapes then wastes no paths (fog-ball's light sees its ball in 2.9 % of the sphere). */
        float3 a = (float3)(em->bx, em->by, em->bz);
        float om = em->bound_om;
        if (em->type == EMITTER_SPOT && 1.0f - em->cos_cutoff < om) {
            a = (float3)(em->ax, em->ay, em->az);
            om = 1.0f - em->cos_cutoff;
        }
        d = om < 2.0f ? sample_uniform_cone(a, om, v1, v2) : sample_uniform_sphere(v1, v2);
        phi0 = es.le * (emitter_falloff(em, d) * 2.0f * PI_F * om / es.pdf_area);
    } else if (em->type == EMITTER_DIRECTIONAL || emitter_is_env(em->type)) {
        /* from a disk covering the scene, along a: the directional's, or the reverse of the
         * environment direction drawn (es.pdf_area then holds its 1/4π) */
        float3 a = emitter_is_env(em->type) ? -es.n : (float3)(em->ax, em->ay, em->az), b1, b2;
        make_frame(a, &b1, &b2);
        float R = sqrt(em->area * INV_PI_F), r = R * sqrt(v1), ph = 2.0f * PI_F * v2;
        o = es.p - R * a + r * (cos(ph) * b1 + sin(ph) * b2);
        d = a;
        phi0 = es.le * (em->area / es.pdf_area);      /* E · disk area / p_choice; L · 4π · area / p_choice */
    } else {
        d = sample_cosine(es.n, v1, v2);
        phi0 = es.le * PI_F / es.pdf_area;
        o = offset_ray(o, es.n, d);
    }
    int medium = es.medium;
    float3 beta = (float3)(1.0f);          /* path throughput (§2.2) */
    int max_bounces = s.info.max_depth < 0 ? 1 << 20 : s.info.max_depth;

    int bounce = 0, nulls = 0;
    while (bounce < max_bounces && nulls < 64) {
        Hit hit;
        int found = scene_intersect(&s, o, d, INFINITY, &hit);
        float t_surf = found ? hit.t : (medium != NO_MEDIUM ? scene_exit_distance(&s, o, d) : 0.0f);
        if (!found && medium == NO_MEDIUM) break;           /* escaped (§2.3) */
        float3 pend = beta * phi0 * inv_num_paths;           /* power of the pending VRL */
        int medium_event = 0;

        if (medium != NO_MEDIUM) {
            Medium m = s.media[medium];
            float3 st = medium_sigma_t(m), ss = medium_sigma_s(m);
            int scatters = ss.x > 0.0f || ss.y > 0.0f || ss.z > 0.0f;
            /* channel-mixture free flight (§2 RGB note); absorbing-only media are not sampled.
             * Random numbers are drawn into variables, in order, before any call that takes two
             * of them: C leaves the evaluation order of arguments unspecified. */
            float t = INFINITY;
            if (scatters) {
                float xc = rng_next(&rng), xt = rng_next(&rng);
                if (first_flight) xt = uc.y;               /* stratified, as above */
                first_flight = 0;
                t = ff_sample(st, xc, xt);
            }
            medium_event = t < t_surf;
            float len = medium_event ? t : t_surf;
            int store = scatters && (pend.x > 0.0f || pend.y > 0.0f || pend.z > 0.0f);
            if (store && count < max_vrls && len > 0.0f) store_vrl(out + count++, o, d, len, medium, pend);
            if (medium_event) {
                /* medium event: beta *= T(t)·σs / pdf_t(t); the short VRL ends here (§2.3) */
                beta *= ff_event_weight(st, ss, t);
                o = o + t * d;
                float p1 = rng_next(&rng), p2 = rng_next(&rng);
                d = m.phase == PHASE_HG ? sample_hg(d, m.g, p1, p2) : sample_uniform_sphere(p1, p2);
            } else {
                /* reached the surface: beta *= T(t_surf) / P_surv(t_surf) */
                beta *= scatters ? ff_pass_weight(st, t_surf) : hom_transmittance(st, t_surf);
                if (!found) break;                           /* cut at the bounding sphere */
            }
        }
        if (!medium_event) {
            /* surface event: sample the BSDF, open the next VRL in the outgoing medium */
            __global const Shape* sh = &s.shapes[hit.shape];
            __global const Bsdf* b = &s.bsdfs[sh->bsdf];
            float3 x = o + hit.t * d;
            if (!surface_scatter(sh, b, surf_color(&s, b, hit.shape, hit.prim, x), hit.n, x, 0, &rng, &o,
                                 &d, &beta, &medium))
                break;
            if (b->type == BSDF_NULL) { ++nulls; continue; }  /* null interfaces are no bounce */
        }
        ++bounce;
        if (!(isfinite(beta.x) && isfinite(beta.y) && isfinite(beta.z))) {
            atomic_inc(nonfinite);
            break;
        }
        if (bounce >= s.info.rr_depth) {                    /* Russian roulette (§2.3) */
            float q = max3(beta);
            q = q < 0.95f ? q : 0.95f;
            if (rng_next(&rng) >= q) break;
            beta /= q;
        }
    }
    counts[p] = count;
}
