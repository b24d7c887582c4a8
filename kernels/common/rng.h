/* Counter-based random numbers (Philox4x32-10 from random123, bundled with pyopencl).
 * A stream is keyed by (seed, pass) and counted by (pixel or path, light, sample, dimension
 * block), so every draw is reproducible and independent of work-item scheduling. */
#pragma once
#include "common/math.h"
#define R123_STATIC_INLINE ALWAYS_INLINE
#include "pyopencl-random123/philox.cl"

typedef struct {
    philox4x32_key_t key;
    philox4x32_ctr_t ctr;
    uint4 buf;
    int used;      /* how many of buf's 4 words are consumed */
} Rng;

/* stream: (seed, pass) -> key; (a, b, c) -> counter words 0..2; word 3 counts blocks of 4. */
ALWAYS_INLINE Rng rng_init(uint seed, uint pass, uint a, uint b, uint c)
{
    Rng r;
    r.key.v[0] = seed;
    r.key.v[1] = pass;
    r.ctr.v[0] = a;
    r.ctr.v[1] = b;
    r.ctr.v[2] = c;
    r.ctr.v[3] = 0;
    r.used = 4;
    return r;
}

ALWAYS_INLINE uint rng_u32(Rng* r)
{
    if (r->used == 4) {
        philox4x32_ctr_t o = philox4x32(r->ctr, r->key);
        r->buf = (uint4)(o.v[0], o.v[1], o.v[2], o.v[3]);
        r->ctr.v[3] += 1;
        r->used = 0;
    }
    uint v = r->used == 0 ? r->buf.x : r->used == 1 ? r->buf.y : r->used == 2 ? r->buf.z : r->buf.w;
    r->used += 1;
    return v;
}

/* Uniform float in [0, 1): the top 24 bits, so 1.0f is never returned. */
ALWAYS_INLINE float rng_next(Rng* r)
{
    return (float)(rng_u32(r) >> 8) * (1.0f / 16777216.0f);
}
