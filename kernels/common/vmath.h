/* Inline scalar math (vm_*): component-wise float3 helpers and Cephes single-precision
 * polynomials (1–2 ulp) for exp, log, log1p, expm1, atan2 (y >= 0) and sincos.
 *
 * This PoCL build calls every OpenCL builtin (dot, cross, sqrt, fabs, exp, atan2, ...) out of
 * line, does not inline ordinary `inline` functions, and its work-item loop vectoriser gives up
 * on vector-typed arithmetic (a float3 a - b is a <3 x float> instruction). Code on hot paths
 * therefore uses float3 only as a container and these ALWAYS_INLINE helpers for arithmetic. */
#pragma once
#include "common/math.h"

#if defined(__has_builtin)
#if __has_builtin(__builtin_sqrtf)
#define VM_SQRT(x) __builtin_sqrtf(x)
#endif
#endif
#ifndef VM_SQRT
#define VM_SQRT(x) sqrt(x)
#endif

ALWAYS_INLINE float vm_sqrt(float x) { return VM_SQRT(x); }
ALWAYS_INLINE float vm_abs(float x) { return x < 0.0f ? -x : x; }
ALWAYS_INLINE float vm_dot(float3 a, float3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
ALWAYS_INLINE float3 vm_add(float3 a, float3 b) { return (float3)(a.x + b.x, a.y + b.y, a.z + b.z); }
ALWAYS_INLINE float3 vm_sub(float3 a, float3 b) { return (float3)(a.x - b.x, a.y - b.y, a.z - b.z); }
ALWAYS_INLINE float3 vm_mul(float3 a, float3 b) { return (float3)(a.x * b.x, a.y * b.y, a.z * b.z); }
ALWAYS_INLINE float3 vm_scale(float3 a, float s) { return (float3)(a.x * s, a.y * s, a.z * s); }
/* a + s b */
ALWAYS_INLINE float3 vm_madd(float3 a, float s, float3 b)
{
    return (float3)(a.x + s * b.x, a.y + s * b.y, a.z + s * b.z);
}
ALWAYS_INLINE float vm_luminance(float3 c) { return 0.212671f * c.x + 0.715160f * c.y + 0.072169f * c.z; }
ALWAYS_INLINE float3 vm_cross(float3 a, float3 b)
{
    return (float3)(a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x);
}

/* e^x, relative error ~1 ulp for x in [−87, 88] (Cephes expf); 0 below −87, 88 is the top. */
ALWAYS_INLINE float vm_exp(float x)
{
    float xc = x < -87.0f ? -87.0f : (x > 88.0f ? 88.0f : x);
    float t = xc * 1.44269504088896341f;
    int n = (int)(t + (t >= 0.0f ? 0.5f : -0.5f));
    float fn = (float)n;
    float r = xc - fn * 0.693359375f - fn * -2.12194440e-4f;
    float z = r * r;
    float p = (((((1.9875691500e-4f * r + 1.3981999507e-3f) * r + 8.3334519073e-3f) * r
                 + 4.1665795894e-2f) * r + 1.6666665459e-1f) * r + 5.0000001201e-1f) * z + r + 1.0f;
    float e = p * as_float((n + 127) << 23);            /* n in [−125, 127]: a normal 2^n */
    return x < -87.0f ? 0.0f : e;
}

/* ln x for finite x > 0 (normal numbers), ~1 ulp (Cephes logf). */
ALWAYS_INLINE float vm_log(float x)
{
    int i = as_int(x);
    int e = ((i >> 23) & 0xff) - 126;
    float m = as_float((i & 0x007fffff) | 0x3f000000);   /* x = m 2^e, m in [0.5, 1) */
    int lo = m < 0.707106781186547524f;
    e = lo ? e - 1 : e;
    float r = lo ? m + m - 1.0f : m - 1.0f;
    float z = r * r;
    float y = ((((((((7.0376836292e-2f * r - 1.1514610310e-1f) * r + 1.1676998740e-1f) * r
                   - 1.2420140846e-1f) * r + 1.4249322787e-1f) * r - 1.6668057665e-1f) * r
                 + 2.0000714765e-1f) * r - 2.4999993993e-1f) * r + 3.3333331174e-1f) * r * z;
    float fe = (float)e;
    y += -2.12194440e-4f * fe;
    y += -0.5f * z;
    return r + y + 0.693359375f * fe;
}

/* ln(1 + z) for z ≥ 0, accurate also for tiny z (Kahan: log(w)·z/(w−1), w = 1 + z). */
ALWAYS_INLINE float vm_log1p(float z)
{
    float w = 1.0f + z;
    float l = vm_log(w);
    float wm = w - 1.0f;
    return wm == 0.0f ? z : l * (z / (wm == 0.0f ? 1.0f : wm));
}

/* e^x − 1 for x ≥ 0: a Taylor polynomial below 0.5 (relative error < 1e-7), exp(x) − 1 above. */
ALWAYS_INLINE float vm_expm1(float x)
{
    float p = x * (1.0f + x * (0.5f + x * (1.0f / 6.0f + x * (1.0f / 24.0f + x * (1.0f / 120.0f
              + x * (1.0f / 720.0f + x * (1.0f / 5040.0f + x * (1.0f / 40320.0f))))))));
    float q = vm_exp(x) - 1.0f;
    return x < 0.5f ? p : q;
}

/* atan(a) for a in [0, 1] (Cephes atanf: reduction at tan(π/8), then an odd polynomial). */
ALWAYS_INLINE float vm_atan01(float a)
{
    int big = a > 0.414213562373095f;
    float t = big ? (a - 1.0f) / (a + 1.0f) : a;
    float z = t * t;
    float y = (((8.05374449538e-2f * z - 1.38776856032e-1f) * z + 1.99777106478e-1f) * z
               - 3.33329491539e-1f) * z * t + t;
    return big ? y + 0.785398163397448f : y;
}

/* atan2(y, x) for y ≥ 0 (result in [0, π]); 0 when both are 0. */
ALWAYS_INLINE float vm_atan2p(float y, float x)
{
    float ax = vm_abs(x);
    int swap = y > ax;
    float num = swap ? ax : y, den = swap ? y : ax;
    float a = vm_atan01(den > 0.0f ? num / den : 0.0f);
    a = swap ? 1.57079632679489662f - a : a;
    return x < 0.0f ? 3.14159265358979324f - a : a;
}

/* sin and cos of θ in [0, π] (θ in [−π/4, 5π/4] works): quadrant reduction with a two-part π/2,
 * Cephes sinf/cosf polynomials on [−π/4, π/4]; relative precision is kept near θ = 0. */
ALWAYS_INLINE float vm_sincos(float th, float* c)
{
    int k = (int)(th * 0.636619772367581343f + 0.5f);   /* round(θ / (π/2)), θ ≥ 0 */
    float fk = (float)k;
    float r = th - fk * 1.5703125f - fk * 4.837512969970703125e-4f - fk * 7.549789948768648e-8f;
    float z = r * r;
    float sr = ((-1.9515295891e-4f * z + 8.3321608736e-3f) * z - 1.6666654611e-1f) * z * r + r;
    float cr = ((2.443315711809948e-5f * z - 1.388731625493765e-3f) * z + 4.166664568298827e-2f)
               * z * z - 0.5f * z + 1.0f;
    float s = k == 0 ? sr : (k == 1 ? cr : -sr);
    *c = k == 0 ? cr : (k == 1 ? -sr : -cr);
    return s;
}

