"""The film: progressive accumulation of per-pass estimates, their variance, and render state.

Pure host code (numpy, and one numba-compiled sweep per layer and pass); no OpenCL.
ALGORITHM.md Part A.3: the film keeps the terms of the estimator as separate layers
(``direct`` = emission + direct/single scattering, ``vrl``, ``residual``) plus their sum, the
*beauty* image; each as a running mean over passes and a running per-pixel variance.

Inputs
    One call of :meth:`Film.add_pass` per render pass, with one image per layer: ``(H, W, 3)``
    (or ``(H*W, 3)``, row-major, row 0 at the top) linear RGB radiance (W sr⁻¹ m⁻², i.e. the
    scene's emitter units), each an independent unbiased estimate of that layer. Every pass
    must provide every layer of the film.

Accumulation
    Welford's update in float64 per layer and for the beauty: ``n += 1; d = x - mean;
    mean += d / n; M2 += d * (x - mean)``. The beauty's sample of a pass is the *sum of that
    pass's layer images*, and its variance comes from those per-pass sums, not from the sum of
    the layer variances: the layers of one pass share camera rays and light paths, so they
    correlate.

Outputs (all float64 ``(H, W, 3)`` copies, radiance or radiance² units)
    * :meth:`mean` ``(layer)`` — the running mean, the image estimate after ``passes`` passes;
    * :meth:`variance` ``(layer)`` — unbiased sample variance of the per-pass samples
      (``M2 / (n - 1)``), i.e. the variance of *one* pass;
    * :meth:`variance_of_mean` ``(layer)`` — ``variance / passes``, the variance of the current
      estimate; this is what to compare with another renderer's variance image (Mitsuba's
      variance of its mean) or use in a Z test. Both are 0 before 2 passes (undefined).
    * :meth:`beauty` — ``mean("beauty")``. ``"beauty"`` is accepted by all three accessors.
    * :meth:`exr_layers` — the dict :func:`vrlcl.imageio.write_exr` takes (naming scheme there).

Non-finite samples
    The kernels replace NaN/Inf samples by 0 and count them; pass those counts as
    ``add_pass(images, nonfinite={"vrl": 3, ...})``: they are summed per layer. As a guard,
    a pass pixel that is itself NaN/Inf in any channel is zeroed (all three channels) before
    accumulation and counted per layer, so such values never reach the mean. Both counts are
    reported by :meth:`stats` for the sidecar; nothing is dropped silently.

Inspection layers
    :meth:`set_aux` stores an arbitrary named ``(H, W)`` or ``(H, W, 3)`` image (``slice_id``,
    ``clusters``, ``v_trace``, ...) without accumulation; it is written with the outputs and
    kept in the saved state.

State (``--resume``)
    :meth:`state_dict` / :meth:`Film.from_state` and :meth:`save_state` / :meth:`Film.load_state`
    (an ``.npz``, written to a temporary file and ``os.replace``-d, so an interrupted save
    leaves the previous state intact). The state holds the accumulators, ``passes``,
    ``rng_counter`` (the RNG stream index the next pass should use; :meth:`add_pass` advances it
    by one, an integrator that uses several streams per pass may set it) and a ``metadata``
    dict (JSON inside the npz) for the caller: scene hash, options, elapsed time, ...
"""

from __future__ import annotations

import io
import json

import numpy as np
from numba import njit

from .errors import VrlclError
from .imageio import BEAUTY, atomic_write_bytes, to_jsonable, write_exr

__all__ = ["Film", "DEFAULT_LAYERS", "STATE_VERSION"]

DEFAULT_LAYERS = ("direct", "vrl", "residual")
STATE_VERSION = 1
_RESERVED = {BEAUTY, "variance"}


def _check_name(name, what):
    if (not isinstance(name, str) or not name or name in _RESERVED or "/" in name
            or name.startswith(".") or name.endswith(".") or name.endswith(".variance")):
        raise ValueError(f"film: bad {what} name {name!r} (reserved: beauty, variance, "
                         "*.variance; no '/', no leading or trailing '.')")


def _luminance(img):
    """Luminance of an (..., 3) image, Mitsuba's weights (as the kernels' luminance)."""
    return img @ np.array([0.212671, 0.715160, 0.072169])


class _Welford:
    """Running mean and sum of squared deviations (M2) of (H, W, 3) float64 samples."""

    __slots__ = ("mean", "m2")

    def __init__(self, shape):
        self.mean = np.zeros(shape, np.float64)
        self.m2 = np.zeros(shape, np.float64)


@njit(cache=True, nogil=True)
def _accumulate(x, mean, m2, peak, total, inv_n):
    """One pass' sample ``x`` (H, W, 3) into a layer, in one sweep: a pixel with a NaN/Inf
    channel counts as 0 (returned: how many); Welford's update of ``mean`` and ``m2`` in
    float64; ``peak`` = max(peak, luminance); the sample added to ``total`` (H, W, 3) unless it
    is empty (the beauty's own call)."""
    bad = 0
    add = total.shape[0] > 0
    for i in range(x.shape[0]):
        for j in range(x.shape[1]):
            r, g, b = np.float64(x[i, j, 0]), np.float64(x[i, j, 1]), np.float64(x[i, j, 2])
            if not (np.isfinite(r) and np.isfinite(g) and np.isfinite(b)):
                r = g = b = 0.0
                bad += 1
            for c, v in ((0, r), (1, g), (2, b)):
                d = v - mean[i, j, c]
                mean[i, j, c] += d * inv_n
                m2[i, j, c] += (v - mean[i, j, c]) * d
                if add:
                    total[i, j, c] += v
            lum = 0.212671 * r + 0.715160 * g + 0.072169 * b
            if lum > peak[i, j]:
                peak[i, j] = lum
    return bad


class Film:
    """Per-layer running mean and variance over passes, the beauty image, and aux layers.

    ``Film(width, height, layers=("direct", "vrl", "residual"))``; pixels are (row, column)
    = (y, x) with y down, as the camera's film (u, v).
    """

    def __init__(self, width: int, height: int, layers=DEFAULT_LAYERS):
        self.width, self.height = int(width), int(height)
        if self.width <= 0 or self.height <= 0:
            raise ValueError(f"film: bad resolution {width}x{height}")
        layers = tuple(layers)
        if not layers or len(set(layers)) != len(layers):
            raise ValueError(f"film: layers must be distinct and non-empty, got {layers}")
        for name in layers:
            _check_name(name, "layer")
        self.layers = layers
        self.shape = (self.height, self.width, 3)
        self.passes = 0
        self.rng_counter = 0
        self.metadata: dict = {}
        self._acc = {name: _Welford(self.shape) for name in layers}
        self._beauty = _Welford(self.shape)
        # the largest single-pass luminance per pixel and layer (the tail statistic, issue 11)
        self._peak = {name: np.zeros(self.shape[:2]) for name in layers + (BEAUTY,)}
        self.nonfinite_samples = {name: 0 for name in layers}   # counted by the kernels
        self.nonfinite_pixels = {name: 0 for name in layers}    # caught by the film's guard
        self._aux: dict[str, np.ndarray] = {}

    # ----------------------------------------------------------------------------------------
    def _as_image(self, name, img):
        a = np.asarray(img)
        if a.shape == (self.height * self.width, 3):
            a = a.reshape(self.shape)
        if a.shape != self.shape:
            raise ValueError(f"film: layer {name!r} has shape {a.shape}, expected {self.shape} "
                             f"or {(self.height * self.width, 3)}")
        if a.dtype not in (np.float32, np.float64):
            a = a.astype(np.float64)
        return np.ascontiguousarray(a)   # read only: _accumulate converts each value

    def add_pass(self, images: dict, nonfinite: dict | None = None) -> dict:
        """Accumulate one pass: ``images`` maps every film layer to its (H, W, 3) estimate.

        ``nonfinite``: optional per-layer counts of NaN/Inf samples the kernels already
        replaced by 0. Returns the per-layer number of pixels the film itself had to zero
        in this pass because they were NaN/Inf (normally all 0).
        """
        missing = [n for n in self.layers if n not in images]
        extra = [n for n in images if n not in self._acc]
        if missing or extra:
            raise ValueError(f"film: pass layers {sorted(images)} do not match the film's "
                             f"{list(self.layers)} (missing {missing}, unknown {extra})")
        nonfinite = dict(nonfinite or {})
        bad_keys = [n for n in nonfinite if n not in self._acc]
        if bad_keys:
            raise ValueError(f"film: non-finite counts for unknown layers {bad_keys}")
        if any(int(v) < 0 for v in nonfinite.values()):
            raise ValueError("film: negative non-finite count")

        samples = {name: self._as_image(name, images[name]) for name in self.layers}

        # Validation done: now mutate (one compiled sweep per layer, then the beauty).
        self.passes += 1
        inv_n = 1.0 / self.passes
        beauty = np.zeros(self.shape, np.float64)
        guarded = {}
        for name in self.layers:
            acc = self._acc[name]
            guarded[name] = int(_accumulate(samples[name], acc.mean, acc.m2, self._peak[name],
                                            beauty, inv_n))
            self.nonfinite_pixels[name] += guarded[name]
            self.nonfinite_samples[name] += int(nonfinite.get(name, 0))
        _accumulate(beauty, self._beauty.mean, self._beauty.m2, self._peak[BEAUTY],
                    np.zeros((0, 0, 3)), inv_n)
        self.rng_counter += 1
        return guarded

    # ----------------------------------------------------------------------------------------
    def _get(self, layer):
        if layer == BEAUTY:
            return self._beauty
        try:
            return self._acc[layer]
        except KeyError:
            raise KeyError(f"film: no layer {layer!r} (have {BEAUTY}, "
                           f"{', '.join(self.layers)})") from None

    @property
    def has_variance(self) -> bool:
        """True once there are 2 passes, the fewest that define a sample variance."""
        return self.passes >= 2

    def mean(self, layer: str = BEAUTY) -> np.ndarray:
        """Running mean of ``layer`` (or ``"beauty"``), float64 (H, W, 3)."""
        return self._get(layer).mean.copy()

    def beauty(self) -> np.ndarray:
        """The beauty image: running mean of the per-pass sum of all layers."""
        return self.mean(BEAUTY)

    def variance(self, layer: str = BEAUTY) -> np.ndarray:
        """Unbiased per-pixel variance of the per-pass samples; zeros before 2 passes."""
        acc = self._get(layer)
        if self.passes < 2:
            return np.zeros(self.shape, np.float64)
        return acc.m2 / (self.passes - 1)

    def variance_of_mean(self, layer: str = BEAUTY) -> np.ndarray:
        """Variance of the current mean estimate, ``variance / passes``; zeros before 2 passes."""
        if self.passes < 2:
            self._get(layer)
            return np.zeros(self.shape, np.float64)
        return self.variance(layer) / self.passes

    # ----------------------------------------------------------------------------------------
    def set_aux(self, name: str, array):
        """Store an inspection image (H, W) or (H, W, 3) under ``name``; not accumulated."""
        _check_name(name, "aux layer")
        if name in self._acc:
            raise ValueError(f"film: aux name {name!r} is an accumulated layer")
        a = np.asarray(array)
        if a.shape[:2] != (self.height, self.width) or a.ndim not in (2, 3) or (
                a.ndim == 3 and a.shape[2] not in (1, 3)):
            raise ValueError(f"film: aux {name!r} has shape {a.shape}, expected "
                             f"{(self.height, self.width)} or {self.shape}")
        if a.ndim == 3 and a.shape[2] == 1:
            a = a[..., 0]
        self._aux[name] = np.array(a, copy=True)

    def aux(self, name: str) -> np.ndarray:
        return self._aux[name].copy()

    @property
    def aux_names(self) -> tuple:
        return tuple(self._aux)

    # ----------------------------------------------------------------------------------------
    def exr_layers(self, variance: bool = True, layers: bool = True, aux: bool = True) -> dict:
        """The dict for :func:`vrlcl.imageio.write_exr`: ``beauty``, ``variance`` (of the
        beauty's mean), each layer and ``<layer>.variance`` (of its mean), and the aux images."""
        out = {BEAUTY: self.beauty()}
        if variance:
            out["variance"] = self.variance_of_mean(BEAUTY)
        if layers:
            for name in self.layers:
                out[name] = self.mean(name)
                if variance:
                    out[name + ".variance"] = self.variance_of_mean(name)
        if aux:
            for name, a in self._aux.items():
                out[name] = a
        return out

    def write_exr(self, path, variance: bool = True, layers: bool = True, aux: bool = True,
                  metadata: dict | None = None):
        """Write :meth:`exr_layers` to ``path`` (float32 OpenEXR); passes go in the header."""
        meta = {"vrlcl.passes": str(self.passes)}
        meta.update(metadata or {})
        write_exr(path, self.exr_layers(variance, layers, aux), metadata=meta)

    def stats(self) -> dict:
        """Plain-type summary for the JSON sidecar."""
        return {
            "width": self.width,
            "height": self.height,
            "layers": list(self.layers),
            "passes": self.passes,
            "rng_counter": self.rng_counter,
            "nonfinite": {
                name: {"kernel_samples": self.nonfinite_samples[name],
                       "film_pixels": self.nonfinite_pixels[name]}
                for name in self.layers},
            "nonfinite_total": (sum(self.nonfinite_samples.values())
                                + sum(self.nonfinite_pixels.values())),
        }

    def tail(self) -> dict:
        """Heavy tails, per layer and for the beauty (issue 11), from the largest single-pass
        luminance of every pixel: ``peak_over_image_mean``, the largest of them over the layer's
        mean luminance over the image (fireflies give hundreds); ``pixel_ratio_p999``, the 99.9th
        percentile over the pixels at least a tenth as bright as the image mean of their peak
        over their own mean (1 for a pixel that never changes, the pass count for one that a
        single pass lit: a pixel whose error estimate is not to be trusted)."""
        out = {"passes": self.passes}
        for name in self.layers + (BEAUTY,):
            mean = _luminance(self._get(name).mean)
            image = float(mean.mean())
            ok = mean >= 0.1 * image
            if image <= 0 or not ok.any():
                out[name] = {"peak_over_image_mean": 0.0, "pixel_ratio_p999": 0.0}
                continue
            peak = self._peak[name]
            out[name] = {"peak_over_image_mean": float(peak.max() / image),
                         "pixel_ratio_p999": float(np.quantile(peak[ok] / mean[ok], 0.999))}
        return out

    # ----------------------------------------------------------------------------------------
    def state_dict(self) -> dict:
        """Everything needed to continue the render: name -> numpy array (npz-ready)."""
        st = {
            "version": np.int64(STATE_VERSION),
            "width": np.int64(self.width),
            "height": np.int64(self.height),
            "layers": np.array(self.layers, dtype=np.str_),
            "passes": np.int64(self.passes),
            "rng_counter": np.int64(self.rng_counter),
            "metadata": np.array(json.dumps(to_jsonable(self.metadata), allow_nan=False)),
            "beauty/mean": self._beauty.mean.copy(),
            "beauty/m2": self._beauty.m2.copy(),
            "beauty/peak": self._peak[BEAUTY].copy(),
            "aux_names": np.array(list(self._aux), dtype=np.str_),
        }
        for name in self.layers:
            st[f"layer/{name}/mean"] = self._acc[name].mean.copy()
            st[f"layer/{name}/m2"] = self._acc[name].m2.copy()
            st[f"layer/{name}/peak"] = self._peak[name].copy()
            st[f"layer/{name}/nonfinite_samples"] = np.int64(self.nonfinite_samples[name])
            st[f"layer/{name}/nonfinite_pixels"] = np.int64(self.nonfinite_pixels[name])
        for name, a in self._aux.items():
            st[f"aux/{name}"] = a.copy()
        return st

    @classmethod
    def from_state(cls, state) -> "Film":
        """Rebuild a film from :meth:`state_dict` output (a dict or a loaded ``NpzFile``)."""
        try:
            version = int(state["version"])
            if version != STATE_VERSION:
                raise ValueError(f"state version {version}, this vrlcl reads {STATE_VERSION}")
            layers = tuple(str(s) for s in np.asarray(state["layers"]).reshape(-1))
            film = cls(int(state["width"]), int(state["height"]), layers)
            film.passes = int(state["passes"])
            film.rng_counter = int(state["rng_counter"])
            film.metadata = json.loads(str(np.asarray(state["metadata"])[()]))

            def arr(key):
                a = np.asarray(state[key], dtype=np.float64)
                if a.shape != film.shape:
                    raise ValueError(f"{key} has shape {a.shape}, expected {film.shape}")
                return a.copy()

            film._beauty.mean, film._beauty.m2 = arr("beauty/mean"), arr("beauty/m2")

            def peak(key, mean):     # states written before the tail statistic: the mean bounds it
                if key in state:
                    a = np.asarray(state[key], dtype=np.float64)
                    if a.shape != film.shape[:2]:
                        raise ValueError(f"{key} has shape {a.shape}, expected {film.shape[:2]}")
                    return a.copy()
                return _luminance(mean)

            film._peak[BEAUTY] = peak("beauty/peak", film._beauty.mean)
            for name in layers:
                acc = film._acc[name]
                acc.mean, acc.m2 = arr(f"layer/{name}/mean"), arr(f"layer/{name}/m2")
                film._peak[name] = peak(f"layer/{name}/peak", acc.mean)
                film.nonfinite_samples[name] = int(state[f"layer/{name}/nonfinite_samples"])
                film.nonfinite_pixels[name] = int(state[f"layer/{name}/nonfinite_pixels"])
            for name in np.asarray(state["aux_names"]).reshape(-1):
                film.set_aux(str(name), np.asarray(state[f"aux/{name}"]))
        except KeyError as e:
            raise ValueError(f"render state is missing {e}") from None
        if film.passes < 0 or film.rng_counter < 0:
            raise ValueError("render state has a negative pass count")
        return film

    def save_state(self, path):
        """Save :meth:`state_dict` as an uncompressed npz, atomically (temp file + os.replace).

        ``path`` is used as given (numpy's automatic ``.npz`` suffix does not apply)."""
        buf = io.BytesIO()
        np.savez(buf, **self.state_dict())
        atomic_write_bytes(path, buf.getvalue())

    @classmethod
    def load_state(cls, path) -> "Film":
        """Load a state saved by :meth:`save_state`; a missing, corrupt or incompatible file
        raises :class:`vrlcl.errors.VrlclError` naming it."""
        try:
            with np.load(path, allow_pickle=False) as npz:
                return cls.from_state(npz)
        except FileNotFoundError:
            raise VrlclError("render state not found", file=path) from None
        except VrlclError:
            raise
        except Exception as e:   # zipfile.BadZipFile, ValueError, OSError, ...
            raise VrlclError(f"cannot read render state: {e}", file=path) from None

    def __repr__(self):
        return (f"Film({self.width}x{self.height}, layers={self.layers}, passes={self.passes}, "
                f"aux={list(self._aux)})")
