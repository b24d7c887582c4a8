/* Stage: the near field's tiles, the gather's filter for its near-field sweep (vrl/near.h).
 *
 * Work-item = tile of NEAR_TILE × NEAR_TILE pixels, numbered row by row (tiles_x across).
 * Inputs: the pass' eye chains (segs, hits; max_seg segments per pixel) of a width × height
 * image; the VRLs' near-field geometry (geo, rows of stride floats, vrl/near.h) of num_vrls VRLs;
 * the near field r in mean free paths. Output: mask[tile · words + l / 32], bit l % 32 set when
 * VRL l may be near a pixel of the tile (words = ⌈num_vrls / 32⌉).
 *
 * The bit is set when the VRL's segment meets one of the boxes of the tile's anchors (the eye
 * segments' origins and the surface ends in a medium, any medium; NearBox) grown by the VRL's
 * reach r / σt,max and a rounding margin. A near pair's anchor lies in one of those boxes and
 * within the reach of the segment, so every near pair's bit is set (the filter is
 * conservative); the gather then decides each set bit with the exact nearness_of. Units: scene
 * units. */
#include "common/scene.h"
#include "vrl/near.h"

/* Per lane: may VRL lane of v be near an anchor in [lo, hi]? Its segment meets the box grown by
 * the VRL's reach r / σt,max (+ margin); σt,max = 0 (nearness 0): always. The slab test, in
 * lanes and without builtins (common/lanes.h); an axis a segment runs parallel to must hold it. */
ALWAYS_INLINE lint near_lanes_meet_box(NearLanes v, float3 lo, float3 hi, float r, float margin)
{
    lint any_st = v.st2 > lane_f(0.0f);
    lfloat reach = lane_f(r) / lane_sqrt(lane_sel(any_st, v.st2, lane_f(1.0f))) * lane_f(1.0f + 1e-4f)
                   + lane_f(margin);
    lfloat t0 = lane_f(0.0f), t1 = v.len;
    lint out = (lint)(0);
#define NEAR_SLAB(c)                                                                              \
    {                                                                                             \
        lfloat l = lane_f(lo.c) - reach, h = lane_f(hi.c) + reach;                                \
        lint par = lane_abs(v.d.c) < lane_f(1e-30f);                                              \
        lfloat inv = lane_f(1.0f) / lane_sel(par, lane_f(1.0f), v.d.c);                           \
        lfloat ta = (l - v.o.c) * inv, tb = (h - v.o.c) * inv;                                    \
        t0 = lane_sel(par, t0, lane_max(t0, lane_min(ta, tb)));                                   \
        t1 = lane_sel(par, t1, lane_min(t1, lane_max(ta, tb)));                                   \
        out |= par & ((v.o.c < l) | (v.o.c > h));                                                 \
    }
    NEAR_SLAB(x) NEAR_SLAB(y) NEAR_SLAB(z)
#undef NEAR_SLAB
    return ~any_st | (~out & (t0 <= t1));
}

/* The box of a tile's anchors of one kind (NEAR_KINDS: the first eye segments' origins, where the
 * eye chains enter a medium; the later segments' origins; the surface ends). Separate boxes keep
 * each small: one box of all of them would span from where the eye rays enter to the walls. */
#define NEAR_KINDS 3
typedef struct { float3 lo, hi; } NearBox;

ALWAYS_INLINE void near_grow(NearBox* b, float x, float y, float z)
{
    b->lo.x = x < b->lo.x ? x : b->lo.x; b->lo.y = y < b->lo.y ? y : b->lo.y;
    b->lo.z = z < b->lo.z ? z : b->lo.z;
    b->hi.x = x > b->hi.x ? x : b->hi.x; b->hi.y = y > b->hi.y ? y : b->hi.y;
    b->hi.z = z > b->hi.z ? z : b->hi.z;
}

__kernel void near_tiles(__global const EyeSegment* segs, __global const EyeHit* hits, int max_seg,
                         int width, int height, __global const float* geo, int stride,
                         int num_vrls, float r, __global uint* mask)
{
    int tiles_x = (width + NEAR_TILE - 1) / NEAR_TILE;
    int tile = get_global_id(0);
    if (tile >= tiles_x * ((height + NEAR_TILE - 1) / NEAR_TILE)) return;
    int x0 = (tile % tiles_x) * NEAR_TILE, y0 = (tile / tiles_x) * NEAR_TILE;
    int x1 = x0 + NEAR_TILE < width ? x0 + NEAR_TILE : width;
    int y1 = y0 + NEAR_TILE < height ? y0 + NEAR_TILE : height;
    NearBox box[NEAR_KINDS];
    for (int k = 0; k < NEAR_KINDS; ++k) {
        box[k].lo = (float3)(INFINITY);
        box[k].hi = (float3)(-INFINITY);
    }
    for (int y = y0; y < y1; ++y)
        for (int x = x0; x < x1; ++x) {
            int pix = y * width + x;
            EyeHit eh = hits[pix];
            for (int j = 0; j < eh.nseg; ++j) {
                EyeSegment sg = segs[(size_t)pix * max_seg + j];
                near_grow(&box[j == 0 ? 0 : 1], sg.ox, sg.oy, sg.oz);
            }
            if (eh.shape >= 0 && eh.medium >= 0) near_grow(&box[2], eh.px, eh.py, eh.pz);
        }
    /* an absolute margin for the rounding of the exact test's coordinates */
    float a = 0.0f;
    for (int k = 0; k < NEAR_KINDS; ++k) {
        if (!(box[k].lo.x <= box[k].hi.x)) continue;
        float3 lo = box[k].lo, hi = box[k].hi;
        a = lo.x > -a ? a : -lo.x; a = lo.y > -a ? a : -lo.y; a = lo.z > -a ? a : -lo.z;
        a = hi.x < a ? a : hi.x; a = hi.y < a ? a : hi.y; a = hi.z < a ? a : hi.z;
    }
    float margin = 1e-5f * (1.0f + a);
    int words = (num_vrls + 31) / 32;
    __global uint* out = mask + (size_t)tile * words;
    for (int w = 0; w < words; ++w) {
        uint bits = 0u;
        for (int g = 0; g < 32 / PAIR_LANES && w * 32 + g * PAIR_LANES < num_vrls; ++g) {
            int l0 = w * 32 + g * PAIR_LANES;
            NearLanes v = near_load(geo, stride, l0);
            LaneI m;
            m.v = (lint)(0);
            for (int k = 0; k < NEAR_KINDS; ++k)
                if (box[k].lo.x <= box[k].hi.x)     /* the kind has anchors in the tile */
                    m.v |= near_lanes_meet_box(v, box[k].lo, box[k].hi, r, margin);
            for (int i = 0; i < PAIR_LANES; ++i)
                if (m.a[i] && l0 + i < num_vrls) bits |= 1u << (g * PAIR_LANES + i);
        }
        out[w] = bits;
    }
}
