/* Isotropic microfacet distributions for the rough conductor (Mitsuba 3's microfacet.h and
 * roughconductor; Walter et al. 2007, "Microfacet models for refraction through rough surfaces";
 * Heitz 2018, "Sampling the GGX distribution of visible normals").
 *
 * Inputs: the distribution (MF_BECKMANN | MF_GGX), the roughness alpha, and cosines against the
 * shading normal n of the unit directions involved (both pointing away from the surface): the
 * half vector m, the viewer's wo, the light's wi. Outputs are unitless (G1), 1/sr (D, pdfs).
 *   D(m)      Beckmann  exp(−tan²θm / α²) / (π α² cos⁴θm)
 *             GGX       α² / (π (cos²θm (α² − 1) + 1)²)
 *   G1(v, m)  Smith's masking, 0 unless (v·m)(v·n) > 0; Beckmann by the rational fit of Walter
 *             et al. (eq. 27, as Mitsuba), GGX exactly: 2 / (1 + √(1 + α² tan²θv)).
 * The BSDF (surface/bsdf.h) is f = R F(wo·m) D(m) G1(wo, m) G1(wi, m) / (4 cos θo cos θi) with
 * m = (wo + wi)/|wo + wi|. Sampling draws m and reflects, from the visible normals (pdf of wi:
 * G1*(wo) D(m) / (4 cos θo), where G1* is the exact Smith term that normalises them: GGX's G1,
 * and for Beckmann 1/(1 + Λ), Λ = (erf(a) − 1)/2 + exp(−a²)/(2a√π), a = 1/(α tan θo), of which
 * the rational G1 is a fit), or with visible sampling off from the full distribution D(m) cos θm
 * (pdf of wi: D(m) cos θm / (4 wo·m)).
 * Visible normals: wo is stretched to the α = 1 configuration, where GGX's visible normals are
 * the projected hemisphere (Heitz 2018) and Beckmann's slopes (x̃, ỹ), in the frame where wo
 * lies in the xz plane at θ, have the density ∝ exp(−x̃² − ỹ²) (cot θ − x̃)⁺: ỹ is normal with
 * variance 1/2, x̃ inverts the CDF ∝ cot θ (√π/2)(1 + erf x̃) + exp(−x̃²)/2 (Heitz & d'Eon 2014;
 * here by a bracketed Newton iteration); the normal is then turned back and unstretched. */
#pragma once
#include "types.h"
#include "common/math.h"

ALWAYS_INLINE float mf_D(int dist, float alpha, float cos_m)
{
    if (!(cos_m > 0.0f)) return 0.0f;
    float a2 = alpha * alpha, c2 = cos_m * cos_m;
    float d;
    if (dist == MF_GGX) {
        float t = c2 * (a2 - 1.0f) + 1.0f;
        d = a2 / (PI_F * t * t);
    } else {
        d = exp(-(1.0f - c2) / (c2 * a2)) / (PI_F * a2 * c2 * c2);
    }
    return d * cos_m > 1e-20f ? d : 0.0f;               /* Mitsuba's underflow guard */
}

/* Smith's G1 for direction v (cos_v = v·n) and microfacet normal m (v_m = v·m). */
ALWAYS_INLINE float mf_G1(int dist, float alpha, float cos_v, float v_m)
{
    if (!(v_m * cos_v > 0.0f)) return 0.0f;
    float s2 = 1.0f - cos_v * cos_v;
    if (!(s2 > 0.0f)) return 1.0f;                      /* along the normal */
    float t2 = alpha * alpha * s2 / (cos_v * cos_v);    /* α² tan²θv */
    if (dist == MF_GGX) return 2.0f / (1.0f + sqrt(1.0f + t2));
    float a = rsqrt(t2);
    if (a >= 1.6f) return 1.0f;
    return (3.535f * a + 2.181f * a * a) / (1.0f + 2.276f * a + 2.577f * a * a);
}

/* The exact Smith G1 of the visible normals' normalisation (see above); GGX's is mf_G1. */
ALWAYS_INLINE float mf_G1_exact(int dist, float alpha, float cos_v, float v_m)
{
    if (dist == MF_GGX) return mf_G1(dist, alpha, cos_v, v_m);
    if (!(v_m * cos_v > 0.0f)) return 0.0f;
    float s2 = 1.0f - cos_v * cos_v;
    if (!(s2 > 0.0f)) return 1.0f;
    float a = cos_v / (alpha * sqrt(s2));
    if (a > 6.0f) return 1.0f;                          /* Λ < 1e-17 */
    float lambda = 0.5f * (erf(a) - 1.0f) + exp(-a * a) / (2.0f * a * 1.7724538509f);
    return 1.0f / (1.0f + lambda);
}

/* x with erf(x) = v, |v| < 1: Newton's method from Winitzki's closed form (error < 2e-3). */
ALWAYS_INLINE float mf_erfinv(float v)
{
    float l = log((1.0f - v) * (1.0f + v));
    float k = 4.3308f + 0.5f * l;                        /* 2/(π·0.147) + ln(1 − v²)/2 */
    float x = copysign(sqrt(fmax(sqrt(k * k - l / 0.147f) - k, 0.0f)), v);
    for (int i = 0; i < 3; ++i)
        x -= (erf(x) - v) / (1.1283791671f * exp(-x * x));
    return x;
}

/* Beckmann's stretched visible slope x̃ for cot θ = c ≥ 0: the root of the CDF's
 * cot θ (√π/2)(1 + erf x) + exp(−x²)/2 = u · (its value at x = c), kept inside a bracket. */
ALWAYS_INLINE float mf_beckmann_slope_x(float c, float u)
{
    const float h = 0.8862269255f;                      /* √π / 2 */
    float target = u * (c * h * erfc(-c) + 0.5f * exp(-c * c));     /* 1 + erf x = erfc(−x) */
    float lo = -6.0f, hi = c, x = c - 1.0f;
    for (int i = 0; i < 40; ++i) {
        float g = c * h * erfc(-x) + 0.5f * exp(-x * x) - target;
        if (fabs(g) <= 1e-7f * target) break;
        if (g > 0.0f) hi = x; else lo = x;
        float dg = exp(-x * x) * (c - x);
        float nx = dg > 0.0f ? x - g / dg : 0.5f * (lo + hi);
        x = (nx > lo && nx < hi) ? nx : 0.5f * (lo + hi);
        if (hi - lo < 1e-6f * (1.0f + fabs(x))) break;
    }
    return x;
}

/* A microfacet normal in the frame (s, t, n), for the viewer direction wo (wo·n > 0). */
ALWAYS_INLINE float3 mf_sample(int dist, float alpha, int visible, float3 s, float3 t, float3 n,
                               float3 wo, float u1, float u2)
{
    float phi = 2.0f * PI_F * u2;
    if (dist == MF_GGX && visible) {
        /* the visible hemisphere of the stretched (α = 1) configuration, unstretched */
        float3 v = normalize((float3)(alpha * dot(wo, s), alpha * dot(wo, t), dot(wo, n)));
        float l2 = v.x * v.x + v.y * v.y;
        float3 t1 = l2 > 0.0f ? (float3)(-v.y, v.x, 0.0f) * rsqrt(l2) : (float3)(1.0f, 0.0f, 0.0f);
        float3 t2 = cross(v, t1);
        float r = sqrt(u1);
        float p1 = r * cos(phi), p2 = r * sin(phi);
        float h = 0.5f * (1.0f + v.z);
        p2 = (1.0f - h) * sqrt(fmax(1.0f - p1 * p1, 0.0f)) + h * p2;
        float3 nh = p1 * t1 + p2 * t2 + sqrt(fmax(1.0f - p1 * p1 - p2 * p2, 0.0f)) * v;
        float3 ml = normalize((float3)(alpha * nh.x, alpha * nh.y, fmax(nh.z, 0.0f)));
        return ml.x * s + ml.y * t + ml.z * n;
    }
    if (visible) {
        /* Beckmann: slopes of the stretched configuration, turned by wo's azimuth, unstretched */
        float3 v = (float3)(alpha * dot(wo, s), alpha * dot(wo, t), dot(wo, n));
        float l2 = v.x * v.x + v.y * v.y, lv = sqrt(l2 + v.z * v.z);
        float cp = 1.0f, sp = 0.0f, sx;
        u1 = clamp(u1, 1e-6f, 1.0f - 1e-6f);
        u2 = clamp(u2, 1e-6f, 1.0f - 1e-6f);
        if (l2 > 1e-12f * lv * lv) {
            float il = rsqrt(l2);
            cp = v.x * il; sp = v.y * il;
            sx = mf_beckmann_slope_x(v.z * il, u1);           /* cot θ = z / |xy| */
        } else {
            sx = mf_erfinv(2.0f * u1 - 1.0f);                 /* normal incidence: both normal */
        }
        float sy = mf_erfinv(2.0f * u2 - 1.0f);
        float x = alpha * (cp * sx - sp * sy), y = alpha * (sp * sx + cp * sy);
        float3 ml = normalize((float3)(-x, -y, 1.0f));
        return ml.x * s + ml.y * t + ml.z * n;
    }
    /* D(m) cos θm: tan²θm = −α² ln(1 − u1) (Beckmann), α² u1 / (1 − u1) (GGX) */
    float a2 = alpha * alpha;
    float t2 = dist == MF_GGX ? a2 * u1 / (1.0f - u1) : -a2 * log(1.0f - u1);
    float c = rsqrt(1.0f + t2), sn = sqrt(fmax(1.0f - c * c, 0.0f));
    return (sn * cos(phi)) * s + (sn * sin(phi)) * t + c * n;
}

/* The pdf (solid angle) with which mf_sample + reflection picks wi, for the viewer wo. */
ALWAYS_INLINE float mf_pdf(int dist, float alpha, int visible, float cos_o, float cos_m, float o_m)
{
    if (!(cos_o > 0.0f) || !(o_m > 0.0f)) return 0.0f;
    float d = mf_D(dist, alpha, cos_m);
    if (visible) return mf_G1_exact(dist, alpha, cos_o, o_m) * d / (4.0f * cos_o);
    return d * cos_m / (4.0f * o_m);
}
