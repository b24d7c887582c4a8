/* Emitter sampling (area triangles, emitting spheres, disks and cylinders, point, spot and
 * directional lights, the constant and envmap environments), chosen by power. A directional
 * light's sample is the centre p of the shapes' bounding sphere (its radius is sqrt(area/π)); an
 * environment's is that centre and a direction n towards the environment (uniform for the
 * constant, by the image for the envmap: env_sample), with pdf_area its solid-angle pdf times the
 * choice and le its radiance along n;
 * nee.h and trace_lights.cl turn them into a direction or a disk.
 * Inputs: the Emitter/EmitTri tables, the quadric table and the envmap buffer of the Scene
 * (types.h, common/scene.h, filled by vrlcl/scene/device.py).
 * Units: radiance W/(m² sr), intensity W/sr, returned flux weights in W. */
#pragma once
#include "common/scene.h"
#include "common/sampling.h"

typedef struct {
    float3 p;        /* point on the emitter */
    float3 n;        /* emitting-side unit normal (zero for point and spot lights) */
    float3 le;       /* radiance (area) or intensity (point, spot: its beam's) */
    float pdf_area;  /* pdf of p per unit area times the emitter choice (point, spot: the choice) */
    int emitter;
    int medium;      /* medium on the emitting side */
} EmitterSample;

/* Point, spot and directional lights: deltas (no area; no ray ever hits them). */
ALWAYS_INLINE int emitter_is_delta(int type)
{
    return type != EMITTER_AREA && type != EMITTER_CONSTANT && type != EMITTER_ENVMAP;
}

/* The environments (constant, envmap): every ray that leaves the scene sees them. */
ALWAYS_INLINE int emitter_is_env(int type) { return type == EMITTER_CONSTANT || type == EMITTER_ENVMAP; }

/* An envmap (vrlcl/scene/envmap.py has the layout and the conventions, Mitsuba 3's): the map-frame
 * direction of world direction d, its texel coordinates (x, y) = (u·W − ½ mod W, t·(H − 1)) and
 * the sampling cell (i, j) holding them. */
typedef struct { float x, y; int i, j; } EnvCoord;

inline EnvCoord env_coord(const Scene* s, float3 d)
{
    const float* r = s->info.env_to_local;
    float3 v = (float3)(r[0] * d.x + r[1] * d.y + r[2] * d.z, r[3] * d.x + r[4] * d.y + r[5] * d.z,
                        r[6] * d.x + r[7] * d.y + r[8] * d.z);
    v *= rsqrt(fmax(dot(v, v), 1e-30f));
    int w = s->info.env_w, h = s->info.env_h;
    float u = atan2(v.x, -v.z) * INV_2PI_F - 0.5f / (float)w;
    u -= floor(u);
    float t = acos(clamp(v.y, -1.0f, 1.0f)) * INV_PI_F;
    EnvCoord c;
    c.x = u * (float)w;
    c.y = t * (float)(h - 1);
    c.i = min((int)c.x, w - 1);
    c.j = min((int)c.y, h - 2);
    return c;
}

/* Radiance seen along world direction d leaving the scene (SceneInfo.env ≥ 0): the constant's,
 * or the envmap's bilinear texel interpolation (times its scale, applied on the host). */
inline float3 env_radiance(const Scene* s, float3 d)
{
    __global const Emitter* em = &s->emitters[s->info.env];
    if (em->type == EMITTER_CONSTANT) return (float3)(em->radiance[0], em->radiance[1], em->radiance[2]);
    int w = s->info.env_w, h = s->info.env_h;
    EnvCoord c = env_coord(s, d);
    float ax = c.x - (float)c.i, ay = c.y - (float)c.j;
    __global const float* tex = s->env + (h - 1) * (w + 1);
    size_t k = ((size_t)c.j * (size_t)(w + 1) + (size_t)c.i);
    float3 v00 = vload3(k, tex), v10 = vload3(k + 1, tex);
    float3 v01 = vload3(k + (size_t)(w + 1), tex), v11 = vload3(k + (size_t)(w + 2), tex);
    return (1.0f - ay) * ((1.0f - ax) * v00 + ax * v10) + ay * ((1.0f - ax) * v01 + ax * v11);
}

/* The solid angle of an envmap sampling cell in row j: (cos θ_j − cos θ_{j+1})·2π/W. */
ALWAYS_INLINE float env_cell_sa(int j, int w, int h)
{
    float dt = PI_F / (float)(h - 1);
    return (cos((float)j * dt) - cos((float)(j + 1) * dt)) * (2.0f * PI_F / (float)w);
}

/* The pdf per solid angle with which light sampling picks world direction d towards the
 * environment, the choice of the environment among the emitters included. */
inline float env_pdf_sa(const Scene* s, float3 d)
{
    int e = s->info.env;
    float pe = s->emitter_cdf[e] - (e > 0 ? s->emitter_cdf[e - 1] : 0.0f);
    if (s->emitters[e].type == EMITTER_CONSTANT) return pe * INV_4PI_F;
    int w = s->info.env_w, h = s->info.env_h;
    EnvCoord c = env_coord(s, d);
    __global const float* rows = s->env;
    __global const float* cols = s->env + (h - 1) + c.j * w;
    float pr = rows[c.j] - (c.j > 0 ? rows[c.j - 1] : 0.0f);
    float pc = cols[c.i] - (c.i > 0 ? cols[c.i - 1] : 0.0f);
    return pe * pr * pc / env_cell_sa(c.j, w, h);
}

/* An envmap direction (world space) from two uniforms: a row by its CDF (u1), a cell of it by the
 * row's CDF (u2), then uniformly by solid angle within the cell (what is left of u1 and u2);
 * *pdf is its pdf per solid angle (without the emitter choice). */
inline float3 env_sample(const Scene* s, float u1, float u2, float* pdf)
{
    int w = s->info.env_w, h = s->info.env_h;
    __global const float* rows = s->env;
    int j = sample_cdf(rows, h - 1, u1);
    float r0 = j > 0 ? rows[j - 1] : 0.0f, pr = rows[j] - r0;
    __global const float* cols = s->env + (h - 1) + j * w;
    int i = sample_cdf(cols, w, u2);
    float c0 = i > 0 ? cols[i - 1] : 0.0f, pc = cols[i] - c0;
    float a = clamp((u2 - c0) / pc, 0.0f, 1.0f), b = clamp((u1 - r0) / pr, 0.0f, 1.0f);
    float dt = PI_F / (float)(h - 1);
    float z0 = cos((float)j * dt), z1 = cos((float)(j + 1) * dt);
    float ct = z0 - b * (z0 - z1), st = sqrt(fmax(0.0f, 1.0f - ct * ct));
    float phi = 2.0f * PI_F * (((float)i + a) / (float)w + 0.5f / (float)w);
    float3 v = (float3)(sin(phi) * st, ct, -cos(phi) * st);
    const float* r = s->info.env_to_world;
    *pdf = pr * pc / ((z0 - z1) * (2.0f * PI_F / (float)w));
    return normalize((float3)(r[0] * v.x + r[1] * v.y + r[2] * v.z, r[3] * v.x + r[4] * v.y + r[5] * v.z,
                              r[6] * v.x + r[7] * v.y + r[8] * v.z));
}

/* The intensity factor of emitter em in the unit direction d leaving it: 1 for a point light;
 * for a spot (Mitsuba 3's falloff) 1 within the beam, (cutoff − θ)·inv_transition between the
 * beam and the cutoff angle, 0 beyond (θ the angle between d and the spot's axis). */
inline float emitter_falloff(__global const Emitter* em, float3 d)
{
    if (em->type != EMITTER_SPOT) return 1.0f;
    float c = d.x * em->ax + d.y * em->ay + d.z * em->az;
    if (!(c > em->cos_cutoff)) return 0.0f;
    if (c >= em->cos_beam) return 1.0f;
    return (em->cutoff - acos(c < 1.0f ? c : 1.0f)) * em->inv_transition;
}

/* Choose an emitter ∝ power and a point on it, uniform by area. */
inline EmitterSample sample_emitter_point(const Scene* s, float u0, float u1, float u2)
{
    EmitterSample es;
    int e = sample_cdf(s->emitter_cdf, s->info.num_emitters, u0);
    float prev = e > 0 ? s->emitter_cdf[e - 1] : 0.0f;
    float pe = s->emitter_cdf[e] - prev;
    __global const Emitter* em = &s->emitters[e];
    es.emitter = e;
    es.le = (float3)(em->radiance[0], em->radiance[1], em->radiance[2]);
    es.medium = em->medium;
    if (em->type == EMITTER_CONSTANT) {
        es.p = (float3)(em->px, em->py, em->pz);
        es.n = sample_uniform_sphere(u1, u2);
        es.pdf_area = pe * INV_4PI_F;
        return es;
    }
    if (em->type == EMITTER_ENVMAP) {   /* a direction by the map's distribution, its radiance */
        float pdf;
        es.p = (float3)(em->px, em->py, em->pz);
        es.n = env_sample(s, u1, u2, &pdf);
        es.le = env_radiance(s, es.n);
        es.pdf_area = pe * pdf;
        return es;
    }
    if (emitter_is_delta(em->type)) {
        es.p = (float3)(em->px, em->py, em->pz);
        es.n = (float3)(0.0f);
        es.pdf_area = pe;
        return es;
    }
    if (em->num_tri == 0 && s->shapes[em->shape].kind != SHAPE_SPHERE) {
        /* an emitting quadric (geometry/intersect.h has the layouts), uniform by area */
        __global const float4* q = s->quadrics + 4 * em->first_tri;
        float4 q0 = q[0], q1 = q[1], q2 = q[2], q3 = q[3];
        float3 c = (float3)(q0.x, q0.y, q0.z), b1 = (float3)(q1.x, q1.y, q1.z);
        float3 b2 = (float3)(q2.x, q2.y, q2.z);
        if (q3.w == (float)QUADRIC_DISK) {
            /* c + a·u + b·v, (a, b) uniform on the unit disk: the map scales every area by the
             * same |u||v|; u = ũ/|ũ|² from the stored ũ = u/|u|² */
            float2 ab = sample_uniform_disk(u1, u2);
            es.p = c + ab.x * b1 / dot(b1, b1) + ab.y * b2 / dot(b2, b2);
            es.n = (float3)(q3.x, q3.y, q3.z);
        } else {               /* a cylinder: height and angle uniform */
            float ph = 2.0f * PI_F * u2;
            float3 radial = cos(ph) * b2 + sin(ph) * (float3)(q3.x, q3.y, q3.z);
            es.p = c + (u1 * q1.w) * b1 + fabs(q2.w) * radial;
            es.n = q2.w < 0.0f ? -radial : radial;
        }
        es.pdf_area = pe / em->area;
        return es;
    }
    if (em->num_tri == 0) {            /* emitting sphere: centre p, area 4πr² */
        float3 c = (float3)(em->px, em->py, em->pz);
        float r = sqrt(em->area / (4.0f * PI_F));
        float3 dir = sample_uniform_sphere(u1, u2);
        es.n = dir;
        es.p = c + r * dir;
        es.pdf_area = pe / em->area;
        return es;
    }
    /* pick a triangle by area (reuse u0's remaining precision) */
    float ut = (u0 - prev) / pe;
    ut = ut < 0.99999994f ? ut : 0.99999994f;
    int lo = em->first_tri, hi = em->first_tri + em->num_tri - 1;
    while (lo < hi) {
        int mid = (lo + hi) >> 1;
        if (s->emit_tris[mid].cdf > ut) hi = mid; else lo = mid + 1;
    }
    __global const EmitTri* t = &s->emit_tris[lo];
    float su = sqrt(u1);
    float b1 = 1.0f - su, b2 = u2 * su;
    es.p = (float3)(t->p0x, t->p0y, t->p0z) + b1 * (float3)(t->e1x, t->e1y, t->e1z)
         + b2 * (float3)(t->e2x, t->e2y, t->e2z);
    es.n = (float3)(t->nx, t->ny, t->nz);
    es.pdf_area = pe / em->area;
    return es;
}
