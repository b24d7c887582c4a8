"""The delta BSDFs of kernels/surface/bsdf.h against closed forms computed here independently:
the conductor's Fresnel reflectance from complex arithmetic (named materials from Mitsuba's
table and explicit eta, k), the thin dielectric's reflection probability R + T²R/(1 − R²) and
the smooth dielectric's R on both sides (total internal reflection included) by binomial Z tests
of their sampled events, Snell's law and the radiance-mode weights, with energy conservation
(white furnace) for all; and the diffuse BSDF: a χ² test of its cosine sampling against
bsdf_pdf, its weight ρ (1 in a white furnace). (These BSDFs are delta but the diffuse one, so the
χ² of sampling against evaluation becomes the Z test of the event probabilities.) The rough
BSDFs have their own files."""
import numpy as np
import pyopencl as cl
import pytest

from vrlcl.cl import DeviceContext
from vrlcl.cl import dtypes
from vrlcl.scene.xml.plugins.conductor_table import CONDUCTORS
from surface_kernels import run_rows

E = dtypes.ENUMS
Z_MAX = 4.5


@pytest.fixture(scope="module")
def dev():
    d = DeviceContext()
    return d, d.program("tests/surface_test.cl").kernel("bsdf_samples")


def _sample(dev, table, rows):
    d, kernel = dev
    return run_rows(d, kernel, table, rows, 8)


def _table(entries):
    t = np.zeros(len(entries), dtypes.BSDF)
    for i, e in enumerate(entries):
        for k, v in e.items():
            t[i][k] = v
    return t


def fresnel_conductor_complex(cos_i, eta, k):
    """Unpolarised reflectance of a conductor from the complex Fresnel equations."""
    n = eta + 1j * k
    sin2 = 1.0 - cos_i ** 2
    cos_t = np.sqrt(1.0 - sin2 / n ** 2)
    rs = (cos_i - n * cos_t) / (cos_i + n * cos_t)
    rp = (n * cos_i - cos_t) / (n * cos_i + cos_t)
    return 0.5 * (np.abs(rs) ** 2 + np.abs(rp) ** 2)


def _incident(cos_i):
    """Unit directions arriving on the +z side at |cos θ| = cos_i (normal +z)."""
    return np.stack([np.sqrt(1 - cos_i ** 2), np.zeros_like(cos_i), -cos_i], 1)


def test_conductor_fresnel_matches_the_complex_fresnel_equations(dev):
    mats = [("Au", *CONDUCTORS["Au"]), ("Cu", *CONDUCTORS["Cu"]), ("Al", *CONDUCTORS["Al"]),
            ("explicit", (0.27, 0.68, 1.3), (3.6, 2.6, 2.3))]
    spec = np.array([0.9, 0.8, 0.7])
    table = _table([{"type": E["BSDF_CONDUCTOR"], "fresnel": 1, "r": spec[0], "g": spec[1],
                     "b": spec[2], "cond_eta": eta, "cond_k": k} for _, eta, k in mats]
                   + [{"type": E["BSDF_CONDUCTOR"], "r": 1, "g": 1, "b": 1}])   # the mirror
    cos_i = np.linspace(0.02, 1.0, 50)
    d = _incident(cos_i)
    for m, (name, eta, k) in enumerate(mats + [("mirror", None, None)]):
        rows = np.column_stack([np.full(len(d), m), np.tile([0, 0, 1.0], (len(d), 1)), d,
                                np.full(len(d), 0.3), np.full(len(d), 0.6)])
        out = _sample(dev, table, rows)
        assert np.all(out[:, 6] == 1)
        assert np.allclose(out[:, :3], d * [1, 1, -1], atol=1e-6)      # the mirror direction
        want = (np.ones((len(d), 3)) if eta is None else
                spec * np.stack([fresnel_conductor_complex(cos_i, eta[c], k[c]) for c in range(3)], 1))
        assert np.allclose(out[:, 3:6], want, rtol=2e-5, atol=1e-6), name
        assert np.all(out[:, 3:6] <= 1.0 + 1e-6)                       # no energy created


def test_thin_dielectric_reflects_with_the_slab_probability(dev):
    eta = 1.5
    table = _table([{"type": E["BSDF_THINDIELECTRIC"], "eta": eta, "r": 1, "g": 1, "b": 1}])
    rng = np.random.default_rng(3)
    for cos_i in (0.05, 0.3, 0.7, 1.0):
        n = 200_000
        d = np.repeat(_incident(np.array([cos_i])), n, 0)
        side = rng.random(n) < 0.5                      # both sides: normal +z or -z
        nrm = np.where(side[:, None], [0, 0, 1.0], [0, 0, -1.0])
        d = np.where(side[:, None], d, d * [1, 1, -1])
        rows = np.column_stack([np.zeros(n), nrm, d, rng.random(n), rng.random(n)])
        out = _sample(dev, table, rows)
        assert np.all(out[:, 6] == 1) and np.allclose(out[:, 3:6], 1.0)   # white furnace
        refl = np.isclose(out[:, 2], -d[:, 2], atol=1e-5)
        straight = np.all(np.isclose(out[:, :3], d, atol=1e-6), 1)
        assert np.all(refl ^ straight)
        # the interface's R from the real Fresnel equations, then the slab's
        sin_t = np.sqrt(1 - cos_i ** 2) / eta
        cos_t = np.sqrt(1 - sin_t ** 2)
        rs = (cos_i - eta * cos_t) / (cos_i + eta * cos_t)
        rp = (eta * cos_i - cos_t) / (eta * cos_i + cos_t)
        R = 0.5 * (rs ** 2 + rp ** 2)
        p = R + (1 - R) ** 2 * R / (1 - R ** 2)
        frac = refl.mean()
        z = (frac - p) / np.sqrt(p * (1 - p) / n)
        assert abs(z) < Z_MAX, (cos_i, frac, p, z)


def _fresnel(cos_i, eta):
    """Unpolarised dielectric reflectance for relative index eta = η_t / η_i (1 on TIR)."""
    sin2_t = (1 - cos_i ** 2) / eta ** 2
    if sin2_t >= 1:
        return 1.0, 0.0
    cos_t = np.sqrt(1 - sin2_t)
    rs = (cos_i - eta * cos_t) / (cos_i + eta * cos_t)
    rp = (eta * cos_i - cos_t) / (eta * cos_i + cos_t)
    return 0.5 * (rs ** 2 + rp ** 2), cos_t


@pytest.mark.parametrize("inside", [False, True])
def test_dielectric_reflects_with_fresnels_probability_and_refracts_by_snell(dev, inside):
    """From outside (η = 1.5) and from inside (1/1.5, past the critical angle too): reflection
    with probability R, else refraction by Snell's law with the radiance weight (η_i/η_t)²,
    so E[weight · (η_t/η_i)² on refraction] = 1: nothing is created or lost."""
    eta = 1.5
    table = _table([{"type": E["BSDF_DIELECTRIC"], "eta": eta, "r": 1, "g": 1, "b": 1}])
    rng = np.random.default_rng(11 + inside)
    nrm = np.array([0, 0, -1.0]) if inside else np.array([0, 0, 1.0])   # arriving on the back
    rel = 1 / eta if inside else eta
    for cos_i in (0.05, 0.3, 0.7, 0.72, 0.8, 0.9, 1.0):     # inside: TIR below cos 0.745
        n = 100_000
        d = np.repeat(_incident(np.array([cos_i])), n, 0)
        rows = np.column_stack([np.zeros(n), np.tile(nrm, (n, 1)), d, rng.random(n), rng.random(n)])
        out = _sample(dev, table, rows)
        assert np.all(out[:, 6] == 1)
        refl = out[:, 2] > 0
        R, cos_t = _fresnel(cos_i, rel)
        np.testing.assert_allclose(out[refl, :3], d[refl] * [1, 1, -1], atol=1e-6)
        np.testing.assert_allclose(out[refl, 3:6], 1.0)
        if R < 1:
            t = out[~refl, :3]
            np.testing.assert_allclose(np.hypot(t[:, 0], t[:, 1]), np.sqrt(1 - cos_i ** 2) / rel,
                                       atol=2e-6)                       # Snell
            np.testing.assert_allclose(-t[:, 2], cos_t, atol=2e-6)
            np.testing.assert_allclose(out[~refl, 3:6], 1 / rel ** 2, rtol=1e-6)
        frac = refl.mean()
        if R == 1:
            assert frac == 1.0, (cos_i, frac)                           # total internal reflection
            continue
        z = (frac - R) / np.sqrt(R * (1 - R) / n)
        assert abs(z) < Z_MAX, (inside, cos_i, frac, R, z)


def test_diffuse_sampling_follows_the_cosine_pdf_and_weighs_rho():
    from surface_kernels import check_sampling, surface_dev
    dev3 = surface_dev()
    rho = np.array([0.8, 0.5, 0.2])
    table = _table([{"type": E["BSDF_DIFFUSE"], "r": rho[0], "g": rho[1], "b": rho[2]},
                    {"type": E["BSDF_DIFFUSE"], "r": 1, "g": 1, "b": 1}])
    for j, cos_o in enumerate((0.9, 0.3)):
        _, out = check_sampling(dev3, table, cos_o, 100_000, 40 + j, "diffuse")
        assert np.all(out[:, 6] == 1)
        np.testing.assert_allclose(out[:, 3:6], np.tile(rho, (len(out), 1)), rtol=1e-6)
    white = run_rows(dev3[0], dev3[1], table[1:], np.column_stack(
        [np.zeros(1000), np.tile([0, 0, 1.0], (1000, 1)), np.repeat(_incident(np.array([0.5])), 1000, 0),
         np.random.default_rng(2).random((1000, 2))]), 8)
    assert np.all(white[:, 6] == 1) and np.allclose(white[:, 3:6], 1.0)   # white furnace
