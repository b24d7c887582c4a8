/* Test entry points for lights/emitters.h's environments, one direction per work-item.
 * env_evals: world direction (3 floats) in, radiance RGB and light-sampling pdf per solid angle
 * (4 floats) out. env_samples: two uniforms in, the sampled direction (3), its pdf, and the
 * radiance along it (3), 8 floats out (the last unused). */
#include "common/scene.h"
#include "lights/emitters.h"

__kernel void env_evals(SCENE_ARGS, __global const float* dirs, int n, __global float* out)
{
    int k = get_global_id(0);
    if (k >= n) return;
    SCENE_INIT(s);
    float3 d = vload3(k, dirs);
    float3 L = env_radiance(&s, d);
    vstore4((float4)(L, env_pdf_sa(&s, d)), k, out);
}

__kernel void env_samples(SCENE_ARGS, __global const float* us, int n, __global float* out)
{
    int k = get_global_id(0);
    if (k >= n) return;
    SCENE_INIT(s);
    float pdf;
    float3 d = env_sample(&s, us[2 * k], us[2 * k + 1], &pdf);
    float3 L = env_radiance(&s, d);
    vstore8((float8)(d, pdf, L, 0.0f), k, out);
}
