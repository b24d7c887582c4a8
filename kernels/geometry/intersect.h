/* Ray queries against the whole scene: triangles through the 8-wide BVH (layouts in
 * geometry/bvh.h), analytic spheres, disks and cylinders in short linear loops after it (scenes
 * hold a handful of them; vrlcl/bvh.py keeps them out of the BVH).
 *
 *   int scene_intersect(const Scene* s, float3 o, float3 d, float tmax, Hit* hit)
 *       closest hit with t in (0, tmax); 1 on a hit. d need not be unit: t is in units of |d|.
 *   int scene_occluded(const Scene* s, float3 o, float3 d, float tmax)
 *       1 if anything is hit with t in (0, tmax).
 *   int scene_any_shape(const Scene* s, float3 o, float3 d, float tmin, float tmax)
 *       the shape of some hit in (tmin, tmax), -1 if none (what geometry/visibility.h needs).
 *
 * Hit: t; shape (index into s->shapes); prim = the stored triangle slot (BVH order; the host maps
 * it to the input triangle with DeviceScene.bvh.tri_index), the sphere or the quadric index; n =
 * unit geometric normal: normalize(cross(p1 - p0, p2 - p0)) in the mesh's winding, (p - c)/r for a
 * sphere (inwards when the sphere is flipped, r < 0), the stored normal for a disk, the radial
 * direction for a cylinder (inwards when flipped). Callers offset ray origins off surfaces
 * (math.h offset_ray); these queries do no self-intersection avoidance beyond t > tmin.
 */
#pragma once
#include "common/scene.h"
#include "geometry/bvh.h"
#include "common/vmath.h"

typedef struct {
    float t;
    int shape;
    int prim;
    float3 n;
} Hit;

/* Nearest root of |o + t d - c|^2 = r^2 with t in (tmin, tmax), numerically stable form
 * (Haines et al., Ray Tracing Gems ch. 7). Returns 1 and *t on a hit. */
ALWAYS_INLINE int sphere_test(float4 sph, float3 o, float3 d, float tmin, float tmax, float* t)
{
    float3 c = (float3)(sph.x, sph.y, sph.z);
    float r = sph.w < 0.0f ? -sph.w : sph.w;
    float3 oc = vm_sub(o, c);
    float a = vm_dot(d, d);
    float b = vm_dot(oc, d);
    float3 f = vm_madd(oc, -(b / a), d);
    float disc = a * (r * r - vm_dot(f, f));
    if (!(disc >= 0.0f)) return 0;
    float sq = vm_sqrt(disc);
    float q = b >= 0.0f ? -(b + sq) : -(b - sq);
    float c0 = vm_dot(oc, oc) - r * r;
    float t0 = c0 / q, t1 = q / a;
    float tlo = t0 < t1 ? t0 : t1, thi = t0 < t1 ? t1 : t0;
    if (tlo > tmin && tlo < tmax) { *t = tlo; return 1; }
    if (thi > tmin && thi < tmax) { *t = thi; return 1; }
    return 0;
}

/* Quadrics: 4 float4 per disk or cylinder, the kind in the last float (QUADRIC_DISK | _CYLINDER).
 *   disk:     c, area | ũ = u/|u|², 0 | ṽ = v/|v|², 0 | n, kind — the points c + a·u + b·v with
 *             a² + b² ≤ 1 (a = (p − c)·ũ, b = (p − c)·ṽ: Mitsuba 3's test in the disk's frame),
 *             unit normal n;
 *   cylinder: p0, area | a, L | e1, r | e2, kind — the open tube of radius |r| around the segment
 *             p0 + z·a, z ∈ [0, L] (unit axis a; e1, e2, a an orthonormal frame), normals
 *             outwards, inwards where r < 0 (flip_normals).
 * Each test returns 1 and *t for the nearest hit with t in (tmin, tmax). */
ALWAYS_INLINE int disk_test(__global const float4* q, float3 o, float3 d, float tmin, float tmax,
                            float* t)
{
    float4 c4 = q[0], u4 = q[1], v4 = q[2], n4 = q[3];
    float3 n = (float3)(n4.x, n4.y, n4.z);
    float dn = vm_dot(d, n);
    float tt = vm_dot(vm_sub((float3)(c4.x, c4.y, c4.z), o), n) / dn;
    if (!(tt > tmin && tt < tmax)) return 0;
    float3 p = vm_sub(vm_madd(o, tt, d), (float3)(c4.x, c4.y, c4.z));
    float a = vm_dot(p, (float3)(u4.x, u4.y, u4.z)), b = vm_dot(p, (float3)(v4.x, v4.y, v4.z));
    if (!(a * a + b * b <= 1.0f)) return 0;
    *t = tt;
    return 1;
}

ALWAYS_INLINE int cylinder_test(__global const float4* q, float3 o, float3 d, float tmin, float tmax,
                                float* t)
{
    float4 p4 = q[0], a4 = q[1], e4 = q[2];
    float3 a = (float3)(a4.x, a4.y, a4.z);
    float3 op = vm_sub(o, (float3)(p4.x, p4.y, p4.z));
    float zo = vm_dot(op, a), zd = vm_dot(d, a);
    float3 oq = vm_madd(op, -zo, a), dq = vm_madd(d, -zd, a);   /* across the axis */
    float A = vm_dot(dq, dq), B = vm_dot(oq, dq), C = vm_dot(oq, oq) - e4.w * e4.w;
    float disc = B * B - A * C;
    if (!(disc >= 0.0f) || !(A > 0.0f)) return 0;
    float sq = vm_sqrt(disc);
    float h = B >= 0.0f ? -(B + sq) : -(B - sq);               /* A t² + 2B t + C = 0, stable */
    if (h == 0.0f) return 0;
    float t0 = C / h, t1 = h / A;
    float tlo = t0 < t1 ? t0 : t1, thi = t0 < t1 ? t1 : t0;
    float zlo = zo + tlo * zd, zhi = zo + thi * zd;
    if (tlo > tmin && tlo < tmax && zlo >= 0.0f && zlo <= a4.w) { *t = tlo; return 1; }
    if (thi > tmin && thi < tmax && zhi >= 0.0f && zhi <= a4.w) { *t = thi; return 1; }
    return 0;
}

ALWAYS_INLINE int quadric_test(__global const float4* q, float3 o, float3 d, float tmin, float tmax,
                               float* t)
{
    return q[3].w == (float)QUADRIC_DISK ? disk_test(q, o, d, tmin, tmax, t)
                                          : cylinder_test(q, o, d, tmin, tmax, t);
}

/* The geometric normal of quadric q at its point p (see above). */
ALWAYS_INLINE float3 quadric_normal(__global const float4* q, float3 p)
{
    float4 n4 = q[3];
    if (n4.w == (float)QUADRIC_DISK) return (float3)(n4.x, n4.y, n4.z);
    float4 p4 = q[0], a4 = q[1], e4 = q[2];
    float3 a = (float3)(a4.x, a4.y, a4.z), v = p - (float3)(p4.x, p4.y, p4.z);
    float3 n = normalize(v - dot(v, a) * a);
    return e4.w < 0.0f ? -n : n;
}

inline int scene_intersect_range(const Scene* s, float3 o, float3 d, float tmin, float tmax, Hit* hit)
{
    BvhRay r = bvh_ray(o, d);
    float t = tmax;
    int slot = bvh_closest(s->nodes, s->tris, &r, tmin, tmax, &t);
    int sphere = -1;
    for (int i = 0; i < s->info.num_spheres; ++i) {
        float ts;
        if (sphere_test(((__global const float4*)s->spheres)[i], o, d, tmin, t, &ts)) { t = ts; sphere = i; }
    }
    int quad = -1;
    for (int i = 0; i < s->info.num_quadrics; ++i) {
        float tq;
        if (quadric_test(s->quadrics + 4 * i, o, d, tmin, t, &tq)) { t = tq; quad = i; }
    }
    if (quad >= 0) {
        hit->t = t;
        hit->shape = s->quadric_shape[quad];
        hit->prim = quad;
        hit->n = quadric_normal(s->quadrics + 4 * quad, o + t * d);
        return 1;
    }
    if (sphere >= 0) {
        float4 sph = ((__global const float4*)s->spheres)[sphere];
        float3 n = normalize(o + t * d - (float3)(sph.x, sph.y, sph.z));
        hit->t = t;
        hit->shape = s->sphere_shape[sphere];
        hit->prim = sphere;
        hit->n = sph.w < 0.0f ? -n : n;
        return 1;
    }
    if (slot >= 0) {
        hit->t = t;
        hit->shape = s->tri_shape[slot];
        hit->prim = slot;
        hit->n = bvh_tri_normal(s->tris, slot);
        return 1;
    }
    return 0;
}

inline int scene_intersect(const Scene* s, float3 o, float3 d, float tmax, Hit* hit)
{
    return scene_intersect_range(s, o, d, 0.0f, tmax, hit);
}

/* scene_any_shape against the scene's spheres, quadrics and the BVH (nodes, tris, tri_shape): the
 * full one,
 * or the inner one of geometry/visibility.h. */
ALWAYS_INLINE int scene_any_shape_in(const Scene* s, __global const float* nodes,
                                     __global const float* tris, __global const int* tri_shape,
                                     float3 o, float3 d, float tmin, float tmax)
{
    for (int i = 0; i < s->info.num_spheres; ++i) {
        float ts;
        if (sphere_test(((__global const float4*)s->spheres)[i], o, d, tmin, tmax, &ts)) return s->sphere_shape[i];
    }
    for (int i = 0; i < s->info.num_quadrics; ++i) {
        float tq;
        if (quadric_test(s->quadrics + 4 * i, o, d, tmin, tmax, &tq)) return s->quadric_shape[i];
    }
    BvhRay r = bvh_ray(o, d);
    int slot = bvh_any(nodes, tris, &r, tmin, tmax);
    return slot >= 0 ? tri_shape[slot] : -1;
}

ALWAYS_INLINE int scene_any_shape(const Scene* s, float3 o, float3 d, float tmin, float tmax)
{
    return scene_any_shape_in(s, s->nodes, s->tris, s->tri_shape, o, d, tmin, tmax);
}

inline int scene_occluded(const Scene* s, float3 o, float3 d, float tmax)
{
    return scene_any_shape(s, o, d, 0.0f, tmax) >= 0;
}
