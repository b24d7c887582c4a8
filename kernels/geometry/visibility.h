/* Visibility with transmittance along straight connections (ALGORITHM.md A.4).
 *
 *   float3 shadow_transmittance(const Scene* s, float3 from, float3 to, int medium)
 *
 * The segment from -> to (the caller offsets endpoints that lie on surfaces, math.h offset_ray)
 * may cross null interfaces (shapes whose BSDF is BSDF_NULL) but no other surface: any other
 * surface on it gives 0. The result is the product over the pieces of exp(-sigma_t * length) of
 * the medium each piece lies in, starting in `medium` (an index into s->media, NO_MEDIUM =
 * vacuum). At a null surface that names media (has_media) the medium becomes `exterior` if the
 * segment's direction points to the side of the geometric normal, `interior` otherwise (NO_MEDIUM
 * where unnamed); a shape that names no medium leaves it unchanged (Mitsuba 3's rule). The
 * segment stops VIS_END_EPS (relative) short of `to`.
 *
 * Cost: one any-hit ray when the segment is clear (the common case) or blocked by an opaque
 * surface found first; only a segment that meets a null surface is walked with closest-hit
 * queries, one per crossing (at most VIS_MAX_CROSSINGS, beyond which it counts as blocked).
 *
 * Shortcuts that cast no ray (each exact, not an approximation):
 *  - both ends strictly inside the hull box (SceneInfo hl, hh) and no inner geometry;
 *  - (vis_clear_medium) both ends in one medium of SceneInfo.clear_media: the inside of one convex
 *    shape that holds no other geometry (vrlcl/scene/convex.py), so the segment stays in it.
 * shadow_transmittance_counted adds the traversal queries it makes to *rays (the sidecar's
 * shadow rays per pair).
 *
 * Helpers are prefixed vis_ (kernels/vrl/media.h owns the medium_* names).
 */
#pragma once
#include "common/math.h"
#include "common/scene.h"
#include "geometry/intersect.h"
#include "common/vmath.h"

#define VIS_END_EPS 1e-4f
#define VIS_MAX_CROSSINGS 64

ALWAYS_INLINE float3 vis_sigma_t(const Scene* s, int medium)
{
    if (medium < 0) return (float3)(0.0f);
    __global const Medium* m = s->media + medium;
    return (float3)(m->sigma_t[0], m->sigma_t[1], m->sigma_t[2]);
}

ALWAYS_INLINE int vis_is_null(const Scene* s, int shape)
{
    return s->bsdfs[s->shapes[shape].bsdf].type == BSDF_NULL;
}

ALWAYS_INLINE float3 vis_exp_neg(float3 tau)
{
    return (float3)(vm_exp(-tau.x), vm_exp(-tau.y), vm_exp(-tau.z));
}

ALWAYS_INLINE float vis_length(float3 d) { return vm_sqrt(vm_dot(d, d)); }

/* Strictly inside the hull box (SceneInfo hl, hh): see shadow_transmittance. */
ALWAYS_INLINE int vis_inside_hull(const SceneInfo* i, float3 p)
{
    return p.x > i->hlx && p.x < i->hhx && p.y > i->hly && p.y < i->hhy && p.z > i->hlz && p.z < i->hhz;
}

/* Both ends lie in medium a == b, one of SceneInfo.clear_media (bit a): no surface between them. */
ALWAYS_INLINE int vis_clear_medium(const Scene* s, int a, int b)
{
    return a == b && a >= 0 && a < 32 && ((s->info.clear_media >> (uint)a) & 1u);
}

/* exp(-sigma_t d) of a connection of length d inside one medium (NO_MEDIUM: 1). */
ALWAYS_INLINE float3 vis_free_transmittance(const Scene* s, int medium, float d)
{
    if (medium < 0) return (float3)(1.0f);
    return vis_exp_neg(vm_scale(vis_sigma_t(s, medium), d));
}

/* T_conn·V of a connection, factored as scale · exp(−sigma · ‖to − from‖) per channel, so that a
 * caller holding many connections can take the exponentials in lanes (vrl/pair.h): a clear
 * segment in one medium gives scale 1 and that medium's σt; a blocked one scale 0; a segment
 * walked across null interfaces its whole transmittance in scale and sigma 0. */
typedef struct {
    float3 scale;
    float3 sigma;
} VisFactor;

ALWAYS_INLINE VisFactor vis_factor(float3 scale, float3 sigma)
{
    VisFactor f;
    f.scale = scale;
    f.sigma = sigma;
    return f;
}

ALWAYS_INLINE VisFactor vis_factor_counted(const Scene* s, float3 from, float3 to, int medium,
                                           int* rays)
{
    const float3 one = (float3)(1.0f);
    /* Both ends inside the (convex) hull box: the segment cannot meet the triangles on the box's
     * faces (a closed room's walls), so it is traced against the inner BVH, which lacks them;
     * with no inner geometry at all the connection needs no ray. */
    int inner = vis_inside_hull(&s->info, from) && vis_inside_hull(&s->info, to);
    if (inner && s->info.inner_num_tris == 0 && s->info.num_spheres == 0 && s->info.num_quadrics == 0)
        return vis_factor(one, vis_sigma_t(s, medium));
    const float tmax = 1.0f - VIS_END_EPS;
    float3 d = vm_sub(to, from);
    *rays += 1;
    int first = inner ? scene_any_shape_in(s, s->inner_nodes, s->inner_tris, s->inner_tri_shape,
                                           from, d, 0.0f, tmax)
                      : scene_any_shape(s, from, d, 0.0f, tmax);
    if (first < 0) return vis_factor(one, vis_sigma_t(s, medium));   /* clear: one medium, one ray */
    if (!vis_is_null(s, first)) return vis_factor((float3)(0.0f), (float3)(0.0f));
    /* walk the null crossings in order; pieces are measured between the crossing points on the
     * segment (the offset origins of the continuation rays leave no gaps) */
    Scene sw = *s;
    if (inner) {
        sw.nodes = s->inner_nodes;
        sw.tris = s->inner_tris;
        sw.tri_shape = s->inner_tri_shape;
    }
    float3 tau = (float3)(0.0f);
    float3 o = from, last = from;
    for (int i = 0; i < VIS_MAX_CROSSINGS; ++i) {
        float3 dd = to - o;
        Hit h;
        *rays += 1;
        if (!scene_intersect_range(&sw, o, dd, 0.0f, tmax, &h))
            return vis_factor(vis_exp_neg(tau + vis_sigma_t(s, medium) * length(to - last)), (float3)(0.0f));
        __global const Shape* sh = s->shapes + h.shape;
        if (s->bsdfs[sh->bsdf].type != BSDF_NULL) return vis_factor((float3)(0.0f), (float3)(0.0f));
        float3 p = o + h.t * dd;
        tau += vis_sigma_t(s, medium) * length(p - last);
        last = p;
        if (sh->has_media) medium = dot(h.n, dd) >= 0.0f ? sh->exterior : sh->interior;
        o = offset_ray(p, h.n, dd);
        if (dot(to - o, dd) <= 0.0f)                 /* `to` lies within the offset */
            return vis_factor(vis_exp_neg(tau + vis_sigma_t(s, medium) * length(to - last)), (float3)(0.0f));
    }
    return vis_factor((float3)(0.0f), (float3)(0.0f));
}

ALWAYS_INLINE float3 shadow_transmittance_counted(const Scene* s, float3 from, float3 to,
                                                  int medium, int* rays)
{
    VisFactor f = vis_factor_counted(s, from, to, medium, rays);
    return vm_mul(f.scale, vis_exp_neg(vm_scale(f.sigma, vis_length(vm_sub(to, from)))));
}

ALWAYS_INLINE float3 shadow_transmittance(const Scene* s, float3 from, float3 to, int medium)
{
    int rays = 0;
    return shadow_transmittance_counted(s, from, to, medium, &rays);
}
