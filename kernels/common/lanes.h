/* Explicit SIMD lanes: one work-item evaluates PAIR_LANES independent samples at once in
 * float8 / int8 arithmetic (issue 10).
 *
 * Why: this PoCL does not vectorise the VRL pair across work-items (its loop vectoriser gives up on
 * the gather's control flow), and the scalar sampling math is one long dependency chain (sqrt,
 * divide, log1p, expm1, atan2, sincos, exp), so a core waits on latency most of the time. Written
 * in vector types, the same chain carries 8 pairs: measured on the default box, 2.3× the pairs/s
 * of the scalar gather (BENCHMARKS.md). GPUs run vector types as 8 scalar operations, so nothing is
 * lost there.
 *
 * The functions are the vm_* of common/vmath.h, lane for lane (same polynomials, same reductions),
 * written with bitwise selects and magic-number conversions: no OpenCL builtins (this PoCL calls
 * them out of line) and no convert_*. Conditions are masks: a comparison gives -1 (true) or 0 per
 * lane. LaneF / LaneI unions read and write single lanes. */
#pragma once
#include "common/rng.h"
#include "common/vmath.h"
#include "types.h"

#if PAIR_LANES != 8
#error "lanes.h is written for float8: PAIR_LANES (vrlcl/cl/dtypes.py) must be 8"
#endif
typedef float8 lfloat;
typedef int8 lint;
#define as_lfloat as_float8
#define as_lint as_int8

typedef union { lfloat v; float a[PAIR_LANES]; } LaneF;
typedef union { lint v; int a[PAIR_LANES]; } LaneI;

/* A 3-vector of lanes. */
typedef struct { lfloat x, y, z; } LVec;

ALWAYS_INLINE lfloat lane_f(float c) { return (lfloat)(c); }
/* (0, 1, …, PAIR_LANES − 1): compare with n for the mask of lanes i < n. */
ALWAYS_INLINE lint lane_index(void) { return (lint)(0, 1, 2, 3, 4, 5, 6, 7); }

/* c ? a : b per lane, c a comparison mask (-1 / 0). */
ALWAYS_INLINE lfloat lane_sel(lint c, lfloat a, lfloat b)
{
    return as_lfloat((as_lint(a) & c) | (as_lint(b) & ~c));
}

ALWAYS_INLINE lfloat lane_abs(lfloat x) { return as_lfloat(as_lint(x) & 0x7fffffff); }
ALWAYS_INLINE lfloat lane_max(lfloat a, lfloat b) { return lane_sel(a > b, a, b); }
ALWAYS_INLINE lfloat lane_min(lfloat a, lfloat b) { return lane_sel(a < b, a, b); }

/* Exact int ↔ float for |n| < 2^22 (adding 1.5·2^23 puts n in the mantissa); lane_round gives
 * the nearest integer of x for |x| < 2^22 (ties to even). */
#define LANE_MAGIC 12582912.0f
#define LANE_MAGIC_BITS 0x4B400000
ALWAYS_INLINE lfloat lane_itof(lint n) { return as_lfloat(n + LANE_MAGIC_BITS) - LANE_MAGIC; }
ALWAYS_INLINE lint lane_round(lfloat x, lfloat* fx)
{
    lfloat m = x + LANE_MAGIC;
    *fx = m - LANE_MAGIC;
    return as_lint(m) - LANE_MAGIC_BITS;
}

ALWAYS_INLINE lfloat lane_sqrt(lfloat x)
{
    LaneF u;
    u.v = x;
    for (int i = 0; i < PAIR_LANES; ++i) u.a[i] = vm_sqrt(u.a[i]);
    return u.v;
}

ALWAYS_INLINE lfloat lv_dot(LVec a, LVec b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
ALWAYS_INLINE LVec lv_sub(LVec a, LVec b)
{
    LVec r = {a.x - b.x, a.y - b.y, a.z - b.z};
    return r;
}
/* a + s b */
ALWAYS_INLINE LVec lv_madd(LVec a, lfloat s, LVec b)
{
    LVec r = {a.x + s * b.x, a.y + s * b.y, a.z + s * b.z};
    return r;
}
ALWAYS_INLINE LVec lv_cross(LVec a, LVec b)
{
    LVec r = {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
    return r;
}
/* A scalar vector in every lane. */
ALWAYS_INLINE LVec lv_splat(float3 a)
{
    LVec r = {lane_f(a.x), lane_f(a.y), lane_f(a.z)};
    return r;
}

/* vm_exp per lane. */
ALWAYS_INLINE lfloat lane_exp(lfloat x)
{
    lfloat xc = lane_min(lane_max(x, lane_f(-87.0f)), lane_f(88.0f));
    lfloat fn;
    lint n = lane_round(xc * 1.44269504088896341f, &fn);
    lfloat r = xc - fn * 0.693359375f - fn * -2.12194440e-4f;
    lfloat z = r * r;
    lfloat p = (((((1.9875691500e-4f * r + 1.3981999507e-3f) * r + 8.3334519073e-3f) * r
                  + 4.1665795894e-2f) * r + 1.6666665459e-1f) * r + 5.0000001201e-1f) * z + r + 1.0f;
    lfloat e = p * as_lfloat((n + 127) << 23);
    return lane_sel(x < -87.0f, lane_f(0.0f), e);
}

/* vm_log per lane (finite x > 0). */
ALWAYS_INLINE lfloat lane_log(lfloat x)
{
    lint i = as_lint(x);
    lint e = ((i >> 23) & 0xff) - 126;
    lfloat m = as_lfloat((i & 0x007fffff) | 0x3f000000);
    lint lo = m < 0.707106781186547524f;
    e = e + lo;                                            /* lo is -1 where true */
    lfloat r = lane_sel(lo, m + m - 1.0f, m - 1.0f);
    lfloat z = r * r;
    lfloat y = ((((((((7.0376836292e-2f * r - 1.1514610310e-1f) * r + 1.1676998740e-1f) * r
                    - 1.2420140846e-1f) * r + 1.4249322787e-1f) * r - 1.6668057665e-1f) * r
                  + 2.0000714765e-1f) * r - 2.4999993993e-1f) * r + 3.3333331174e-1f) * r * z;
    lfloat fe = lane_itof(e);
    y += -2.12194440e-4f * fe;
    y += -0.5f * z;
    return r + y + 0.693359375f * fe;
}

/* vm_log1p per lane (z ≥ 0). */
ALWAYS_INLINE lfloat lane_log1p(lfloat z)
{
    lfloat w = 1.0f + z;
    lfloat l = lane_log(w);
    lfloat wm = w - 1.0f;
    lint zero = wm == 0.0f;
    return lane_sel(zero, z, l * (z / lane_sel(zero, lane_f(1.0f), wm)));
}

/* vm_expm1 per lane (x ≥ 0). */
ALWAYS_INLINE lfloat lane_expm1(lfloat x)
{
    lfloat p = x * (1.0f + x * (0.5f + x * (1.0f / 6.0f + x * (1.0f / 24.0f + x * (1.0f / 120.0f
               + x * (1.0f / 720.0f + x * (1.0f / 5040.0f + x * (1.0f / 40320.0f))))))));
    lfloat q = lane_exp(x) - 1.0f;
    return lane_sel(x < 0.5f, p, q);
}

/* vm_atan01 per lane (a in [0, 1]). */
ALWAYS_INLINE lfloat lane_atan01(lfloat a)
{
    lint big = a > 0.414213562373095f;
    lfloat t = lane_sel(big, (a - 1.0f) / (a + 1.0f), a);
    lfloat z = t * t;
    lfloat y = (((8.05374449538e-2f * z - 1.38776856032e-1f) * z + 1.99777106478e-1f) * z
                - 3.33329491539e-1f) * z * t + t;
    return lane_sel(big, y + 0.785398163397448f, y);
}

/* vm_atan2p per lane (y ≥ 0; result in [0, π]; 0 when both are 0). */
ALWAYS_INLINE lfloat lane_atan2p(lfloat y, lfloat x)
{
    lfloat ax = lane_abs(x);
    lint swap = y > ax;
    lfloat num = lane_sel(swap, ax, y), den = lane_sel(swap, y, ax);
    lint pos = den > 0.0f;
    lfloat a = lane_atan01(lane_sel(pos, num / lane_sel(pos, den, lane_f(1.0f)), lane_f(0.0f)));
    a = lane_sel(swap, 1.57079632679489662f - a, a);
    return lane_sel(x < 0.0f, 3.14159265358979324f - a, a);
}

/* vm_sincos per lane (θ in [0, π]). */
ALWAYS_INLINE lfloat lane_sincos(lfloat th, lfloat* c)
{
    lfloat fk;
    lint k = lane_round(th * 0.636619772367581343f, &fk);
    lfloat r = th - fk * 1.5703125f - fk * 4.837512969970703125e-4f - fk * 7.549789948768648e-8f;
    lfloat z = r * r;
    lfloat sr = ((-1.9515295891e-4f * z + 8.3321608736e-3f) * z - 1.6666654611e-1f) * z * r + r;
    lfloat cr = ((2.443315711809948e-5f * z - 1.388731625493765e-3f) * z + 4.166664568298827e-2f)
                * z * z - 0.5f * z + 1.0f;
    lint k0 = k == 0, k1 = k == 1;
    *c = lane_sel(k0, cr, lane_sel(k1, -sr, -cr));
    return lane_sel(k0, sr, lane_sel(k1, cr, -sr));
}

/* ---- Philox4x32-10 in lanes ----------------------------------------------------------------------
 * RngLanes is PAIR_LANES streams of common/rng.h at once: lane i gives exactly the words of
 * rng_init(seed, pass, a[i], b, c[i]) (the test suite checks it bit for bit), four per block, every
 * lane drawing together. The 32×32→64 multiplies run as ulong8 (one vector multiply for 8 lanes;
 * clang's __builtin_convertvector widens and narrows without a library call). */
typedef uint8 luint;
typedef ulong8 lulong;

#if defined(__has_builtin)
#if __has_builtin(__builtin_convertvector)
#define LANE_CVT(v, T) __builtin_convertvector(v, T)
#endif
#endif
#ifndef LANE_CVT
#define LANE_CVT(v, T) convert_##T(v)
#endif

typedef struct {
    uint seed, pass, b;         /* the key and counter word 1, shared by every lane */
    luint a, c;                 /* counter words 0 (the pixel) and 2 per lane */
    uint block;                 /* counter word 3: blocks of 4 words drawn so far */
    luint buf[4];
    int used;                   /* words of buf consumed (4: draw a block) */
} RngLanes;

ALWAYS_INLINE RngLanes rng_lanes_init(uint seed, uint pass, luint a, uint b, luint c)
{
    RngLanes r;
    r.seed = seed; r.pass = pass; r.a = a; r.b = b;
    r.c = c;
    r.block = 0;
    r.used = 4;
    return r;
}

/* One Philox round on lanes (random123's _philox4x32round). */
ALWAYS_INLINE void philox_lanes_round(luint* x, uint k0, uint k1)
{
    lulong p0 = LANE_CVT(x[0], lulong) * (ulong)0xD2511F53u;
    lulong p1 = LANE_CVT(x[2], lulong) * (ulong)0xCD9E8D57u;
    luint hi0 = LANE_CVT(p0 >> 32, luint), lo0 = LANE_CVT(p0, luint);
    luint hi1 = LANE_CVT(p1 >> 32, luint), lo1 = LANE_CVT(p1, luint);
    luint n0 = hi1 ^ x[1] ^ k0, n2 = hi0 ^ x[3] ^ k1;
    x[0] = n0; x[1] = lo1; x[2] = n2; x[3] = lo0;
}

ALWAYS_INLINE luint rng_lanes_u32(RngLanes* r)
{
    if (r->used == 4) {
        luint x[4] = {r->a, (luint)(r->b), r->c, (luint)(r->block)};
        uint k0 = r->seed, k1 = r->pass;
        for (int i = 0; i < 10; ++i) {              /* philox4x32_rounds = 10 */
            philox_lanes_round(x, k0, k1);
            k0 += 0x9E3779B9u;
            k1 += 0xBB67AE85u;
        }
        r->buf[0] = x[0]; r->buf[1] = x[1]; r->buf[2] = x[2]; r->buf[3] = x[3];
        r->block += 1;
        r->used = 0;
    }
    luint v = r->buf[0];
    v = r->used == 1 ? r->buf[1] : v;
    v = r->used == 2 ? r->buf[2] : v;
    v = r->used == 3 ? r->buf[3] : v;
    r->used += 1;
    return v;
}

/* Uniform in [0, 1) per lane: the top 24 bits, as rng_next. */
ALWAYS_INLINE lfloat rng_lanes_next(RngLanes* r)
{
    return LANE_CVT(rng_lanes_u32(r) >> 8, lfloat) * (1.0f / 16777216.0f);
}

/* The scalar stream of lane i (common/rng.h), at its start. */
ALWAYS_INLINE Rng rng_lane(const RngLanes* r, int i, uint b)
{
    LaneI a, c;
    a.v = as_lint(r->a);
    c.v = as_lint(r->c);
    return rng_init(r->seed, r->pass, (uint)a.a[i], b, (uint)c.a[i]);
}
