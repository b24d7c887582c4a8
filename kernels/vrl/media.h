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

/* Hot-path code here and in estimator.h keeps to the inline vm_* math of common/vmath.h (why:
 * see there). */
#define VRL_INLINE ALWAYS_INLINE   /* common/math.h */
#include "common/vmath.h"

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

/* Phase-aware equi-angular sampling (issue 12; vrl/pair.h has the lane form and the derivation):
 * an angle θ ∈ [0, Δ] from the start angle (cos c0, sin s0) drawn from the piecewise-linear
 * density through phase_hg(g, −sin(start + kΔ/PHASE_SEGS)), k = 0 … PHASE_SEGS, with an exact
 * pdf. Returns θ and *w = 1 / p(θ), p the density of θ on [0, Δ]: the factor that replaces Δ
 * in an equi-angular weight (uniform θ: *w = Δ). Used by D's single scattering (direct.cl): the phase cosine at
 * x(u) towards a light point is −sin α of the equi-angular angle α. */
#define PHASE_SEGS 8

VRL_INLINE float phase_angle_sample(float delta, float c0, float s0, float g, float xi, float* w)
{
    float cd;
    float sd = vm_sincos(delta * (1.0f / PHASE_SEGS), &cd);
    float f[PHASE_SEGS + 1];
    float ca = c0, sa = s0, tot = 0.0f;
    for (int k = 0; k <= PHASE_SEGS; ++k) {
        f[k] = phase_hg(g, -sa);
        float cn = ca * cd - sa * sd;
        sa = sa * cd + ca * sd;
        ca = cn;
    }
    for (int k = 0; k < PHASE_SEGS; ++k) tot += f[k] + f[k + 1];
    float target = xi * tot, cum = 0.0f;
    int k = 0;
    while (k < PHASE_SEGS - 1 && cum + f[k] + f[k + 1] <= target) {
        cum += f[k] + f[k + 1];
        ++k;
    }
    float fa = f[k], fb = f[k + 1];
    float r = (target - cum) / (fa + fb);
    r = r > 0.0f ? (r < 1.0f ? r : 1.0f) : 0.0f;
    float t = r * (fa + fb) / (fa + vm_sqrt(fa * fa + (fb * fb - fa * fa) * r));
    t = t < 1.0f ? t : 1.0f;
    *w = delta * tot / ((2.0f * PHASE_SEGS) * (fa + (fb - fa) * t));
    return (k + t) * delta * (1.0f / PHASE_SEGS);
}
