/* Stratified samples within a pass: randomised (0,2)-sequence points for the n samples that a
 * stage takes of one pixel in one pass (D's and R's samples, vrlcl/direct.py, residual.py), and
 * for the pass' light paths (trace_lights.cl).
 *
 * Sample k = 0 … n−1 of a pixel takes, for each pair of dimensions it stratifies, point
 * π(k) of the (0,2)-sequence (x: van der Corput, y: Sobol's second dimension), XORed with two
 * random 32-bit words (a random digital shift). π is a random permutation of 0 … n−1 (identity
 * for the first pair, the camera jitter), so that the pairs do not stratify in lockstep.
 *   - Unbiased for any n: the digital shift makes each point, alone, uniform on [0,1)², and
 *     the pairs' words are independent Philox draws, so every sample, alone, is uniform on its
 *     whole domain, as with independent numbers. Passes are independent, so the film's
 *     per-pass variance stays the variance of the pass' estimate.
 *   - Stratified when n is a power of two: the n points of a shifted (0,2)-sequence still form
 *     a (0, m, 2)-net, one point in every elementary box of area 1/n (n × 1, n/2 × 2, … strata).
 *     So the pixel's edge of a lamp, a penumbra or a glossy highlight is averaged with an error
 *     that falls faster than 1/√n.
 * The words are keyed by (seed, pass, pixel, STREAM_QMC, pair), apart from every other stream. */
#pragma once
#include "common/rng.h"

#define STREAM_QMC 7u

/* D's pairs (direct.cl, and trace_eye.cl's camera jitter) */
#define QMC_D_CAMERA 0u
#define QMC_D_NEE 1u
#define QMC_D_BSDF 2u
#define QMC_D_PICK 3u
#define QMC_D_SEG 4u
#define QMC_D_SEG_XI 5u
/* R's (residual.cl): the camera jitter, and the direction sampled at v1 */
#define QMC_R_CAMERA 8u
#define QMC_R_V1 9u
/* the light tracer's (trace_lights.cl; one point set per pass, "pixel" 0): the point on the
   light, the emitted direction, the emitter choice with the first free flight */
#define QMC_L_POS 16u
#define QMC_L_DIR 17u
#define QMC_L_PICK 18u

typedef struct {
    uint sx, sy;     /* the digital shift of x and y */
    uint key, rot;   /* the index permutation's key and rotation */
    uint n;          /* the pass' sample count */
} QmcPair;

ALWAYS_INLINE QmcPair qmc_pair(uint seed, uint pass, uint pix, uint pair, uint n)
{
    Rng r = rng_init(seed, pass, pix, STREAM_QMC, pair);
    QmcPair q;
    q.sx = rng_u32(&r);
    q.sy = rng_u32(&r);
    q.key = rng_u32(&r);
    q.rot = rng_u32(&r);
    q.n = n;
    return q;
}

/* A permutation of 0 … n − 1: a bijection of 0 … 2^m − 1 ≥ n (mask = 2^m − 1) mixing every bit
 * into every other (xor or add the key's four bytes in turn, multiply by odd numbers: bijective
 * mod 2^m, low bits into high; xorshift right: high bits into low), cycle-walked until it lands
 * below n, then rotated by rot · n / 2^32, so that over keys every k lands anywhere in 0 … n − 1
 * with equal probability (cycle walking alone favours some landings when n < 2^m). */
ALWAYS_INLINE uint qmc_permute(uint k, uint key, uint rot, uint n)
{
    uint mask = n - 1u;
    mask |= mask >> 1; mask |= mask >> 2; mask |= mask >> 4; mask |= mask >> 8; mask |= mask >> 16;
    uint hb = (32u - clz(mask) + 1u) >> 1;        /* ⌈m / 2⌉, m the mask's bits */
    for (int walk = 0; walk < 256; ++walk) {
        k = ((k ^ key) * 0x9e3779b1u) & mask;
        k ^= k >> hb;
        k = ((k + (key >> 8)) * 0x85ebca77u) & mask;
        k ^= k >> hb;
        k = ((k ^ (key >> 16)) * 0xc2b2ae3du) & mask;
        k ^= k >> hb;
        k = ((k + (key >> 24)) * 0x27d4eb2fu) & mask;
        if (k < n) break;
    }
    /* k < n here for n ≤ 256: the walk follows k's cycle, which comes back to k itself within
       2^m ≤ 256 steps. For larger n, k % n keeps the index in range (a repeat there leaves each
       point uniform, so unbiased, only less stratified). */
    k = k % n;
    return (k + (uint)(((ulong)rot * n) >> 32)) % n;
}

/* Point k of the (0,2)-sequence, as 32-bit fractions: x the van der Corput radical inverse,
 * y Sobol's second dimension (direction numbers v_1 = 2^31, v_(i+1) = v_i ^ (v_i >> 1)). */
ALWAYS_INLINE uint2 qmc_02(uint k)
{
    uint x = 0u, y = 0u, v = 0x80000000u;
    for (uint b = 0x80000000u; k != 0u; k >>= 1, b >>= 1, v ^= v >> 1) {
        if (k & 1u) { x ^= b; y ^= v; }
    }
    return (uint2)(x, y);
}

ALWAYS_INLINE float qmc_float(uint bits) { return (float)(bits >> 8) * (1.0f / 16777216.0f); }

/* The pair's numbers for sample k: permuted unless `identity`, then shifted. */
ALWAYS_INLINE float2 qmc_sample(QmcPair q, uint k, int identity)
{
    uint i = (identity || q.n <= 1u) ? k : qmc_permute(k, q.key, q.rot, q.n);
    uint2 p = qmc_02(i);
    return (float2)(qmc_float(p.x ^ q.sx), qmc_float(p.y ^ q.sy));
}
