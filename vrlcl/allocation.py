"""Samples per layer and pass (issue 12): spend each pass where the error is.

The beauty is the sum of independent layer estimates (ALGORITHM.md A.3): E + D (``direct``), V
(``vrl``) and R (``residual``). With ``n`` samples per pixel (direct: each a camera ray of its
own with its light sample, vrlcl/direct.py; residual: paths), a layer's pass image has a
variance, mean over pixels,

    var_i(n) = a_i + b_i / n

(``a_i``: the part common to all n samples of a pass, about 0 where they are independent, as
both layers' are; ``b_i``: the part that more samples average away) and costs
``t_i(n) = t0_i + c_i · n`` device seconds. The VRL layer, the eye pass and the film are fixed
per pass. The image's MSE after time T is
V(n) · C(n) / T with V = v_vrl + Σ var_i(n_i) and C = c_fixed + Σ t_i(n_i), so the renderer
chooses, before every pass, the counts in {1, 2, 4, …, MAX_SAMPLES} that minimise V · C (of
those within TIE of the minimum, the cheapest).

Measuring a and b needs two sample counts: the first CALIBRATION passes alternate between the
fixed defaults (1 direct sample, 4 residual paths) and twice as many (never fewer: a heavy-tailed
layer, caustics, stays sampled while it is measured). Every
count a render uses keeps its own per-pixel running sums, so var_i(n) is the unbiased variance
between the passes of that count; a, b (≥ 0) and t0, c (≥ 0) are least-squares fits over the
counts used, weighted by their passes.

Unbiased: a pass' layer image is an unbiased estimate whatever its count, and the counts of pass k
depend only on passes before k, so the film's average over passes stays unbiased (and so does
the film's variance of the mean, Σ(x_p − x̄)²/(P(P−1)), for independent passes of unequal
variance). A layer given a fixed count (``--residual-samples 32``) keeps it.

Measured (BENCHMARKS.md): it wins where a cheap layer is noisy (the box: 4 direct samples, 1.25×
in wall × variance) and loses where the residual is heavy-tailed (the brain, 0.76×): a few passes
underestimate a heavy tail's variance, so the fit makes its samples look cheaper to drop than they
are. That is why "auto" is not the default.
"""
import numpy as np

CALIBRATION = 8                     # passes alternating between the two calibration counts
TIE = 0.05                          # counts within 5 % of the lowest predicted V·C: the cheapest
MAX_SAMPLES = 64
CHOICES = tuple(2 ** i for i in range(7))        # 1 … 64
START = {"direct": (1, 2), "residual": (4, 8)}   # calibration counts, alternating


class _Group:
    """Running per-pixel sums of the pass images of one sample count."""

    def __init__(self, shape):
        self.n = 0
        self.s1 = np.zeros(shape)
        self.s2 = np.zeros(shape)
        self.seconds = []

    def add(self, img, seconds):
        self.n += 1
        self.s1 += img
        self.s2 += img * img
        if seconds is not None:
            self.seconds.append(seconds)

    def variance(self):
        """Unbiased variance between this count's passes, mean over pixels and channels."""
        m = self.s1 / self.n
        return float(np.mean(np.maximum(self.s2 - self.n * m * m, 0.0)) / (self.n - 1))


def _fit_nonneg(x, y, w):
    """(p, q) ≥ 0 minimising Σ w (y − p − q x)²."""
    x, y, w = (np.asarray(v, np.float64) for v in (x, y, w))
    best = None
    for fix in (None, "p", "q"):
        if fix is None and len(set(x)) < 2:
            continue
        if fix is None:
            A = np.stack([np.ones_like(x), x], 1) * np.sqrt(w)[:, None]
            p, q = np.linalg.lstsq(A, y * np.sqrt(w), rcond=None)[0]
        elif fix == "p":
            p, q = 0.0, float(np.sum(w * x * y) / max(np.sum(w * x * x), 1e-300))
        else:
            p, q = float(np.sum(w * y) / np.sum(w)), 0.0
        if p < 0 or q < 0:
            continue
        err = float(np.sum(w * (y - p - q * x) ** 2))
        if best is None or err < best[0]:
            best = (err, float(p), float(q))
    return (best[1], best[2]) if best else (0.0, 0.0)


class LayerModel:
    """var(n) = a + b/n and t(n) = t0 + c·n of one layer, from its passes grouped by count."""

    def __init__(self):
        self.groups = {}

    def add(self, img, n, seconds):
        img = np.asarray(img, np.float64)
        self.groups.setdefault(int(n), _Group(img.shape)).add(img, seconds)

    def fit(self):
        """(a, b, t0, c), or None until two counts have two passes each."""
        g = {n: gr for n, gr in self.groups.items() if gr.n >= 2}
        if len(g) < 2:
            return None
        ns = sorted(g)
        a, b = _fit_nonneg([1.0 / n for n in ns], [g[n].variance() for n in ns],
                           [g[n].n - 1 for n in ns])
        tn = [n for n in ns if g[n].seconds]
        t0, c = _fit_nonneg(tn, [np.median(g[n].seconds) for n in tn], [len(g[n].seconds) for n in tn])
        return a, b, t0, c

    def measured(self):
        """(variance, median seconds) of one pass at the most used count, or None (for the VRL
        layer and a fixed-count layer)."""
        n = max(self.groups, key=lambda k: self.groups[k].n)
        g = self.groups[n]
        if g.n < 2:
            return None
        return g.variance(), float(np.median(g.seconds)) if g.seconds else 0.0


def best_counts(models, v_fixed, c_fixed, choices=CHOICES, tie=TIE):
    """{layer: n} over ``choices`` minimising (v_fixed + Σ a + b/n)(c_fixed + Σ t0 + c n), for
    ``models`` = {layer: (a, b, t0, c)}; of the counts within ``tie`` of the lowest product, the
    cheapest (the product is flat near its minimum, and the fits are noisy: fewer samples cost
    less time for about the same error)."""
    names = list(models)
    n = np.asarray(choices, np.float64)
    grids = np.meshgrid(*([n] * len(names)), indexing="ij")
    var = v_fixed + sum(models[k][0] + models[k][1] / g for k, g in zip(names, grids))
    cost = c_fixed + sum(models[k][2] + models[k][3] * g for k, g in zip(names, grids))
    prod = var * cost
    near = prod <= (1.0 + tie) * prod.min()
    idx = np.unravel_index(np.argmin(np.where(near, cost, np.inf)), var.shape)
    return {k: int(n[i]) for k, i in zip(names, idx)}


class SampleAllocator:
    """Chooses the direct and residual sample counts of each pass (see the module doc).

    ``requested``: {layer: int or "auto"} for the layers the render has. ``counts()`` gives the
    counts of the next pass; ``record(images, counts, seconds, wall)`` takes a rendered pass (its
    per-layer images, the counts it used, its stage seconds and its wall time)."""

    def __init__(self, requested):
        self.requested = dict(requested)
        self.auto = [k for k, v in self.requested.items() if v == "auto"]
        self.fixed = {k: int(v) for k, v in self.requested.items() if v != "auto"}
        self.models = {k: LayerModel() for k in ("direct", "vrl", "residual")}
        self.fixed_seconds = []
        self.chosen = None               # counts chosen after the calibration
        self.history = []                # (first pass, counts) whenever the counts change
        self._last = None

    def restore(self, chosen):
        """Continue a resumed render with the counts it had chosen (its passes' images are not
        kept, so the models start again from this process' passes)."""
        if chosen:
            self.chosen = {k: int(v) for k, v in chosen.items() if k in self.auto}

    def counts(self, index=None):
        """The counts of the next pass, or of pass ``index`` when passes are handed out before
        the earlier ones are recorded (workers.py); either way they depend only on recorded
        passes, so every pass stays unbiased."""
        p = len(self.fixed_seconds) if index is None else int(index)
        if self.chosen is None:
            out = {k: START[k][p % 2] for k in self.auto}
        else:
            out = dict(self.chosen)
        out.update(self.fixed)
        if out != self._last:
            self.history.append((p, dict(out)))
            self._last = dict(out)
        return out

    def record(self, images, counts, seconds, wall):
        if not self.auto:               # fixed counts (the default): nothing to measure
            return
        layer_seconds = 0.0
        for name, img in images.items():
            t = seconds.get(name) if name in counts else None
            self.models[name].add(img, counts.get(name, 1), t)
            layer_seconds += t or 0.0
        self.fixed_seconds.append(max(wall - layer_seconds, 0.0))
        if len(self.fixed_seconds) < CALIBRATION:
            return
        fits = {k: self.models[k].fit() for k in self.auto}
        fixed = [self.models[k].measured() for k in ["vrl"] + list(self.fixed)
                 if self.models[k].groups]
        if any(f is None for f in fits.values()) or any(m is None for m in fixed):
            return
        v_fixed = sum(m[0] for m in fixed)
        c_fixed = float(np.median(self.fixed_seconds)) + sum(m[1] for m in fixed)
        self.chosen = best_counts(fits, v_fixed, c_fixed)

    def report(self):
        """The sidecar's ``samples``: what was requested, the counts of the last pass, when they
        changed, and the fitted models."""
        out = {"requested": self.requested, "per_pass": self._last,
               "changes": [{"from_pass": p, "counts": c} for p, c in self.history],
               "calibration_passes": CALIBRATION if self.auto else 0}
        for name, m in self.models.items():
            f = m.fit() if name in self.auto else None
            if f is not None:
                out.setdefault("model", {})[name] = {"a": f[0], "b": f[1], "t0": f[2], "c": f[3]}
            elif m.groups and m.measured() is not None:
                out.setdefault("measured", {})[name] = dict(zip(("variance", "seconds"), m.measured()))
        out["fixed_seconds"] = float(np.median(self.fixed_seconds)) if self.fixed_seconds else None
        return out
