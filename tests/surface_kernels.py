"""Running the entry points of kernels/tests/surface_test.cl from the BSDF tests: one row of
float32 inputs per work-item against a Bsdf table, ``width`` float32 outputs per work-item."""
import numpy as np
import pyopencl as cl


def surface_dev():
    """(DeviceContext, the bsdf_samples kernel, the bsdf_evals kernel): the ``dev`` of the
    helpers below."""
    from vrlcl.cl import DeviceContext
    d = DeviceContext()
    prg = d.program("tests/surface_test.cl")
    return d, prg.kernel("bsdf_samples"), prg.kernel("bsdf_evals")


def run_rows(dctx, kernel, table, rows, width):
    rows = np.ascontiguousarray(rows, np.float32)
    out = np.empty((len(rows), width), np.float32)
    mf = cl.mem_flags
    tb = cl.Buffer(dctx.ctx, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=table)
    ib = cl.Buffer(dctx.ctx, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=rows)
    ob = cl.Buffer(dctx.ctx, mf.WRITE_ONLY, out.nbytes)
    kernel(dctx.queue, (len(rows),), None, tb, ib, np.int32(len(rows)), ob)
    cl.enqueue_copy(dctx.queue, out, ob)
    return out


# --- sampling on the hemisphere of the normal +z, for a Bsdf table's entry 0 ----------------------
# dev: (DeviceContext, the bsdf_samples kernel, the bsdf_evals kernel)
Z_MAX = 4.5
P_MIN = 1e-4            # χ² p-value below which a sampler and its pdf disagree
NRM = np.array([0.0, 0.0, 1.0])


def from_cos(c, phi=0.0):
    s = np.sqrt(1 - c * c)
    return np.array([s * np.cos(phi), s * np.sin(phi), c])


def sample(dev, table, cos_o, n, seed):
    """n bsdf_samples for the viewer at cos θo (azimuth 0.3): (wo, out rows (n, 8))."""
    d, smp, _ = dev
    rng = np.random.default_rng(seed)
    wo = from_cos(cos_o, 0.3)
    rows = np.column_stack([np.zeros(n), np.tile(NRM, (n, 1)), np.tile(-wo, (n, 1)),
                            rng.random((n, 2))])
    return wo, run_rows(d, smp, table, rows, 8).astype(np.float64)


def evals(dev, table, wi, wo):
    """bsdf_evals rows (f rgb, pdf) for the pairs wi (n, 3) and wo ((3,) or (n, 3))."""
    d, _, ev = dev
    wo = np.broadcast_to(wo, wi.shape)
    rows = np.column_stack([np.zeros(len(wi)), np.tile(NRM, (len(wi), 1)), wi, wo])
    return run_rows(d, ev, table, rows, 4).astype(np.float64)


def grid_eval(dev, table, wo, nc, nphi):
    """bsdf_evals on the midpoints of an nc × nphi grid of the upper hemisphere in (cos θ, φ),
    where every cell has the same solid angle: (directions, out rows (nc, nphi, 4), the cell's
    dω = dcos dφ)."""
    c = (np.arange(nc) + 0.5) / nc
    p = 2 * np.pi * (np.arange(nphi) + 0.5) / nphi
    C, P = np.meshgrid(c, p, indexing="ij")
    s = np.sqrt(1 - C * C)
    wi = np.stack([s * np.cos(P), s * np.sin(P), C], -1).reshape(-1, 3)
    return wi, evals(dev, table, wi, wo).reshape(nc, nphi, 4), (1.0 / nc) * (2 * np.pi / nphi)


def bin_pdf(dev, table, wo, nc, nphi, sub=24):
    """∫ pdf over each (cos θ, φ) bin of the upper hemisphere, by a sub × sub midpoint rule."""
    _, out, cell = grid_eval(dev, table, wo, nc * sub, nphi * sub)
    return (out[..., 3] * cell).reshape(nc, sub, nphi, sub).sum((1, 3))


def check_sampling(dev, table, cos_o, n, seed, label, nc=16, nphi=24):
    """n samples for the viewer at cos θo: χ² of the sampled directions against the pdf integrated
    over (cos θ, φ) bins (small bins pooled, so that no sample goes untested); the absorbed
    fraction against the pdf's missing mass by a binomial Z test, with the quadrature's error
    estimated from the same integral at half the resolution; and every sample's weight equal to
    f·cos/pdf at its direction."""
    from scipy import stats
    wo, out = sample(dev, table, cos_o, n, seed)
    ok = out[:, 6] == 1
    wi = out[ok, :3]
    assert np.allclose(np.linalg.norm(wi, axis=1), 1, atol=1e-4) and np.all(wi[:, 2] > 0)
    expect = bin_pdf(dev, table, wo, nc, nphi) * n
    ci = np.minimum((wi[:, 2] * nc).astype(int), nc - 1)
    pi = np.minimum((np.mod(np.arctan2(wi[:, 1], wi[:, 0]), 2 * np.pi) / (2 * np.pi) * nphi)
                    .astype(int), nphi - 1)
    seen = np.bincount(ci * nphi + pi, minlength=nc * nphi).reshape(nc, nphi)
    big = expect >= 5
    obs = np.append(seen[big], seen[~big].sum())
    exp = np.append(expect[big], expect[~big].sum())
    keep = exp > 0
    chi2 = np.sum((obs[keep] - exp[keep]) ** 2 / exp[keep])
    p = stats.chi2.sf(chi2, keep.sum() - 1)
    assert p > P_MIN, (label, cos_o, chi2, keep.sum())
    q = 1 - expect.sum() / n
    quad = abs(expect.sum() / n - bin_pdf(dev, table, wo, nc, nphi, 12).sum())
    tol = Z_MAX * np.sqrt(max(n * q * (1 - q), 1.0)) + 2 * n * quad
    assert abs((~ok).sum() - n * q) < tol, (label, cos_o, (~ok).mean(), q, quad)
    fe = evals(dev, table, wi, wo)
    good = fe[:, 3] > 1e-3 * fe[:, 3].max()
    np.testing.assert_allclose(out[ok, 3:6][good], (fe[:, :3] * wi[:, 2:3] / fe[:, 3:4])[good],
                               rtol=2e-3)
    return wo, out



def albedo(dev, table, cos_o, n, seed):
    """The albedo for the viewer at cos θo two ways: the mean sample weight (channel 0) with its
    standard error, and ∫ f cos dω by the midpoint rule on a 256² (cos θ, φ) grid:
    (mean, se, quadrature, the samples' rows)."""
    wo, out = sample(dev, table, cos_o, n, seed)
    w = np.where(out[:, 6] == 1, out[:, 3], 0.0)
    wi, out_f, cell = grid_eval(dev, table, wo, 256, 256)
    return w.mean(), w.std() / np.sqrt(n), np.sum(out_f[..., 0].ravel() * wi[:, 2]) * cell, out

# --- Mitsuba 3's microfacet formulas, in float64 (normal +z) ------------------------------------
def ref_D(dist, a, c):
    c2 = c * c
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        if dist == "ggx":
            d = a * a / (np.pi * (c2 * (a * a - 1) + 1) ** 2)
        else:
            d = np.exp(-(1 - c2) / (c2 * a * a)) / (np.pi * a * a * c2 * c2)
    return np.where(c > 0, d, 0.0)


def ref_G1(dist, a, cv, vm):
    with np.errstate(divide="ignore", invalid="ignore"):
        t2 = a * a * (1 - cv * cv) / (cv * cv)
        if dist == "ggx":
            g = 2 / (1 + np.sqrt(1 + t2))
        else:
            x = 1 / np.sqrt(t2)
            g = np.where(x >= 1.6, 1.0, (3.535 * x + 2.181 * x * x) / (1 + 2.276 * x + 2.577 * x * x))
    g = np.where(t2 > 0, g, 1.0)
    return np.where(vm * cv > 0, g, 0.0)


def ref_G1_exact(dist, a, cv, vm):
    """The Smith G1 that normalises the visible normals: GGX's G1, Beckmann's 1/(1 + Λ)."""
    if dist == "ggx":
        return ref_G1(dist, a, cv, vm)
    from scipy.special import erf
    with np.errstate(divide="ignore", invalid="ignore"):
        x = cv / (a * np.sqrt(1 - cv * cv))
        lam = 0.5 * (erf(x) - 1) + np.exp(-x * x) / (2 * x * np.sqrt(np.pi))
        g = np.where(np.sqrt(1 - cv * cv) > 0, 1 / (1 + lam), 1.0)
    return np.where(vm * cv > 0, g, 0.0)
