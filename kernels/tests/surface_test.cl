/* Test entry points for surface/bsdf.h: bsdf_samples and bsdf_samples3 (one bsdf_sample per
 * work-item) and bsdf_evals (below).
 * Inputs: a Bsdf table (types.h) and per work-item (bsdf index, normal xyz, direction xyz,
 * u1, u2) as 9 floats, the index stored as a float. Outputs per work-item 8 floats: the sampled
 * direction xyz, the weight rgb (f·|cos|/pdf), the return value (0 absorbed, 1 sampled), 0. */
#include "surface/bsdf.h"

__kernel void bsdf_samples(__global const Bsdf* bsdfs, __global const float* in, int n,
                           __global float* out)
{
    int i = get_global_id(0);
    if (i >= n) return;
    __global const float* q = in + 9 * i;
    float3 nrm = (float3)(q[1], q[2], q[3]), d = (float3)(q[4], q[5], q[6]);
    float3 d_out = (float3)(0.0f), w = (float3)(0.0f);
    int ok = bsdf_sample(&bsdfs[(int)q[0]], bsdf_color(&bsdfs[(int)q[0]]), nrm, d, q[7], q[8], 0.5f, 1,
                         &d_out, &w);
    vstore8((float8)(d_out, w, (float)ok, 0.0f), i, out);
}

/* bsdf_sample with a third uniform (the rough dielectric's lobe choice): 10 floats in, the 9 of
 * bsdf_samples and u3; radiance mode where in[10 i + 9] ≥ 0, importance mode (light tracing)
 * where u3 is given negated minus one (u3' = −1 − u3). Out as bsdf_samples. */
__kernel void bsdf_samples3(__global const Bsdf* bsdfs, __global const float* in, int n,
                            __global float* out)
{
    int i = get_global_id(0);
    if (i >= n) return;
    __global const float* q = in + 10 * i;
    float3 nrm = (float3)(q[1], q[2], q[3]), d = (float3)(q[4], q[5], q[6]);
    float3 d_out = (float3)(0.0f), w = (float3)(0.0f);
    int radiance = q[9] >= 0.0f;
    float u3 = radiance ? q[9] : -1.0f - q[9];
    int ok = bsdf_sample(&bsdfs[(int)q[0]], bsdf_color(&bsdfs[(int)q[0]]), nrm, d, q[7], q[8], u3,
                         radiance, &d_out, &w);
    vstore8((float8)(d_out, w, (float)ok, 0.0f), i, out);
}

/* bsdf_eval and bsdf_pdf per work-item: in (bsdf index, normal xyz, wi xyz, wo xyz) as 10 floats;
 * out 4 floats: f rgb (without cosine, 1/sr), the pdf of bsdf_sample continuing along wi (1/sr). */
__kernel void bsdf_evals(__global const Bsdf* bsdfs, __global const float* in, int n,
                         __global float* out)
{
    int i = get_global_id(0);
    if (i >= n) return;
    __global const float* q = in + 10 * i;
    __global const Bsdf* b = &bsdfs[(int)q[0]];
    float3 nrm = (float3)(q[1], q[2], q[3]), wi = (float3)(q[4], q[5], q[6]);
    float3 wo = (float3)(q[7], q[8], q[9]);
    vstore4((float4)(bsdf_eval(b, bsdf_color(b), nrm, wi, wo), bsdf_pdf(b, nrm, wi, wo)), i, out);
}

/* The whole BSDF at a hit as the light tracer scatters (surface_scatter without the shape):
 * smooth plastic's lobe choice by plastic_lobe, then bsdf_sample. In: 10 floats (bsdf index,
 * normal xyz, arriving direction xyz, u_lobe, u1, u2); out: 8 floats (direction xyz, weight rgb,
 * 1 if not absorbed, 1 if plastic's specular lobe was chosen). Importance mode. */
__kernel void bsdf_scatters(__global const Bsdf* bsdfs, __global const float* in, int n,
                            __global float* out)
{
    int i = get_global_id(0);
    if (i >= n) return;
    __global const float* q = in + 10 * i;
    __global const Bsdf* b = &bsdfs[(int)q[0]];
    float3 nrm = (float3)(q[1], q[2], q[3]), d = (float3)(q[4], q[5], q[6]);
    float3 d_out = (float3)(0.0f), w;
    int spec = plastic_lobe(b, bsdf_color(b), nrm, d, q[7], &d_out, &w);
    int ok = w.x > 0.0f || w.y > 0.0f || w.z > 0.0f;
    if (ok && !spec) {
        float3 w2;
        ok = bsdf_sample(b, bsdf_color(b), nrm, d, q[8], q[9], 0.5f, 0, &d_out, &w2);
        w *= w2;
    }
    __global float* o = out + 8 * i;
    vstore3(ok ? d_out : (float3)(0.0f), 0, o);
    vstore3(ok ? w : (float3)(0.0f), 1, o);
    o[6] = (float)ok;
    o[7] = (float)spec;
}
