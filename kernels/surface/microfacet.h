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
 * m = (wo + wi)/|wo + wi|. Sampling draws m and reflects: visible normals (pdf of wi:
 * G1(wo, m) D(m) / (4 cos θo)) for GGX; the full distribution D(m) cos θm (pdf of wi:
 * D(m) cos θm / (4 wo·m)) for Beckmann, and for GGX when visible sampling is off. */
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
    if (dist == MF_GGX && visible) return mf_G1(dist, alpha, cos_o, o_m) * d / (4.0f * cos_o);
    return d * cos_m / (4.0f * o_m);
}
