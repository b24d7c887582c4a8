/* Test entry points for surface/texture.h, one query per work-item.
 * hit_uvs: rays as in geometry_test.cl (8 floats: ox, oy, oz, tmax, dx, dy, dz, unused); out 4
 *   floats: t of the closest hit (-1: none), its u, v (surface_uv) and the shape's kd there
 *   (surf_color's, luminance-free: its red channel).
 * texture_evals: texture `tex` at uv (2 floats each); out RGB + 0 (4 floats). */
#include "common/scene.h"
#include "geometry/intersect.h"
#include "surface/texture.h"

__kernel void hit_uvs(SCENE_ARGS, __global const float* rays, int n, __global float* out)
{
    int i = get_global_id(0);
    if (i >= n) return;
    SCENE_INIT(s);
    float8 r = ((__global const float8*)rays)[i];
    Hit h;
    float4 o = (float4)(-1.0f, 0.0f, 0.0f, 0.0f);
    if (scene_intersect(&s, r.s012, r.s456, r.s3, &h)) {
        float3 p = r.s012 + h.t * r.s456;
        float2 uv = surface_uv(&s, h.shape, h.prim, p);
        SurfColor c = surf_color(&s, &s.bsdfs[s.shapes[h.shape].bsdf], h.shape, h.prim, p);
        o = (float4)(h.t, uv.x, uv.y, c.kd.x);
    }
    vstore4(o, i, out);
}

__kernel void texture_evals(SCENE_ARGS, int tex, __global const float* uv, int n,
                            __global float* out)
{
    int i = get_global_id(0);
    if (i >= n) return;
    SCENE_INIT(s);
    vstore4((float4)(texture_eval(&s, tex, vload2(i, uv)), 0.0f), i, out);
}
