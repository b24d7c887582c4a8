"""What the BSDF table generators (make_roughconductor_table.py, make_roughplastic_table.py)
share: Mitsuba 3's own eval and pdf of a BSDF on random direction pairs in the local frame
(normal +z), half of them near the mirror configuration where a glossy lobe is. Imported from
those scripts, run in a Python with Mitsuba 3 (scalar_rgb set by the caller)."""
import mitsuba as mi
import numpy as np


def directions(rng, n):
    """n uniform unit directions of the upper hemisphere."""
    v = rng.standard_normal((n, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    v[:, 2] = np.abs(v[:, 2])
    return v


def eval_rows(bsdf, rng, rows):
    """(rows, 10): wo xyz (Mitsuba's si.wi, towards the viewer), wi xyz (the light's), f·cos θi
    rgb, pdf."""
    ctx = mi.BSDFContext()
    wo, wi = directions(rng, rows), directions(rng, rows)
    h = rows // 2
    wi[:h] = np.stack([-wo[:h, 0], -wo[:h, 1], wo[:h, 2]], 1)
    wi[:h] += 0.15 * rng.standard_normal((h, 3))
    wi /= np.linalg.norm(wi, axis=1, keepdims=True)
    wi[:, 2] = np.abs(wi[:, 2])
    out = []
    for a, b in zip(wo, wi):
        si = mi.SurfaceInteraction3f()
        si.wi = mi.Vector3f(*a)
        si.sh_frame = mi.Frame3f(mi.Vector3f(0, 0, 1))
        f = bsdf.eval(ctx, si, mi.Vector3f(*b))
        out.append([*a, *b, f[0], f[1], f[2], bsdf.pdf(ctx, si, mi.Vector3f(*b))])
    return np.array(out, np.float64)
