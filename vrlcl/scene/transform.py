"""4x4 affine transforms as Mitsuba 3 builds them (float64 numpy).

Each XML transform operation is *left*-multiplied onto the matrix built so far, in document
order, exactly as Mitsuba's parser does: ``<translate/><rotate/>`` means "translate, then rotate".
Angles are in degrees; rotations are right-handed (counter-clockwise looking down the axis).
"""
import numpy as np


def identity():
    return np.eye(4)


def translate(v):
    m = np.eye(4)
    m[:3, 3] = np.asarray(v, dtype=np.float64)
    return m


def scale(v):
    v = np.broadcast_to(np.asarray(v, dtype=np.float64), (3,))
    return np.diag([v[0], v[1], v[2], 1.0])


def rotate(axis, angle_deg, normalize=True):
    """Rotation by ``angle_deg`` about ``axis`` (Rodrigues).

    Mitsuba 3's ``Transform4f::rotate`` (and so its XML ``<rotate>``) does *not* normalise the
    axis: a non-unit axis gives c·I + (1-c)·a·aᵀ + s·[a]ₓ, which is no rotation. The loader passes
    ``normalize=False`` to reproduce that; the default normalises."""
    a = np.asarray(axis, dtype=np.float64)
    n = np.linalg.norm(a)
    if not n > 0:
        raise ValueError("rotation axis must be non-zero")
    x, y, z = a / n if normalize else a
    t = np.radians(angle_deg)
    c, s = np.cos(t), np.sin(t)
    C = 1.0 - c
    m = np.eye(4)
    m[:3, :3] = [[x * x * C + c, x * y * C - z * s, x * z * C + y * s],
                 [y * x * C + z * s, y * y * C + c, y * z * C - x * s],
                 [z * x * C - y * s, z * y * C + x * s, z * z * C + c]]
    return m


def coordinate_system(n):
    """Two unit vectors orthogonal to unit ``n`` (Duff et al. 2017, as in Mitsuba)."""
    n = np.asarray(n, dtype=np.float64)
    sign = 1.0 if n[2] >= 0 else -1.0
    a = -1.0 / (sign + n[2])
    b = n[0] * n[1] * a
    s = np.array([1.0 + sign * n[0] * n[0] * a, sign * b, -sign * n[0]])
    t = np.array([b, sign + n[1] * n[1] * a, -n[1]])
    return s, t


def look_at(origin, target, up=None):
    """Camera-to-world matrix of Mitsuba's ``lookat``: columns (left, up', forward, origin).

    Camera space is +Z forward, +Y up and +X *left*, so the matrix is right-handed.
    ``up`` None (or zero) picks an arbitrary perpendicular, as Mitsuba does.
    Raises ValueError when origin == target or up is parallel to the view direction.
    """
    o = np.asarray(origin, dtype=np.float64)
    d = np.asarray(target, dtype=np.float64) - o
    dn = np.linalg.norm(d)
    if not dn > 0:
        raise ValueError("lookat origin and target coincide")
    d = d / dn
    if up is None or not np.linalg.norm(up) > 0:
        up, _ = coordinate_system(d)
    left = np.cross(np.asarray(up, dtype=np.float64), d)
    ln = np.linalg.norm(left)
    if not ln > 1e-12:
        raise ValueError("lookat 'up' is parallel to the viewing direction")
    left /= ln
    new_up = np.cross(d, left)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = left, new_up, d, o
    return m


def transform_points(m, p):
    p = np.asarray(p, dtype=np.float64)
    return p @ m[:3, :3].T + m[:3, 3]


def transform_vectors(m, v):
    return np.asarray(v, dtype=np.float64) @ m[:3, :3].T


def is_affine(m, tol=1e-9):
    return np.allclose(m[3], [0.0, 0.0, 0.0, 1.0], atol=tol)


def uniform_scale(m, rtol=1e-5):
    """The uniform scale factor of an affine ``m`` (rotation × uniform scale × translation), or
    None when its linear part has a non-uniform scale or shear."""
    lin = m[:3, :3]
    gram = lin.T @ lin
    s2 = np.trace(gram) / 3.0
    if not s2 > 0 or not np.allclose(gram, s2 * np.eye(3), rtol=0, atol=rtol * s2):
        return None
    return float(np.sqrt(s2))
