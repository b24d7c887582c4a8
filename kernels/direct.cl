/* Stage: D, direct lighting at v1 (ALGORITHM.md Part A.2, row "direct").
 *
 * D owns the paths whose first non-delta vertex v1 (a medium point on an eye segment, or the
 * chain end x_s) is joined to a light point v2 by a straight connection (null interfaces allowed,
 * no delta event). One work-item per pixel; it reads `nsub` samples' chains of an eye pass of the
 * same pass (trace_eye.cl: for sample j, entry i = j · num_pixels + pixel: segs[i * max_seg + k],
 * k < hits[i].nseg, hits[i] and, with `emission`, the term E in emitted[3 i + c]).
 *
 * Medium part, on every eye segment x(u) = e + u ω, u ∈ [0, U], in a medium with σs, phase f_p:
 *   L_ss = β_seg ∫_0^U σs f_p(ω·wi) T(u) ∫_A Le T_sh(x(u), y) cos_l / |y − x(u)|² dA(y) du
 * One light point y is drawn by power (pdf_A per area, or a point light's choice probability),
 * then u equi-angularly towards y (Kulla & Fajardo 2012): with t_y = (y − e)·ω, D = distance from
 * y to the line, θ_a = atan(−t_y/D), θ_b = atan((U − t_y)/D), u = t_y + D tan(θ_a + ξ(θ_b − θ_a)),
 *   pdf(u) = D / ((θ_b − θ_a) |x(u) − y|²),
 * so the 1/|x − y|² cancels (in an HG medium the angle comes from a piecewise-linear table of
 * f_p(ω·wi) = f_p(−sin θ) instead, vrl/media.h phase_angle_sample, and (θ_b − θ_a) below becomes
 * 1/p of the drawn angle), and the one-sample estimate is
 *   β_seg · σs f_p(ω·wi) T(u) · T_sh · Le cos_l/pdf_A · (θ_b − θ_a)/D     (area; cos_l one-sided)
 *   β_seg · σs f_p(ω·wi) T(u) · T_sh · I/pdf_e       · (θ_b − θ_a)/D     (point light);
 * a directional light (irradiance E, no distance falloff) takes u uniform on [0, U] instead:
 *   β_seg · σs f_p(ω·wi) T(u) · T_sh · E/pdf_e       · U,
 * and so does an environment (constant or envmap: radiance L along a direction drawn with pdf_sa):
 * L/pdf_sa in place of E/pdf_e.
 * T_sh: shadow_transmittance from x(u) in the segment's medium (nulls crossed, any other surface
 * blocks). Surface part at x_s (hits[pixel].shape ≥ 0, a non-delta BSDF): lights/nee.h
 * nee_surface times the chain throughput β_s (which already holds T over the chain), and a
 * BSDF-sampled direction to the light, the two combined by MIS (direct_bsdf_hit).
 *
 * One light sample per segment and at x_s of each sample's chain. Output rgb[3·pixel+c] is the
 * mean over the nsub samples of D, plus E with `emission` (the film's "direct" layer is E + D);
 * samples that come out NaN/Inf are left out (still counted in the mean's nsub) and counted in
 * counts[0]; counts[2] += the ray queries cast (lights/nee.h's count: a shadow ray's null
 * crossings each one more, none for a light sample of 0; one per traversal of the BSDF ray),
 * the cost that vrlcl/allocation.py weighs the layer's samples by (their eye chains' are the
 * eye pass' counts).
 * Depth: with SceneInfo.max_depth ∈ {0, 1} (Mitsuba: emitters only) D is 0; for
 * max_depth ≥ 2 the delta events of the eye chain are not counted (the eye pass does not report
 * them), which is exact for chains without delta events and for max_depth = −1.
 * RNG stream (seed, pass | pixel, STREAM_DIRECT, sub + j) for sample j, as its eye chain's
 * (vrlcl/direct.py); the numbers that matter most are stratified over the pass' `ntotal`
 * samples (common/qmc.h: the light point, light choice and BSDF direction at x_s, the first
 * segment's light point, choice and ξ; the camera jitter in trace_eye.cl), the rest are
 * drawn from that stream. */
#include "common/scene.h"
#include "common/rng.h"
#include "common/qmc.h"
#include "lights/nee.h"

#define STREAM_DIRECT 6u

/* One single-scattering sample on eye segment sg (without its throughput β_seg); u: the light
 * choice, the point on the light, and ξ for u along the segment. */
inline float3 direct_segment(const Scene* s, EyeSegment sg, float4 un, int* rays)
{
    EmitterSample es = nee_pick_u(s, un.x, un.y, un.z);
    float xi = un.w;
    float U = sg.length;
    if (!(es.pdf_area > 0.0f) || !(U > 0.0f)) return (float3)(0.0f);
    Medium m = s->media[sg.medium];
    float3 e = (float3)(sg.ox, sg.oy, sg.oz), w = (float3)(sg.dx, sg.dy, sg.dz);
    float u, w_u;
    NeeLight nl;
    int type = s->emitters[es.emitter].type;
    if (type == EMITTER_DIRECTIONAL || emitter_is_env(type)) {
        /* no 1/d² to cancel: u uniform on [0, U], weight 1/pdf(u) = U */
        u = xi * U;
        nl = nee_connect(s, es, e + u * w);
        w_u = U;
    } else {
        float3 ey = es.p - e;
        float ty = dot(ey, w);
        float D = length(ey - ty * w);
        float scale = 1.0f + fabs(e.x) + fabs(e.y) + fabs(e.z) + U;
        if (!(D > 1e-7f * scale)) return (float3)(0.0f);   /* light on the segment's line */
        float ta = atan2(-ty, D), tb = atan2(U - ty, D);
        float dth = tb - ta;
        if (!(dth > 0.0f)) return (float3)(0.0f);
        float g = medium_g(m);
        if (g != 0.0f) {
            /* HG: the angle from the phase table (media.h phase_angle_sample): f_p(ω·wi) is
             * f_p(−sin α) of the equi-angular angle α; dth becomes 1 / p(θ) */
            float ir = 1.0f / sqrt(D * D + ty * ty);
            float wth;
            float th = phase_angle_sample(dth, D * ir, -ty * ir, g, xi, &wth);
            u = clamp(ty + D * tan(ta + th), 0.0f, U);
            dth = wth;
        } else {
            u = clamp(ty + D * tan(ta + xi * dth), 0.0f, U);
        }
        nl = nee_connect(s, es, e + u * w);
        /* le_g = Le cos_l / (d² pdf_A) and 1/(d² pdf(u)) = dth / D: multiply le_g by d² dth / D */
        w_u = nl.dist * nl.dist * dth / D;
    }
    float3 x = e + u * w;
    if (!nee_nonzero(nl.le_g)) return (float3)(0.0f);
    float3 ss = medium_sigma_s(m);
    float3 T = hom_transmittance(medium_sigma_t(m), u);
    float fp = phase_eval(medium_g(m), dot(w, nl.wi));
    float3 c = ss * T * (fp * w_u) * nl.le_g;
    if (!nee_nonzero(c)) return (float3)(0.0f);
    return c * shadow_transmittance_counted(s, x, nl.p, sg.medium, rays);
}

/* D's second strategy at x_s: the BSDF-sampled direction, followed across null interfaces (each
 * medium's transmittance taken along the way), to the first other surface; when that is an area
 * emitter seen from the front (or the scene is left, towards the environment),
 * β_BSDF · T · Le with the power-heuristic weight against
 * nee_surface's light sampling (which runs with mis = 1), so the two strategies' weights sum to 1
 * on every straight x_s → light path (Mitsuba's volpath does the same). Light sampling alone
 * has unbounded variance next to an area light (the 1/d² of a wall point by a lamp's edge) and
 * samples a glossy lobe badly; the BSDF's weight is bounded there. u: the BSDF's two uniform
 * numbers and its lobe choice's third. */
inline float3 direct_bsdf_hit(const Scene* s, int shape, SurfColor col, float3 x, float3 n,
                              float3 wo, int medium, float3 u, int* rays)
{
    __global const Shape* sh = &s->shapes[shape];
    __global const Bsdf* b = &s->bsdfs[sh->bsdf];
    float u1 = u.x, u2 = u.y;
    float3 d, w;
    float u3 = bsdf_wants_u3(b) ? u.z : 0.0f;
    if (!bsdf_sample(b, col, n, -wo, u1, u2, u3, 1, &d, &w)) return (float3)(0.0f);
    float pdf = bsdf_pdf(b, n, d, wo);
    medium = medium_after(sh, n, d, medium);
    float3 o = offset_ray(x, n, d), tau = (float3)(0.0f);
    for (int i = 0; i < VIS_MAX_CROSSINGS; ++i) {
        Hit h;
        ++*rays;
        if (!scene_intersect_range(s, o, d, 0.0f, INFINITY, &h)) {
            /* it left the scene: the environment, against light sampling's pick of d */
            if (s->info.env < 0 || medium != NO_MEDIUM) return (float3)(0.0f);
            return w * vis_exp_neg(tau) * env_radiance(s, d) * nee_mis(pdf, env_pdf_sa(s, d));
        }
        float3 p = o + h.t * d;
        tau += vis_sigma_t(s, medium) * h.t;
        __global const Shape* hs = &s->shapes[h.shape];
        if (hs->emitter >= 0 && dot(h.n, d) < 0.0f) {
            __global const Emitter* em = &s->emitters[hs->emitter];
            float wb = nee_mis(pdf, nee_pdf_sa(s, hs->emitter, x, p, h.n));
            return w * vis_exp_neg(tau) * (float3)(em->radiance[0], em->radiance[1], em->radiance[2]) * wb;
        }
        if (s->bsdfs[hs->bsdf].type != BSDF_NULL) return (float3)(0.0f);
        if (hs->has_media) medium = dot(h.n, d) >= 0.0f ? hs->exterior : hs->interior;
        o = offset_ray(p, h.n, d);
    }
    return (float3)(0.0f);
}

inline int finite3(float3 c) { return isfinite(c.x) && isfinite(c.y) && isfinite(c.z); }

__kernel void direct(SCENE_ARGS, __global const EyeSegment* segs, __global const EyeHit* hits,
                     __global const float* emitted, int emission, int max_seg, int num_pixels,
                     uint seed, uint pass, uint sub, int nsub, int ntotal,
                     __global float* rgb, __global int* counts)
{
    int pix = get_global_id(0);
    if (pix >= num_pixels) return;
    SCENE_INIT(s);
    float3 L = (float3)(0.0f);
    int bad = 0, rays = 0;
    /* the stratified pairs of the pass' ntotal samples (common/qmc.h; pair 0, the camera
       jitter, is trace_eye's): the light point at x_s, the BSDF direction, the light choice at
       x_s with the BSDF's lobe choice, and the first segment's light point and (choice, ξ) */
    QmcPair q_nee = qmc_pair(seed, pass, (uint)pix, QMC_D_NEE, (uint)ntotal);
    QmcPair q_bsdf = qmc_pair(seed, pass, (uint)pix, QMC_D_BSDF, (uint)ntotal);
    QmcPair q_pick = qmc_pair(seed, pass, (uint)pix, QMC_D_PICK, (uint)ntotal);
    QmcPair q_seg = qmc_pair(seed, pass, (uint)pix, QMC_D_SEG, (uint)ntotal);
    QmcPair q_segx = qmc_pair(seed, pass, (uint)pix, QMC_D_SEG_XI, (uint)ntotal);
    for (int j = 0; j < nsub; ++j) {
        size_t item = (size_t)j * num_pixels + pix;     /* sample sub + j's eye chain */
        uint k = sub + (uint)j;
        Rng rng = rng_init(seed, pass, (uint)pix, STREAM_DIRECT, k);
        EyeHit eh = hits[item];
        if (emission)
            L += (float3)(emitted[3 * item + 0], emitted[3 * item + 1], emitted[3 * item + 2]);
        if (s.info.max_depth >= 0 && s.info.max_depth < 2) continue;
        __global const EyeSegment* my = segs + item * max_seg;
        for (int i = 0; i < eh.nseg; ++i) {
            EyeSegment sg = my[i];
            float3 beta = (float3)(sg.tr, sg.tg, sg.tb);
            float4 un;
            if (i == 0) {
                float2 p = qmc_sample(q_seg, k, 0), cx = qmc_sample(q_segx, k, 0);
                un = (float4)(cx.x, p.x, p.y, cx.y);
            } else {
                un.x = rng_next(&rng); un.y = rng_next(&rng); un.z = rng_next(&rng); un.w = rng_next(&rng);
            }
            float3 c = beta * direct_segment(&s, sg, un, &rays);
            if (finite3(c)) L += c; else ++bad;
        }
        if (eh.shape >= 0) {
            float3 x = (float3)(eh.px, eh.py, eh.pz), n = (float3)(eh.nx, eh.ny, eh.nz);
            float3 wo = (float3)(eh.wox, eh.woy, eh.woz);
            float3 beta = (float3)(eh.tr, eh.tg, eh.tb);
            SurfColor col = surf_color(&s, &s.bsdfs[s.shapes[eh.shape].bsdf], eh.shape, eh.prim, x);
            float2 ul = qmc_sample(q_nee, k, 0), ub = qmc_sample(q_bsdf, k, 0);
            float2 uc = qmc_sample(q_pick, k, 0);
            EmitterSample es = nee_pick_u(&s, uc.x, ul.x, ul.y);
            float3 c = beta * (nee_surface_at(&s, eh.shape, col, x, n, wo, eh.medium, 1, es, &rays)
                               + direct_bsdf_hit(&s, eh.shape, col, x, n, wo, eh.medium,
                                                 (float3)(ub.x, ub.y, uc.y), &rays));
            if (finite3(c)) L += c; else ++bad;
        }
    }
    if (bad) atomic_add(counts, bad);
    if (rays > 0) atomic_add(counts + 2, rays);
    L /= (float)nsub;
    rgb[3 * pix + 0] = L.x;
    rgb[3 * pix + 1] = L.y;
    rgb[3 * pix + 2] = L.z;
}
