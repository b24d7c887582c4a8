/* Small vector helpers. float3 is used in private code only, never in buffers. */
#pragma once

/* This PoCL does not inline plain `inline` functions (and calls builtins out of line), which
 * stops its loop vectoriser: hot-path helpers are ALWAYS_INLINE. NVIDIA's compiler inlines
 * anyway; elsewhere it is plain inline. */
#if defined(__clang__)
#define ALWAYS_INLINE inline __attribute__((always_inline))
#else
#define ALWAYS_INLINE inline
#endif

#define PI_F 3.14159265358979323846f
#define INV_PI_F 0.31830988618379067154f
#define INV_4PI_F 0.07957747154594766788f
#define INV_2PI_F 0.15915494309189533577f
#define RAY_EPS 1e-4f

ALWAYS_INLINE float luminance(float3 c) { return 0.212671f * c.x + 0.715160f * c.y + 0.072169f * c.z; }
ALWAYS_INLINE float max3(float3 c) { float m = c.x > c.y ? c.x : c.y; return m > c.z ? m : c.z; }
inline float3 exp3(float3 x) { return (float3)(exp(x.x), exp(x.y), exp(x.z)); }

/* An orthonormal basis (s, t, n) around unit n (Duff et al. 2017). */
inline void make_frame(float3 n, float3* s, float3* t)
{
    float sign = n.z >= 0.0f ? 1.0f : -1.0f;
    float a = -1.0f / (sign + n.z);
    float b = n.x * n.y * a;
    *s = (float3)(1.0f + sign * n.x * n.x * a, sign * b, -sign * n.x);
    *t = (float3)(b, sign + n.y * n.y * a, -n.y);
}

/* A point offset off a surface along its geometric normal, to the side of direction d. */
ALWAYS_INLINE float3 offset_ray(float3 p, float3 n, float3 d)
{
    float ax = p.x < 0.0f ? -p.x : p.x, ay = p.y < 0.0f ? -p.y : p.y, az = p.z < 0.0f ? -p.z : p.z;
    float scale = RAY_EPS * (1.0f + ax + ay + az);
    float k = (n.x * d.x + n.y * d.y + n.z * d.z) >= 0.0f ? scale : -scale;
    return (float3)(p.x + k * n.x, p.y + k * n.y, p.z + k * n.z);
}
