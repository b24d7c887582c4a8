"""The two numbers per angle that Mitsuba 3's ``roughplastic`` precomputes for its diffuse base,
in float64: the rough dielectric coating's transmittance from outside, at the ``ROUGH_T_RES``
cosines of ``linspace(0, 1)`` (the first clamped to 1e-6), and its internal diffuse reflectance.

For a direction wi at cos θ from the normal, both are expectations over the visible microfacet
normals m of wi, the density G1*(wi) ⟨wi·m⟩ D(m) / cos θ (Heitz 2014):
    T(cos θ) = E[(1 − F(wi·m, η)) G1(wt, m)],    wt = wi refracted into the coating (η = η_int/η_ext),
    R(cos θ) = E[F(wi·m, 1/η) G1(wr, m)],        wr = wi reflected, from inside,
F the unpolarised dielectric Fresnel term, G1 Smith's masking of the outgoing direction (Beckmann's
rational fit, as Mitsuba and kernels/surface/microfacet.h). Mitsuba's internal reflectance is
R_int = 2 · mean over the same cosines of R(cos θ)·cos θ. Mitsuba integrates by Gauss–Legendre
nodes pushed through its visible-normal sampler; here the integral is taken in slope space,
m ∝ (−x̃, −ỹ, 1), where D(m) dω_m ⟨wi·m⟩/cos θ_m = P22(x̃, ỹ) (cos θ − sin θ x̃)⁺ dx̃ dỹ (wi in the
xz plane), with x̃ = α tan a, ỹ = α tan b and Gauss–Legendre nodes in (a, b) over the visible
half-plane x̃ < cot θ. The density is normalised by the same quadrature, so the exact G1* is not
needed. tests/test_roughplastic.py checks the result against Mitsuba 3's own evaluation."""
from functools import lru_cache

import numpy as np
from numba import njit

ROUGH_T_RES = 64        # Mitsuba's MI_ROUGH_TRANSMITTANCE_RES; the kernels' ROUGH_T_RES
NODES = 96              # Gauss–Legendre nodes per slope axis


@njit(cache=True)
def _fresnel(c, eta):
    """Unpolarised dielectric Fresnel reflectance for cos c > 0 of the incidence, relative index
    eta = η_t/η_i (1 on total internal reflection), and cos θ_t."""
    s2 = (1.0 - c * c) / (eta * eta)
    if s2 >= 1.0:
        return 1.0, 0.0
    ct = np.sqrt(1.0 - s2)
    rs = (c - eta * ct) / (c + eta * ct)
    rp = (eta * c - ct) / (eta * c + ct)
    return 0.5 * (rs * rs + rp * rp), ct


@njit(cache=True)
def _g1(ggx, alpha, vx, vy, vz, m):
    """Smith's masking G1(v, m) of microfacet.h (unit v, m; normal +z)."""
    if (vx * m[0] + vy * m[1] + vz * m[2]) * vz <= 0.0:
        return 0.0
    s2 = max(1.0 - vz * vz, 0.0)
    if s2 <= 0.0:
        return 1.0
    t2 = alpha * alpha * s2 / (vz * vz)
    if ggx:
        return 2.0 / (1.0 + np.sqrt(1.0 + t2))
    a = 1.0 / np.sqrt(t2)
    if a >= 1.6:
        return 1.0
    return (3.535 * a + 2.181 * a * a) / (1.0 + 2.276 * a + 2.577 * a * a)


@njit(cache=True)
def _expectation(ggx, alpha, mu, eta, reflect, x, w):
    """E over the visible normals of wi at cos θ = mu[i] of the coating's transmittance (reflect
    False: from outside, relative index eta) or reflectance (True), on the nodes x, w."""
    n = x.size
    out = np.zeros(mu.size)
    m = np.empty(3)
    b = 0.5 * np.pi * x                                                  # (−π/2, π/2)
    sys, wb = alpha * np.tan(b), 0.5 * np.pi * w / np.cos(b) ** 2
    for i in range(mu.size):
        c = mu[i]
        s = np.sqrt(max(1.0 - c * c, 0.0))
        a_hi = np.arctan(c / (s * alpha)) if s > 0.0 else 0.5 * np.pi
        half = 0.5 * (a_hi + 0.5 * np.pi)
        total = acc = 0.0
        for j in range(n):
            a = -0.5 * np.pi + half * (x[j] + 1.0)                       # (−π/2, a_hi)
            sx, ca = alpha * np.tan(a), np.cos(a)
            vis = c - s * sx                                             # (cos θ − sin θ x̃)⁺
            if vis <= 0.0:
                continue
            wa = vis * half * w[j] / (ca * ca)
            for k in range(n):
                sy = sys[k]
                r2 = (sx * sx + sy * sy) / (alpha * alpha)
                p22 = 1.0 / ((1.0 + r2) * (1.0 + r2)) if ggx else np.exp(-r2)  # × 1/(π α²)
                d = p22 * wa * wb[k]
                if d == 0.0:
                    continue
                inv = 1.0 / np.sqrt(sx * sx + sy * sy + 1.0)
                m[0], m[1], m[2] = -sx * inv, -sy * inv, inv
                im = s * m[0] + c * m[2]
                F, ct = _fresnel(im, eta)
                if reflect:
                    ox, oy, oz = 2.0 * im * m[0] - s, 2.0 * im * m[1], 2.0 * im * m[2] - c
                    g = F * _g1(ggx, alpha, ox, oy, oz, m) if oz > 0.0 else 0.0
                else:                                                    # refracted, below
                    q = im / eta - ct
                    ox, oy, oz = q * m[0] - s / eta, q * m[1], q * m[2] - c / eta
                    g = (1.0 - F) * _g1(ggx, alpha, ox, oy, oz, m) if oz < 0.0 else 0.0
                total += d
                acc += d * g
        out[i] = acc / total if total > 0.0 else 0.0
    return out


@lru_cache(maxsize=64)
def rough_plastic_tables(dist, alpha, eta):
    """(T (ROUGH_T_RES,), R_int) of a rough plastic coating: microfacet ``dist`` ("beckmann" |
    "ggx"), roughness ``alpha``, relative index ``eta`` = η_int / η_ext (> 1 or < 1, not 1)."""
    mu = np.maximum(np.linspace(0.0, 1.0, ROUGH_T_RES), 1e-6)
    x, w = np.polynomial.legendre.leggauss(NODES)
    ggx = dist == "ggx"
    T = _expectation(ggx, float(alpha), mu, float(eta), False, x, w)
    R = _expectation(ggx, float(alpha), mu, 1.0 / float(eta), True, x, w)
    return T, float(2.0 * np.mean(R * mu))


def fresnel_diffuse_reflectance(eta):
    """Mitsuba 3's fit of the dielectric Fresnel reflectance averaged over the cosine-weighted
    hemisphere, for relative index ``eta`` (its ``fresnel_diffuse_reflectance``): Egan and
    Hilgeman's polynomial below 1, d'Eon and Irving's in 1/eta above. The smooth ``plastic``'s
    internal reflectance is its value at 1/eta."""
    if eta < 1.0:
        return -1.4399 * eta * eta + 0.7099 * eta + 0.6681 + 0.0636 / eta
    x = 1.0 / eta
    return 0.919317 + x * (-3.4793 + x * (6.75335 + x * (-7.80989 + x * (4.98554 - 1.36881 * x))))
