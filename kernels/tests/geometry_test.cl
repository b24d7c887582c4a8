/* Test and benchmark entry points for geometry/: one ray (or segment) per work-item.
 * Rays: 8 floats each (ox, oy, oz, tmax, dx, dy, dz, unused). Segments: 8 floats each
 * (from x, y, z, unused, to x, y, z, unused) with the start medium in a separate int array. */
#include "common/scene.h"
#include "geometry/intersect.h"
#include "geometry/visibility.h"

__kernel void closest_hits(SCENE_ARGS, __global const float* rays, int n, __global float* out_t,
                           __global int* out_shape, __global int* out_prim, __global float* out_n)
{
    int i = get_global_id(0);
    if (i >= n) return;
    SCENE_INIT(s);
    float8 r = ((__global const float8*)rays)[i];
    Hit h;
    int found = scene_intersect(&s, r.s012, r.s456, r.s3, &h);
    out_t[i] = found ? h.t : -1.0f;
    out_shape[i] = found ? h.shape : -1;
    out_prim[i] = found ? h.prim : -1;
    vstore4(found ? (float4)(h.n, 0.0f) : (float4)(0.0f), i, out_n);
}

__kernel void any_hits(SCENE_ARGS, __global const float* rays, int n, __global int* out)
{
    int i = get_global_id(0);
    if (i >= n) return;
    SCENE_INIT(s);
    float8 r = ((__global const float8*)rays)[i];
    out[i] = scene_occluded(&s, r.s012, r.s456, r.s3);
}

__kernel void transmittances(SCENE_ARGS, __global const float* segs, __global const int* medium,
                             int n, __global float* out)
{
    int i = get_global_id(0);
    if (i >= n) return;
    SCENE_INIT(s);
    float8 g = ((__global const float8*)segs)[i];
    float3 tr = shadow_transmittance(&s, g.s012, g.s456, medium[i]);
    vstore4((float4)(tr, 0.0f), i, out);
}

#ifdef BVH_STATS
/* Node and block tests per ray (build with -DBVH_STATS): st[2i] nodes, st[2i+1] blocks. */
__kernel void traversal_stats(SCENE_ARGS, __global const float* rays, int n, int any,
                              __global int* st)
{
    int i = get_global_id(0);
    if (i >= n) return;
    SCENE_INIT(s);
    float8 g = ((__global const float8*)rays)[i];
    BvhRay r = bvh_ray(g.s012, g.s456);
    r.stat = st + 2 * i;
    st[2 * i] = 0;
    st[2 * i + 1] = 0;
    float t;
    if (any) bvh_any(s.nodes, s.tris, &r, 0.0f, g.s3);
    else bvh_closest(s.nodes, s.tris, &r, 0.0f, g.s3, &t);
}
#endif
