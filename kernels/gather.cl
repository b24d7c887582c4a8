/* Stage: the gather (ALGORITHM.md Part B §12): every pixel sums its slice's representatives.
 *
 * Work-item = a group of up to PAIR_LANES pixels that share one list, one pixel per lane:
 * groups[PAIR_LANES·g + i] (-1: an empty lane; vrlcl/gather.py pixel_groups). list =
 * pixel_list[pixel] selects a CSR range [offsets[list], offsets[list+1]) of (VRL index, weight
 * W_C / w_rep) entries: a slice's clustering, the fallback clustering, or (unclustered) every VRL
 * with weight 1. The pairs are evaluated PAIR_LANES at a time in vector lanes (vrl/pair.h), each
 * lane on its own pixel's eye chain (vrl/eyelanes.h). When the group's chains are alike (as many
 * segments, a surface end or not), a list entry is one batch, its VRL against the 8 pixels, so a
 * slice's k clusters cost k batches per 8 pixels; a pixel alone would spend ⌈k/8⌉ batches, and a
 * batch costs about as much idle as full (BENCHMARKS.md, issue 10). Otherwise each pixel takes
 * its list in batches of its own, whose lanes hold 8 VRLs (unlike chains in one batch would leave
 * lanes idle on the longer chains' segments).
 * Output: rgb[3*pixel + c], the VRL term L_j = Σ weight · F̂(j, rep) (W/(m² sr)), with fresh
 * K_vv + K_vs samples per pair (§4.3).
 * Non-finite pair estimates are left out and counted in counts[0]; counts[1] += the pairs
 * evaluated (list entries of pixels with an eye segment in a medium or a surface end);
 * counts[2] += the shadow rays cast. rr_tau: the visibility roulette's threshold (vrl/pair.h
 * VisBudget; 0 = every connection traced), one budget per pixel over its list.
 * near2 > 0 (clustered passes with a near field, vrl/near.h): the list's entries whose VRL is near
 * the pixel count 0, and the pixel adds every near VRL of the pass' num_vrls with weight 1;
 * counts[1] counts both, counts[3] += the near pairs. near_geo: the VRLs' geometry for the test
 * (vrl/near.h), rows of near_stride floats; near_mask: per NEAR_TILE² tile of the width-wide
 * image, near_words words whose bits name the VRLs that may be near it (near_tiles.cl), the only
 * ones tested. near2 = 0: the list alone (unclustered lists hold every VRL already).
 * RNG stream (seed, pass | pixel, STREAM_GATHER, vrl): one pair per VRL and pixel either way; a
 * lane whose chain is shorter than its batch's longest draws the missing segments' words too. */
#include "vrl/near.h"
#include "vrl/pair.h"

#define STREAM_GATHER 4u

/* Pairs queued for one batch: lane i is VRL v[i] of weight w[i] for the group's pixel lane q[i]. */
typedef struct {
    int q[PAIR_LANES], v[PAIR_LANES];
    float w[PAIR_LANES];
    int n;
} PairQueue;

ALWAYS_INLINE void queue_push(PairQueue* Q, int q, int v, float w)
{
    Q->q[Q->n] = q;
    Q->v[Q->n] = v;
    Q->w[Q->n] = w;
    Q->n += 1;
}

/* One list entry of a group whose chains are alike: VRL v of weight w in every lane set in `on`
 * (lane i: the group's pixel i, whose pixel index is pixels[i]); adds w · F̂ to L. */
ALWAYS_INLINE void gather_entry(const Scene* s, __global const Vrl* vrls, int v, float w, lint on,
                                const EyeLanes* E, VisBudget* vb, const int* lane_id, luint pixels,
                                int kvv, int kvs, uint seed, uint pass, LVec* L,
                                __global int* counts)
{
    VrlLanes l = vrl_lanes_one(s, vrls, v);
    float wi[PAIR_LANES];
    for (int i = 0; i < PAIR_LANES; ++i) wi[i] = w;
    RngLanes rng = rng_lanes_init(seed, pass, pixels, STREAM_GATHER, (luint)((uint)v));
    PairLanes pl = pair_estimate_lanes(s, &l, wi, on, E, vb, lane_id, kvv, kvs, &rng);
    lint fin = ((as_lint(pl.r.v) & 0x7f800000) != 0x7f800000)     /* no channel Inf or NaN */
               & ((as_lint(pl.g.v) & 0x7f800000) != 0x7f800000)
               & ((as_lint(pl.b.v) & 0x7f800000) != 0x7f800000);
    LaneI bad;
    lint ok = on & fin;
    bad.v = on & ~fin;
    lfloat z = lane_f(0.0f), wl = lane_f(w);
    L->x += lane_sel(ok, pl.r.v * wl, z);
    L->y += lane_sel(ok, pl.g.v * wl, z);
    L->z += lane_sel(ok, pl.b.v * wl, z);
    for (int i = 0; i < PAIR_LANES; ++i)
        if (bad.a[i]) atomic_inc(counts);
}

/* The queued pairs in one batch (idle lanes copy lane 0): lane i is VRL v[i] of weight w[i]
 * against the chain of the group's pixel q[i] (pixel px[q[i]], budget vb[q[i]]); adds w[i] · F̂
 * to lane q[i] of L. A batch of one pixel's pairs reads its chain as the matrix does
 * (pair_estimate_pixel); a batch of several pixels' pairs picks their lanes out of E. */
ALWAYS_INLINE void gather_flush(const Scene* s, __global const Vrl* vrls, PairQueue* Q,
                                const EyeLanes* E, __global const EyeSegment* segs, int max_seg,
                                const EyeHit* eh, VisBudget* vb, const int* px, int kvv, int kvs,
                                uint seed, uint pass, LVec* L, __global int* counts)
{
    int n = Q->n, one = 1;
    LaneI a, c;
    for (int i = 0; i < PAIR_LANES; ++i) {
        if (i >= n) {
            Q->q[i] = Q->q[0];
            Q->v[i] = Q->v[0];
            Q->w[i] = Q->w[0];
        }
        one &= Q->q[i] == Q->q[0];
        a.a[i] = px[Q->q[i]];
        c.a[i] = Q->v[i];
    }
    RngLanes rng = rng_lanes_init(seed, pass, as_uint8(a.v), STREAM_GATHER, as_uint8(c.v));
    lint on = lane_index() < n;
    PairLanes pl;
    if (one) {
        int q = Q->q[0];
        pl = pair_estimate_pixel(s, vrls, Q->v, Q->w, n, segs + (size_t)px[q] * max_seg, eh + q,
                                 kvv, kvs, vb + q, &rng);
    } else {
        EyeLanes picked;
        eye_lanes_pick(&picked, E, Q->q);
        VrlLanes l = vrl_lanes(s, vrls, Q->v, n);
        pl = pair_estimate_lanes(s, &l, Q->w, on, &picked, vb, Q->q, kvv, kvs, &rng);
    }
    lint fin = ((as_lint(pl.r.v) & 0x7f800000) != 0x7f800000)     /* no channel Inf or NaN */
               & ((as_lint(pl.g.v) & 0x7f800000) != 0x7f800000)
               & ((as_lint(pl.b.v) & 0x7f800000) != 0x7f800000);
    LaneI ok;
    ok.v = on & fin;
    LaneF lx, ly, lz;
    lx.v = L->x; ly.v = L->y; lz.v = L->z;
    for (int i = 0; i < n; ++i) {
        if (!ok.a[i]) {
            atomic_inc(counts);
            continue;
        }
        lx.a[Q->q[i]] += pl.r.a[i] * Q->w[i];
        ly.a[Q->q[i]] += pl.g.a[i] * Q->w[i];
        lz.a[Q->q[i]] += pl.b.a[i] * Q->w[i];
    }
    L->x = lx.v; L->y = ly.v; L->z = lz.v;
    Q->n = 0;
}

__kernel void gather(SCENE_ARGS, __global const Vrl* vrls, __global const EyeSegment* segs,
                     __global const EyeHit* hits, int max_seg, int num_groups,
                     __global const int* groups, __global const int* pixel_list,
                     __global const int* offsets, __global const int* list_vrl,
                     __global const float* list_weight, uint seed, uint pass, int kvv, int kvs,
                     float rr_tau, float near2, int num_vrls, __global const float* near_geo,
                     int near_stride, __global const uint* near_mask, int near_words, int width,
                     __global float* rgb, __global int* counts)
{
    int g = get_global_id(0);
    if (g >= num_groups) return;
    SCENE_INIT(s);
    int px[PAIR_LANES], lane_id[PAIR_LANES], tile[PAIR_LANES];
    EyeHit eh[PAIR_LANES];
    VisBudget vb[PAIR_LANES];
    LaneI work, pix;
    int first = groups[PAIR_LANES * g], any = 0, same = 1, key = -1;
    int tiles_x = (width + NEAR_TILE - 1) / NEAR_TILE;
    for (int i = 0; i < PAIR_LANES; ++i) {
        int p = groups[PAIR_LANES * g + i];
        px[i] = p >= 0 ? p : first;
        pix.a[i] = px[i];
        lane_id[i] = i;
        tile[i] = (px[i] / width) / NEAR_TILE * tiles_x + (px[i] % width) / NEAR_TILE;
        eh[i] = hits[px[i]];
        vb[i] = vis_budget(rr_tau);
        int w = p >= 0 && (eh[i].nseg > 0 || eh[i].shape >= 0);
        work.a[i] = w ? -1 : 0;
        any |= w;
        /* are the working lanes' chains alike: as many segments, a surface end or not? */
        int k = 2 * eh[i].nseg + (eh[i].shape >= 0);
        if (w && key >= 0 && k != key) same = 0;
        if (w) key = k;
    }
    LVec L = lv_splat((float3)(0.0f));
    int pairs = 0, near = 0, rays = 0;
    if (any) {
        EyeLanes E;                 /* the lanes' chains, for groups of alike chains only */
        if (same) eye_lanes_pixels(&E, &s, segs, max_seg, px, eh);
        int list = pixel_list[first];
        int a0 = offsets[list], m = offsets[list + 1] - a0;
        /* Alike chains: each list entry is one batch, its VRL against the group's pixels. */
        for (int e = 0; same && e < m; ++e) {
            int v = list_vrl[a0 + e];
            LaneI on;
            on.v = work.v;
            if (near2 > 0.0f)
                on.v &= ~near_px(near_geo, near_stride, v, E.seg, E.nseg, &E.hit, E.surface, eh,
                                 near2);
            int c = 0;
            for (int i = 0; i < PAIR_LANES; ++i) c -= on.a[i];
            if (c == 0) continue;
            gather_entry(&s, vrls, v, list_weight[a0 + e], on.v, &E, vb, lane_id, as_uint8(pix.v),
                         kvv, kvs, seed, pass, &L, counts);
            pairs += c;
        }
        /* The other pairs go through a queue, PAIR_LANES to a batch. Unlike chains (whose
         * segment counts would leave lanes idle): pixel by pixel, as each lane its own work-item,
         * its list's far entries, then the near VRLs its tile's mask names (near_tiles.cl), tested
         * PAIR_LANES VRLs at a time (vrl/near.h nearness_of). Alike chains: the near VRLs that the
         * union of the group's tiles names, one VRL against all lanes at a time (near_px), which
         * is also the list entries' test above. Either way each pixel takes its list in order,
         * then its near VRLs in order, as its roulette budget counts them, and both of a pair's
         * near tests go through the same function. */
        PairQueue Q;
        Q.n = 0;
        int q = 0, e = 0, part = 0, wd = 0, ch = 0, base = 0;     /* base: VRL of bits' bit 0 */
        uint bits = 0u;
        for (int done = 0; !done;) {
            int iq[PAIR_LANES], iv[PAIR_LANES], cnt = 0, is_near = 1;
            float iw[PAIR_LANES];
            if (!same) {
                if (q >= PAIR_LANES) done = 1;
                __global const EyeSegment* qsegs =
                    segs + (size_t)px[min(q, PAIR_LANES - 1)] * max_seg;
                if (done) {
                } else if (!work.a[q] || (part == 1 && (near2 <= 0.0f || wd >= near_words))) {
                    ++q;
                    e = part = wd = ch = 0;
                    continue;
                } else if (part == 0) {                    /* the list, PAIR_LANES entries */
                    if (e >= m) {
                        part = 1;
                        continue;
                    }
                    int c = min(m - e, PAIR_LANES);
                    for (int i = 0; i < PAIR_LANES; ++i)
                        iv[i] = list_vrl[a0 + e + (i < c ? i : 0)];
                    LaneI nm;
                    nm.v = near2 > 0.0f ? nearness_lanes(near_geo, near_stride, iv, qsegs, eh + q)
                                          < lane_f(near2)
                                        : (lint)(0);
                    for (int i = 0; i < c; ++i) {
                        if (nm.a[i]) continue;
                        iq[cnt] = q;
                        iv[cnt] = iv[i];
                        iw[cnt++] = list_weight[a0 + e + i];
                    }
                    e += PAIR_LANES;
                    is_near = 0;
                } else {                            /* the next PAIR_LANES VRLs of the tile */
                    uint byte = near_mask[(size_t)tile[q] * near_words + wd] >> (PAIR_LANES * ch);
                    int l0 = 32 * wd + PAIR_LANES * ch;
                    if (++ch == 32 / PAIR_LANES) {
                        ch = 0;
                        ++wd;
                    }
                    if (!(byte & ((1u << PAIR_LANES) - 1u))) continue;
                    LaneI nm;
                    nm.v = nearness_of(near_load(near_geo, near_stride, l0), qsegs, eh + q)
                           < lane_f(near2);
                    for (int i = 0; i < PAIR_LANES; ++i) {
                        if (!nm.a[i] || l0 + i >= num_vrls) continue;
                        iq[cnt] = q;
                        iv[cnt] = l0 + i;
                        iw[cnt++] = 1.0f;
                    }
                }
            } else if (near2 <= 0.0f || (bits == 0u && wd >= near_words)) {
                done = 1;
            } else if (bits == 0u) {                /* the union of the tiles' next word */
                for (int i = 0; i < PAIR_LANES; ++i)
                    if (i == 0 || tile[i] != tile[i - 1])
                        bits |= near_mask[(size_t)tile[i] * near_words + wd];
                base = 32 * wd++;
                continue;
            } else {
                while (!(bits & 0xffu)) {           /* to the next set bit (bits != 0) */
                    bits >>= 8;
                    base += 8;
                }
                while (!(bits & 1u)) {
                    bits >>= 1;
                    ++base;
                }
                bits >>= 1;
                int v = base++;
                if (v >= num_vrls) {
                    bits = 0u;
                    continue;
                }
                LaneI nm;
                nm.v = work.v & near_px(near_geo, near_stride, v, E.seg, E.nseg, &E.hit, E.surface,
                                        eh, near2);
                for (int i = 0; i < PAIR_LANES; ++i) {
                    if (!nm.a[i]) continue;
                    iq[cnt] = i;
                    iv[cnt] = v;
                    iw[cnt++] = 1.0f;
                }
            }
            /* a batch is full, or (unlike chains) holds one pixel's pairs only, or the last */
            for (int k = 0; k < cnt || (done && Q.n > 0);) {
                if (Q.n == PAIR_LANES || (k < cnt && !same && Q.n > 0 && Q.q[0] != iq[k])
                    || k >= cnt) {
                    gather_flush(&s, vrls, &Q, &E, segs, max_seg, eh, vb, px, kvv, kvs, seed, pass,
                                 &L, counts);
                    continue;
                }
                queue_push(&Q, iq[k], iv[k], iw[k]);
                pairs += 1;
                near += is_near;
                ++k;
            }
        }
        for (int i = 0; i < PAIR_LANES; ++i) rays += vb[i].rays;
    }
    LaneF r, gg, b;
    r.v = L.x; gg.v = L.y; b.v = L.z;
    for (int i = 0; i < PAIR_LANES; ++i) {
        if (groups[PAIR_LANES * g + i] < 0) continue;
        rgb[3 * px[i] + 0] = r.a[i];
        rgb[3 * px[i] + 1] = gg.a[i];
        rgb[3 * px[i] + 2] = b.a[i];
    }
    if (pairs > 0) atomic_add(counts + 1, pairs);
    if (near > 0) atomic_add(counts + 3, near);
    if (rays > 0) atomic_add(counts + 2, rays);
}
