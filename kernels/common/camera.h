/* The perspective camera ray of film position (pixel pix, jitter jx, jy in [0,1)²): the Camera
 * struct (types.h, from vrlcl/scene/model.py Camera.basis) has r and u already scaled by the
 * field of view, so the ray through normalised film position (u, v) (v down) points along
 * d + (2u−1)·r + (1−2v)·u. Mitsuba 3's convention, checked by tests/test_camera.py. */
#pragma once
#include "types.h"

inline float3 camera_ray_dir(const Camera* cam, int pix, float jx, float jy)
{
    float u = ((pix % cam->width) + jx) / cam->width, v = ((pix / cam->width) + jy) / cam->height;
    return normalize((float3)(cam->dx, cam->dy, cam->dz)
                     + (2.0f * u - 1.0f) * (float3)(cam->rx, cam->ry, cam->rz)
                     + (1.0f - 2.0f * v) * (float3)(cam->ux, cam->uy, cam->uz));
}
