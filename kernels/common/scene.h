/* The scene as the kernels see it: one private struct of pointers to the scene buffers, filled
 * by SCENE_INIT from the kernel arguments SCENE_ARGS (the host passes DeviceScene.args() in
 * exactly this order). Layouts: structs in "types.h" (generated from vrlcl/cl/dtypes.py); BVH
 * nodes and triangles in geometry/bvh.h. */
#pragma once
#include "types.h"

typedef struct {
    __global const float* nodes;        /* BVH nodes, layout in geometry/bvh.h */
    __global const float* tris;         /* triangles in BVH order, layout in geometry/bvh.h */
    __global const int* tri_shape;      /* shape index per stored triangle (-1: padding) */
    __global const float* spheres;      /* cx, cy, cz, r per sphere; r < 0 flips the normal */
    __global const int* sphere_shape;   /* shape index per sphere */
    __global const float4* quadrics;    /* disks and cylinders, 4 float4 each (layout in
                                         * geometry/intersect.h, filled by scene/device.py) */
    __global const int* quadric_shape;  /* shape index per quadric */
    __global const Shape* shapes;
    __global const Bsdf* bsdfs;
    __global const Medium* media;
    __global const Emitter* emitters;
    __global const float* emitter_cdf;  /* running CDF over emitters by power, last = 1 */
    __global const EmitTri* emit_tris;
    __global const float* inner_nodes;  /* BVH without the triangles on the hull box's faces */
    __global const float* inner_tris;
    __global const int* inner_tri_shape;
    __global const float* env;          /* an envmap's CDFs and texels (SceneInfo env_w, env_h) */
    __global const Texture* textures;   /* surface textures, texels and uv: surface/texture.h */
    __global const float* texels;
    __global const float* tri_uv;
    __global const float* shape_uv;
    SceneInfo info;
} Scene;

#define SCENE_ARGS                                                                              \
    __global const float* scene_nodes, __global const float* scene_tris,                         \
    __global const int* scene_tri_shape, __global const float* scene_spheres,                    \
    __global const int* scene_sphere_shape, __global const float4* scene_quadrics,               \
    __global const int* scene_quadric_shape, __global const Shape* scene_shapes,                 \
    __global const Bsdf* scene_bsdfs, __global const Medium* scene_media,                        \
    __global const Emitter* scene_emitters, __global const float* scene_emitter_cdf,             \
    __global const EmitTri* scene_emit_tris, __global const float* scene_inner_nodes,          \
    __global const float* scene_inner_tris, __global const int* scene_inner_tri_shape,           \
    __global const SceneInfo* scene_info, __global const float* scene_env,                     \
    __global const Texture* scene_textures, __global const float* scene_texels,                  \
    __global const float* scene_tri_uv, __global const float* scene_shape_uv

#define SCENE_INIT(s)                                                                           \
    Scene s;                                                                                    \
    s.nodes = scene_nodes; s.tris = scene_tris; s.tri_shape = scene_tri_shape;                  \
    s.spheres = scene_spheres; s.sphere_shape = scene_sphere_shape; s.shapes = scene_shapes;    \
    s.quadrics = scene_quadrics; s.quadric_shape = scene_quadric_shape;                         \
    s.bsdfs = scene_bsdfs; s.media = scene_media; s.emitters = scene_emitters;                  \
    s.emitter_cdf = scene_emitter_cdf; s.emit_tris = scene_emit_tris;                          \
    s.inner_nodes = scene_inner_nodes; s.inner_tris = scene_inner_tris;                         \
    s.inner_tri_shape = scene_inner_tri_shape; s.info = *scene_info; s.env = scene_env;        \
    s.textures = scene_textures; s.texels = scene_texels; s.tri_uv = scene_tri_uv;              \
    s.shape_uv = scene_shape_uv

/* Distance along unit d from o to where the ray leaves the scene's bounding sphere (0 if o is
 * already outside and moving away). Rays escaping inside an unbounded medium stop there (A.4). */
inline float scene_exit_distance(const Scene* s, float3 o, float3 d)
{
    float3 oc = o - (float3)(s->info.bcx, s->info.bcy, s->info.bcz);
    float b = dot(oc, d);
    float c = dot(oc, oc) - s->info.br * s->info.br;
    float disc = b * b - c;
    if (disc <= 0.0f) return 0.0f;
    float t = -b + sqrt(disc);
    return t > 0.0f ? t : 0.0f;
}
