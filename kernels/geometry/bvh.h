/* 8-wide BVH traversal over triangles in blocks of 4 (written by vrlcl/bvh.py).
 *
 * Node layout (64 floats = 256 bytes per node, node i at nodes + 64*i; slots j = 0..7):
 *     [ 0.. 7] lo.x of child j     [ 8..15] hi.x of child j
 *     [16..23] lo.y                [24..31] hi.y
 *     [32..39] lo.z                [40..47] hi.z
 *     [48..55] child code j (int32 bits):  c >= 0: inner node c;
 *              c < 0: leaf, ~c = (first_block << 3) | (num_blocks - 1), num_blocks in 1..8
 *     [56..63] unused (keeps nodes 64-byte aligned)
 * Empty slots have the box lo = 1e30, hi = -1e30, which no ray hits. The root is node 0; a
 * scene without triangles has one node with 8 empty slots.
 *
 * Triangle layout (blocks of 4, 36 floats = 144 bytes per block, block b at tris + 36*b; lane k):
 *     [ 0.. 3] p0.x  [ 4.. 7] p0.y  [ 8..11] p0.z
 *     [12..15] e1.x  [16..19] e1.y  [20..23] e1.z       e1 = p1 - p0 (original winding)
 *     [24..27] e2.x  [28..31] e2.y  [32..35] e2.z       e2 = p2 - p0
 * Stored triangle ("slot") index = 4*b + k; tri_shape[slot] is its shape (-1 for padding, whose
 * edges are zero so that it never hits). The geometric normal is normalize(cross(e1, e2)).
 *
 * Traversal: one private stack of (code, entry distance); node tests are float8 slab tests
 * (near/far planes chosen once per ray from the direction signs), pushes are branch-free; for
 * closest hits the nearest pushed child goes on top and popped entries beyond the current
 * closest hit are skipped. Loads are aligned vector dereferences (vload4/vload8 are out-of-line
 * calls in this PoCL), and only plain comparisons and ?: are used (fmin/fmax/select/any/fabs are
 * out-of-line calls too: CONVENTIONS.md, "Measured here"). Measured with callgrind on 8k
 * incoherent rays: ~870 instructions and ~8 mispredicted branches per closest-hit ray, ~815 and
 * ~3 per shadow ray, on 20k triangles (~6 node and ~1.5 block tests per ray).
 *
 * Rays are (o, d, tmin, tmax) with t in (tmin, tmax); d need not be normalised, and zero
 * direction components are fine (replaced by ±1e-30 for the slab reciprocal only).
 */
#pragma once
#include "common/math.h"

#define BVH_STACK_SIZE 64   /* = vrlcl.bvh.STACK_SIZE */
#define BVH_NODE_FLOATS 64
#define BVH_BLOCK_FLOATS 36
#define BVH_TRI_EPS 1e-7f   /* barycentric slack: closes cracks on shared edges */
#ifdef BVH_STATS            /* traversal counters (node and block tests), for tuning only */
#define BVH_STAT_NODE() (r->stat[0] += 1)
#define BVH_STAT_BLOCK() (r->stat[1] += 1)
#else
#define BVH_STAT_NODE()
#define BVH_STAT_BLOCK()
#endif

typedef struct {
    float3 o, d;
    float ix, iy, iz;          /* 1/d (zero components replaced by ±1e-30) */
    int nx, ny, nz;            /* float8 index of the near planes in a node (far = near ^ 1) */
#ifdef BVH_STATS
    __global int* stat;
#endif
} BvhRay;

ALWAYS_INLINE BvhRay bvh_ray(float3 o, float3 d)
{
    BvhRay r;
    r.o = o; r.d = d;
    float dx = (d.x > 1e-30f || d.x < -1e-30f) ? d.x : (d.x >= 0.0f ? 1e-30f : -1e-30f);
    float dy = (d.y > 1e-30f || d.y < -1e-30f) ? d.y : (d.y >= 0.0f ? 1e-30f : -1e-30f);
    float dz = (d.z > 1e-30f || d.z < -1e-30f) ? d.z : (d.z >= 0.0f ? 1e-30f : -1e-30f);
    r.ix = 1.0f / dx; r.iy = 1.0f / dy; r.iz = 1.0f / dz;
    r.nx = r.ix >= 0.0f ? 0 : 1;
    r.ny = r.iy >= 0.0f ? 2 : 3;
    r.nz = r.iz >= 0.0f ? 4 : 5;
    return r;
}

/* float8 slab test of the 8 children of one node: entry distances *tn, returns the hit mask
 * (-1 per hit lane). Robust: far distances are scaled by 1 + 2*gamma(3) (Ize 2013). */
ALWAYS_INLINE int8 bvh_node_test(__global const float8* node, const BvhRay* r, float tmin, float tmax,
                          float8* tn_out)
{
    float8 ix = (float8)(r->ix), iy = (float8)(r->iy), iz = (float8)(r->iz);
    float8 ox = (float8)(r->o.x), oy = (float8)(r->o.y), oz = (float8)(r->o.z);
    float8 tnx = (node[r->nx] - ox) * ix;
    float8 tfx = (node[r->nx ^ 1] - ox) * ix;
    float8 tny = (node[r->ny] - oy) * iy;
    float8 tfy = (node[r->ny ^ 1] - oy) * iy;
    float8 tnz = (node[r->nz] - oz) * iz;
    float8 tfz = (node[r->nz ^ 1] - oz) * iz;
    float8 tn = tnx > tny ? tnx : tny;
    tn = tn > tnz ? tn : tnz;
    float8 tmn = (float8)(tmin);
    tn = tn > tmn ? tn : tmn;
    float8 tf = tfx < tfy ? tfx : tfy;
    tf = tf < tfz ? tf : tfz;
    tf = tf * 1.00000036f;
    float8 tmx = (float8)(tmax);
    tf = tf < tmx ? tf : tmx;
    *tn_out = tn;
    return tn <= tf;
}

/* Möller–Trumbore on one block of 4 triangles: the hit mask (-1 per lane) and distances. */
ALWAYS_INLINE int4 bvh_block_test(__global const float4* blk, const BvhRay* r, float tmin, float tmax,
                           float4* t_out)
{
    float4 dx = (float4)(r->d.x), dy = (float4)(r->d.y), dz = (float4)(r->d.z);
    float4 e1x = blk[3], e1y = blk[4], e1z = blk[5];
    float4 e2x = blk[6], e2y = blk[7], e2z = blk[8];
    float4 px = dy * e2z - dz * e2y;                 /* pvec = d x e2 */
    float4 py = dz * e2x - dx * e2z;
    float4 pz = dx * e2y - dy * e2x;
    float4 det = e1x * px + e1y * py + e1z * pz;
    float4 inv = 1.0f / det;
    float4 tx = (float4)(r->o.x) - blk[0];           /* tvec = o - p0 */
    float4 ty = (float4)(r->o.y) - blk[1];
    float4 tz = (float4)(r->o.z) - blk[2];
    float4 u = (tx * px + ty * py + tz * pz) * inv;
    float4 qx = ty * e1z - tz * e1y;                 /* qvec = tvec x e1 */
    float4 qy = tz * e1x - tx * e1z;
    float4 qz = tx * e1y - ty * e1x;
    float4 v = (dx * qx + dy * qy + dz * qz) * inv;
    float4 t = (e2x * qx + e2y * qy + e2z * qz) * inv;
    *t_out = t;
    return (det != (float4)(0.0f)) & (u >= (float4)(-BVH_TRI_EPS)) & (v >= (float4)(-BVH_TRI_EPS))
           & (u + v <= (float4)(1.0f + BVH_TRI_EPS)) & (t > (float4)(tmin)) & (t < (float4)(tmax));
}

/* Push lane k of (codes, entry distance tn) if its box is hit. Branch-free: every lane is
 * written, the stack pointer advances only for hits. */
#define BVH_PUSH(k)                                                                             \
    { stack[sp] = codes.s##k; stack_t[sp] = tn.s##k; sp -= hit.s##k; }

#define BVH_PUSH_ANY(k)                                                                         \
    { stack[sp] = codes.s##k; sp -= hit.s##k; }

/* Memory safety of the stack: the builder bounds the worst case (vrlcl.bvh.Bvh.max_stack, all
 * 8 children hit at every level of a path) and warns when it exceeds the stack; only then could
 * entries be dropped here. */
#define BVH_STACK_GUARD() { sp = sp <= BVH_STACK_SIZE - 8 ? sp : BVH_STACK_SIZE - 8; }

/* Closest triangle hit with t in (tmin, tmax): returns the slot index (-1: none), *t_hit. */
ALWAYS_INLINE int bvh_closest(__global const float* nodes, __global const float* tris, const BvhRay* r,
                       float tmin, float tmax, float* t_hit)
{
    int stack[BVH_STACK_SIZE];
    float stack_t[BVH_STACK_SIZE];
    int sp = 1;
    int found = -1;
    stack[0] = 0;
    stack_t[0] = tmin;
    while (sp > 0) {
        --sp;
        int c = stack[sp];
        if (stack_t[sp] >= tmax) continue;
        if (c >= 0) {
            BVH_STAT_NODE();
            __global const float8* node = (__global const float8*)nodes + (c << 3);
            float8 tn;
            int8 hit = bvh_node_test(node, r, tmin, tmax, &tn);
            int8 codes = as_int8(node[6]);
            BVH_STACK_GUARD();
            int sp0 = sp;
            BVH_PUSH(0) BVH_PUSH(1) BVH_PUSH(2) BVH_PUSH(3)
            BVH_PUSH(4) BVH_PUSH(5) BVH_PUSH(6) BVH_PUSH(7)
            if (sp > sp0 + 1) {                     /* nearest child on top */
                int best_i = sp0;
                float best_t = stack_t[sp0];
                for (int j = sp0 + 1; j < sp; ++j) {
                    float tj = stack_t[j];
                    int b = tj < best_t;
                    best_i = b ? j : best_i;
                    best_t = b ? tj : best_t;
                }
                int top = sp - 1;
                int ci = stack[best_i];
                stack[best_i] = stack[top]; stack_t[best_i] = stack_t[top];
                stack[top] = ci; stack_t[top] = best_t;
            }
        } else {
            int lc = ~c;
            int b = lc >> 3, nb = (lc & 7) + 1;
            for (int k = 0; k < nb; ++k, ++b) {
                float4 t;
                BVH_STAT_BLOCK();
                int4 m = bvh_block_test((__global const float4*)tris + b * 9, r, tmin, tmax, &t);
                if (m.x | m.y | m.z | m.w) {        /* nearest hit lane, branch-free */
                    float4 tt = m ? t : (float4)(INFINITY);
                    float tb = tt.x;
                    int lane = 0;
                    lane = tt.y < tb ? 1 : lane; tb = tt.y < tb ? tt.y : tb;
                    lane = tt.z < tb ? 2 : lane; tb = tt.z < tb ? tt.z : tb;
                    lane = tt.w < tb ? 3 : lane; tb = tt.w < tb ? tt.w : tb;
                    tmax = tb;                      /* < tmax: the test required t < tmax */
                    found = 4 * b + lane;
                }
            }
        }
    }
    *t_hit = tmax;
    return found;
}

/* Any triangle hit with t in (tmin, tmax): returns a slot index of one hit (-1: none). */
ALWAYS_INLINE int bvh_any(__global const float* nodes, __global const float* tris, const BvhRay* r,
                   float tmin, float tmax)
{
    int stack[BVH_STACK_SIZE];
    int sp = 1;
    stack[0] = 0;
    while (sp > 0) {
        int c = stack[--sp];
        if (c >= 0) {
            BVH_STAT_NODE();
            __global const float8* node = (__global const float8*)nodes + (c << 3);
            float8 tn;
            int8 hit = bvh_node_test(node, r, tmin, tmax, &tn);
            int8 codes = as_int8(node[6]);
            BVH_STACK_GUARD();
            BVH_PUSH_ANY(0) BVH_PUSH_ANY(1) BVH_PUSH_ANY(2) BVH_PUSH_ANY(3)
            BVH_PUSH_ANY(4) BVH_PUSH_ANY(5) BVH_PUSH_ANY(6) BVH_PUSH_ANY(7)
        } else {
            int lc = ~c;
            int b = lc >> 3, nb = (lc & 7) + 1;
            for (int k = 0; k < nb; ++k, ++b) {
                float4 t;
                BVH_STAT_BLOCK();
                int4 m = bvh_block_test((__global const float4*)tris + b * 9, r, tmin, tmax, &t);
                if (m.x | m.y | m.z | m.w)
                    return 4 * b + (m.x ? 0 : m.y ? 1 : m.z ? 2 : 3);
            }
        }
    }
    return -1;
}

/* Unit geometric normal of a stored triangle, in its original winding. */
inline float3 bvh_tri_normal(__global const float* tris, int slot)
{
    __global const float* blk = tris + (slot >> 2) * BVH_BLOCK_FLOATS + (slot & 3);
    float3 e1 = (float3)(blk[12], blk[16], blk[20]);
    float3 e2 = (float3)(blk[24], blk[28], blk[32]);
    return normalize(cross(e1, e2));
}
