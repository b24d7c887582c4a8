/* Warps from [0,1)² to directions and discrete choices. */
#pragma once
#include "common/math.h"

inline float3 sample_uniform_sphere(float u1, float u2)
{
    float z = 1.0f - 2.0f * u1;
    float r = sqrt(fmax(0.0f, 1.0f - z * z));
    float phi = 2.0f * PI_F * u2;
    return (float3)(r * cos(phi), r * sin(phi), z);
}

/* Uniform over the cone of unit axis a whose directions have 1 − cos θ < om (solid angle 2π·om;
 * om = 2 is the whole sphere). om rather than cos θ_max, so that a narrow cone keeps its
 * precision: 1 − cos² is computed as om_u (2 − om_u). */
inline float3 sample_uniform_cone(float3 a, float om, float u1, float u2)
{
    float omu = u1 * om, ct = 1.0f - omu, st = sqrt(fmax(0.0f, omu * (2.0f - omu)));
    float3 b1, b2;
    make_frame(a, &b1, &b2);
    float ph = 2.0f * PI_F * u2;
    return ct * a + st * (cos(ph) * b1 + sin(ph) * b2);
}

/* Henyey–Greenstein: a direction around the propagation direction d with mean cosine g
 * (g > 0 forward). The weight f_p/pdf is 1. */
inline float3 sample_hg(float3 d, float g, float u1, float u2)
{
    float c;
    if (fabs(g) < 1e-3f) {
        c = 1.0f - 2.0f * u1;
    } else {
        float sq = (1.0f - g * g) / (1.0f + g - 2.0f * g * u1);
        c = (1.0f + g * g - sq * sq) / (2.0f * g);
    }
    c = clamp(c, -1.0f, 1.0f);
    float s = sqrt(fmax(0.0f, 1.0f - c * c));
    float phi = 2.0f * PI_F * u2;
    float3 a, b;
    make_frame(d, &a, &b);
    return normalize(s * cos(phi) * a + s * sin(phi) * b + c * d);
}

/* Index of the first CDF entry > u in cdf[0..n) (cdf[n-1] = 1), by binary search. */
/* A point uniform on the unit disk (polar: r = sqrt(u1), φ = 2π u2). */
inline float2 sample_uniform_disk(float u1, float u2)
{
    float r = sqrt(u1), ph = 2.0f * PI_F * u2;
    return (float2)(r * cos(ph), r * sin(ph));
}

inline int sample_cdf(__global const float* cdf, int n, float u)
{
    int lo = 0, hi = n - 1;
    while (lo < hi) {
        int mid = (lo + hi) >> 1;
        if (cdf[mid] > u) hi = mid; else lo = mid + 1;
    }
    return lo;
}
