"""Samples per layer and pass (issue 12): spend each pass where the error is, reproducibly.

The beauty is the sum of layer estimates (ALGORITHM.md A.3): E + D (``direct``), V (``vrl``) and
R (``residual``). With ``n`` samples per pixel (direct: each a camera ray of its own with its light
sample, vrlcl/direct.py; residual: paths), a layer's pass image has a variance, mean over pixels
and channels, of at most

    var_i(n) = b_i / n

(b_i / n exactly for independent samples; a pass' samples of a pixel are stratified,
kernels/common/qmc.h, which lowers it further where a pixel's noise is an edge or a penumbra,
so for n > 1 the model overstates a layer's variance and the value of more samples; on sky-fog
and disk-fog, the 64 direct samples it chose measured as good as the best fixed count, within
the 10 % that repeated runs differ by, BENCHMARKS.md)

and costs ``r_i · n`` ray queries, counted on the device (the kernels' counts[2]). The VRL layer
and the shared eye pass are fixed per pass: variance v_0, cost c_0 rays, their pairs counted as
PAIR_COST rays each (the pair math next to a ray query; CONVENTIONS.md's rates). The image's MSE
after a fixed budget is then proportional to

    (v_0 + Σ b_i / n_i) · (c_0 + Σ r_i n_i),

and the renderer picks the counts in {1, 2, 4, …, MAX_SAMPLES} that minimise it.

**When.** Before the first pass, the renderer renders ``calibration_passes(P)`` pilot passes at
the defaults (1 direct sample, 4 residual paths), keyed apart from the render's passes and left
out of the film; b_i is their between-pass variance times the count, r_i and c_0 their mean ray
counts. The counts chosen from them are kept for the whole render, so every pass of the film has
the same variance and the film's equal weights are the right ones. They never fall below the
defaults: a few passes underestimate a heavy-tailed layer's variance (the brain's residual,
caustics), and that error can only argue for fewer samples, which the floor refuses. Nor do they
make a pass cost more than MAX_COST_RATIO times a default pass, so that passes stay short enough
for a progressive preview and for ``--time``.

**Reproducible.** Variances and ray counts are functions of the seeded pilot passes alone, not of
the clock, so a render with the same seed chooses the same counts on any machine; a cluster's
workers get the choice with the render's plan (workers.py).

**Unbiased.** The counts are fixed before the first pass of the film, so every pass is an
unbiased estimate and the film's mean stays unbiased.

A layer given a fixed count (``--residual-samples 32``) keeps it, and counts as fixed cost.
"""
import numpy as np

CALIBRATION_PIXEL_PASSES = 1 << 17    # pilot pixel-passes: 8 passes at 128², 2 at 256²
MAX_SAMPLES = 64
CHOICES = tuple(2 ** i for i in range(MAX_SAMPLES.bit_length()))     # 1, 2, 4 … MAX_SAMPLES
DEFAULTS = {"direct": 1, "residual": 4}          # the calibration counts, and the floor
PAIR_COST = 0.1                     # one pair evaluation's cost in ray queries
MAX_COST_RATIO = 8.0                # a pass costs at most this × a pass at the defaults


def calibration_passes(pixels):
    """Pilot passes for a film of ``pixels`` pixels: 2 … 8, about 2^17 pixel-passes."""
    return int(min(8, max(2, -(-CALIBRATION_PIXEL_PASSES // max(int(pixels), 1)))))


def best_counts(models, v_fixed, c_fixed, floor=None, max_cost=None, choices=CHOICES):
    """{layer: n} over ``choices`` (at least ``floor[layer]``, total cost at most ``max_cost``)
    minimising (v_fixed + Σ b / n)(c_fixed + Σ r n), for ``models`` = {layer: (b, r)}; of equal
    products, the cheapest."""
    names = list(models)
    floor = floor or {}
    n = np.asarray(choices, np.float64)
    grids = np.meshgrid(*([n] * len(names)), indexing="ij")
    var = v_fixed + sum(models[k][0] / g for k, g in zip(names, grids))
    cost = c_fixed + sum(models[k][1] * g for k, g in zip(names, grids))
    allowed = np.ones(var.shape, bool)
    for k, g in zip(names, grids):
        allowed &= g >= floor.get(k, 1)
    if max_cost is not None:
        allowed &= cost <= max_cost * (1 + 1e-12)
    if not allowed.any():                       # the floor alone costs more: take the floor
        return {k: int(floor.get(k, 1)) for k in names}
    prod = np.where(allowed, var * cost, np.inf)
    best = np.flatnonzero(prod == prod.min())
    i = best[np.argmin(cost.ravel()[best])]
    idx = np.unravel_index(i, var.shape)
    return {k: int(n[j]) for k, j in zip(names, idx)}


class _Sums:
    """Running per-pixel sums of one layer's pilot pass images."""

    def __init__(self):
        self.n, self.s1, self.s2 = 0, 0.0, 0.0

    def add(self, img):
        img = np.asarray(img, np.float64)
        self.n += 1
        self.s1 = self.s1 + img
        self.s2 = self.s2 + img * img

    def variance(self):
        """Unbiased variance between the passes, mean over pixels and channels."""
        m = self.s1 / self.n
        return float(np.mean(np.maximum(self.s2 - self.n * m * m, 0.0)) / (self.n - 1))


class SampleAllocator:
    """The direct and residual sample counts of a render's passes (see the module doc).

    ``requested``: {layer: int or "auto"} for the layers the render has. ``counts()`` gives the
    counts of every pass: the defaults for "auto" layers until :meth:`calibrate` has chosen.
    ``calibrate(pilots)`` takes the pilot passes, each (per-layer images, the counts used, ray
    queries per layer with ``fixed`` for the eye pass and the VRL layer)."""

    def __init__(self, requested):
        self.requested = dict(requested)
        self.auto = [k for k, v in self.requested.items() if v == "auto"]
        self.fixed = {k: int(v) for k, v in self.requested.items() if v != "auto"}
        self.chosen = None               # counts chosen by the calibration
        self.model = None                # what the choice was made from
        self.pilot_passes = 0

    def restore(self, chosen):
        """Take the counts chosen elsewhere (a resumed render's, a cluster's plan)."""
        if chosen:
            self.chosen = {k: int(v) for k, v in chosen.items() if k in self.auto}

    def counts(self):
        out = {k: (self.chosen or DEFAULTS)[k] for k in self.auto}
        out.update(self.fixed)
        return out

    def calibrate(self, pilots):
        """Choose the auto layers' counts from the pilot passes (at least two)."""
        sums, rays = {}, {}
        for images, counts, queries in pilots:
            for name, img in images.items():
                sums.setdefault(name, _Sums()).add(img)
            for name, r in queries.items():
                rays[name] = rays.get(name, 0.0) + float(r) / len(pilots)
        counts = pilots[-1][1]
        var = {k: s.variance() for k, s in sums.items()}
        models = {k: (var.get(k, 0.0) * counts[k], rays.get(k, 0.0) / counts[k]) for k in self.auto}
        v_fixed = sum(v for k, v in var.items() if k not in self.auto)
        c_fixed = sum(r for k, r in rays.items() if k not in self.auto)
        default_cost = c_fixed + sum(r * counts[k] for k, (b, r) in models.items())
        self.chosen = best_counts(models, v_fixed, c_fixed, floor=DEFAULTS,
                                  max_cost=MAX_COST_RATIO * default_cost)
        self.pilot_passes = len(pilots)
        self.model = {"per_sample": {k: {"variance": b, "rays": r} for k, (b, r) in models.items()},
                      "fixed": {"variance": v_fixed, "rays": c_fixed}}

    def report(self):
        """The sidecar's ``samples``: what was requested, the counts of every pass and, for
        "auto", the pilot passes and the model the choice came from."""
        out = {"requested": self.requested, "per_pass": self.counts()}
        if self.auto:
            out.update(chosen=self.chosen, pilot_passes=self.pilot_passes, model=self.model)
        return out
