/* Test-only entry kernels for the VRL estimator (vrl/estimator.h), the pair estimate the renderer
 * uses (vrl/pair.h) and the media helpers (vrl/media.h); driven by tests/test_vrl_estimator.py.
 * Every work-item owns its own RNG streams rng_init(seed, 0, gid, tag, lane), so every result is
 * reproducible.
 *
 * The sampler and estimator kernels run the renderer's lane functions (vrl/pair.h lane_*): all
 * PAIR_LANES lanes hold the work-item's case with their own random numbers, and the work-item
 * reports lane gid % PAIR_LANES. The vv_throughput* kernels time the scalar reference of
 * estimator.h (the probe at the end of the test file). */
#include "common/rng.h"
#include "vrl/estimator.h"
#include "vrl/pair.h"

inline float3 ld3(__global const float* p) { return (float3)(p[0], p[1], p[2]); }

/* A VrlLanes holding the segment (s, d, len) in every lane: all the samplers read. */
inline VrlLanes lanes_geom(float3 s, float3 d, float len)
{
    VrlLanes L = {0};
    L.s = lv_splat(s);
    L.d = lv_splat(d);
    L.len = lane_f(len);
    return L;
}

/* Uniforms for every lane from the streams (seed, 0, gid, tag, lane), `k` per lane. */
inline void lane_uniforms(uint seed, int gid, uint tag, int k, LaneF* u)
{
    for (int i = 0; i < PAIR_LANES; ++i) {
        Rng r = rng_init(seed, 0, gid, tag, i);
        for (int j = 0; j < k; ++j) u[j].a[i] = rng_next(&r);
    }
}

/* Geometry records for the sampler tests, 16 floats each:
 * vv: s[3] d[3] len e[3] w[3] U h_min pad; out: u, v, G per sample. gl, ge: the HG parameters of
 * the VRL's and the eye segment's media (both 0: the isotropic sampler; else phase-aware u | v). */
__kernel void sample_vv(__global const float* geo, int nper, uint seed, float gl, float ge,
                        __global float* out)
{
    int gid = get_global_id(0), lane = gid % PAIR_LANES;
    __global const float* g = geo + 16 * (gid / nper);
    VrlLanes l = lanes_geom(ld3(g), ld3(g + 3), g[6]);
    LaneF xi[2], u, v, G;
    lane_uniforms(seed, gid, 1, 2, xi);
    LVec x, y;
    G.v = lane_sample_vv(&l, lv_splat(ld3(g + 7)), lv_splat(ld3(g + 10)), lane_f(g[13]), g[14],
                         gl != 0.0f || ge != 0.0f, lane_f(gl), lane_f(ge), xi[0].v, xi[1].v, &x,
                         &y, &u.v, &v.v);
    out[3 * gid] = u.a[lane];
    out[3 * gid + 1] = v.a[lane];
    out[3 * gid + 2] = G.a[lane];
}

/* vs: s[3] d[3] len xs[3] h_min pad...; out: v, G per sample; gl as for sample_vv. */
__kernel void sample_vs(__global const float* geo, int nper, uint seed, float gl,
                        __global float* out)
{
    int gid = get_global_id(0), lane = gid % PAIR_LANES;
    __global const float* g = geo + 16 * (gid / nper);
    VrlLanes l = lanes_geom(ld3(g), ld3(g + 3), g[6]);
    LaneF xi, v, G;
    lane_uniforms(seed, gid, 2, 1, &xi);
    G.v = lane_sample_vs(&l, lv_splat(ld3(g + 7)), g[10], gl != 0.0f, lane_f(gl), xi.v, &v.v);
    out[2 * gid] = v.a[lane];
    out[2 * gid + 1] = G.a[lane];
}

/* The lanes of VRL vrls[p] in every lane, its media from `media`. */
inline VrlLanes lanes_of(__global const Vrl* vrls, int p, __global const Medium* media)
{
    Scene sc;
    sc.media = media;
    int idx[PAIR_LANES];
    for (int i = 0; i < PAIR_LANES; ++i) idx[i] = p;
    return vrl_lanes(&sc, vrls, idx, PAIR_LANES);
}

/* Full vv estimate of pair gid / nper, connection transmittance in media[conn[pair]] multiplied
 * in (visibility 1): out rgb per sample. */
__kernel void vv_estimate(__global const Vrl* vrls, __global const EyeSegment* segs,
                          __global const Medium* media, __global const int* conn, int nper,
                          float h_min, uint seed, __global float* out)
{
    int gid = get_global_id(0), lane = gid % PAIR_LANES;
    int p = gid / nper;
    VrlLanes l = lanes_of(vrls, p, media);
    EyeSegment sg = segs[p];
    LaneF xi[2], dist, fr, fg, fb;
    lane_uniforms(seed, gid, 3, 2, xi);
    LVec x, y;
    SegLanes S = seg_lanes_splat(sg, media[sg.medium]);
    LVec f = lane_vv_unoccluded_factor(&l, &S, h_min, xi[0].v, xi[1].v, &x, &y, &dist.v);
    fr.v = f.x; fg.v = f.y; fb.v = f.z;
    float3 T = hom_transmittance(medium_sigma_t(media[conn[p]]), dist.a[lane]);
    out[3 * gid] = fr.a[lane] * T.x;
    out[3 * gid + 1] = fg.a[lane] * T.y;
    out[3 * gid + 2] = fb.a[lane] * T.z;
}

/* Full vs estimate of pair gid / nper; fs: rgb BSDF value per pair. */
__kernel void vs_estimate(__global const Vrl* vrls, __global const EyeHit* hits,
                          __global const Medium* media, __global const int* conn,
                          __global const float* fs, int nper, float h_min, uint seed,
                          __global float* out)
{
    int gid = get_global_id(0), lane = gid % PAIR_LANES;
    int p = gid / nper;
    VrlLanes l = lanes_of(vrls, p, media);
    EyeHit eh = hits[p];
    LaneF xi, dist, fr, fg, fb;
    lane_uniforms(seed, gid, 4, 1, &xi);
    LVec y;
    HitLanes H = hit_lanes_splat(&eh);
    LVec f = lane_vs_unoccluded_factor(&l, &H, h_min, xi.v, &y, &dist.v);
    fr.v = f.x; fg.v = f.y; fb.v = f.z;
    float3 T = hom_transmittance(medium_sigma_t(media[conn[p]]), dist.a[lane]);
    float3 b = ld3(fs + 3 * p);
    out[3 * gid] = fr.a[lane] * b.x * T.x;
    out[3 * gid + 1] = fg.a[lane] * b.y * T.y;
    out[3 * gid + 2] = fb.a[lane] * b.z * T.z;
}

/* §5 matrix entry of one pair (vrls[0], its eye chain segs[0 .. hits[0].nseg), end hits[0]) from
 * K_vv = K_vs = K samples, repeated once per work-item, by the production estimator
 * (vrl/pair.h pair_estimate_pixel, as eval_matrix.cl and gather.cl call it) in the scene
 * SCENE_ARGS, with the pair in lane gid % PAIR_LANES of a full set of lanes whose other lanes hold
 * the same VRL on other streams (so that a lane's result must not depend on its neighbours).
 * out[4 gid ..] = mean_vv, mean_vs, Â, ξ̂² (luminance). Â and ξ̂² come from one call on the whole
 * pair; mean_vv and mean_vs from two more calls on the same random numbers (the vv part alone,
 * then the vs part alone from where the vv part left the stream), so the host can check that
 * Â = mean_vv + mean_vs. */
__kernel void pair_entry(SCENE_ARGS, __global const Vrl* vrls, __global const EyeSegment* segs,
                         __global const EyeHit* hits, int K, uint seed, __global float* out)
{
    int gid = get_global_id(0);
    int lane = gid % PAIR_LANES;
    SCENE_INIT(s);
    EyeHit eh = hits[0];
    EyeHit eh_vv = eh, eh_vs = eh;
    eh_vv.shape = -1;                  /* no surface end: the vv part alone */
    eh_vs.nseg = 0;                    /* no eye segments: the vs part alone */
    int idx[PAIR_LANES];
    float w[PAIR_LANES];
    LaneI c;
    for (int i = 0; i < PAIR_LANES; ++i) {
        idx[i] = 0;
        w[i] = 1.0f;
        c.a[i] = i == lane ? 0 : 1 + i;
    }
    RngLanes r = rng_lanes_init(seed, 0, (luint)((uint)gid), 5, as_uint8(c.v)), r_parts = r;
    VisBudget b = vis_budget(0.0f);    /* every connection traced, as in the matrix */
    PairLanes vv = pair_estimate_pixel(&s, vrls, idx, w, PAIR_LANES, segs, &eh_vv, K, K, &b, &r_parts);
    PairLanes vs = pair_estimate_pixel(&s, vrls, idx, w, PAIR_LANES, segs, &eh_vs, K, K, &b, &r_parts);
    PairLanes pe = pair_estimate_pixel(&s, vrls, idx, w, PAIR_LANES, segs, &eh, K, K, &b, &r);
    out[4 * gid] = vv.mean.a[lane];
    out[4 * gid + 1] = vs.mean.a[lane];
    out[4 * gid + 2] = pe.mean.a[lane];
    out[4 * gid + 3] = pe.xi2.a[lane];
}

/* Free-flight samples of the channel mixture for sigma_t = st[0..2]. */
__kernel void ff_samples(__global const float* st, uint seed, __global float* out)
{
    int gid = get_global_id(0);
    Rng r = rng_init(seed, 0, gid, 6, 0);
    float xc = rng_next(&r), xt = rng_next(&r);
    out[gid] = ff_sample(ld3(st), xc, xt);
}

/* Media helper values at distances t[gid]: pdf, surv, pass weight rgb, event weight rgb,
 * hg(g = st[6], cos = t clamped to [-1,1]), transmittance rgb (12 floats each). */
__kernel void ff_eval(__global const float* st, __global const float* t, __global float* out)
{
    int gid = get_global_id(0);
    float3 s = ld3(st), ss = ld3(st + 3);
    float tt = t[gid];
    __global float* o = out + 12 * gid;
    o[0] = ff_pdf(s, tt);
    o[1] = ff_surv(s, tt);
    float3 pw = short_vrl_factor(s, tt);
    o[2] = pw.x; o[3] = pw.y; o[4] = pw.z;
    float3 ew = ff_event_weight(s, ss, tt);
    o[5] = ew.x; o[6] = ew.y; o[7] = ew.z;
    float c = tt < -1.0f ? -1.0f : (tt > 1.0f ? 1.0f : tt);
    o[8] = phase_eval(st[6], c);
    float3 T = hom_transmittance(s, tt);
    o[9] = T.x; o[10] = T.y; o[11] = T.z;
}

/* Throughput probe (information only): eye segment gid against every VRL, one unoccluded vv
 * sample per pair with connection transmittance in the eye's medium; out: summed luminance. */
__kernel void vv_throughput(__global const Vrl* vrls, int nvrl, __global const EyeSegment* segs,
                            __global const Medium* media, float h_min, uint seed,
                            __global float* out)
{
    int gid = get_global_id(0);
    EyeSegment sg = segs[gid];
    Medium me = media[sg.medium];
    float3 sig_conn = medium_sigma_t(me);
    Rng r = rng_init(seed, 0, gid, 7, 0);
    float acc = 0.0f;
    for (int i = 0; i < nvrl; ++i) {
        Vrl vr = vrls[i];
        float xi1 = rng_next(&r), xi2 = rng_next(&r);
        float3 x, y;
        float dist;
        float3 f = vrl_vv_unoccluded_factor(vr, media[vr.medium], sg, me, h_min, xi1, xi2, &x, &y, &dist);
        acc += vm_luminance(vm_mul(f, hom_transmittance(sig_conn, dist)));
    }
    out[gid] = acc;
}

/* Throughput probe, one pair per work-item (no inner loop, so PoCL may vectorise across
 * work-items): pair gid = (segment gid / nvrl, VRL gid % nvrl); out: luminance per pair. */
__kernel void vv_throughput_flat(__global const Vrl* vrls, int nvrl, __global const EyeSegment* segs,
                                 __global const Medium* media, float h_min, uint seed,
                                 __global float* out)
{
    int gid = get_global_id(0);
    EyeSegment sg = segs[gid / nvrl];
    Vrl vr = vrls[gid % nvrl];
    Medium me = media[sg.medium];
    Rng r = rng_init(seed, 0, gid, 8, 0);
    float xi1 = rng_next(&r), xi2 = rng_next(&r);
    float3 x, y;
    float dist;
    float3 f = vrl_vv_unoccluded_factor(vr, media[vr.medium], sg, me, h_min, xi1, xi2, &x, &y, &dist);
    out[gid] = vm_luminance(vm_mul(f, hom_transmittance(medium_sigma_t(me), dist)));
}

/* The inline math of media.h at x[gid] (and y[gid] for atan2): exp, log, log1p, expm1, atan2p,
 * sin, cos (7 floats each). */
__kernel void vm_eval(__global const float* xs, __global const float* ys, __global float* out)
{
    int gid = get_global_id(0);
    float x = xs[gid], y = ys[gid];
    __global float* o = out + 7 * gid;
    o[0] = vm_exp(x);
    o[1] = vm_log(x);
    o[2] = vm_log1p(x);
    o[3] = vm_expm1(x);
    o[4] = vm_atan2p(y, x);
    float c;
    o[5] = vm_sincos(x, &c);
    o[6] = c;
}

/* As vv_throughput_flat but with an inline integer hash for the two random numbers instead of the
 * Philox stream (whose rng_u32 this PoCL calls out of line): the estimator's own cost. */
VRL_INLINE float hash01(uint x)
{
    x ^= x >> 16; x *= 0x7feb352du; x ^= x >> 15; x *= 0x846ca68bu; x ^= x >> 16;
    return (float)(x >> 8) * (1.0f / 16777216.0f);
}

__kernel void vv_throughput_hash(__global const Vrl* vrls, int nvrl, __global const EyeSegment* segs,
                                 __global const Medium* media, float h_min, uint seed,
                                 __global float* out)
{
    int gid = get_global_id(0);
    EyeSegment sg = segs[gid / nvrl];
    Vrl vr = vrls[gid % nvrl];
    Medium me = media[sg.medium];
    float xi1 = hash01(2u * (uint)gid + seed * 0x9e3779b9u), xi2 = hash01(2u * (uint)gid + 1u + seed * 0x9e3779b9u);
    float3 x, y;
    float dist;
    float3 f = vrl_vv_unoccluded_factor(vr, media[vr.medium], sg, me, h_min, xi1, xi2, &x, &y, &dist);
    out[gid] = vm_luminance(vm_mul(f, hom_transmittance(medium_sigma_t(me), dist)));
}

/* As vv_throughput_flat but drawing one Philox4x32-10 block directly (philox4x32 is force-inlined
 * by random123, unlike rng_u32), i.e. what an inlined rng_next would cost. */
__kernel void vv_throughput_philox(__global const Vrl* vrls, int nvrl, __global const EyeSegment* segs,
                                   __global const Medium* media, float h_min, uint seed,
                                   __global float* out)
{
    int gid = get_global_id(0);
    EyeSegment sg = segs[gid / nvrl];
    Vrl vr = vrls[gid % nvrl];
    Medium me = media[sg.medium];
    philox4x32_key_t key;
    key.v[0] = seed; key.v[1] = 0;
    philox4x32_ctr_t ctr;
    ctr.v[0] = (uint)gid; ctr.v[1] = 9; ctr.v[2] = 0; ctr.v[3] = 0;
    philox4x32_ctr_t o = philox4x32(ctr, key);
    float xi1 = (float)(o.v[0] >> 8) * (1.0f / 16777216.0f);
    float xi2 = (float)(o.v[1] >> 8) * (1.0f / 16777216.0f);
    float3 x, y;
    float dist;
    float3 f = vrl_vv_unoccluded_factor(vr, media[vr.medium], sg, me, h_min, xi1, xi2, &x, &y, &dist);
    out[gid] = vm_luminance(vm_mul(f, hom_transmittance(medium_sigma_t(me), dist)));
}

/* One vv and one vs sample per record for degenerate inputs (16 floats as for sample_vv; the vs
 * sample goes to the eye origin e), in all lanes with lane 0 reported: out = G_vv, u, v, G_vs,
 * v_vs. gph: the HG parameter of both media (0: the isotropic samplers). */
__kernel void degenerate(__global const float* geo, float gph, __global float* out)
{
    int gid = get_global_id(0);
    __global const float* g = geo + 16 * gid;
    VrlLanes l = lanes_geom(ld3(g), ld3(g + 3), g[6]);
    LaneF xi[2], u, v, G, Gs, vs;
    lane_uniforms(1, gid, 10, 2, xi);
    LVec x, y;
    int hg = gph != 0.0f;
    G.v = lane_sample_vv(&l, lv_splat(ld3(g + 7)), lv_splat(ld3(g + 10)), lane_f(g[13]), g[14], hg,
                         lane_f(gph), lane_f(gph), xi[0].v, xi[1].v, &x, &y, &u.v, &v.v);
    Gs.v = lane_sample_vs(&l, lv_splat(ld3(g + 7)), g[14], hg, lane_f(gph), xi[0].v, &vs.v);
    __global float* o = out + 5 * gid;
    o[0] = G.a[0];
    o[1] = u.a[0];
    o[2] = v.a[0];
    o[3] = Gs.a[0];
    o[4] = vs.a[0];
}

/* The first 4·nblocks words of lane streams (seed, pass, a, b, c[8 gid + i]) drawn together by
 * RngLanes (common/lanes.h), and the same streams drawn one by one by common/rng.h, as floats of
 * their bits: out[(8 gid + i) · 2W + w] = lanes word w, out[(8 gid + i) · 2W + W + w] = scalar
 * word w, W = 4·nblocks. They must agree bit for bit. */
__kernel void rng_lanes_words(uint seed, uint pass, uint a, uint b, __global const uint* c,
                              int nblocks, __global float* out)
{
    int gid = get_global_id(0);
    LaneI ci;
    for (int i = 0; i < PAIR_LANES; ++i) ci.a[i] = (int)c[PAIR_LANES * gid + i];
    RngLanes rl = rng_lanes_init(seed, pass, (luint)(a), b, as_uint8(ci.v));
    int W = 4 * nblocks;
    for (int w = 0; w < W; ++w) {
        LaneI v;
        v.v = as_lint(rng_lanes_u32(&rl));
        for (int i = 0; i < PAIR_LANES; ++i)
            out[(size_t)(PAIR_LANES * gid + i) * 2 * W + w] = as_float(v.a[i]);
    }
    for (int i = 0; i < PAIR_LANES; ++i) {
        Rng r = rng_lane(&rl, i, b);
        for (int w = 0; w < W; ++w)
            out[(size_t)(PAIR_LANES * gid + i) * 2 * W + W + w] = as_float(rng_u32(&r));
    }
}

/* D's scalar phase-aware angle (vrl/media.h phase_angle_sample): out = θ, 1/p(θ) per work-item,
 * for the angle range [a0, a0 + delta] and HG parameter g. */
__kernel void phase_angle(float a0, float delta, float g, uint seed, __global float* out)
{
    int gid = get_global_id(0);
    Rng r = rng_init(seed, 0, gid, 11, 0);
    float w;
    float th = phase_angle_sample(delta, cos(a0), sin(a0), g, rng_next(&r), &w);
    out[2 * gid] = th;
    out[2 * gid + 1] = w;
}
