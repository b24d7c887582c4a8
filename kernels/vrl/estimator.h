/* The Virtual Ray Light estimator: one sample of a (eye segment, VRL) or (surface point, VRL) pair.
 * ALGORITHM.md Part B §3 (integrals), §4.1–4.2 (estimators and pdfs), §5 (per-pair statistics),
 * §15.3–4 (singularities, float precision).
 *
 * Units: lengths in scene units; σs, σt in 1/scene-unit; phase functions f_p in 1/sr; f_s in 1/sr;
 * VRL power Φ (Vrl.pr/pg/pb) in W, already divided by N_p; the result is radiance, W/(m² sr).
 *
 * Notation (§1): VRL y(v) = s + v ω_l, v ∈ [0, ℓ]; eye segment x(u) = e + u ω_j, u ∈ [0, U].
 *
 * ---- Medium → medium (§3, §4.1) ------------------------------------------------------------------
 *   L_vv = Φ ∫_0^U ∫_0^ℓ σs(y) f_p(ω_l·ω_yx) σs(x) f_p(ω_yx·(−ω_j)) T_l(v) T_conn(‖x−y‖) V(x,y) T(u)
 *          / ‖x−y‖²  dv du                                                              (§3)
 *   with ω_yx = (x−y)/‖x−y‖ (light travels from y to x, then to the eye along −ω_j).
 *
 * vrl_sample_vv draws (v, u) with pdf p(v) p(u|v) and returns the geometric weight
 *   G = 1 / (p(v) p(u|v) ‖x−y‖²),
 * an unbiased estimate of ∫∫ 1/‖x−y‖² du dv. The full one-sample estimator is (§4.1 step 4)
 *   F_vv = Φ · σs(y) f_p(y) · σs(x) f_p(x) · T_l(v) · T(u) · [T_conn(‖x−y‖) · V(x,y)] · G.
 *
 *  Step 1 (infinite-line closest points, §4.1.1). w0 = e − s, c = ω_j × ω_l, sθ = ‖c‖ (the cross
 *   product, not sqrt(1 − b²): float32). The line distance is h = |w0·c| / sθ, clamped to h ≥ h_min.
 *   Instead of v_h (which is O(‖w0‖/sθ²) and would cancel catastrophically in v = v_h + v̂ for
 *   near-parallel lines) we work with x(v) = sθ v̂ / h, v̂ = v − v_h:
 *     x0 = x(0) = −(p·w0)/(sθ h),  p = c × ω_j = ω_l − (ω_l·ω_j) ω_j,  x1 = x(ℓ) = x0 + sθ ℓ/h,
 *   so that D(v) = sqrt(h² + sθ² v̂²) = h sqrt(1 + x²) and A_k = asinh(x_k). (v_h = p·w0/sθ² is the
 *   VRL-line point in the plane through the eye line spanned by ω_j and c; unlike (q − b d)/sθ²
 *   it stays exact when the float32 directions are not exactly unit.)
 *  Step 2 (sinh sampler, §4.1.2). p(v) = sθ / (ΔA · D(v)), ΔA = A1 − A0; v̂ = (h/sθ) sinh(A0 + ξ1 ΔA).
 *   Float32 form: mirror the segment so that x0 + x1 ≥ 0 (then x1 > 0 and |x0| ≤ x1); with
 *   g(x) = x + sqrt(1+x²) (= 1/(sqrt(1+x²) − x) for x < 0),
 *     ΔA = log1p( (x1−x0)(1 + (x1+x0)/(s1+s0)) / g(x0) ),  s_k = sqrt(1 + x_k²),
 *   and, measured from the (mirrored) start, with θ = ξ1 ΔA and m = expm1(θ):
 *     v' = (h/sθ)(sinh(A0+θ) − x0) = (h/sθ) · m (g(x0) m + 2 s0) / (2 (1 + m))
 *   (x0 + s0 written as g(x0): for x0 ≪ 0 it is the difference of two nearly equal numbers).
 *   No term cancels, so close, far-away and near-parallel configurations keep full precision.
 *  Step 3 (equi-angular u | v, §4.1.3). t_y = (y − e)·ω_j, D = D(v) (the analytic form, so the
 *   cancellation of step 4 is exact); p(u|v) = D / (Δα ‖x(u) − y‖²) with
 *     Δα = α1 − α0 = atan2(U D, D² − t_y (U − t_y))        (no cancellation of two near-π/2 atans)
 *     u  = t_y + D tan(α0 + θ) = sinθ (D² + t_y²) / (D cosθ + t_y sinθ),  θ = ξ2 Δα.
 *  Step 4 (§4.1.4). G = ΔA Δα / sθ: the 1/‖x−y‖², the D of p(v) and the D of p(u|v) cancel. G
 *   grows only like log(1/h) when the VRL passes through the eye ray (no spike).
 *  Step 5 (near-parallel, §4.1.5). For sθ < VRL_PARALLEL_SIN = 1e-4: uniform v, p(v) = 1/ℓ, D is the
 *   distance from y to the eye line (clamped ≥ h_min), and G = ℓ Δα / D. The 1/D growth for
 *   collinear segments is the genuine singularity of the integral (§15.4); no other clamp is done.
 *
 * ---- Medium → surface (§3, §4.2) -----------------------------------------------------------------
 *   L_vs = Φ T(U_j) ∫_0^ℓ σs(y) f_p(ω_l·ω_{y→x}) T_l(v) T_conn(‖x_s−y‖) V(x_s,y) f_s |n·ω_{x→y}|
 *          / ‖x_s−y‖² dv                                                                      (§3)
 * vrl_sample_vs draws v equi-angularly towards x_s: t_x = (x_s − s)·ω_l, D_s = ‖(x_s − s) × ω_l‖
 * (clamped ≥ h_min), p(v) = D_s / (Δβ ‖x_s − y‖²), Δβ as Δα above, and returns G_s = Δβ / D_s,
 * an unbiased estimate of ∫ 1/‖x_s−y‖² dv. The one-sample estimator is (§4.2)
 *   F_vs = Φ · σs(y) f_p(y) · T_l(v) · f_s · |cos θ_x| · T(U_j) · [T_conn(‖x_s−y‖) · V] · G_s.
 *
 * ---- Terms and who multiplies them --------------------------------------------------------------
 *   T_l(v)  short-VRL factor T(v)/P_surv(v) of the VRL's medium (§3; media.h short_vrl_factor).
 *   T(u)    transmittance along the eye segment from its origin to x, in the segment's medium.
 *   T(U_j)  and the delta-chain throughput: EyeSegment.t* / EyeHit.t* (EyeHit.t* includes T(U_j)).
 *   f_p     phase_eval(g, cos) (media.h): 1/(4π) for isotropic media, HG otherwise. This scalar
 *           reference samples as if isotropic (§4.3 NOTE2, §15.14: HG only changes the weight);
 *           the renderer's lane form (vrl/pair.h) draws the equi-angular angles of an HG pair
 *           from a table of its phase functions instead ("Phase-aware angles" there).
 *   T_conn·V  transmittance and visibility of the connection x↔y, which may cross null interfaces
 *           between media: NOT computed here; the caller multiplies them in (shadow-ray code).
 * vrl_vv_unoccluded_factor / vrl_vs_unoccluded_factor return everything but T_conn·V, in RGB.
 *
 * ---- Robustness parameters ---------------------------------------------------------------------
 *   h_min  (> 0, passed by the caller): lower clamp on the line distance h (vv) and on D (both
 *          estimators), so every weight is finite. Recommended h_min = VRL_HMIN_REL × scene diameter
 *          (vrl_h_min()). The clamp is biased only for pairs closer than h_min, i.e. never in
 *          practice; 1e-6 of the scene keeps the points representable in float32.
 *   VRL_PARALLEL_SIN = 1e-4: sθ below which the uniform-v fallback is used (§4.1.5).
 *
 * ---- Per-pair statistics (§5) ------------------------------------------------------------------
 * PairStats accumulates K iid scalar samples (luminance of F) with Welford's update; the pair's
 * mean is Â = mean_vv + mean_vs and its variance ξ̂² = xi2_vv + xi2_vs, xi2 = Σ(y−ȳ)²/(K(K−1)).
 * The samples must use independent random numbers (no stratification across the K samples).
 *
 * Performance: straight-line code (the near-parallel case is a select, not a branch) built only from
 * scalar arithmetic and the inline vm_* functions of media.h: no OpenCL builtins (this PoCL calls
 * them out of line) and no float3 operators (vector instructions stop PoCL's work-item
 * vectoriser). A caller that keeps to the same rules in its loop body (and draws its random
 * numbers inline: common/rng.h's rng_u32 is not inlined on PoCL) gets 8-wide AVX code.
 */
#pragma once
#include "common/math.h"
#include "types.h"
#include "vrl/media.h"

#define VRL_PARALLEL_SIN 1e-4f   /* sθ below this: uniform v (§4.1 step 5) */
#define VRL_HMIN_REL 1e-6f       /* h_min relative to the scene diameter */

/* The geometry of a VRL as private vectors. */
typedef struct {
    float3 s;     /* start */
    float3 d;     /* unit direction ω_l */
    float len;    /* length ℓ */
} VrlGeom;

VRL_INLINE VrlGeom vrl_geom(Vrl v)
{
    VrlGeom g;
    g.s = (float3)(v.sx, v.sy, v.sz);
    g.d = (float3)(v.dx, v.dy, v.dz);
    g.len = v.length;
    return g;
}

/* The recommended h_min for a scene: VRL_HMIN_REL × the bounding-sphere diameter. */
VRL_INLINE float vrl_h_min(SceneInfo info) { return VRL_HMIN_REL * 2.0f * info.br; }

/* Equi-angular sample on [0, L] of a line p(t) = o + t·dir, towards a point whose foot on the line
 * is at t = tp and whose distance from the line is D > 0 (Kulla–Fajardo; §4.1 step 3, §4.2).
 * pdf(t) = D / (Δ (D² + (t − tp)²)); returns t, and Δ = α1 − α0 in *delta. Float32 form: Δ by one
 * atan2 of the tangent-difference formula, t measured from 0 (see the top comment). */
VRL_INLINE float equiangular_sample(float tp, float D, float L, float xi, float* delta)
{
    float D2 = D * D;
    float da = vm_atan2p(L * D, D2 - tp * (L - tp));
    float c;
    float sn = vm_sincos(xi * da, &c);
    float t = sn * (D2 + tp * tp) / (D * c + tp * sn);
    t = t > 0.0f ? t : 0.0f;
    t = t < L ? t : L;
    *delta = da;
    return t;
}

/* One medium→medium sample (§4.1). l: the VRL; e, w, U: eye segment origin, unit direction, length;
 * h_min > 0 (see the top comment); xi1, xi2 uniform in [0,1): xi1 picks v, xi2 picks u | v.
 * Returns the geometric weight G = 1/(p(v) p(u|v) ‖x−y‖²) (ΔA Δα / sθ, or ℓ Δα / D when
 * near-parallel), and the points x = x(u), y = y(v) and the parameters u, v. */
VRL_INLINE float vrl_sample_vv(VrlGeom l, float3 e, float3 w, float U, float h_min, float xi1,
                               float xi2, float3* x, float3* y, float* u_out, float* v_out)
{
    float3 w0 = vm_sub(e, l.s);
    float3 c = vm_cross(w, l.d);
    float s2 = vm_dot(c, c);
    int par = s2 < VRL_PARALLEL_SIN * VRL_PARALLEL_SIN;
    float st = vm_sqrt(s2);
    float ist = par ? 0.0f : 1.0f / st;
    /* step 1: line distance and x0 = sθ v̂(0)/h, x1 = sθ v̂(ℓ)/h */
    float h = vm_abs(vm_dot(w0, c)) * ist;
    h = h > h_min ? h : h_min;
    float ih = 1.0f / h;
    float x0 = -vm_dot(vm_cross(c, w), w0) * ist * ih;
    float dx = st * l.len * ih;
    float x1 = x0 + dx;
    /* step 2: sinh sampler in the mirrored frame where a0 + a1 >= 0 */
    int flip = x0 + x1 < 0.0f;
    float a0 = flip ? -x1 : x0;
    float a1 = flip ? -x0 : x1;
    float s0 = vm_sqrt(1.0f + a0 * a0);
    float s1 = vm_sqrt(1.0f + a1 * a1);
    float g0 = a0 >= 0.0f ? a0 + s0 : 1.0f / (s0 - a0);
    float dA = vm_log1p(dx * (1.0f + (a1 + a0) / (s1 + s0)) / g0);
    float m = vm_expm1(xi1 * dA);
    float vp = h * ist * m * (g0 * m + 2.0f * s0) / (2.0f * (1.0f + m));   /* a0 + s0 = g0 */
    float v = flip ? l.len - vp : vp;
    v = par ? xi1 * l.len : v;
    v = v > 0.0f ? v : 0.0f;
    v = v < l.len ? v : l.len;
    /* step 3: equi-angular u | v */
    float3 yy = vm_madd(l.s, v, l.d);
    float3 ye = vm_sub(yy, e);
    float ty = vm_dot(ye, w);
    float xv = x0 + st * v * ih;
    float D = h * vm_sqrt(1.0f + xv * xv);
    float3 cr = vm_cross(ye, w);
    float Dd = vm_sqrt(vm_dot(cr, cr));
    Dd = Dd > h_min ? Dd : h_min;
    D = par ? Dd : D;
    float da;
    float u = equiangular_sample(ty, D, U, xi2, &da);
    /* step 4/5: the closed-form weight */
    float G = par ? l.len * da / D : dA * da * ist;
    *x = vm_madd(e, u, w);
    *y = yy;
    *u_out = u;
    *v_out = v;
    return G;
}

/* One medium→surface sample (§4.2): v equi-angular towards the surface point xs. Returns
 * G_s = Δβ / D_s = 1/(p(v) ‖xs−y‖²), the point y and v. */
VRL_INLINE float vrl_sample_vs(VrlGeom l, float3 xs, float h_min, float xi, float3* y, float* v_out)
{
    float3 d = vm_sub(xs, l.s);
    float tx = vm_dot(d, l.d);
    float3 cr = vm_cross(d, l.d);
    float Ds = vm_sqrt(vm_dot(cr, cr));
    Ds = Ds > h_min ? Ds : h_min;
    float db;
    float v = equiangular_sample(tx, Ds, l.len, xi, &db);
    *y = vm_madd(l.s, v, l.d);
    *v_out = v;
    return db / Ds;
}

/* RGB contribution of one medium→medium sample, everything of F_vv (§4.1 step 4) except the
 * connection's T_conn(‖x−y‖)·V(x,y):
 *   Φ · σs_l f_p(ω_l·ω_yx) · σs_e f_p(−ω_yx·ω_j) · T_l(v) · T_e(u) · seg.throughput · G.
 * vrl, mv: the VRL and its medium; seg, me: the eye segment and its medium (may differ from mv when
 * the connection crosses a null interface). Outputs x, y and dist = ‖x−y‖ for the shadow ray and
 * T_conn. */
VRL_INLINE float3 vrl_vv_unoccluded_factor(Vrl vrl, Medium mv, EyeSegment seg, Medium me,
                                           float h_min, float xi1, float xi2, float3* x, float3* y,
                                           float* dist)
{
    VrlGeom l = vrl_geom(vrl);
    float3 e = (float3)(seg.ox, seg.oy, seg.oz);
    float3 w = (float3)(seg.dx, seg.dy, seg.dz);
    float u, v;
    float3 xx, yy;
    float G = vrl_sample_vv(l, e, w, seg.length, h_min, xi1, xi2, &xx, &yy, &u, &v);
    float3 dxy = vm_sub(xx, yy);
    float d = vm_sqrt(vm_dot(dxy, dxy));
    float gl = medium_g(mv), ge = medium_g(me);
    float fp = INV_4PI_F * INV_4PI_F;
    if (gl != 0.0f || ge != 0.0f) {
        float id = d > 0.0f ? 1.0f / d : 0.0f;
        fp = phase_eval(gl, vm_dot(l.d, dxy) * id) * phase_eval(ge, -vm_dot(dxy, w) * id);
    }
    float3 Tl = short_vrl_factor(medium_sigma_t(mv), v);
    float3 Te = hom_transmittance(medium_sigma_t(me), u);
    float k = fp * G;
    *x = xx;
    *y = yy;
    *dist = d;
    return (float3)(vrl.pr * seg.tr * mv.sigma_s[0] * me.sigma_s[0] * Tl.x * Te.x * k,
                    vrl.pg * seg.tg * mv.sigma_s[1] * me.sigma_s[1] * Tl.y * Te.y * k,
                    vrl.pb * seg.tb * mv.sigma_s[2] * me.sigma_s[2] * Tl.z * Te.z * k);
}

/* RGB contribution of one medium→surface sample, everything of F_vs (§4.2) except the connection's
 * T_conn(‖xs−y‖)·V(xs,y):
 *   Φ · σs_l f_p(ω_l·ω_{y→x}) · T_l(v) · f_s · |n·ω_{x→y}| · hit.throughput · G_s,
 * where hit.throughput (EyeHit.t*) already holds T(U_j) and the delta chain. f_s is the BSDF value
 * for this pair of directions (diffuse: ρ/π), with the caller's one-/two-sided rule applied; the
 * contribution is 0 when y and the eye lie on opposite sides of the surface (no transmission
 * through a non-delta surface). Outputs y and dist = ‖xs−y‖. */
VRL_INLINE float3 vrl_vs_unoccluded_factor(Vrl vrl, Medium mv, EyeHit hit, float3 f_s, float h_min,
                                           float xi, float3* y, float* dist)
{
    VrlGeom l = vrl_geom(vrl);
    float3 xs = (float3)(hit.px, hit.py, hit.pz);
    float3 n = (float3)(hit.nx, hit.ny, hit.nz);
    float3 wo = (float3)(hit.wox, hit.woy, hit.woz);
    float v;
    float3 yy;
    float G = vrl_sample_vs(l, xs, h_min, xi, &yy, &v);
    float3 dxy = vm_sub(yy, xs);                           /* x_s → y */
    float d = vm_sqrt(vm_dot(dxy, dxy));
    float id = d > 0.0f ? 1.0f / d : 0.0f;
    float cn = vm_dot(n, dxy) * id;
    float co = vm_dot(n, wo);
    float cosx = (cn * co > 0.0f) ? vm_abs(cn) : 0.0f;
    float fp = phase_eval(medium_g(mv), -vm_dot(l.d, dxy) * id);   /* ω_l · ω_{y→x} */
    float3 Tl = short_vrl_factor(medium_sigma_t(mv), v);
    float k = fp * cosx * G;
    *y = yy;
    *dist = d;
    return (float3)(vrl.pr * hit.tr * mv.sigma_s[0] * Tl.x * f_s.x * k,
                    vrl.pg * hit.tg * mv.sigma_s[1] * Tl.y * f_s.y * k,
                    vrl.pb * hit.tb * mv.sigma_s[2] * Tl.z * f_s.z * k);
}

/* ---- §5 per-pair statistics ---- */
typedef struct {
    float n;      /* samples so far */
    float mean;
    float m2;     /* Σ (y − mean)² */
} PairStats;

VRL_INLINE PairStats pair_stats_init(void)
{
    PairStats s;
    s.n = 0.0f;
    s.mean = 0.0f;
    s.m2 = 0.0f;
    return s;
}

VRL_INLINE void pair_stats_add(PairStats* s, float y)
{
    s->n += 1.0f;
    float d = y - s->mean;
    s->mean += d / s->n;
    s->m2 += d * (y - s->mean);
}

/* Unbiased variance of the mean of the samples: Σ(y−ȳ)² / (K(K−1)) (§5); 0 for K < 2. */
VRL_INLINE float pair_stats_xi2(PairStats s)
{
    return s.n > 1.0f ? s.m2 / (s.n * (s.n - 1.0f)) : 0.0f;
}
