"""An envmap's device tables: its texels as Mitsuba 3 interpolates them, and the distribution with
which light sampling and light tracing pick its directions (kernels/lights/emitters.h).

Radiance (Mitsuba 3's envmap in RGB mode). A direction v in the map's frame has latitude-longitude
coordinates u = atan2(v_x, −v_z)/2π, t = acos(v_y)/π. The image of W × H texels, with its first
column repeated after its last (the periodic boundary), is interpolated bilinearly at
(x, y) = ((u − 1/2W mod 1)·W, t·(H − 1)): texel column i sits at u = (i + ½)/W and row j at
θ_j = jπ/(H − 1), so rows 0 and H − 1 are the poles. Times ``scale``.

Sampling. The bilinear patches are W × (H − 1) cells, cell (i, j) between columns i, i + 1 and
rows j, j + 1, of solid angle Ω_j = (cos θ_j − cos θ_{j+1})·2π/W. A cell is chosen with
probability ∝ the mean luminance of its four corners × Ω_j, through a CDF over rows and one over
the cells of each row, and a direction in it uniformly by solid angle (u and cos θ uniform), so
pdf_sa = P(cell)/Ω_j. The luminance is positive wherever a corner is, so every direction with
radiance has a positive pdf (the estimators that sample only the light stay unbiased); Mitsuba's
own warp differs, which changes only the noise.
"""
import numpy as np

from .model import LUMINANCE


def padded(rgb):
    """(H, W, 3) texels → (H, W + 1, 3) with the first column repeated (Mitsuba's periodic pad)."""
    return np.concatenate([rgb, rgb[:, :1]], axis=1)


def cell_weights(rgb):
    """(H − 1, W) sampling weights: the mean corner luminance of each cell times its solid angle."""
    h, w = rgb.shape[:2]
    lum = padded(rgb) @ LUMINANCE
    corners = 0.25 * (lum[:-1, :-1] + lum[:-1, 1:] + lum[1:, :-1] + lum[1:, 1:])
    cos_t = np.cos(np.arange(h) * np.pi / (h - 1))
    omega = (cos_t[:-1] - cos_t[1:]) * 2.0 * np.pi / w
    return corners * omega[:, None]


def tables(rgb):
    """The float32 ``env`` buffer of an (H, W, 3) envmap (already scaled), laid out as
    dtypes.SCENE_INFO's comment says, and ∫ luminance dω over the sphere (its power per unit area
    of the disk its light paths start on: the emitter choice by power)."""
    weights = cell_weights(rgb)
    total = float(weights.sum())
    if not total > 0:
        rows = np.full(weights.shape[0], 1.0 / weights.shape[0])
        cols = np.full(weights.shape, 1.0 / weights.shape[1])
    else:
        row_sum = weights.sum(axis=1)
        rows = row_sum / total
        with np.errstate(invalid="ignore", divide="ignore"):
            cols = np.where(row_sum[:, None] > 0, weights / row_sum[:, None], 1.0 / weights.shape[1])
    row_cdf = np.cumsum(rows)
    row_cdf[-1] = 1.0
    col_cdf = np.cumsum(cols, axis=1)
    col_cdf[:, -1] = 1.0
    buf = np.concatenate([row_cdf, col_cdf.reshape(-1), padded(rgb).reshape(-1)])
    return buf.astype(np.float32), total
