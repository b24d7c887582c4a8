/* One pixel against up to PAIR_LANES VRLs at once: the matrix entries Â_il, their variances ξ̂²_il
 * (ALGORITHM.md Part B §5) and the RGB estimates the gather sums. Shared by eval_matrix.cl and
 * gather.cl, so that the sample matrix and the render use the same estimator and the same K (§5,
 * §15.8); the χ² suite tests it (tests/vrl_test.cl pair_entry).
 *
 * A pixel's eye chain (trace_eye.cl) has nseg eye segments in media and maybe a surface end x_s.
 * Sample k (k < K_vv) takes one medium→medium sample on *every* segment and sums them (§4.1),
 * giving one iid estimate of the pair's whole vv contribution; likewise K_vs samples of the
 * medium→surface term at x_s (§4.2). Â = mean_vv + mean_vs, ξ̂² = xi2_vv + xi2_vs, on luminance
 * (§5, Mitsuba's luminance weights); the RGB estimate is the same mean in RGB.
 * Connections: T_conn·V from the VRL point (in the VRL's medium) to the eye point; from x_s
 * (offset to y's side, in the medium on that side) to y. A sample whose unoccluded factor is 0
 * casts no shadow ray, nor does a connection inside a clear medium (geometry/visibility.h); the
 * others may be rouletted (VisBudget). Units: radiance W/(m² sr).
 *
 * Lanes (issue 10): the sampling math of vrl/estimator.h (§4.1 steps 1–5, §4.2; the equation
 * references are there) runs on 8 pairs at once in explicit vector lanes (common/lanes.h), and so
 * do the connection's exponentials (VisFactor); only the shadow rays and the roulette go one lane
 * at a time. Each lane has its VRL (VrlLanes) and its eye chain (vrl/eyelanes.h): the matrix's
 * lanes share one pixel, the gather's mostly share one VRL. Per lane it is the scalar estimator:
 * the same terms, the same draws from the lane's own stream in the same order (xi1, xi2 of each
 * segment, then xi of the surface sample), drawn for all lanes at once (common/lanes.h RngLanes).
 * The roulette draws come from a second stream per lane, (seed, pass, a, b ^ RNG_ROULETTE, c),
 * since only some lanes draw. Lanes outside the caller's mask compute on a copy of another lane
 * and give 0. */
#pragma once
#include "common/lanes.h"
#include "common/scene.h"
#include "common/rng.h"
#include "geometry/visibility.h"
#include "surface/texture.h"
#include "vrl/estimator.h"
#include "vrl/eyelanes.h"

#define RNG_ROULETTE 0x80000000u   /* stream-word flag of the roulette draws */

/* Russian roulette on a connection's visibility (issue 10). A connection whose unoccluded
 * contribution to the pixel, c = weight · luminance(f) / K, lies below tau × the mean c of the
 * pixel's connections so far (sum / n) casts its shadow ray with probability
 * q = c n / (tau · sum) and weighs the result by 1/q; otherwise it contributes 0. The decision
 * uses only unoccluded values and a fresh uniform, so E[V·1{ξ<q}/q] = V given everything else:
 * unbiased. It adds at most tau · (sum/n) · c of variance per connection, a share of about tau/n
 * of the pixel's squared estimate. tau = 0 (the sample matrix) traces every connection. `rays`
 * counts the traversal queries made. */
typedef struct {
    float tau;      /* roulette threshold relative to the running mean (0: off) */
    float weight;   /* the pair's weight in the pixel (W_C / w_rep), times 1/K */
    float sum;      /* Σ c of the pixel's connections so far */
    float n;        /* their number */
    int rays;       /* shadow-ray traversal queries cast */
} VisBudget;

ALWAYS_INLINE VisBudget vis_budget(float tau)
{
    VisBudget b;
    b.tau = tau;
    b.weight = 1.0f;
    b.sum = 0.0f;
    b.n = 0.0f;
    b.rays = 0;
    return b;
}

/* T_conn·V of a connection from `from` (in medium mf) to `to` (in medium mt) of unoccluded
 * contribution f, under the budget's roulette, as a VisFactor (its exponential is the caller's). */
ALWAYS_INLINE VisFactor pair_visibility(const Scene* s, float3 from, float3 to, int mf, int mt,
                                        float3 f, VisBudget* b, Rng* rng)
{
    float c = b->weight * luminance(f);
    float mean_tau = b->tau * b->sum;           /* tau · mean · n */
    b->sum += c;
    b->n += 1.0f;
    if (vis_clear_medium(s, mf, mt)) return vis_factor((float3)(1.0f), vis_sigma_t(s, mf));
    float inv_q = 1.0f;
    if (c > 0.0f && c * (b->n - 1.0f) < mean_tau) {
        float q = c * (b->n - 1.0f) / mean_tau;
        if (rng_next(rng) >= q) return vis_factor((float3)(0.0f), (float3)(0.0f));
        inv_q = 1.0f / q;
    }
    VisFactor v = vis_factor_counted(s, from, to, mf, &b->rays);
    v.scale *= inv_q;
    return v;
}

typedef struct {
    LaneF r, g, b;      /* RGB estimate per lane */
    LaneF mean;         /* Â: luminance of the estimate */
    LaneF xi2;          /* ξ̂²: variance of the mean, on luminance (§5) */
} PairLanes;

/* The lanes' VRLs and their media, as lanes. */
typedef struct {
    LVec s, d;                  /* start, unit direction */
    lfloat len;                 /* length ℓ */
    lfloat pr, pg, pb;          /* power Φ */
    lfloat sr, sg, sb;          /* σs of the VRL's medium */
    lfloat tr, tg, tb;          /* σt of the VRL's medium */
    lfloat g;                   /* HG g of the VRL's medium (0: isotropic) */
    int any_hg;                 /* some lane's medium is HG */
    int medium[PAIR_LANES];
} VrlLanes;

ALWAYS_INLINE VrlLanes vrl_lanes(const Scene* s, __global const Vrl* vrls, const int* idx, int n)
{
    LaneF sx, sy, sz, dx, dy, dz, len, pr, pg, pb;
    VrlLanes L;
    int same = 1;
    for (int i = 0; i < PAIR_LANES; ++i) {
        Vrl v = vrls[idx[i < n ? i : 0]];
        sx.a[i] = v.sx; sy.a[i] = v.sy; sz.a[i] = v.sz;
        dx.a[i] = v.dx; dy.a[i] = v.dy; dz.a[i] = v.dz;
        len.a[i] = v.length;
        pr.a[i] = v.pr; pg.a[i] = v.pg; pb.a[i] = v.pb;
        L.medium[i] = v.medium;
        same &= v.medium == L.medium[0];
    }
    L.s.x = sx.v; L.s.y = sy.v; L.s.z = sz.v;
    L.d.x = dx.v; L.d.y = dy.v; L.d.z = dz.v;
    L.len = len.v;
    L.pr = pr.v; L.pg = pg.v; L.pb = pb.v;
    if (same) {                 /* the common case: one medium, loaded once */
        Medium m = s->media[L.medium[0]];
        L.sr = lane_f(m.sigma_s[0]); L.sg = lane_f(m.sigma_s[1]); L.sb = lane_f(m.sigma_s[2]);
        L.tr = lane_f(m.sigma_t[0]); L.tg = lane_f(m.sigma_t[1]); L.tb = lane_f(m.sigma_t[2]);
        L.g = lane_f(medium_g(m));
        L.any_hg = medium_g(m) != 0.0f;
        return L;
    }
    LaneF sr, sg, sb, tr, tg, tb, g;
    L.any_hg = 0;
    for (int i = 0; i < PAIR_LANES; ++i) {
        Medium m = s->media[L.medium[i]];
        sr.a[i] = m.sigma_s[0]; sg.a[i] = m.sigma_s[1]; sb.a[i] = m.sigma_s[2];
        tr.a[i] = m.sigma_t[0]; tg.a[i] = m.sigma_t[1]; tb.a[i] = m.sigma_t[2];
        g.a[i] = medium_g(m);
        L.any_hg |= g.a[i] != 0.0f;
    }
    L.sr = sr.v; L.sg = sg.v; L.sb = sb.v;
    L.tr = tr.v; L.tg = tg.v; L.tb = tb.v;
    L.g = g.v;
    return L;
}

/* VRL vrls[v] in every lane. */
ALWAYS_INLINE VrlLanes vrl_lanes_one(const Scene* s, __global const Vrl* vrls, int v)
{
    Vrl q = vrls[v];
    Medium m = s->media[q.medium];
    VrlLanes L;
    L.s = lv_splat((float3)(q.sx, q.sy, q.sz));
    L.d = lv_splat((float3)(q.dx, q.dy, q.dz));
    L.len = lane_f(q.length);
    L.pr = lane_f(q.pr); L.pg = lane_f(q.pg); L.pb = lane_f(q.pb);
    L.sr = lane_f(m.sigma_s[0]); L.sg = lane_f(m.sigma_s[1]); L.sb = lane_f(m.sigma_s[2]);
    L.tr = lane_f(m.sigma_t[0]); L.tg = lane_f(m.sigma_t[1]); L.tb = lane_f(m.sigma_t[2]);
    L.g = lane_f(medium_g(m));
    L.any_hg = medium_g(m) != 0.0f;
    for (int i = 0; i < PAIR_LANES; ++i) L.medium[i] = q.medium;
    return L;
}

/* phase_eval per lane. */
ALWAYS_INLINE lfloat lane_phase(lfloat g, lfloat cos_theta)
{
    lfloat t = 1.0f + g * g - 2.0f * g * cos_theta;
    lfloat hg = INV_4PI_F * (1.0f - g * g) / (t * lane_sqrt(t));
    return lane_sel(g == 0.0f, lane_f(INV_4PI_F), hg);
}

/* short_vrl_factor (media.h) per lane: T_c(v)/P_surv(v) of the VRL's medium (§3). */
ALWAYS_INLINE LVec lane_short_vrl_factor(const VrlLanes* L, lfloat v)
{
    lfloat m = lane_min(lane_min(L->tr, L->tg), L->tb);
    LVec T = {lane_exp(-(L->tr - m) * v), lane_exp(-(L->tg - m) * v), lane_exp(-(L->tb - m) * v)};
    lfloat k = 3.0f / (T.x + T.y + T.z);
    T.x *= k; T.y *= k; T.z *= k;
    return T;
}

/* Equi-angular sampling per lane (estimator.h equiangular_sample), in two halves: the angle
 * Δ = α1 − α0 that [0, L] subtends from a point at distance D from the line, whose foot is at tp;
 * and the t ∈ [0, L] at angle θ ∈ [0, Δ] from α0 (uniform θ = ξΔ gives Kulla–Fajardo's pdf). */
ALWAYS_INLINE lfloat lane_equiangular_delta(lfloat tp, lfloat D, lfloat L)
{
    return lane_atan2p(L * D, D * D - tp * (L - tp));
}

ALWAYS_INLINE lfloat lane_equiangular_at(lfloat tp, lfloat D, lfloat L, lfloat theta)
{
    lfloat c;
    lfloat sn = lane_sincos(theta, &c);
    lfloat t = sn * (D * D + tp * tp) / (D * c + tp * sn);
    return lane_min(lane_max(t, lane_f(0.0f)), L);
}

ALWAYS_INLINE lfloat lane_equiangular(lfloat tp, lfloat D, lfloat L, lfloat xi, lfloat* delta)
{
    lfloat da = lane_equiangular_delta(tp, D, L);
    *delta = da;
    return lane_equiangular_at(tp, D, L, xi * da);
}

/* ---- Phase-aware angles (issue 12; ALGORITHM.md §4.3, §15.14) -----------------------------------
 * In an HG medium the integrand is not flat in the equi-angular angle: the phase functions
 * vary by up to ((1+|g|)/(1−|g|))³ along it. Each phase term is a function of that angle alone:
 *   vv, u | v: with α the angle at y from the foot of y on the eye line, x(u) − y ∝
 *     cos α n̂ + sin α ω_j (n̂ the unit vector from y to that foot), so
 *     f_p(y) = f_p,l(ω_l · ω_yx) = f_p,l(a cos α + b sin α), a = ω_l·n̂, b = ω_l·ω_j, and
 *     f_p(x) = f_p,e(−ω_yx · ω_j) = f_p,e(−sin α);
 *   vs, v: with β the angle at x_s from the foot of x_s on the VRL line, ω_l · ω_{y→x_s} = −sin β,
 *     so f_p(y) = f_p,l(−sin β).
 * The angle is then drawn from the piecewise-linear density through that product at
 * PHASE_SEGS + 1 evenly spaced angles (Novák et al. 2012's angular-domain sampling, with an exact
 * pdf), instead of uniformly; the weight G takes 1/pdf of the drawn angle (the uniform case's Δ
 * becomes Δ · inv_pdf), and the estimator still multiplies the exact phase values, so it stays
 * unbiased whatever the table (its values are all > 0 where the integrand may be). Isotropic
 * lanes (g = 0) give a flat table, i.e. the uniform angle; a batch with no HG medium skips it. */
/* PHASE_SEGS: vrl/media.h (its scalar phase_angle_sample is the same sampler for one phase
 * function, in D's single scattering). */

/* s ∈ [0, 1] drawn with the density through f[0 .. PHASE_SEGS] (f[k] at s = k / PHASE_SEGS,
 * all > 0) normalised to 1, from one uniform xi; *inv_pdf = 1 / p(s). Branch-free: the segment
 * is the last k whose cumulative area lies at or below xi's share. */
ALWAYS_INLINE lfloat lane_pl_sample(const lfloat* f, lfloat xi, lfloat* inv_pdf)
{
    lfloat tot = lane_f(0.0f);
    for (int k = 0; k < PHASE_SEGS; ++k) tot += f[k] + f[k + 1];     /* 2 · PHASE_SEGS · area */
    lfloat target = xi * tot, cum = lane_f(0.0f);
    lfloat fa = f[0], fb = f[1], c0 = cum, kk = lane_f(0.0f);
    for (int k = 1; k < PHASE_SEGS; ++k) {
        cum += f[k - 1] + f[k];
        lint in = cum <= target;
        fa = lane_sel(in, f[k], fa);
        fb = lane_sel(in, f[k + 1], fb);
        c0 = lane_sel(in, cum, c0);
        kk = lane_sel(in, lane_f((float)k), kk);
    }
    /* inside the piece: the linear density fa + (fb − fa) t on [0, 1], its CDF solved for t in
     * the form without cancellation (fa = fb gives t = r) */
    lfloat r = lane_min(lane_max((target - c0) / (fa + fb), lane_f(0.0f)), lane_f(1.0f));
    lfloat t = r * (fa + fb) / (fa + lane_sqrt(fa * fa + (fb * fb - fa * fa) * r));
    t = lane_min(t, lane_f(1.0f));
    *inv_pdf = tot / ((2.0f * PHASE_SEGS) * (fa + (fb - fa) * t));
    return (kk + t) * (1.0f / PHASE_SEGS);
}

/* The angle θ ∈ [0, Δ] (from the start angle) of a phase-aware equi-angular sample: the table
 * is f_p,l(gl, a cos + b sin) · f_p,e(ge, −sin) at the angles start + kΔ/PHASE_SEGS, (c0, s0) the
 * cosine and sine of the start angle (see above for a, b). Returns θ, and *w = Δ · inv_pdf =
 * 1 / p(θ), the factor that takes Δ's place in G (uniform θ: Δ). */
ALWAYS_INLINE lfloat lane_phase_angle(lfloat delta, lfloat c0, lfloat s0, lfloat al, lfloat bl,
                                      lfloat gl, lfloat ge, lfloat xi, lfloat* w)
{
    lfloat cd;
    lfloat sd = lane_sincos(delta * (1.0f / PHASE_SEGS), &cd);
    lfloat f[PHASE_SEGS + 1];
    lfloat ca = c0, sa = s0;
    for (int k = 0; k <= PHASE_SEGS; ++k) {
        f[k] = lane_phase(gl, ca * al + sa * bl) * lane_phase(ge, -sa);
        lfloat cn = ca * cd - sa * sd;
        sa = sa * cd + ca * sd;
        ca = cn;
    }
    lfloat inv;
    lfloat s = lane_pl_sample(f, xi, &inv);
    *w = delta * inv;
    return s * delta;
}

/* vrl_sample_vv (estimator.h, §4.1 steps 1–5) per lane, against one eye segment (e, w, U). With
 * `hg`, u | v takes the phase-aware angle (above) for the VRL lanes' HG parameters gl and the eye
 * segment medium's ge. */
ALWAYS_INLINE lfloat lane_sample_vv(const VrlLanes* l, LVec e, LVec w, lfloat U, float h_min,
                                    int hg, lfloat gl, lfloat ge, lfloat xi1, lfloat xi2, LVec* x,
                                    LVec* y, lfloat* u_out, lfloat* v_out)
{
    LVec w0 = lv_sub(e, l->s);
    LVec c = lv_cross(w, l->d);
    lfloat s2 = lv_dot(c, c);
    lint par = s2 < VRL_PARALLEL_SIN * VRL_PARALLEL_SIN;
    lfloat st = lane_sqrt(s2);
    lfloat ist = lane_sel(par, lane_f(0.0f), 1.0f / lane_sel(par, lane_f(1.0f), st));
    /* step 1: line distance and x0 = sθ v̂(0)/h, x1 = sθ v̂(ℓ)/h */
    lfloat h = lane_max(lane_abs(lv_dot(w0, c)) * ist, lane_f(h_min));
    lfloat ih = 1.0f / h;
    lfloat x0 = -lv_dot(lv_cross(c, w), w0) * ist * ih;
    lfloat dx = st * l->len * ih;
    lfloat x1 = x0 + dx;
    /* step 2: sinh sampler in the mirrored frame where a0 + a1 >= 0 */
    lint flip = x0 + x1 < 0.0f;
    lfloat a0 = lane_sel(flip, -x1, x0);
    lfloat a1 = lane_sel(flip, -x0, x1);
    lfloat s0 = lane_sqrt(1.0f + a0 * a0);
    lfloat s1 = lane_sqrt(1.0f + a1 * a1);
    lfloat g0 = lane_sel(a0 >= 0.0f, a0 + s0, 1.0f / (s0 - a0));
    lfloat dA = lane_log1p(dx * (1.0f + (a1 + a0) / (s1 + s0)) / g0);
    lfloat m = lane_expm1(xi1 * dA);
    lfloat vp = h * ist * m * (g0 * m + 2.0f * s0) / (2.0f * (1.0f + m));
    lfloat v = lane_sel(flip, l->len - vp, vp);
    v = lane_sel(par, xi1 * l->len, v);
    v = lane_min(lane_max(v, lane_f(0.0f)), l->len);
    /* step 3: equi-angular u | v */
    LVec yy = lv_madd(l->s, v, l->d);
    LVec ye = lv_sub(yy, e);
    lfloat ty = lv_dot(ye, w);
    lfloat xv = x0 + st * v * ih;
    lfloat D = h * lane_sqrt(1.0f + xv * xv);
    LVec cr = lv_cross(ye, w);
    lfloat Dd = lane_max(lane_sqrt(lv_dot(cr, cr)), lane_f(h_min));
    D = lane_sel(par, Dd, D);
    lfloat da;
    lfloat u;
    if (hg) {
        /* α0 from the foot of y on the eye line: cos α0 = D/r, sin α0 = −t_y/r */
        lfloat ir = 1.0f / lane_sqrt(D * D + ty * ty);
        lfloat al = lv_dot(l->d, lv_sub(lv_madd(e, ty, w), yy)) / D;    /* ω_l · n̂ */
        lfloat bl = lv_dot(l->d, w);                                   /* ω_l · ω_j */
        lfloat dl = lane_equiangular_delta(ty, D, U);
        lfloat th = lane_phase_angle(dl, D * ir, -ty * ir, al, bl, gl, ge, xi2, &da);
        u = lane_equiangular_at(ty, D, U, th);
    } else {
        u = lane_equiangular(ty, D, U, xi2, &da);
    }
    /* step 4/5: the closed-form weight (da: Δα, or 1 / p(α) with the phase) */
    lfloat G = lane_sel(par, l->len * da / D, dA * da * ist);
    *x = lv_madd(e, u, w);
    *y = yy;
    *u_out = u;
    *v_out = v;
    return G;
}

/* vrl_vv_unoccluded_factor (estimator.h, F_vv of §4.1 step 4 without T_conn·V) per lane, against
 * each lane's eye segment in *S. */
ALWAYS_INLINE LVec lane_vv_unoccluded_factor(const VrlLanes* l, const SegLanes* S, float h_min,
                                             lfloat xi1, lfloat xi2, LVec* x, LVec* y, lfloat* dist)
{
    lfloat u, v;
    LVec xx, yy;
    int hg = l->any_hg || S->any_hg;
    lfloat G = lane_sample_vv(l, S->e, S->w, S->U, h_min, hg, l->g, S->g, xi1, xi2, &xx, &yy, &u,
                              &v);
    LVec dxy = lv_sub(xx, yy);
    lfloat d = lane_sqrt(lv_dot(dxy, dxy));
    lfloat fp = lane_f(INV_4PI_F * INV_4PI_F);
    if (hg) {
        lint pos = d > 0.0f;
        lfloat id = lane_sel(pos, 1.0f / lane_sel(pos, d, lane_f(1.0f)), lane_f(0.0f));
        fp = lane_phase(l->g, lv_dot(l->d, dxy) * id) * lane_phase(S->g, -lv_dot(dxy, S->w) * id);
    }
    LVec Tl = lane_short_vrl_factor(l, v);
    lfloat k = fp * G;
    *x = xx;
    *y = yy;
    *dist = d;
    LVec f = {l->pr * (S->tr * S->sr) * l->sr * Tl.x * lane_exp(-S->mr * u) * k,
              l->pg * (S->tg * S->sg) * l->sg * Tl.y * lane_exp(-S->mg * u) * k,
              l->pb * (S->tb * S->sb) * l->sb * Tl.z * lane_exp(-S->mb * u) * k};
    return f;
}

/* vrl_sample_vs (estimator.h, §4.2) per lane: v equi-angular towards xs, with `hg` by the
 * phase-aware angle (above) for the lanes' gl; returns G_s = 1/(p(v) ‖xs−y‖²) (Δβ / D_s when
 * uniform in β) and v. */
ALWAYS_INLINE lfloat lane_sample_vs(const VrlLanes* l, LVec xs, float h_min, int hg, lfloat gl,
                                    lfloat xi, lfloat* v)
{
    LVec dd = lv_sub(xs, l->s);
    lfloat tx = lv_dot(dd, l->d);
    LVec cr = lv_cross(dd, l->d);
    lfloat Ds = lane_max(lane_sqrt(lv_dot(cr, cr)), lane_f(h_min));
    lfloat db;
    if (hg) {
        /* β0 from the foot of xs on the VRL line: cos β0 = D_s/r, sin β0 = −t_x/r; the phase
         * cosine ω_l · ω_{y→x_s} = −sin β is the vv form with a = 0, b = −1 and ge = 0 */
        lfloat ir = 1.0f / lane_sqrt(Ds * Ds + tx * tx);
        lfloat dl = lane_equiangular_delta(tx, Ds, l->len);
        lfloat th = lane_phase_angle(dl, Ds * ir, -tx * ir, lane_f(0.0f), lane_f(-1.0f), gl,
                                     lane_f(0.0f), xi, &db);
        *v = lane_equiangular_at(tx, Ds, l->len, th);
    } else {
        *v = lane_equiangular(tx, Ds, l->len, xi, &db);
    }
    return db / Ds;
}

/* vrl_vs_unoccluded_factor (estimator.h, F_vs of §4.2 without f_s and T_conn·V)
 * per lane, towards each lane's surface point in *H. The factor is 0 for a VRL point on the other
 * side of the surface from the viewer: light that reaches x_s through a transmitting surface (rough
 * glass) from a medium vertex behind it is R's (residual.cl), whose
 * BSDF sampling meets no 1/distance singularity where the light enters the medium under x_s. */
ALWAYS_INLINE LVec lane_vs_unoccluded_factor(const VrlLanes* l, const HitLanes* H, float h_min,
                                             lfloat xi, LVec* y, lfloat* dist)
{
    lfloat v;
    lfloat G = lane_sample_vs(l, H->xs, h_min, l->any_hg, l->g, xi, &v);
    LVec yy = lv_madd(l->s, v, l->d);
    LVec dxy = lv_sub(yy, H->xs);                        /* x_s → y */
    lfloat d = lane_sqrt(lv_dot(dxy, dxy));
    lint pos = d > 0.0f;
    lfloat id = lane_sel(pos, 1.0f / lane_sel(pos, d, lane_f(1.0f)), lane_f(0.0f));
    lfloat cn = lv_dot(H->n, dxy) * id;
    lfloat cosx = lane_sel(cn * H->co > 0.0f, lane_abs(cn), lane_f(0.0f));
    lfloat fp = lane_f(INV_4PI_F);
    if (l->any_hg) fp = lane_phase(l->g, -lv_dot(l->d, dxy) * id);      /* ω_l · ω_{y→x} */
    LVec Tl = lane_short_vrl_factor(l, v);
    lfloat k = fp * cosx * G;
    *y = yy;
    *dist = d;
    LVec f = {l->pr * H->tr * l->sr * Tl.x * k, l->pg * H->tg * l->sg * Tl.y * k,
              l->pb * H->tb * l->sb * Tl.z * k};
    return f;
}

/* Welford's update (§5 PairStats) per lane. */
typedef struct { lfloat n, mean, m2; } StatLanes;

ALWAYS_INLINE void stat_lanes_add(StatLanes* st, lfloat y)
{
    st->n += 1.0f;
    lfloat d = y - st->mean;
    st->mean += d / st->n;
    st->m2 += d * (y - st->mean);
}

ALWAYS_INLINE lfloat stat_lanes_xi2(StatLanes st)
{
    return lane_sel(st.n > 1.0f, st.m2 / (st.n * (st.n - 1.0f)), lane_f(0.0f));
}

ALWAYS_INLINE lfloat lv_luminance(LVec c) { return 0.212671f * c.x + 0.715160f * c.y + 0.072169f * c.z; }

/* The lanes' connections after the one-lane-at-a-time visibility: per lane the VisFactor (scale,
 * sigma) and whether the lane contributes; conn_lanes gives f · scale · exp(−sigma · dist). */
typedef struct {
    LaneF kr, kg, kb, sr, sg, sb;
    LaneI on;
} ConnLanes;

ALWAYS_INLINE void conn_set(ConnLanes* c, int i, int on, VisFactor v)
{
    c->on.a[i] = on ? -1 : 0;
    c->kr.a[i] = v.scale.x; c->kg.a[i] = v.scale.y; c->kb.a[i] = v.scale.z;
    c->sr.a[i] = v.sigma.x; c->sg.a[i] = v.sigma.y; c->sb.a[i] = v.sigma.z;
}

ALWAYS_INLINE LVec conn_lanes(const ConnLanes* c, LVec f, lfloat dist)
{
    lfloat z = lane_f(0.0f);
    LVec r = {lane_sel(c->on.v, f.x * c->kr.v * lane_exp(-c->sr.v * dist), z),
              lane_sel(c->on.v, f.y * c->kg.v * lane_exp(-c->sg.v * dist), z),
              lane_sel(c->on.v, f.z * c->kb.v * lane_exp(-c->sb.v * dist), z)};
    return r;
}

/* The lanes in mask `lanes` (-1 / 0): VRL lane i of *l, of weight weight[i] in its pixel's sum (for
 * the roulette, whose budget is vb[budget[i]]), against lane i's eye
 * chain in *E (vrl/eyelanes.h), with the streams *rng, from K_vv + K_vs fresh
 * samples. A lane whose chain has fewer segments than another lane's draws (and ignores) the
 * words of the missing segments: its draws depend on the lanes it shares, never on their values. */
ALWAYS_INLINE PairLanes pair_estimate_lanes(const Scene* s, const VrlLanes* l, const float* weight,
                                            lint lanes, const EyeLanes* E, VisBudget* vb,
                                            const int* budget, int kvv, int kvs, RngLanes* rng)
{
    Rng rr[PAIR_LANES];
    for (int i = 0; i < PAIR_LANES; ++i) rr[i] = rng_lane(rng, i, rng->b ^ RNG_ROULETTE);
    float h_min = vrl_h_min(s->info);
    const VisFactor none = vis_factor((float3)(0.0f), (float3)(0.0f));
    LVec rgb = lv_splat((float3)(0.0f));
    lfloat xi2 = lane_f(0.0f);
    LaneF xa, xb, xc, ya, yb, yc, fa, fb, fc;
    LaneI on;
    ConnLanes cn;
    if (E->nseg > 0) {
        StatLanes st = {lane_f(0.0f), lane_f(0.0f), lane_f(0.0f)};
        LVec acc = rgb;
        for (int k = 0; k < kvv; ++k) {
            LVec sum = lv_splat((float3)(0.0f));
            for (int j = 0; j < E->nseg; ++j) {
                const SegLanes* sg = &E->seg[j];
                lfloat u1 = rng_lanes_next(rng);
                lfloat u2 = rng_lanes_next(rng);
                LVec x, y, f;
                lfloat dist;
                f = lane_vv_unoccluded_factor(l, sg, h_min, u1, u2, &x, &y, &dist);
                xa.v = x.x; xb.v = x.y; xc.v = x.z;
                ya.v = y.x; yb.v = y.y; yc.v = y.z;
                fa.v = f.x; fb.v = f.y; fc.v = f.z;
                on.v = lanes & sg->on & ((f.x > 0.0f) | (f.y > 0.0f) | (f.z > 0.0f));
                for (int i = 0; i < PAIR_LANES; ++i) {
                    VisFactor v = none;
                    if (on.a[i]) {
                        VisBudget* b = vb + budget[i];
                        b->weight = weight[i] / (float)kvv;
                        v = pair_visibility(s, (float3)(ya.a[i], yb.a[i], yc.a[i]),
                                            (float3)(xa.a[i], xb.a[i], xc.a[i]), l->medium[i],
                                            sg->medium[i], (float3)(fa.a[i], fb.a[i], fc.a[i]), b,
                                            &rr[i]);
                    }
                    conn_set(&cn, i, on.a[i], v);
                }
                LVec c = conn_lanes(&cn, f, dist);
                sum.x += c.x; sum.y += c.y; sum.z += c.z;
            }
            acc.x += sum.x; acc.y += sum.y; acc.z += sum.z;
            stat_lanes_add(&st, lv_luminance(sum));
        }
        float ik = 1.0f / (float)kvv;
        rgb.x += acc.x * ik; rgb.y += acc.y * ik; rgb.z += acc.z * ik;
        xi2 += stat_lanes_xi2(st);
    }
    if (E->surface) {
        const EyeHit* last = 0;         /* the chain end whose surface colour `col` is */
        SurfColor col;
        StatLanes st = {lane_f(0.0f), lane_f(0.0f), lane_f(0.0f)};
        LVec acc = lv_splat((float3)(0.0f));
        for (int k = 0; k < kvs; ++k) {
            LaneF dd;
            lfloat u1 = rng_lanes_next(rng);
            LVec y, f;
            f = lane_vs_unoccluded_factor(l, &E->hit, h_min, u1, &y, &dd.v);
            ya.v = y.x; yb.v = y.y; yc.v = y.z;
            fa.v = f.x; fb.v = f.y; fc.v = f.z;
            on.v = lanes & E->hit.on & ((f.x > 0.0f) | (f.y > 0.0f) | (f.z > 0.0f));
            for (int i = 0; i < PAIR_LANES; ++i) {
                VisFactor v = none;
                int lit = on.a[i];
                if (lit) {
                    const EyeHit* eh = E->eh[i];
                    __global const Shape* sh = &s->shapes[eh->shape];
                    __global const Bsdf* bsdf = &s->bsdfs[sh->bsdf];
                    float3 xs = (float3)(eh->px, eh->py, eh->pz), nrm = (float3)(eh->nx, eh->ny, eh->nz);
                    if (eh != last) {
                        col = surf_color(s, bsdf, eh->shape, eh->prim, xs);
                        last = eh;
                    }
                    /* f_s needs the direction to y, which the sampler picked */
                    float3 yi = (float3)(ya.a[i], yb.a[i], yc.a[i]);
                    float3 wi = (yi - xs) / dd.a[i];
                    float3 fs = bsdf_eval(bsdf, col, nrm, wi, (float3)(eh->wox, eh->woy, eh->woz));
                    lit = fs.x > 0.0f || fs.y > 0.0f || fs.z > 0.0f;
                    if (lit) {
                        VisBudget* b = vb + budget[i];
                        int medium = medium_after(sh, nrm, wi, eh->medium);
                        b->weight = weight[i] / (float)kvs;
                        v = pair_visibility(s, offset_ray(xs, nrm, wi), yi, medium, l->medium[i],
                                            (float3)(fa.a[i], fb.a[i], fc.a[i]) * fs, b, &rr[i]);
                        v.scale *= fs;
                    }
                }
                conn_set(&cn, i, lit, v);
            }
            LVec c = conn_lanes(&cn, f, dd.v);
            acc.x += c.x; acc.y += c.y; acc.z += c.z;
            stat_lanes_add(&st, lv_luminance(c));
        }
        float ik = 1.0f / (float)kvs;
        rgb.x += acc.x * ik; rgb.y += acc.y * ik; rgb.z += acc.z * ik;
        xi2 += stat_lanes_xi2(st);
    }
    PairLanes pl;
    pl.r.v = rgb.x; pl.g.v = rgb.y; pl.b.v = rgb.z;
    pl.mean.v = lv_luminance(rgb);
    pl.xi2.v = xi2;
    return pl;
}

/* ---- Lanes that share one pixel's chain ---------------------------------------------------- */

/* One pixel's eye chain (segs, *eh) in every lane against lanes i < n: VRLs vrls[idx[i]] of weight
 * weight[i] in the pixel's sum (for the budget's roulette), with the streams *rng, from K_vv + K_vs
 * fresh samples: pair_estimate_lanes for lanes that share one chain (the matrix; the gather's
 * batches of one pixel), which broadcasts each segment as it reads it instead of reading stored
 * lanes (EyeLanes), and sets the surface end up once per batch: pair_estimate_lanes on a
 * broadcast EyeLanes costs 6-20 % more per batch here (BENCHMARKS.md). */
ALWAYS_INLINE PairLanes pair_estimate_pixel(const Scene* s, __global const Vrl* vrls, const int* idx,
                                            const float* weight, int n,
                                            __global const EyeSegment* segs, const EyeHit* eh,
                                            int kvv, int kvs, VisBudget* b, RngLanes* rng)
{
    Rng rr[PAIR_LANES];
    for (int i = 0; i < PAIR_LANES; ++i) rr[i] = rng_lane(rng, i, rng->b ^ RNG_ROULETTE);
    VrlLanes l = vrl_lanes(s, vrls, idx, n);
    float h_min = vrl_h_min(s->info);
    const VisFactor none = vis_factor((float3)(0.0f), (float3)(0.0f));
    LVec rgb = lv_splat((float3)(0.0f));
    lfloat xi2 = lane_f(0.0f);
    LaneF xa, xb, xc, ya, yb, yc, fa, fb, fc;
    ConnLanes cn;
    if (eh->nseg > 0) {
        StatLanes st = {lane_f(0.0f), lane_f(0.0f), lane_f(0.0f)};
        LVec acc = rgb;
        for (int k = 0; k < kvv; ++k) {
            LVec sum = lv_splat((float3)(0.0f));
            for (int j = 0; j < eh->nseg; ++j) {
                EyeSegment seg = segs[j];
                Medium me = s->media[seg.medium];
                lfloat u1 = rng_lanes_next(rng);
                lfloat u2 = rng_lanes_next(rng);
                LVec x, y, f;
                lfloat dist;
                SegLanes sl = seg_lanes_splat(seg, me);
                f = lane_vv_unoccluded_factor(&l, &sl, h_min, u1, u2, &x, &y, &dist);
                xa.v = x.x; xb.v = x.y; xc.v = x.z;
                ya.v = y.x; yb.v = y.y; yc.v = y.z;
                fa.v = f.x; fb.v = f.y; fc.v = f.z;
                for (int i = 0; i < PAIR_LANES; ++i) {
                    float3 fi = (float3)(fa.a[i], fb.a[i], fc.a[i]);
                    int on = i < n && (fi.x > 0.0f || fi.y > 0.0f || fi.z > 0.0f);
                    VisFactor v = none;
                    if (on) {
                        b->weight = weight[i] / (float)kvv;
                        v = pair_visibility(s, (float3)(ya.a[i], yb.a[i], yc.a[i]),
                                            (float3)(xa.a[i], xb.a[i], xc.a[i]), l.medium[i],
                                            seg.medium, fi, b, &rr[i]);
                    }
                    conn_set(&cn, i, on, v);
                }
                LVec c = conn_lanes(&cn, f, dist);
                sum.x += c.x; sum.y += c.y; sum.z += c.z;
            }
            acc.x += sum.x; acc.y += sum.y; acc.z += sum.z;
            stat_lanes_add(&st, lv_luminance(sum));
        }
        float ik = 1.0f / (float)kvv;
        rgb.x += acc.x * ik; rgb.y += acc.y * ik; rgb.z += acc.z * ik;
        xi2 += stat_lanes_xi2(st);
    }
    if (eh->shape >= 0) {
        __global const Shape* sh = &s->shapes[eh->shape];
        __global const Bsdf* bsdf = &s->bsdfs[sh->bsdf];
        float3 xs = (float3)(eh->px, eh->py, eh->pz), nrm = (float3)(eh->nx, eh->ny, eh->nz);
        float3 wo = (float3)(eh->wox, eh->woy, eh->woz);
        SurfColor col = surf_color(s, bsdf, eh->shape, eh->prim, xs);
        HitLanes hl = hit_lanes_splat(eh);
        StatLanes st = {lane_f(0.0f), lane_f(0.0f), lane_f(0.0f)};
        LVec acc = lv_splat((float3)(0.0f));
        for (int k = 0; k < kvs; ++k) {
            LaneF dd;
            lfloat u1 = rng_lanes_next(rng);
            LVec y, f;
            f = lane_vs_unoccluded_factor(&l, &hl, h_min, u1, &y, &dd.v);
            ya.v = y.x; yb.v = y.y; yc.v = y.z;
            fa.v = f.x; fb.v = f.y; fc.v = f.z;
            for (int i = 0; i < PAIR_LANES; ++i) {
                float3 fi = (float3)(fa.a[i], fb.a[i], fc.a[i]);
                int on = i < n && (fi.x > 0.0f || fi.y > 0.0f || fi.z > 0.0f);
                VisFactor v = none;
                if (on) {
                    /* f_s needs the direction to y, which the sampler picked */
                    float3 yi = (float3)(ya.a[i], yb.a[i], yc.a[i]);
                    float3 wi = (yi - xs) / dd.a[i];
                    float3 fs = bsdf_eval(bsdf, col, nrm, wi, wo);
                    on = fs.x > 0.0f || fs.y > 0.0f || fs.z > 0.0f;
                    if (on) {
                        int medium = medium_after(sh, nrm, wi, eh->medium);
                        fi *= fs;
                        b->weight = weight[i] / (float)kvs;
                        v = pair_visibility(s, offset_ray(xs, nrm, wi), yi, medium, l.medium[i],
                                            fi, b, &rr[i]);
                        v.scale *= fs;
                    }
                }
                conn_set(&cn, i, on, v);
            }
            LVec c = conn_lanes(&cn, f, dd.v);
            acc.x += c.x; acc.y += c.y; acc.z += c.z;
            stat_lanes_add(&st, lv_luminance(c));
        }
        float ik = 1.0f / (float)kvs;
        rgb.x += acc.x * ik; rgb.y += acc.y * ik; rgb.z += acc.z * ik;
        xi2 += stat_lanes_xi2(st);
    }
    PairLanes pl;
    pl.r.v = rgb.x; pl.g.v = rgb.y; pl.b.v = rgb.z;
    pl.mean.v = lv_luminance(rgb);
    pl.xi2.v = xi2;
    return pl;
}
