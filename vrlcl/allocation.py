"""Samples per layer and pass (issue 12): spend each pass where the error is, reproducibly.

The beauty is the sum of layer estimates (ALGORITHM.md A.3): E + D (``direct``), V (``vrl``) and
R (``residual``). With ``n`` samples per pixel (direct: each a camera ray of its own with its light
sample, vrlcl/direct.py; residual: paths), a layer's pass image has a variance, mean over pixels
and channels, of at most

    var_i(n) = b_i / n

(b_i / n exactly for independent samples; a pass' samples of a pixel are stratified,
kernels/common/qmc.h, which lowers it further where a pixel's noise is an edge or a penumbra:
the second round below measures by how much)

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
make a pass cost more than MAX_COST_RATIO times a default pass or MAX_PASS_QUERIES ray queries,
whichever is more, so that passes stay short enough for a progressive preview and for ``--time``
(2^22 queries are about half a second on the 2 cores of BENCHMARKS.md), while a small film's
passes, whose fixed costs are a few milliseconds, may still take the 64–256 samples that pay
there.

**A second round where the first moved.** b / n and r · n are measured at the defaults only, and
both are wrong away from them, and both errors favour the direct layer:
- a pass' samples of a pixel are stratified, so the direct layer's variance falls faster than
  1/n: on disk-fog, 4.1e-4 / 1.5e-4 / 4.1e-5 at n = 16 / 32 / 64, an exponent of 1.5–1.9;
- its first sample lies on the shared eye chain, the others trace camera rays of their own, so
  a further sample costs 2–3 × the first (disk-fog: 1507 rays at n = 1, 4146 a sample at 64).
So where the first round changed a layer's count, the renderer renders as many pilot passes
again at the counts it chose, and the layer is modelled through both measurements (n_0, v_0,
q_0) and (n_1, v_1, q_1):

    var(n) = v_1 (n_1 / n)^p between them, p = ln(v_0 / v_1) / ln(n_1 / n_0) clamped to
             [1, P_MAX], and v_1 n_1 / n beyond n_1 (independent samples' rate: nothing was
             measured there, so no more is promised);
    cost(n) = q_0 + (q_1 − q_0)(n − n_0) / (n_1 − n_0), the line through both.

The fixed layers' variance (the VRL layer's, which the counts do not change) is pooled over both
rounds: it is often heavy-tailed, and one round of 8 passes gave rough-fog's VRL layer 0.048 where
three others gave 0.002–0.005. The choice from this model is final. Measured side by side
(BENCHMARKS.md): the first round alone gave disk-fog 64 direct and 8 residual samples, whose
variance × time is 1.8 × that of 64 and 32.

**Reproducible.** Variances and ray counts are functions of the seeded pilot passes alone, not of
the clock, so a render with the same seed chooses the same counts on any machine; a cluster's
workers get the choice with the render's plan (workers.py).

**Unbiased.** The counts are fixed before the first pass of the film, so every pass is an
unbiased estimate and the film's mean stays unbiased.

A layer given a fixed count (``--residual-samples 32``) keeps it, and counts as fixed cost.
"""
import numpy as np

CALIBRATION_PIXEL_PASSES = 1 << 17    # pilot pixel-passes: 8 passes at 128², 2 at 256²
MAX_SAMPLES = 256
CHOICES = tuple(2 ** i for i in range(MAX_SAMPLES.bit_length()))     # 1, 2, 4 … MAX_SAMPLES
DEFAULTS = {"direct": 1, "residual": 4}          # the calibration counts, and the floor
PAIR_COST = 0.1                     # one pair evaluation's cost in ray queries
MAX_COST_RATIO = 8.0                # a pass costs at most this × a pass at the defaults,
MAX_PASS_QUERIES = float(1 << 22)   # or this many ray queries, whichever is more
P_MAX = 2.0                         # the variance exponent of two measurements, at most this


def calibration_passes(pixels):
    """Pilot passes for a film of ``pixels`` pixels: 2 … 8, about 2^17 pixel-passes."""
    return int(min(8, max(2, -(-CALIBRATION_PIXEL_PASSES // max(int(pixels), 1)))))


def best_counts(models, v_fixed, c_fixed, floor=None, max_cost=None, choices=CHOICES):
    """{layer: n} over ``choices`` (at least ``floor[layer]``, total cost at most ``max_cost``)
    minimising (v_fixed + Σ var_k(n_k))(c_fixed + Σ cost_k(n_k)); of equal products, the
    cheapest. ``models`` = {layer: (b, r)}, var = b / n and cost = r n, or {layer: (var, cost)},
    arrays over ``choices`` (:func:`two_point_model`)."""
    names = list(models)
    floor = floor or {}
    n = np.asarray(choices, np.float64)
    tables = {}
    for k in names:
        a, b = models[k]
        tables[k] = ((np.asarray(a, np.float64), np.asarray(b, np.float64)) if np.ndim(a)
                     else (a / n, b * n))
    idx = np.meshgrid(*([np.arange(n.size)] * len(names)), indexing="ij")
    grids = [n[i] for i in idx]
    var = v_fixed + sum(tables[k][0][i] for k, i in zip(names, idx))
    cost = c_fixed + sum(tables[k][1][i] for k, i in zip(names, idx))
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


def pass_cost_cap(default_cost):
    """The most ray queries a pass may cost, given a pass' cost at the default counts."""
    return max(MAX_COST_RATIO * default_cost, MAX_PASS_QUERIES)


def two_point_model(n0, v0, q0, n1, v1, q1, choices=CHOICES):
    """A layer's pass variance and cost over ``choices`` from two pilot rounds at n0 < n1 samples
    (pass variances v0, v1; ray queries q0, q1): see the module doc. Returns (var, cost, p)."""
    n = np.asarray(choices, np.float64)
    p = 1.0
    if v0 > 0 and v1 > 0:
        p = float(np.clip(np.log(v0 / v1) / np.log(n1 / n0), 1.0, P_MAX))
    if v1 > 0:
        var = np.where(n <= n1, v1 * (n1 / n) ** p, v1 * n1 / n)
    else:                               # nothing left to average away at n1
        var = np.where(n < n1, v0 * (n0 / n), 0.0)
    slope = max((q1 - q0) / (n1 - n0), 0.0)
    cost = np.maximum(q0 + slope * (n - n0), 0.0)
    return var, cost, p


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
        self.rounds = []                 # (counts, pass variances, rays, passes) per pilot round
        self._cap = None                 # the cost cap of a pass (pass_cost_cap)

    def restore(self, chosen):
        """Take the counts chosen elsewhere (a resumed render's, a cluster's plan)."""
        if chosen:
            self.chosen = {k: int(v) for k, v in chosen.items() if k in self.auto}

    def counts(self):
        out = {k: (self.chosen or DEFAULTS)[k] for k in self.auto}
        out.update(self.fixed)
        return out

    def _measure(self, pilots):
        """(counts, {layer: pass variance}, {layer: mean ray queries}, passes) of one round."""
        sums, rays = {}, {}
        for images, counts, queries in pilots:
            for name, img in images.items():
                sums.setdefault(name, _Sums()).add(img)
            for name, r in queries.items():
                rays[name] = rays.get(name, 0.0) + float(r) / len(pilots)
        return dict(pilots[-1][1]), {k: s.variance() for k, s in sums.items()}, rays, len(pilots)

    def calibrate(self, pilots):
        """Choose the auto layers' counts from the pilot passes at the defaults (at least two)."""
        counts, var, rays, n = self._measure(pilots)
        models = {k: (var.get(k, 0.0) * counts[k], rays.get(k, 0.0) / counts[k]) for k in self.auto}
        v_fixed = sum(v for k, v in var.items() if k not in self.auto)
        c_fixed = sum(r for k, r in rays.items() if k not in self.auto)
        self._cap = pass_cost_cap(c_fixed + sum(r * counts[k] for k, (b, r) in models.items()))
        self.chosen = best_counts(models, v_fixed, c_fixed, floor=DEFAULTS, max_cost=self._cap)
        self.pilot_passes = n
        self.rounds = [(counts, var, rays, n)]
        self.model = {"per_sample": {k: {"variance": b, "rays": r} for k, (b, r) in models.items()},
                      "fixed": {"variance": v_fixed, "rays": c_fixed},
                      "rounds": [self._round_report(counts, var, rays, n)]}

    def second_round(self):
        """True where the first round changed an auto layer's count: the renderer then renders
        pilot passes at the chosen counts for :meth:`recalibrate`."""
        return (self.chosen is not None and len(self.rounds) == 1
                and any(self.chosen[k] != self.rounds[0][0][k] for k in self.auto))

    def recalibrate(self, pilots):
        """The final choice from the first round and ``pilots``, passes at the first round's
        choice: each changed layer modelled through both measurements (module doc)."""
        (c0, var0, rays0, n0), (c1, var1, rays1, n1) = self.rounds[0], self._measure(pilots)
        self.model["first_choice"] = dict(self.chosen)

        def pooled_var(k):              # both rounds' pass variances, by degrees of freedom
            return ((n0 - 1) * var0.get(k, 0.0) + (n1 - 1) * var1.get(k, 0.0)) / (n0 + n1 - 2)

        def mean_rays(k):
            return 0.5 * (rays0.get(k, 0.0) + rays1.get(k, 0.0))
        models, exponents = {}, {}
        for k in self.auto:
            if c1[k] == c0[k]:          # unchanged: the first model, both rounds pooled
                models[k] = (pooled_var(k) * c0[k], mean_rays(k) / c0[k])
            else:
                var, cost, exponents[k] = two_point_model(c0[k], var0.get(k, 0.0), rays0.get(k, 0.0),
                                                          c1[k], var1.get(k, 0.0), rays1.get(k, 0.0))
                models[k] = (var, cost)
        v_fixed = sum(pooled_var(k) for k in set(var0) | set(var1) if k not in self.auto)
        c_fixed = sum(mean_rays(k) for k in set(rays0) | set(rays1) if k not in self.auto)
        self.chosen = best_counts(models, v_fixed, c_fixed, floor=DEFAULTS, max_cost=self._cap)
        self.pilot_passes = n0 + n1
        self.rounds.append((c1, var1, rays1, n1))
        self.model["fixed"] = {"variance": v_fixed, "rays": c_fixed}
        self.model["exponent"] = exponents
        self.model["rounds"].append(self._round_report(c1, var1, rays1, n1))

    @staticmethod
    def _round_report(counts, var, rays, n):
        return {"counts": dict(counts), "passes": n, "pass_variance": dict(var), "rays": dict(rays)}

    def report(self):
        """The sidecar's ``samples``: what was requested, the counts of every pass and, for
        "auto", the pilot passes and the model the choice came from."""
        out = {"requested": self.requested, "per_pass": self.counts()}
        if self.auto:
            out.update(chosen=self.chosen, pilot_passes=self.pilot_passes, model=self.model)
        return out
