/* Textures at surface points: Mitsuba 3's bitmap and checkerboard, at the uv of its shapes.
 *
 * Inputs: the scene's `textures` (Texture structs, types.h), `texels` (linear RGB floats of the
 * bitmaps), `tri_uv` (per BVH slot the u, v of its three corners, 6 floats) and `shape_uv` (per
 * shape 12 floats: the rows of the affine world → object map of a sphere, disk or cylinder),
 * all filled by vrlcl/scene/device.py; the hit's shape, prim (Hit.prim: BVH slot, sphere or
 * quadric index) and world point p. Output: SurfColor (surface/bsdf.h), linear RGB, unitless.
 *
 * uv as Mitsuba 3 computes it (tests/data/make_texture_table.py measured it):
 *   meshes      the corners' uv interpolated with the hit's barycentrics (b1, b2); a mesh without
 *               uv has the corners (0, 0), (1, 0), (0, 1), so uv = (b1, b2);
 *   sphere      (φ / 2π, θ / π) of the object-space point, φ = atan2(y, x) in [0, 2π), θ = acos z;
 *   disk        (r, φ / 2π), r = |(x, y)|;
 *   cylinder    (φ / 2π, z), z ∈ [0, 1] along the axis.
 * Bitmap lookup (Mitsuba's dr::Texture): texel (i, j) covers [i, i + 1) / W × [j, j + 1) / H of
 * uv, row j = 0 the image's top; bilinear filtering between texel centres (uv · size − 1/2),
 * the wrap mode applied to each texel index. */
#pragma once
#include "common/scene.h"
#include "geometry/bvh.h"
#include "surface/bsdf.h"

/* The barycentrics (b1, b2) of point p on the triangle in BVH slot `slot`. */
inline float2 tri_barycentrics(__global const float* tris, int slot, float3 p)
{
    __global const float* blk = tris + (slot >> 2) * BVH_BLOCK_FLOATS + (slot & 3);
    float3 p0 = (float3)(blk[0], blk[4], blk[8]);
    float3 e1 = (float3)(blk[12], blk[16], blk[20]), e2 = (float3)(blk[24], blk[28], blk[32]);
    float3 q = p - p0;
    float d11 = dot(e1, e1), d12 = dot(e1, e2), d22 = dot(e2, e2);
    float q1 = dot(q, e1), q2 = dot(q, e2);
    float inv = 1.0f / (d11 * d22 - d12 * d12);
    return (float2)((d22 * q1 - d12 * q2) * inv, (d11 * q2 - d12 * q1) * inv);
}

/* φ / 2π in [0, 1) of the object-space direction (x, y). */
inline float uv_turn(float x, float y)
{
    float t = atan2(y, x) * (0.5f * INV_PI_F);
    return t < 0.0f ? t + 1.0f : t;
}

inline float2 surface_uv(const Scene* s, int shape, int prim, float3 p)
{
    int kind = s->shapes[shape].kind;
    if (kind == SHAPE_MESH) {
        float2 b = tri_barycentrics(s->tris, prim, p);
        __global const float* t = s->tri_uv + 6 * prim;
        float b0 = 1.0f - b.x - b.y;
        return (float2)(b0 * t[0] + b.x * t[2] + b.y * t[4], b0 * t[1] + b.x * t[3] + b.y * t[5]);
    }
    __global const float* m = s->shape_uv + 12 * shape;
    float3 q = (float3)(m[0] * p.x + m[1] * p.y + m[2] * p.z + m[3],
                        m[4] * p.x + m[5] * p.y + m[6] * p.z + m[7],
                        m[8] * p.x + m[9] * p.y + m[10] * p.z + m[11]);
    if (kind == SHAPE_SPHERE) {
        float z = q.z / length(q);
        return (float2)(uv_turn(q.x, q.y), acos(clamp(z, -1.0f, 1.0f)) * INV_PI_F);
    }
    if (kind == SHAPE_DISK) return (float2)(sqrt(q.x * q.x + q.y * q.y), uv_turn(q.x, q.y));
    return (float2)(uv_turn(q.x, q.y), q.z);                /* cylinder */
}

/* Texel index i of a row or column of n texels under the wrap mode. */
inline int tex_wrap(int i, int n, int mode)
{
    if (mode == WRAP_CLAMP) return clamp(i, 0, n - 1);
    if (mode == WRAP_REPEAT) { int r = i % n; return r < 0 ? r + n : r; }
    int r = i % (2 * n);                                    /* mirror */
    if (r < 0) r += 2 * n;
    return r < n ? r : 2 * n - 1 - r;
}

inline float3 texel(const Scene* s, __global const Texture* t, int i, int j)
{
    return vload3(0, s->texels + t->offset + 3 * (tex_wrap(j, t->height, t->wrap) * t->width
                                                  + tex_wrap(i, t->width, t->wrap)));
}

/* uv folded into one period of the wrap mode before it becomes texel indices, so that they
 * stay small at any uv: [0, 1) for repeat, [0, 2) for mirror (its period), [−1, 2] for clamp
 * (the same texels). Non-finite uv read as 0. */
inline float tex_fold(float u, int mode)
{
    if (!isfinite(u)) return 0.0f;
    if (mode == WRAP_CLAMP) return clamp(u, -1.0f, 2.0f);
    float p = mode == WRAP_MIRROR ? 2.0f : 1.0f;
    return u - p * floor(u / p);
}

/* The texture `tex` at texture coordinates uv (before its to_uv). */
inline float3 texture_eval(const Scene* s, int tex, float2 uv)
{
    __global const Texture* t = &s->textures[tex];
    float u = t->to_uv[0] * uv.x + t->to_uv[1] * uv.y + t->to_uv[2];
    float v = t->to_uv[3] * uv.x + t->to_uv[4] * uv.y + t->to_uv[5];
    u = tex_fold(u, t->kind == TEX_CHECKERBOARD ? WRAP_REPEAT : t->wrap);
    v = tex_fold(v, t->kind == TEX_CHECKERBOARD ? WRAP_REPEAT : t->wrap);
    if (t->kind == TEX_CHECKERBOARD) {
        int a = u - floor(u) > 0.5f, b = v - floor(v) > 0.5f;
        return a == b ? vload3(0, t->c0) : vload3(0, t->c1);
    }
    float x = u * (float)t->width, y = v * (float)t->height;
    if (t->filter == FILTER_NEAREST) return texel(s, t, (int)floor(x), (int)floor(y));
    x -= 0.5f; y -= 0.5f;
    float fx = floor(x), fy = floor(y);
    int i = (int)fx, j = (int)fy;
    float wx = x - fx, wy = y - fy;
    float3 top = mix(texel(s, t, i, j), texel(s, t, i + 1, j), wx);
    float3 bottom = mix(texel(s, t, i, j + 1), texel(s, t, i + 1, j + 1), wx);
    return mix(top, bottom, wy);
}

/* BSDF b's parameters at point p of `shape` (prim as in Hit): its textures where it has them. */
inline SurfColor surf_color(const Scene* s, __global const Bsdf* b, int shape, int prim, float3 p)
{
    SurfColor c = bsdf_color(b);
    if (b->tex_kd < 0 && b->tex_ks < 0) return c;
    float2 uv = surface_uv(s, shape, prim, p);
    if (b->tex_kd >= 0) c.kd = texture_eval(s, b->tex_kd, uv);
    if (b->tex_ks >= 0) c.ks = texture_eval(s, b->tex_ks, uv);
    return c;
}
