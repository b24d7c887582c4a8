/* Emitter sampling (area triangles, emitting spheres, point, spot and directional lights, the
 * constant environment), chosen by power. A directional light's sample is the centre p of the
 * shapes' bounding sphere (its radius is sqrt(area/π)); the environment's is that centre and a
 * uniform direction n towards the environment, with pdf_area its solid-angle pdf (choice / 4π);
 * nee.h and trace_lights.cl turn them into a direction or a disk.
 * Inputs: the Emitter/EmitTri tables of the Scene (types.h, filled by vrlcl/scene/device.py).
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
ALWAYS_INLINE int emitter_is_delta(int type) { return type != EMITTER_AREA && type != EMITTER_CONSTANT; }

/* The constant environment (SceneInfo.env ≥ 0) that every ray leaving the scene sees: its
 * radiance, and the solid-angle pdf with which light sampling picks such a ray's direction. */
ALWAYS_INLINE float3 env_radiance(const Scene* s)
{
    __global const Emitter* em = &s->emitters[s->info.env];
    return (float3)(em->radiance[0], em->radiance[1], em->radiance[2]);
}

ALWAYS_INLINE float env_pdf_sa(const Scene* s)
{
    int e = s->info.env;
    return (s->emitter_cdf[e] - (e > 0 ? s->emitter_cdf[e - 1] : 0.0f)) * INV_4PI_F;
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
    if (emitter_is_delta(em->type)) {
        es.p = (float3)(em->px, em->py, em->pz);
        es.n = (float3)(0.0f);
        es.pdf_area = pe;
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
