/* Test kernels for common/qmc.h (tests/test_qmc.py). One work-item per (pixel, sample):
 * gid = pix · n + k. pts[2 gid + {0, 1}] = qmc_sample of pair `pair` for sample k of pixel pix
 * (seed, pass); idx[gid] = the permuted index that point came from. */
#include "common/qmc.h"

__kernel void qmc_points(uint seed, uint pass, uint pair, uint n, int identity,
                         __global float* pts, __global uint* idx)
{
    uint gid = get_global_id(0);
    uint pix = gid / n, k = gid % n;
    QmcPair q = qmc_pair(seed, pass, pix, pair, n);
    float2 p = qmc_sample(q, k, identity);
    pts[2 * gid] = p.x;
    pts[2 * gid + 1] = p.y;
    idx[gid] = (identity || n <= 1u) ? k : qmc_permute(k, q.key, q.rot, n);
}
