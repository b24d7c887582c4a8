/* Homogeneous media for the VRL estimator and the light tracer: transmittance, the RGB
 * channel-mixture ("balance") free-flight sampler, the short-VRL factor, and the phase function.
 * ALGORITHM.md Part B §1–§3, §15.1–2. Units: distances in scene units, coefficients in
 * 1/scene-unit, phase functions in 1/sr.
 *
 * Free-flight sampling (§2, RGB note, with Mitsuba's extra mixing weight w_m = 1): pick a channel
 * c uniformly, draw t ~ Exp(σt_c). Then
 *     pdf_t(t)  = (1/3) Σ_c σt_c e^{−σt_c t}        (ff_pdf)
 *     P_surv(t) = (1/3) Σ_c e^{−σt_c t}             (ff_surv, the probability that the flight
 *                                                    exceeds t)
 * and the per-channel weights are T_c(t)·σs_c/pdf_t(t) for a medium event (ff_event_weight) and
 * T_c(t)/P_surv(t) for passing a surface at t (ff_pass_weight). The same T/P_surv is the short-VRL
 * factor T_l(v) of §3 (short_vrl_factor): a point at v on a short VRL exists only when the flight
 * exceeded v. Every ratio is computed with the smallest σt factored out, so that it stays finite
 * (between 0 and 3) for any distance, where T and P_surv themselves underflow in float32.
 *
 * A channel with σt_c = 0 is allowed: its flights are infinite (ff_sample returns INFINITY) and the
 * mixture still covers the other channels.
 *
 * Phase function: phase_eval(g, cosθ) is Henyey–Greenstein as a function of the cosine between
 * the propagation direction before scattering and the propagation direction after it (g > 0:
 * forward scattering). This is Mitsuba 3's HG (which takes cos = wi·wo with wi pointing back
 * along the incident ray, i.e. our −cosθ). g = 0 gives exactly the isotropic 1/(4π).
 */
#pragma once
#include "common/math.h"
#include "types.h"

/* ---- Inline math for the innermost loops --------------------------------------------------------
 * This PoCL build calls every OpenCL builtin (dot, cross, sqrt, fabs, exp, atan2, ...) out of line
 * and does not inline ordinary `inline` functions, and its work-item loop vectoriser gives up on
 * any vector-typed arithmetic (float3 a - b is a <3 x float> instruction: "instruction return type
 * cannot be vectorized"). So the code of this file and of estimator.h uses float3 only as a
 * container: every operation is component-wise scalar arithmetic (vm_add, vm_sub, ...), and the
 * vm_* functions below are plain arithmetic (Cephes single-precision polynomials, 1–2 ulp) that
 * LLVM inlines. A kernel that keeps to this (one pair per work-item, no builtins, no float3
 * operators) is vectorised 8-wide by PoCL. VRL_INLINE forces inlining under Clang (PoCL) and is
 * plain `inline` elsewhere (NVIDIA's compiler inlines anyway). */
#define VRL_INLINE ALWAYS_INLINE   /* common/math.h */
#if defined(__has_builtin)
#if __has_builtin(__builtin_sqrtf)
#define VM_SQRT(x) __builtin_sqrtf(x)
#endif
#endif
#ifndef VM_SQRT
#define VM_SQRT(x) sqrt(x)
#endif

VRL_INLINE float vm_sqrt(float x) { return VM_SQRT(x); }
VRL_INLINE float vm_abs(float x) { return x < 0.0f ? -x : x; }
VRL_INLINE float vm_dot(float3 a, float3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
VRL_INLINE float3 vm_add(float3 a, float3 b) { return (float3)(a.x + b.x, a.y + b.y, a.z + b.z); }
VRL_INLINE float3 vm_sub(float3 a, float3 b) { return (float3)(a.x - b.x, a.y - b.y, a.z - b.z); }
VRL_INLINE float3 vm_mul(float3 a, float3 b) { return (float3)(a.x * b.x, a.y * b.y, a.z * b.z); }
VRL_INLINE float3 vm_scale(float3 a, float s) { return (float3)(a.x * s, a.y * s, a.z * s); }
/* a + s b */
VRL_INLINE float3 vm_madd(float3 a, float s, float3 b)
{
    return (float3)(a.x + s * b.x, a.y + s * b.y, a.z + s * b.z);
}
VRL_INLINE float vm_luminance(float3 c) { return 0.212671f * c.x + 0.715160f * c.y + 0.072169f * c.z; }
VRL_INLINE float3 vm_cross(float3 a, float3 b)
{
    return (float3)(a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x);
}

/* e^x, relative error ~1 ulp for x in [−87, 88] (Cephes expf); 0 below −87, 88 is the top. */
VRL_INLINE float vm_exp(float x)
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
VRL_INLINE float vm_log(float x)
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
VRL_INLINE float vm_log1p(float z)
{
    float w = 1.0f + z;
    float l = vm_log(w);
    float wm = w - 1.0f;
    return wm == 0.0f ? z : l * (z / (wm == 0.0f ? 1.0f : wm));
}

/* e^x − 1 for x ≥ 0: a Taylor polynomial below 0.5 (relative error < 1e-7), exp(x) − 1 above. */
VRL_INLINE float vm_expm1(float x)
{
    float p = x * (1.0f + x * (0.5f + x * (1.0f / 6.0f + x * (1.0f / 24.0f + x * (1.0f / 120.0f
              + x * (1.0f / 720.0f + x * (1.0f / 5040.0f + x * (1.0f / 40320.0f))))))));
    float q = vm_exp(x) - 1.0f;
    return x < 0.5f ? p : q;
}

/* atan(a) for a in [0, 1] (Cephes atanf: reduction at tan(π/8), then an odd polynomial). */
VRL_INLINE float vm_atan01(float a)
{
    int big = a > 0.414213562373095f;
    float t = big ? (a - 1.0f) / (a + 1.0f) : a;
    float z = t * t;
    float y = (((8.05374449538e-2f * z - 1.38776856032e-1f) * z + 1.99777106478e-1f) * z
               - 3.33329491539e-1f) * z * t + t;
    return big ? y + 0.785398163397448f : y;
}

/* atan2(y, x) for y ≥ 0 (result in [0, π]); 0 when both are 0. */
VRL_INLINE float vm_atan2p(float y, float x)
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
VRL_INLINE float vm_sincos(float th, float* c)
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

/* σt and σs of a Medium (already scaled) as private vectors, and its HG asymmetry (0 when the
 * medium is isotropic, so that phase_eval is correct for both phase kinds). */
VRL_INLINE float3 medium_sigma_t(Medium m) { return (float3)(m.sigma_t[0], m.sigma_t[1], m.sigma_t[2]); }
VRL_INLINE float3 medium_sigma_s(Medium m) { return (float3)(m.sigma_s[0], m.sigma_s[1], m.sigma_s[2]); }
VRL_INLINE float medium_g(Medium m) { return m.phase == PHASE_HG ? m.g : 0.0f; }

/* Transmittance over a distance d, per channel: T(d) = exp(−σt d)  (§1). */
VRL_INLINE float3 hom_transmittance(float3 sigma_t, float d)
{
    return (float3)(vm_exp(-sigma_t.x * d), vm_exp(-sigma_t.y * d), vm_exp(-sigma_t.z * d));
}

VRL_INLINE float min3f(float3 c) { float m = c.x < c.y ? c.x : c.y; return m < c.z ? m : c.z; }

/* Free-flight pdf of the channel mixture (§2):  pdf_t(t) = (1/3) Σ_c σt_c e^{−σt_c t}. */
VRL_INLINE float ff_pdf(float3 sigma_t, float t)
{
    float3 T = hom_transmittance(sigma_t, t);
    return (sigma_t.x * T.x + sigma_t.y * T.y + sigma_t.z * T.z) * (1.0f / 3.0f);
}

/* Survival probability of the channel mixture (§2):  P_surv(t) = (1/3) Σ_c e^{−σt_c t}. */
VRL_INLINE float ff_surv(float3 sigma_t, float t)
{
    float3 T = hom_transmittance(sigma_t, t);
    return (T.x + T.y + T.z) * (1.0f / 3.0f);
}

/* Sample a free-flight distance: channel from xi_c, distance from xi_t (both uniform in [0,1)).
 * Returns INFINITY when the chosen channel has σt = 0. */
VRL_INLINE float ff_sample(float3 sigma_t, float xi_c, float xi_t)
{
    float s = xi_c < (1.0f / 3.0f) ? sigma_t.x : (xi_c < (2.0f / 3.0f) ? sigma_t.y : sigma_t.z);
    float t = -vm_log(1.0f - xi_t);                 /* Exp(1), finite since xi_t < 1 */
    return s > 0.0f ? t / s : INFINITY;
}

/* T_c(t) / P_surv(t) per channel: the weight for passing a surface at t and the short-VRL factor
 * T_l(v) of §3 (exactly 1 for grey σt). With m = min σt:  T_c/P = 3 / Σ_k e^{−(σt_k − σt_c) t}
 * = 3 e^{−(σt_c−m)t} / Σ_k e^{−(σt_k−m)t}, each exponent ≤ 0, so nothing overflows. */
VRL_INLINE float3 ff_pass_weight(float3 sigma_t, float t)
{
    float m = min3f(sigma_t);
    float3 Tm = hom_transmittance((float3)(sigma_t.x - m, sigma_t.y - m, sigma_t.z - m), t);
    return vm_scale(Tm, 3.0f / (Tm.x + Tm.y + Tm.z));   /* Tm in (0, 1], one component is 1 */
}
VRL_INLINE float3 short_vrl_factor(float3 sigma_t, float v) { return ff_pass_weight(sigma_t, v); }

/* T_c(t) σs_c / pdf_t(t) per channel: the throughput factor of a sampled medium event (§2).
 * Same shift by the smallest σt as above. */
VRL_INLINE float3 ff_event_weight(float3 sigma_t, float3 sigma_s, float t)
{
    float m = min3f(sigma_t);
    float3 Tm = hom_transmittance((float3)(sigma_t.x - m, sigma_t.y - m, sigma_t.z - m), t);
    return vm_scale(vm_mul(sigma_s, Tm), 3.0f / vm_dot(sigma_t, Tm));
}

/* Henyey–Greenstein phase function in 1/sr (see the top comment for the sign convention):
 *   f_p(cosθ) = (1 − g²) / (4π (1 + g² − 2g cosθ)^{3/2}). */
VRL_INLINE float phase_hg(float g, float cos_theta)
{
    float t = 1.0f + g * g - 2.0f * g * cos_theta;
    return INV_4PI_F * (1.0f - g * g) / (t * vm_sqrt(t));
}

/* Phase function value: isotropic for g == 0 (no square root), HG otherwise. cos_theta is
 * dot(propagation in, propagation out). */
VRL_INLINE float phase_eval(float g, float cos_theta)
{
    return g == 0.0f ? INV_4PI_F : phase_hg(g, cos_theta);
}
