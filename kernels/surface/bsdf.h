/* Surface scattering shared by the light tracer and the eye pass (Mitsuba 3 semantics).
 *
 * Inputs: the Bsdf struct (types.h), the unit geometric normal n of the hit (Mitsuba: the
 * exterior side), the unit propagation direction d of the arriving ray.
 * Non-delta BSDFs (the ends x_s of eye chains, ALGORITHM.md A.1): diffuse, roughconductor,
 * roughplastic and roughdielectric (surface/microfacet.h), with bsdf_eval and bsdf_pdf beside
 * bsdf_sample; and the smooth plastic, part delta: plastic_lobe chooses its lobe at a hit, its
 * coat is a delta event, and bsdf_eval, bsdf_pdf and bsdf_sample are its diffuse lobe's.
 * diffuse, conductor, roughconductor, plastic and roughplastic are one-sided (black from the
 * back) unless `twosided`; dielectric, roughdielectric, thindielectric and null are two-sided by
 * nature. Light tracing carries importance (no eta² radiance scaling); the eye pass carries
 * radiance (factor (eta_i/eta_t)² on refraction), as in Mitsuba 3, and so does bsdf_eval, which
 * only the eye side calls. */
#pragma once
#include "types.h"
#include "common/math.h"
#include "common/rng.h"
#include "surface/microfacet.h"

/* Which side of the surface a direction points to: +1 the normal's (exterior), -1 the other. */
inline float side_of(float3 n, float3 d) { return dot(n, d) >= 0.0f ? 1.0f : -1.0f; }

/* The medium after leaving the surface along `d_out` (ALGORITHM.md A.4). */
ALWAYS_INLINE int medium_after(__global const Shape* sh, float3 n, float3 d_out, int current)
{
    if (!sh->has_media) return current;
    return (n.x * d_out.x + n.y * d_out.y + n.z * d_out.z) >= 0.0f ? sh->exterior : sh->interior;
}

/* Unpolarised Fresnel reflectance for cos_i = cos of the incident angle (> 0) and relative
 * index eta = eta_t / eta_i. Returns 1 on total internal reflection; *cos_t the refracted cos. */
inline float fresnel_dielectric(float cos_i, float eta, float* cos_t)
{
    float sin2_t = (1.0f - cos_i * cos_i) / (eta * eta);
    if (sin2_t >= 1.0f) { *cos_t = 0.0f; return 1.0f; }
    float ct = sqrt(1.0f - sin2_t);
    *cos_t = ct;
    float rs = (cos_i - eta * ct) / (cos_i + eta * ct);
    float rp = (eta * cos_i - ct) / (eta * cos_i + ct);
    return 0.5f * (rs * rs + rp * rp);
}

inline float3 reflect_dir(float3 d, float3 n) { return d - 2.0f * dot(d, n) * n; }

/* Cosine-weighted direction about unit n (pdf cos/pi). */
inline float3 sample_cosine(float3 n, float u1, float u2)
{
    float r = sqrt(u1), phi = 2.0f * PI_F * u2;
    float3 s, t;
    make_frame(n, &s, &t);
    float z = sqrt(1.0f - u1 > 0.0f ? 1.0f - u1 : 0.0f);
    return normalize(r * cos(phi) * s + r * sin(phi) * t + z * n);
}

/* A BSDF's reflectance-like parameters at one surface point: kd its r, g, b (diffuse reflectance,
 * a conductor's specular_reflectance, a rough dielectric's specular_transmittance), ks its spec
 * (specular_reflectance of plastic, roughplastic and roughdielectric). Constant, or from the
 * textures that surface/texture.h surf_color looks up. */
typedef struct { float3 kd; float3 ks; } SurfColor;

/* The constant parameters, textures' means in place of the textures. */
ALWAYS_INLINE SurfColor bsdf_color(__global const Bsdf* b)
{
    SurfColor c;
    c.kd = (float3)(b->r, b->g, b->b);
    c.ks = vload3(0, b->spec);
    return c;
}

/* Unpolarised Fresnel reflectance of a conductor with complex IOR eta + i k, per channel, at
 * cos_i = |cos θ_i| (Mitsuba 3's fresnel_conductor, the same arithmetic). */
inline float3 fresnel_conductor(float cos_i, float3 eta, float3 k)
{
    float c2 = cos_i * cos_i, s2 = 1.0f - c2, s4 = s2 * s2;
    float3 t1 = eta * eta - k * k - s2;
    float3 a2b2 = sqrt(fmax(t1 * t1 + 4.0f * k * k * eta * eta, 0.0f));
    float3 a = sqrt(fmax(0.5f * (a2b2 + t1), 0.0f));
    float3 term1 = a2b2 + c2, term2 = 2.0f * cos_i * a;
    float3 rs = (term1 - term2) / (term1 + term2);
    float3 term3 = a2b2 * c2 + s4, term4 = term2 * s2;
    float3 rp = rs * (term3 - term4) / (term3 + term4);
    return 0.5f * (rs + rp);
}

/* True for the delta/null events that the eye chain follows (Part A.1). */
inline int bsdf_is_delta(int type)
{
    return type != BSDF_DIFFUSE && type != BSDF_ROUGHCONDUCTOR && type != BSDF_ROUGHPLASTIC
        && type != BSDF_ROUGHDIELECTRIC && type != BSDF_PLASTIC;
}

/* Rough plastic's coating transmittance at cos c in [0, 1]: the table at linspace(0, 1,
 * ROUGH_T_RES), interpolated linearly (Mitsuba 3's lerp_gather). */
ALWAYS_INLINE float plastic_transmittance(__global const Bsdf* b, float c)
{
    float x = c * (float)(ROUGH_T_RES - 1);
    int i = min((int)x, ROUGH_T_RES - 2);
    float w = x - (float)i;
    return b->ext_t[i] + w * (b->ext_t[i + 1] - b->ext_t[i]);
}

/* The probability that rough plastic samples its specular lobe, for the coating's transmittance
 * t at the arriving direction: (1 − t)·s / ((1 − t)·s + t·(1 − s)), s = spec_weight (Mitsuba). */
ALWAYS_INLINE float plastic_specular_prob(__global const Bsdf* b, float t)
{
    float ps = (1.0f - t) * b->spec_weight, pd = t * (1.0f - b->spec_weight);
    return ps + pd > 0.0f ? ps / (ps + pd) : 0.0f;
}

/* The conductor's colour at cos_i = |cos| of the incidence on the (micro)surface:
 * specular_reflectance × its Fresnel term (1 without eta, k). */
ALWAYS_INLINE float3 conductor_color(__global const Bsdf* b, float3 kd, float cos_i)
{
    float3 c = kd;
    if (b->fresnel) c *= fresnel_conductor(cos_i, vload3(0, b->cond_eta), vload3(0, b->cond_k));
    return c;
}

/* The dielectric Fresnel reflectance at a signed cosine c against the normal on the exterior
 * side, eta = int_ior / ext_ior (from the inside, c < 0, the interface seen with 1/eta). */
ALWAYS_INLINE float fresnel_signed(float c, float eta)
{
    float ct;
    return c >= 0.0f ? fresnel_dielectric(c, eta, &ct) : fresnel_dielectric(-c, 1.0f / eta, &ct);
}

/* Rough dielectric (Mitsuba 3's roughdielectric; Walter et al. 2007), two-sided, for the viewer
 * wo and the light wi (transmission when they lie on opposite sides of n). With η the relative
 * IOR seen from the viewer's side (b->eta outside, 1/b->eta inside) and the microfacet normal
 * m = ±normalize(wo + wi·(reflection ? 1 : η)) turned towards n:
 *   reflection    f = spec · F(wo·m) D(m) G / (4 |cos o| |cos i|)
 *   transmission  f = trans · (1 − F) D(m) G |wo·m| |wi·m| / (|cos o| |cos i| (wo·m + η wi·m)²)
 * (radiance: Mitsuba's η² of the Jacobian cancels its (1/η)² radiance scaling), G = G1(wo) G1(wi).
 * *pdf: the pdf per solid angle of bsdf_sample from wo continuing along wi: the visible (or full)
 * normal density at m for the viewer, times the lobe's F or 1 − F, times the Jacobian
 * 1/(4 |wi·m|) or η² |wi·m| / (wo·m + η wi·m)². */
ALWAYS_INLINE float3 rough_dielectric(__global const Bsdf* b, SurfColor c, float3 n, float3 wi,
                                      float3 wo, float* pdf)
{
    float co = dot(n, wo), ci = dot(n, wi);
    *pdf = 0.0f;
    if (co == 0.0f || ci == 0.0f) return (float3)(0.0f);
    int refl = ci * co > 0.0f;
    float eta = co > 0.0f ? b->eta : 1.0f / b->eta;
    float3 m = normalize(wo + wi * (refl ? 1.0f : eta));
    if (dot(m, n) < 0.0f) m = -m;
    float om = dot(wo, m), im = dot(wi, m), cm = dot(n, m);
    if (!(om * co > 0.0f) || !(im * ci > 0.0f)) return (float3)(0.0f);
    float D = mf_D(b->distribution, b->alpha, cm);
    float F = fresnel_signed(om, b->eta);
    float G = mf_G1(b->distribution, b->alpha, co, om) * mf_G1(b->distribution, b->alpha, ci, im);
    float s = co > 0.0f ? 1.0f : -1.0f;
    float pm = mf_pdf(b->distribution, b->alpha, b->visible, s * co, cm, s * om) * 4.0f * s * om;
    if (refl) {
        *pdf = pm * F / (4.0f * fabs(im));
        return c.ks * (F * D * G / (4.0f * fabs(co) * fabs(ci)));
    }
    float den = om + eta * im;
    *pdf = pm * (1.0f - F) * eta * eta * fabs(im) / (den * den);
    return c.kd * ((1.0f - F) * D * G * fabs(om * im) / (fabs(co) * fabs(ci) * den * den));
}

/* The value f (without cosine) of a non-delta BSDF for light arriving from direction wi
 * (pointing away from the surface, towards the light) and leaving towards wo (pointing to the
 * viewer); 0 for the delta BSDFs; the smooth plastic's diffuse lobe alone. */
ALWAYS_INLINE float3 bsdf_eval(__global const Bsdf* b, SurfColor c, float3 n, float3 wi, float3 wo)
{
    if (b->type == BSDF_ROUGHDIELECTRIC) { float p; return rough_dielectric(b, c, n, wi, wo, &p); }
    float ci = n.x * wi.x + n.y * wi.y + n.z * wi.z, co = n.x * wo.x + n.y * wo.y + n.z * wo.z;
    if (b->twosided) { if (co < 0.0f) { ci = -ci; co = -co; n = -n; } }
    if (ci <= 0.0f || co <= 0.0f) return (float3)(0.0f);
    if (b->type == BSDF_DIFFUSE) return c.kd * INV_PI_F;
    if (b->type == BSDF_PLASTIC) {
        /* smooth plastic's diffuse lobe (Mitsuba 3): the base through the coating and back,
         * R / (1 − R_int) · (1 − F(θi)) (1 − F(θo)) / (π η²), R·R_int in place of R_int where
         * nonlinear (its specular lobe is delta: plastic_lobe) */
        float ct;
        float ti = 1.0f - fresnel_dielectric(ci, b->eta, &ct);
        float to = 1.0f - fresnel_dielectric(co, b->eta, &ct);
        float3 ri = b->nonlinear ? c.kd * b->internal : (float3)(b->internal);
        return c.kd / (1.0f - ri) * (ti * to * INV_PI_F / (b->eta * b->eta));
    }
    if (b->type != BSDF_ROUGHCONDUCTOR && b->type != BSDF_ROUGHPLASTIC) return (float3)(0.0f);
    float3 m = normalize(wi + wo);
    float o_m = dot(wo, m), cos_m = dot(n, m);
    float g = mf_G1(b->distribution, b->alpha, co, o_m) * mf_G1(b->distribution, b->alpha, ci, o_m);
    float spec = mf_D(b->distribution, b->alpha, cos_m) * g / (4.0f * ci * co);
    if (b->type == BSDF_ROUGHCONDUCTOR) return conductor_color(b, c.kd, o_m) * spec;
    /* rough plastic (Mitsuba 3): the coating's specular lobe with the dielectric Fresnel term,
     * plus the diffuse base seen through it, R / (1 − R_int) · T(θi) T(θo) / (π η²), with
     * R·R_int in place of R_int where nonlinear */
    float ct;
    float3 f = c.ks * (fresnel_dielectric(o_m, b->eta, &ct) * spec);
    float3 r = c.kd;
    float3 ri = b->nonlinear ? r * b->internal : (float3)(b->internal);
    float t = plastic_transmittance(b, ci) * plastic_transmittance(b, co);
    return f + r / (1.0f - ri) * (t * INV_PI_F / (b->eta * b->eta));
}

/* The pdf (solid angle) with which bsdf_sample, for a ray that came from wo, continues along
 * wi; both point away from the surface. 0 for the delta BSDFs. */
ALWAYS_INLINE float bsdf_pdf(__global const Bsdf* b, float3 n, float3 wi, float3 wo)
{
    if (b->type == BSDF_ROUGHDIELECTRIC) {
        float p;
        SurfColor one = {(float3)(1.0f), (float3)(1.0f)};
        rough_dielectric(b, one, n, wi, wo, &p);
        return p;
    }
    float ci = dot(n, wi), co = dot(n, wo);
    if (b->twosided) { if (co < 0.0f) { ci = -ci; co = -co; n = -n; } }
    if (ci <= 0.0f || co <= 0.0f) return 0.0f;
    if (b->type == BSDF_DIFFUSE || b->type == BSDF_PLASTIC)
        return ci * INV_PI_F;                                   /* cosine sampling */
    if (b->type != BSDF_ROUGHCONDUCTOR && b->type != BSDF_ROUGHPLASTIC) return 0.0f;
    float3 m = normalize(wi + wo);
    float p = mf_pdf(b->distribution, b->alpha, b->visible, co, dot(n, m), dot(wo, m));
    if (b->type == BSDF_ROUGHCONDUCTOR) return p;
    float ps = plastic_specular_prob(b, plastic_transmittance(b, co));
    return ps * p + (1.0f - ps) * ci * INV_PI_F;
}

/* Sample the continuation of a ray arriving along d at a surface with geometric normal n.
 * Returns 0 if the path is absorbed (one-sided surface seen from the back). On success *d_out is
 * the new direction and *weight the throughput factor f·|cos|/pdf (with the Fresnel choice made
 * with probability F for dielectrics). radiance != 0 applies the eye pass' eta² factor. u3: the
 * rough dielectric's choice between reflection and transmission (the others ignore it; callers
 * draw it only for that BSDF, bsdf_wants_u3, so the other materials' random streams stay). */
ALWAYS_INLINE int bsdf_wants_u3(__global const Bsdf* b) { return b->type == BSDF_ROUGHDIELECTRIC; }

inline int bsdf_sample(__global const Bsdf* b, SurfColor c, float3 n, float3 d, float u1, float u2,
                       float u3, int radiance, float3* d_out, float3* weight)
{
    float cos_d = dot(n, d);           /* < 0: arriving on the normal (exterior) side */
    if (b->type == BSDF_ROUGHDIELECTRIC) {
        /* m for the viewer -d (its side's hemisphere), then reflection with probability
         * F(wv·m), else refraction through m; the weight f·|cos|/pdf of the chosen lobe is
         * G1(out)·G1(in)/G1*(in) (visible normals; G1(out) for GGX) or G·(in·m)/(cos_in cos_m),
         * times the transmission's (1/η)² in radiance mode */
        float3 wv = -d, nf = cos_d < 0.0f ? n : -n, ts, tt;
        float cv = fabs(cos_d);
        if (cv == 0.0f) return 0;
        make_frame(nf, &ts, &tt);
        float3 m = mf_sample(b->distribution, b->alpha, b->visible, ts, tt, nf, wv, u1, u2);
        float v_m = dot(wv, m), cos_m = dot(m, nf);
        if (!(v_m > 0.0f)) return 0;
        float eta = cos_d < 0.0f ? b->eta : 1.0f / b->eta;     /* η_t / η_i */
        float ct;
        float F = fresnel_dielectric(v_m, eta, &ct);
        float3 out, tint;
        float s = 1.0f;
        if (u3 < F) {
            out = 2.0f * v_m * m - wv;
            tint = c.ks;
        } else {
            out = normalize(-wv / eta + (v_m / eta - ct) * m);
            tint = c.kd;
            if (radiance) s = 1.0f / (eta * eta);
        }
        float cos_out = dot(out, nf);
        if ((u3 < F) != (cos_out > 0.0f) || cos_out == 0.0f) return 0;
        float g = mf_G1(b->distribution, b->alpha, cos_out, dot(out, m));
        if (!b->visible)
            g *= mf_G1(b->distribution, b->alpha, cv, v_m) * v_m / (cv * cos_m);
        else if (b->distribution != MF_GGX)
            g *= mf_G1(b->distribution, b->alpha, cv, v_m)
                 / mf_G1_exact(b->distribution, b->alpha, cv, v_m);
        *d_out = out;
        *weight = tint * (g * s);
        return g > 0.0f;
    }
    if (b->type == BSDF_NULL) {
        *d_out = d;
        *weight = (float3)(1.0f);
        return 1;
    }
    if (b->type == BSDF_DIELECTRIC) {
        int entering = cos_d < 0.0f;
        float eta = entering ? b->eta : 1.0f / b->eta;     /* eta_t / eta_i */
        float3 nf = entering ? n : -n;                     /* normal on the incident side */
        float cos_i = entering ? -cos_d : cos_d;
        float cos_t;
        float F = fresnel_dielectric(cos_i, eta, &cos_t);
        if (u1 < F) {
            *d_out = reflect_dir(d, nf);
            *weight = (float3)(1.0f);
        } else {
            *d_out = normalize(d / eta + (cos_i / eta - cos_t) * nf);
            float s = radiance ? 1.0f / (eta * eta) : 1.0f;
            *weight = (float3)(s);
        }
        return 1;
    }
    if (b->type == BSDF_THINDIELECTRIC) {
        /* a thin slab (Mitsuba 3's thindielectric): reflection with the slab's total
         * reflectance R + T²R/(1 − R²) of the interface's R, else straight through */
        float cos_t;
        float R = fresnel_dielectric(fabs(cos_d), b->eta, &cos_t);
        if (R < 1.0f) R += (1.0f - R) * (1.0f - R) * R / (1.0f - R * R);
        *d_out = u1 < R ? reflect_dir(d, cos_d < 0.0f ? n : -n) : d;
        *weight = (float3)(1.0f);
        return 1;
    }
    /* the others: one-sided unless twosided */
    float3 nf = n;
    if (cos_d > 0.0f) {
        if (!b->twosided) return 0;
        nf = -n;
    }
    if (b->type == BSDF_CONDUCTOR) {
        *d_out = reflect_dir(d, nf);
        *weight = conductor_color(b, c.kd, fabs(cos_d));
    } else if (b->type == BSDF_ROUGHCONDUCTOR) {
        /* m from the microfacet sampler, for the direction the ray came from; the weight
         * f·cos/pdf is F·G1(in)G1(out)/G1*(in) (visible normals; F·G1(out) for GGX) or
         * F·G1(in)G1(out)(in·m)/(cos_in cos_m) */
        float3 wv = -d, ts, tt;
        make_frame(nf, &ts, &tt);
        float3 m = mf_sample(b->distribution, b->alpha, b->visible, ts, tt, nf, wv, u1, u2);
        float v_m = dot(wv, m), cos_v = dot(wv, nf), cos_m = dot(m, nf);
        float3 out = 2.0f * v_m * m - wv;
        float cos_out = dot(out, nf);
        if (!(v_m > 0.0f) || !(cos_out > 0.0f)) return 0;
        float g = mf_G1(b->distribution, b->alpha, cos_out, v_m);
        if (!b->visible)
            g *= mf_G1(b->distribution, b->alpha, cos_v, v_m) * v_m / (cos_v * cos_m);
        else if (b->distribution != MF_GGX)
            g *= mf_G1(b->distribution, b->alpha, cos_v, v_m)
                 / mf_G1_exact(b->distribution, b->alpha, cos_v, v_m);
        *d_out = out;
        *weight = conductor_color(b, c.kd, v_m) * g;
    } else if (b->type == BSDF_ROUGHPLASTIC) {
        /* one lobe, chosen with plastic_specular_prob (u1 rescaled), then the weight of the
         * mixture: f·cos / (p_s pdf_spec + (1 − p_s) pdf_diffuse), as Mitsuba 3 */
        float3 wv = -d;
        float ps = plastic_specular_prob(b, plastic_transmittance(b, dot(wv, nf)));
        float3 out;
        if (u1 < ps) {
            float3 ts, tt;
            make_frame(nf, &ts, &tt);
            u1 = fmin(u1 / ps, 0x1.fffffep-1f);
            float3 m = mf_sample(b->distribution, b->alpha, b->visible, ts, tt, nf, wv, u1, u2);
            out = 2.0f * dot(wv, m) * m - wv;
        } else {
            u1 = fmin((u1 - ps) / (1.0f - ps), 0x1.fffffep-1f);
            out = sample_cosine(nf, u1, u2);
        }
        float cos_out = dot(out, nf);
        float pdf = bsdf_pdf(b, nf, out, wv);
        if (!(cos_out > 0.0f) || !(pdf > 0.0f)) return 0;
        *d_out = out;
        *weight = bsdf_eval(b, c, nf, out, wv) * (cos_out / pdf);
    } else if (b->type == BSDF_PLASTIC) {                  /* its diffuse lobe: π f */
        float3 out = sample_cosine(nf, u1, u2);
        *d_out = out;
        *weight = bsdf_eval(b, c, nf, out, -d) * PI_F;
    } else {
        *d_out = sample_cosine(nf, u1, u2);
        *weight = c.kd;
    }
    return 1;
}

/* Smooth plastic's choice between its lobes for a ray arriving along d (Mitsuba 3's plastic):
 * the specular one with probability p_s = F w / (F w + (1 − F)(1 − w)), F the coating's Fresnel
 * reflectance at the arrival, w = spec_weight. Returns 1 for it, with *d_out the mirror
 * direction and *weight = ks F / p_s (a delta event); 0 for the diffuse lobe, with *weight =
 * 1 / (1 − p_s), after which bsdf_eval, bsdf_pdf and bsdf_sample are that lobe's (the part of
 * the BSDF with a density). From the back of a one-sided plastic: 0 with *weight 0. The other
 * BSDFs: 0 with *weight 1. u: one uniform, drawn only for plastic. */
inline int plastic_lobe(__global const Bsdf* b, SurfColor c, float3 n, float3 d, float u,
                        float3* d_out, float3* weight)
{
    *weight = (float3)(1.0f);
    if (b->type != BSDF_PLASTIC) return 0;
    float cos_d = dot(n, d);
    float3 nf = n;
    if (cos_d > 0.0f) {
        if (!b->twosided) { *weight = (float3)(0.0f); return 0; }
        nf = -n;
    }
    float ct;
    float F = fresnel_dielectric(fabs(cos_d), b->eta, &ct);
    float ps = F * b->spec_weight, pd = (1.0f - F) * (1.0f - b->spec_weight);
    ps = ps + pd > 0.0f ? ps / (ps + pd) : 0.0f;
    if (u < ps) {
        *d_out = reflect_dir(d, nf);
        *weight = c.ks * (F / ps);
        return 1;
    }
    *weight = (float3)(1.0f / (1.0f - ps));
    return 0;
}

/* Continue a ray that arrived along *d at surface point x (shape sh, BSDF b with its parameters c
 * there, geometric normal n):
 * sample the BSDF (u1, u2 and where it needs one u3, drawn in that order so every compiler gives
 * the same stream),
 * multiply *beta by the weight, switch *medium by the A.4 rule and move *o off the surface along
 * the new *d. Returns 0 if the path is absorbed. radiance: as in bsdf_sample. Shared by the light
 * tracer, the eye chain and the residual path tracer; surface_continue_u takes u1, u2, u3 from
 * the caller (R's stratified first bounce, common/qmc.h). */
ALWAYS_INLINE int surface_continue_u(__global const Shape* sh, __global const Bsdf* b, SurfColor c,
                                     float3 n, float3 x, int radiance, float3 u, float3* o,
                                     float3* d, float3* beta, int* medium)
{
    float3 d_out, w;
    if (!bsdf_sample(b, c, n, *d, u.x, u.y, u.z, radiance, &d_out, &w)) return 0;
    *beta *= w;
    *medium = medium_after(sh, n, d_out, *medium);
    *o = offset_ray(x, n, d_out);
    *d = d_out;
    return 1;
}

ALWAYS_INLINE int surface_continue(__global const Shape* sh, __global const Bsdf* b, SurfColor c,
                                   float3 n, float3 x, int radiance, Rng* rng, float3* o,
                                   float3* d, float3* beta, int* medium)
{
    float u1 = rng_next(rng);
    float u2 = rng_next(rng);
    float u3 = bsdf_wants_u3(b) ? rng_next(rng) : 0.0f;
    return surface_continue_u(sh, b, c, n, x, radiance, (float3)(u1, u2, u3), o, d, beta, medium);
}

/* The whole BSDF at a hit, for the light tracer: smooth plastic's lobe choice (plastic_lobe,
 * one uniform drawn first) and its mirror reflection or the rest by surface_continue; the other
 * BSDFs surface_continue alone. Returns 0 if the path is absorbed. */
ALWAYS_INLINE int surface_scatter(__global const Shape* sh, __global const Bsdf* b, SurfColor c,
                                  float3 n, float3 x, int radiance, Rng* rng, float3* o,
                                  float3* d, float3* beta, int* medium)
{
    if (b->type == BSDF_PLASTIC) {
        float3 d_out, w;
        int spec = plastic_lobe(b, c, n, *d, rng_next(rng), &d_out, &w);
        *beta *= w;
        if (!(w.x > 0.0f || w.y > 0.0f || w.z > 0.0f)) return 0;
        if (spec) {
            *medium = medium_after(sh, n, d_out, *medium);
            *o = offset_ray(x, n, d_out);
            *d = d_out;
            return 1;
        }
    }
    return surface_continue(sh, b, c, n, x, radiance, rng, o, d, beta, medium);
}
