/* The eye chains of PAIR_LANES lanes, each lane its own pixel's, loaded into lanes once per
 * gather work-item (issue 10; trace_eye.cl: segments in media, maybe a surface end). The gather
 * (gather.cl) puts 8 pixels of one slice across the lanes and one VRL of the slice's list in all
 * of them, so that a slice's k clusters cost k batches per 8 pixels instead of ⌈k/8⌉ per pixel (a
 * batch costs about as much idle as full), and picks lanes out of them for batches of several
 * pixels' near pairs (eye_lanes_pick). Read by vrl/pair.h pair_estimate_lanes and vrl/near.h
 * near_px; lanes that share one pixel's chain (the matrix, a pixel's own batches) use
 * pair_estimate_pixel instead, which broadcasts it from global memory. Units: scene units,
 * 1/scene unit for σ, unitless throughputs. */
#pragma once
#include "common/lanes.h"
#include "common/scene.h"
#include "vrl/media.h"

/* Segment j of each lane's chain with its medium, as lanes. `on`: the lanes whose chain has a
 * segment j; the others hold a copy of the first lane that has one (so that their arithmetic stays
 * finite) and contribute nothing. */
typedef struct {
    LVec e, w;                  /* origin, unit direction */
    lfloat U;                   /* length */
    lfloat tr, tg, tb;          /* eye throughput at e */
    lfloat sr, sg, sb;          /* σs of the segment's medium */
    lfloat mr, mg, mb;          /* σt of the segment's medium */
    lfloat g;                   /* HG g of the segment's medium (0: isotropic) */
    lint on;
    int any_hg;                 /* some lane's g ≠ 0 */
    int medium[PAIR_LANES];
} SegLanes;

/* Each lane's surface end x_s, as lanes; `on` as for SegLanes (lanes whose chain has one). */
typedef struct {
    LVec xs, n;                 /* x_s, geometric normal */
    lfloat co;                  /* n · wo */
    lfloat tr, tg, tb;          /* chain throughput up to x_s */
    lint on;
} HitLanes;

#ifndef EYE_SEGMENTS
#define EYE_SEGMENTS 8          /* the eye pass' max_segments (the host builds with its value) */
#endif

typedef struct {
    SegLanes seg[EYE_SEGMENTS];     /* segment j of every lane's chain, j < nseg */
    HitLanes hit;
    int nseg;                       /* the most segments of any lane */
    int surface;                    /* some lane's chain has a surface end */
    const EyeHit* eh[PAIR_LANES];   /* each lane's chain end (BSDF, one lane at a time) */
} EyeLanes;

ALWAYS_INLINE SegLanes seg_lanes_splat(EyeSegment sg, Medium m)
{
    SegLanes S;
    S.e = lv_splat((float3)(sg.ox, sg.oy, sg.oz));
    S.w = lv_splat((float3)(sg.dx, sg.dy, sg.dz));
    S.U = lane_f(sg.length);
    S.tr = lane_f(sg.tr); S.tg = lane_f(sg.tg); S.tb = lane_f(sg.tb);
    S.sr = lane_f(m.sigma_s[0]); S.sg = lane_f(m.sigma_s[1]); S.sb = lane_f(m.sigma_s[2]);
    S.mr = lane_f(m.sigma_t[0]); S.mg = lane_f(m.sigma_t[1]); S.mb = lane_f(m.sigma_t[2]);
    S.g = lane_f(medium_g(m));
    S.any_hg = medium_g(m) != 0.0f;
    for (int i = 0; i < PAIR_LANES; ++i) S.medium[i] = sg.medium;
    S.on = (lint)(-1);
    return S;
}

ALWAYS_INLINE HitLanes hit_lanes_splat(const EyeHit* h)
{
    HitLanes H;
    H.xs = lv_splat((float3)(h->px, h->py, h->pz));
    H.n = lv_splat((float3)(h->nx, h->ny, h->nz));
    H.co = lane_f(h->nx * h->wox + h->ny * h->woy + h->nz * h->woz);
    H.tr = lane_f(h->tr); H.tg = lane_f(h->tg); H.tb = lane_f(h->tb);
    H.on = (lint)(h->shape >= 0 ? -1 : 0);
    return H;
}


/* Lane i on pixel px[i]'s chain: segments segs + px[i]·max_seg, end eh[i]. Every lane names a
 * pixel (the caller repeats one in lanes it leaves idle). */
ALWAYS_INLINE void eye_lanes_pixels(EyeLanes* E, const Scene* s, __global const EyeSegment* segs,
                                    int max_seg, const int* px, const EyeHit* eh)
{
    int nseg = 0, surface = 0;
    for (int i = 0; i < PAIR_LANES; ++i) {
        nseg = max(nseg, eh[i].nseg);
        surface |= eh[i].shape >= 0;
        E->eh[i] = eh + i;
    }
    E->nseg = min(nseg, EYE_SEGMENTS);
    E->surface = surface;
    for (int j = 0; j < E->nseg; ++j) {
        int ref = 0;
        for (int i = PAIR_LANES - 1; i >= 0; --i)
            if (j < eh[i].nseg) ref = i;
        LaneF ox, oy, oz, dx, dy, dz, U, tr, tg, tb, sr, sg, sb, mr, mg, mb, g;
        LaneI on;
        SegLanes* S = &E->seg[j];
        S->any_hg = 0;
        for (int i = 0; i < PAIR_LANES; ++i) {
            int has = j < eh[i].nseg, src = has ? i : ref;
            EyeSegment q = segs[(size_t)px[src] * max_seg + j];
            Medium m = s->media[q.medium];
            on.a[i] = has ? -1 : 0;
            ox.a[i] = q.ox; oy.a[i] = q.oy; oz.a[i] = q.oz;
            dx.a[i] = q.dx; dy.a[i] = q.dy; dz.a[i] = q.dz;
            U.a[i] = q.length;
            tr.a[i] = q.tr; tg.a[i] = q.tg; tb.a[i] = q.tb;
            sr.a[i] = m.sigma_s[0]; sg.a[i] = m.sigma_s[1]; sb.a[i] = m.sigma_s[2];
            mr.a[i] = m.sigma_t[0]; mg.a[i] = m.sigma_t[1]; mb.a[i] = m.sigma_t[2];
            g.a[i] = medium_g(m);
            S->any_hg |= g.a[i] != 0.0f;
            S->medium[i] = q.medium;
        }
        S->e.x = ox.v; S->e.y = oy.v; S->e.z = oz.v;
        S->w.x = dx.v; S->w.y = dy.v; S->w.z = dz.v;
        S->U = U.v;
        S->tr = tr.v; S->tg = tg.v; S->tb = tb.v;
        S->sr = sr.v; S->sg = sg.v; S->sb = sb.v;
        S->mr = mr.v; S->mg = mg.v; S->mb = mb.v;
        S->g = g.v;
        S->on = on.v;
    }
    if (surface) {
        int ref = 0;
        for (int i = PAIR_LANES - 1; i >= 0; --i)
            if (eh[i].shape >= 0) ref = i;
        LaneF x, y, z, nx, ny, nz, co, tr, tg, tb;
        LaneI on;
        for (int i = 0; i < PAIR_LANES; ++i) {
            int has = eh[i].shape >= 0;
            const EyeHit* h = eh + (has ? i : ref);
            on.a[i] = has ? -1 : 0;
            x.a[i] = h->px; y.a[i] = h->py; z.a[i] = h->pz;
            nx.a[i] = h->nx; ny.a[i] = h->ny; nz.a[i] = h->nz;
            co.a[i] = h->nx * h->wox + h->ny * h->woy + h->nz * h->woz;
            tr.a[i] = h->tr; tg.a[i] = h->tg; tb.a[i] = h->tb;
        }
        HitLanes* H = &E->hit;
        H->xs.x = x.v; H->xs.y = y.v; H->xs.z = z.v;
        H->n.x = nx.v; H->n.y = ny.v; H->n.z = nz.v;
        H->co = co.v;
        H->tr = tr.v; H->tg = tg.v; H->tb = tb.v;
        H->on = on.v;
    }
}

/* x with lane i taken from lane sel[i]. */
ALWAYS_INLINE lfloat lane_pick(lfloat x, const int* sel)
{
    LaneF u, v;
    u.v = x;
    for (int i = 0; i < PAIR_LANES; ++i) v.a[i] = u.a[sel[i]];
    return v.v;
}

ALWAYS_INLINE lint lane_pick_i(lint x, const int* sel)
{
    return as_lint(lane_pick(as_lfloat(x), sel));
}

ALWAYS_INLINE LVec lv_pick(LVec a, const int* sel)
{
    LVec r = {lane_pick(a.x, sel), lane_pick(a.y, sel), lane_pick(a.z, sel)};
    return r;
}

/* *E with lane i holding lane sel[i]'s chain (a gather batch of one pixel's pairs, or of several
 * pixels' pairs), with the segment count and surface flag of the lanes picked. */
ALWAYS_INLINE void eye_lanes_pick(EyeLanes* out, const EyeLanes* E, const int* sel)
{
    int nseg = 0, surface = 0;
    for (int i = 0; i < PAIR_LANES; ++i) {
        out->eh[i] = E->eh[sel[i]];
        nseg = max(nseg, out->eh[i]->nseg);
        surface |= out->eh[i]->shape >= 0;
    }
    out->nseg = min(nseg, E->nseg);
    out->surface = surface;
    for (int j = 0; j < out->nseg; ++j) {
        const SegLanes* a = &E->seg[j];
        SegLanes* b = &out->seg[j];
        b->e = lv_pick(a->e, sel);
        b->w = lv_pick(a->w, sel);
        b->U = lane_pick(a->U, sel);
        b->tr = lane_pick(a->tr, sel); b->tg = lane_pick(a->tg, sel); b->tb = lane_pick(a->tb, sel);
        b->sr = lane_pick(a->sr, sel); b->sg = lane_pick(a->sg, sel); b->sb = lane_pick(a->sb, sel);
        b->mr = lane_pick(a->mr, sel); b->mg = lane_pick(a->mg, sel); b->mb = lane_pick(a->mb, sel);
        b->g = lane_pick(a->g, sel);
        b->on = lane_pick_i(a->on, sel);
        b->any_hg = a->any_hg;
        for (int i = 0; i < PAIR_LANES; ++i) b->medium[i] = a->medium[sel[i]];
    }
    if (surface) {
        const HitLanes* a = &E->hit;
        HitLanes* b = &out->hit;
        b->xs = lv_pick(a->xs, sel);
        b->n = lv_pick(a->n, sel);
        b->co = lane_pick(a->co, sel);
        b->tr = lane_pick(a->tr, sel); b->tg = lane_pick(a->tg, sel); b->tb = lane_pick(a->tb, sel);
        b->on = lane_pick_i(a->on, sel);
    }
}
