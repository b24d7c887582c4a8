"""The per-pass pipeline: light tracing → eye pass → sample matrix → clustering → gather → film.

:class:`Renderer` is the Python API that the CLI, the notebooks and the benchmarks drive::

    import vrlcl
    scene = vrlcl.load_scene("scenes/cornell-fog.xml", {"res": "128"})
    r = vrlcl.Renderer(scene, method="adaptive", vrls=300, seed=1)
    r.run(passes=16)                     # or r.run(seconds=60); progress shows on a terminal/notebook
    vrl = r.film.mean("vrl")             # (H, W, 3) float64
    r.save("out.exr")                    # EXR layers + PNG preview + JSON sidecar

Methods (issue 4 / ALGORITHM.md Part B): ``adaptive`` (§11 stopping rule), ``fixed`` (N_repr =
N/β per slice), ``unclustered`` (every VRL for every pixel, the paper's baseline).
"""
import logging
import time
from dataclasses import dataclass, field, asdict
from pathlib import Path

import numpy as np

from . import imageio, slicing
from .allocation import PAIR_COST, SampleAllocator, calibration_passes
from .cl import DeviceContext
from .cl.device import read_only_buffer
from .cl.dtypes import PAIR_LANES
from .clustering import cluster_pass
from .direct import DirectLighting
from .errors import VrlclError
from .eyepass import EyePass
from .film import Film
from .gather import Gather
from .lighttrace import LightTracer
from .nearfield import NearField
from .matrix import SampleMatrix
from .progress import Progress
from .residual import Residual
from .stage import Black
from .scene.device import DeviceScene

log = logging.getLogger("vrlcl")
METHODS = ("adaptive", "fixed", "unclustered")
COMPONENTS = ("direct", "vrl", "residual")   # ALGORITHM.md A.3: E+D, V, R


@dataclass
class Settings:
    method: str = "adaptive"
    vrls: int = 300             # N, VRLs per pass (A.5)
    slices: object = "auto"     # target slice count (§6), or "auto" (C.3: Renderer._pilot_slicing)
    alpha: object = "auto"      # pixel undersampling, P_repr = max(2, P/α) (§7), or "auto" (C.3)
    beta: float = None          # fixed VRL undersampling (method "fixed")
    seed: int = 0
    k_vv: int = 2               # samples per (pixel, VRL) pair, medium→medium part (§4.3)
    k_vs: int = 2               # samples per pair, medium→surface part
    gather_k: int = 1           # samples per pair and part in the gather (C.4; ξ² rescaled by
                                # κ = max(k_vv, k_vs)/gather_k where the clustering reads it)
    visibility_rr: float = 0.5  # gather: roulette on the shadow ray of a connection below this
                                # × the pixel's mean unoccluded contribution (vrl/pair.h; 0 = off)
    max_segments: int = 8       # eye segments per pixel kept for V and D (more: a random,
                                # reweighted max_segments of them, unbiased; trace_eye.cl)
    debiased_cost: bool = False # §8's debiased cluster cost instead of ALVRL's plug-in form
    defensive: float = 0.2      # ε of the representatives' defensive mixture (C.2): p_l =
                                # (1 − ε) w_l/W_C + ε/|C|, every weight at most |C|/ε
    near_field: object = "auto" # VRLs within this many mean free paths of a pixel's eye chain
                                # are evaluated for it exactly, outside the clusters (vrl/near.h);
                                # "auto": chosen with the slices by the pilot (C.3); 0: none
    lane_cost: object = 0.0     # what a batch of PAIR_LANES gather lanes costs beyond its pairs'
                                # own work, per PAIR_LANES pairs, in the stopping rule's cost
                                # (§11), for pixels whose batches are their own (gather.cl fills
                                # lanes across a slice's pixels where their chains are alike);
                                # "auto": timed on the device at setup (the image then depends
                                # on the timing); 0: pairs, the paper's
    components: tuple = COMPONENTS   # which terms of Part A.2 to render (film layers)
    direct_samples: object = "auto"     # samples per pixel and pass of the direct layer, each
                                        # with its own camera ray (vrlcl/direct.py), at least 1,
    residual_samples: object = "auto"   # and residual paths, at least 4; "auto": chosen for the
                                        # render by pilot passes from each layer's variance and
                                        # ray queries (allocation.py; reproducible)

    def validate(self):
        if self.method not in METHODS:
            raise VrlclError(f"unknown method '{self.method}' (choose from {', '.join(METHODS)})")
        if self.method == "fixed" and (self.beta is None or self.beta < 1):
            raise VrlclError("method 'fixed' needs --beta B with B >= 1")
        for name in ("vrls", "k_vv", "k_vs", "max_segments", "gather_k"):
            if getattr(self, name) < (2 if name in ("k_vv", "k_vs") else 1):
                raise VrlclError(f"--{name.replace('_', '-')} must be at least "
                                 f"{2 if name in ('k_vv', 'k_vs') else 1}")
        if not (self.visibility_rr >= 0 and np.isfinite(self.visibility_rr)):
            raise VrlclError("--visibility-rr must be a finite number >= 0")
        if not 0 <= self.defensive < 1:
            raise VrlclError("--defensive must be in [0, 1)")
        for name, low, kind in (("slices", 1, int), ("alpha", 1, float), ("near_field", 0, float),
                                ("lane_cost", 0, float),
                                ("direct_samples", 1, int), ("residual_samples", 1, int)):
            v = getattr(self, name)
            if v != "auto":
                try:
                    v = kind(v)
                except (TypeError, ValueError):
                    raise VrlclError(f"--{name.replace('_', '-')} must be 'auto' or a number, "
                                     f"not {v!r}") from None
                if not v >= low or not np.isfinite(v):
                    raise VrlclError(f"--{name.replace('_', '-')} must be at least {low}")
                setattr(self, name, v)
        self.components = tuple(self.components)
        bad = [c for c in self.components if c not in COMPONENTS]
        if bad or not self.components:
            raise VrlclError(f"unknown component(s) {', '.join(bad) or '(none)'}: choose from "
                             f"{', '.join(COMPONENTS)}")


@dataclass
class PassStats:
    seconds: dict = field(default_factory=dict)
    vrls: int = 0
    n_prep: int = 0
    n_rend: int = 0
    rays_prep: int = 0          # shadow rays cast by the sample matrix
    rays_rend: int = 0          # ... and by the gather
    n_near: int = 0             # gather pairs of the near field (part of n_rend; vrl/near.h)
    rows: int = 0               # representative rows of the sample matrix (with work or not)
    samples: dict = field(default_factory=dict)   # direct / residual samples of the pass
    queries: dict = field(default_factory=dict)   # ray queries per layer (allocation.py's cost)
    mean_clusters: float = 0.0
    c_estimate: float = 0.0
    wall: float = 0.0           # the whole pass, host and device, seconds
    worker: str = "this process"    # who rendered it (workers.py)


def state_path_for(output):
    """Where ``--resume`` keeps the state of a render written to ``output`` (an EXR path)."""
    output = Path(output)
    return output.with_name(output.name + ".state.npz")


class _Clock:
    """Seconds per named stage of one pass: device stages from their kernels' profiling events
    (read once the pass is done, so nothing waits for them), host stages by the wall clock."""

    def __init__(self):
        self.seconds, self._events = {}, []

    def device(self, name, event):
        if event is not None:
            self._events.append((name, event))

    def host(self, name):
        clock = self

        class _Stage:
            def __enter__(self):
                self.t0 = time.perf_counter()

            def __exit__(self, *exc):
                clock.add(name, time.perf_counter() - self.t0)
        return _Stage()

    def add(self, name, seconds):
        self.seconds[name] = self.seconds.get(name, 0.0) + seconds

    def finish(self):
        for name, ev in self._events:
            ev.wait()
            self.add(name, 1e-9 * (ev.profile.end - ev.profile.start))
        self._events = []
        return self.seconds


def _compile_clustering():
    """Compile the host clustering before its first use, saying so where numba's cache does not
    hold it yet (a plain pip install; ./vrl compiles it when it installs)."""
    from . import clustering
    if not clustering.compiled():
        log.warning("compiling the host clustering with numba (first use only, about a minute)")
        log.warning("compiled in %.0f s", clustering.warm_up())


class Renderer:
    """Progressive VRL renderer of one scene on one OpenCL device (see the module docstring)."""

    def __init__(self, scene, settings=None, device=None, scene_info=None, plan=None,
                 **overrides):
        settings = settings or Settings()
        for k, v in overrides.items():
            if not hasattr(settings, k):
                raise TypeError(f"Renderer: unknown setting '{k}'")
            setattr(settings, k, v)
        settings.validate()
        self.settings, self.scene = settings, scene
        self.scene_info = dict(scene_info or {})
        t0 = time.perf_counter()
        self.dctx = device if isinstance(device, DeviceContext) else DeviceContext.shared(device)
        self.dscene = DeviceScene(self.dctx, scene)
        self.setup_seconds = {"scene": time.perf_counter() - t0}
        t0 = time.perf_counter()
        comps = settings.components
        self.eye = EyePass(self.dctx, self.dscene, settings.max_segments)
        vrl = "vrl" in comps
        self.lights = LightTracer(self.dctx, self.dscene) if vrl else None
        self.matrix = SampleMatrix(self.dctx, self.dscene, self.eye) if vrl else None
        self.gather = Gather(self.dctx, self.dscene, self.eye) if vrl else None
        self.near = (NearField(self.dctx, self.eye, [m.sigma_t.max() for m in scene.media])
                     if vrl and settings.method != "unclustered" else None)
        self.direct = DirectLighting(self.dctx, self.dscene, self.eye) if "direct" in comps else None
        self.residual = Residual(self.dctx, self.dscene, self.eye) if "residual" in comps else None
        self.allocator = SampleAllocator({name: getattr(settings, f"{name}_samples")
                                          for name in ("direct", "residual") if name in comps})
        self.setup_seconds["kernels"] = time.perf_counter() - t0
        self.width, self.height = self.eye.width, self.eye.height
        self.layers = tuple(c for c in COMPONENTS if c in comps)
        self.film = Film(self.width, self.height, layers=self.layers)
        self.history = []           # PassStats of the passes rendered by this object
        self.prior_totals = {}      # totals of the passes a resumed render started with
        self.worker_passes = {}     # passes rendered per worker ("this process" when local)
        self.worker_setup = {}      # seconds each worker took to make its renderer (workers.py)
        self.cluster_seconds = {}   # this process' share of a cluster render: scatter, merge
        self.cluster_tasks = 0      # Dask tasks those passes came in (workers.py)
        # N_p fixed for the render from a pilot pass (A.5), unless a plan brings it (workers.py)
        t0 = time.perf_counter()
        if plan is not None:
            self.num_paths = int(plan["num_paths"])
        else:
            self.num_paths = self.lights.calibrate(settings.seed, settings.vrls) if vrl else 0
        self.setup_seconds["pilot"] = time.perf_counter() - t0
        scattering = any(np.any(m.sigma_s > 0) for m in scene.media)
        if self.num_paths == 0 and vrl and scattering:
            log.warning("the light paths of this scene create no VRLs (no scattering medium is lit); "
                        "the vrl layer will be black")
        if vrl and scattering and scene.max_depth >= 0:
            log.warning("max_depth %d is not applied to the vrl layer: it renders multiple scattering "
                        "of every length, so it differs from Mitsuba's volpath at this max_depth "
                        "(max_depth -1 is exact)", scene.max_depth)
        self._vrl_buf = None
        if vrl and settings.method != "unclustered":
            _compile_clustering()
        self.kappa = max(settings.k_vv, settings.k_vs) / settings.gather_k   # C.4: gather ξ² / matrix ξ²
        self.prep_cost = (settings.k_vv + settings.k_vs) / (2.0 * settings.gather_k)  # matrix pair / gather pair
        t0 = time.perf_counter()
        if plan is not None:
            self._set_slicing(plan["slice_id"], plan["alpha"], plan["slicing"])
        else:
            self.lane_cost, lane_times = self._measure_lane_cost()
            self._choose_slices(lane_times)
        self.setup_seconds["slices"] = time.perf_counter() - t0
        if plan is not None:
            self.allocator.restore(plan.get("samples_chosen"))
        elif self.allocator.auto:
            t0 = time.perf_counter()
            self._calibrate_samples()
            self.setup_seconds["samples"] = time.perf_counter() - t0

    def plan(self):
        """What a copy of this renderer on another process needs to render the same passes
        (``Renderer(scene, settings, plan=...)``, used by :mod:`vrlcl.workers`): N_p, the
        slicing and the sample counts, so that the pilots are not rerun there and every worker
        slices and samples alike."""
        return {"num_paths": self.num_paths, "slice_id": self.slice_id, "alpha": self.alpha,
                "slicing": self.slicing_info, "samples_chosen": self.allocator.chosen}

    # --- slices, α (§6, §7, C.3) ------------------------------------------------------------------
    PILOT_PASS = 0xFFFFFFFE     # the pass index of the pilot (render passes count up from 0)
    PILOT_PASSES = 2            # pilot passes that choose the slice count
    PILOT_SPLITS = 1            # fit/held-out splits of a pilot's rows per candidate slicing
    PILOT_TIE = 0.1             # predicted c this close to the lowest counts as a tie
    NEAR_CANDIDATES = (0.0, 0.1, 0.25, 0.5, 1.0, 2.0, 3.0)  # near fields the pilot tries, in MFP
    NEAR_PILOT_SLICES = 16      # the slicing at which the pilot chooses the near field

    LANE_COST_MAX = 8.0         # the measured lane cost is clamped to [0, this]

    def _measure_lane_cost(self):
        """§11's cost in gather time. The gather evaluates pairs PAIR_LANES at a time, and a
        batch costs a fixed part whether its lanes are full or not, plus each pair's own work
        (its shadow ray, mostly); where it fills the lanes across a slice's pixels (gather.cl)
        the fixed part is shared, and the timing below shows a smaller lane cost. With
        --lane-cost auto it is timed here, on this scene and
        device: the gather of one pilot pass with lists of 0, 1 and L = PAIR_LANES VRLs on every
        4th pixel (the others empty), the fastest of 3 launches each, T(n) − T(0) = a + b·n per
        pixel; lane = a / (L·b), the batch's fixed part per L pairs' own work. Returns (lane,
        {"T0", "T1", "T8"} ms), or (the setting, None)."""
        s = self.settings
        if s.lane_cost != "auto":
            return float(s.lane_cost), None
        if "vrl" not in self.layers or s.method == "unclustered" or self.num_paths == 0:
            return 0.0, None
        L = PAIR_LANES
        vrls = self.lights.trace(s.seed ^ 0x1A2E, self.PILOT_PASS, self.num_paths)
        if len(vrls) < L:
            return 0.0, None
        ctx = self.dctx.ctx
        self.eye.trace(s.seed ^ 0x1A2E, self.PILOT_PASS)
        buf = read_only_buffer(ctx, vrls, vrls.dtype)
        lists = np.ones(self.width * self.height, np.int32)
        lists[::4] = 0
        plist = self.gather.pixel_lists(lists)
        pick = np.linspace(0, len(vrls) - 1, L).astype(np.int32)   # spread (Morton order)
        ms = {}
        for _ in range(3):
            for n in (0, 1, L):
                p = self.gather.enqueue(buf, plist, np.array([0, n, n], np.int32), pick[:n],
                                        np.ones(n, np.float32), s.seed, self.PILOT_PASS,
                                        s.gather_k, s.gather_k, s.visibility_rr)
                p.result()
                t = 1e-6 * (p.event.profile.end - p.event.profile.start)
                ms[n] = min(ms.get(n, np.inf), t)
        self.gather.nonfinite = 0
        b = (ms[L] - ms[1]) / (L - 1)
        a = ms[1] - ms[0] - b
        lane = self.LANE_COST_MAX if b <= 0 else float(np.clip(a / (L * b), 0.0, self.LANE_COST_MAX))
        return lane, {"T0": ms[0], "T1": ms[1], f"T{L}": ms[L]}

    def _choose_slices(self, lane_times=None):
        """Slices from the pixel-centre first hits (§6), once per render, and α. With
        ``slices`` "auto" the count is the one with the lowest convergence constant that the
        variance model predicts from a pilot pass (_pilot_slicing); with ``alpha`` "auto" every
        slice gets R_MIN representative rows on average (C.3). The choice is held for the whole
        render and shown in the sidecar under "slicing"."""
        s = self.settings
        self.eye.trace(s.seed, 0, centre=True)
        hits = self.eye.read_hits()
        self.eye.thinned_segments = 0       # count render passes only
        pos = np.stack([hits["px"], hits["py"], hits["pz"]], 1).astype(np.float64)
        nrm = np.stack([hits["nx"], hits["ny"], hits["nz"]], 1).astype(np.float64)
        valid = hits["shape"] >= 0
        # a view that meets no surface at all (a medium-only scene: fog-ball) is sliced by where
        # each pixel's eye path enters the medium and its direction there, in place of the hit
        # and its normal (issue 11): without slices every pixel would take the fallback's fixed
        # N/5 clusters. Where some pixels see a surface, the few that see only fog keep the
        # fallback: joined to the surfaces' slices they measured worse (sky-fog, sun-fog and
        # spot-fog, BENCHMARKS.md)
        medium_only = ~valid & (hits["nseg"] > 0)
        if medium_only.any() and not valid.any():
            seg = self.eye.read_first_segments()[medium_only]
            pos[medium_only] = np.stack([seg["ox"], seg["oy"], seg["oz"]], 1)
            nrm[medium_only] = np.stack([seg["dx"], seg["dy"], seg["dz"]], 1)
            valid = valid | medium_only
        # τ of §6 from the diagonal of what the pixels see, not of the whole scene: an off-screen
        # floor 10 units wide made the brain's normals outweigh its positions (slices spread
        # over the brain by normal, and its VRL light is local)
        lo, hi = (pos[valid].min(0), pos[valid].max(0)) if valid.any() else self.scene.bounds()
        diag = float(np.linalg.norm(hi - lo))
        P = int(valid.sum())
        alpha = None if s.alpha == "auto" else float(s.alpha)
        slices = None if s.slices == "auto" else int(s.slices)
        info = {"alpha": s.alpha, "slices": s.slices, "rows_per_slice": slicing.R_MIN,
                "sliced_pixels": P, "lane_cost": self.lane_cost}
        if lane_times is not None:
            info["lane_cost_ms"] = lane_times
        near = None if s.near_field == "auto" else float(s.near_field)
        info["near_field"] = s.near_field
        clustered = "vrl" in self.layers and s.method != "unclustered" and self.num_paths > 0
        slice_id = None
        if (slices is None or near is None) and clustered and P > 0:
            slice_id, near = self._pilot_slicing(pos, nrm, valid, diag, P, alpha, info, slices, near)
        if slice_id is None:
            slice_id = slicing.build_slices(pos, nrm, valid, diag, target=slices or 100)
        S = int(slice_id.max()) + 1 if (slice_id >= 0).any() else 0
        if alpha is None:               # R_MIN rows per slice on average
            alpha = max(1.0, P / (max(S, 1) * slicing.R_MIN)) if P else 64.0
        info.update(chosen_alpha=alpha, chosen_slices=S,
                    chosen_near_field=float(near or 0.0) if clustered else 0.0)
        self._set_slicing(slice_id, alpha, info)
        log.info("slicing: %d slices, alpha %.3g (%s)", self.num_slices, alpha,
                 ", ".join(f"{k} {v}" for k, v in info.items()))

    def _set_slicing(self, slice_id, alpha, info):
        """Hold the slicing (slice per pixel, -1 for none), α and their sidecar entry."""
        s = self.settings
        self.alpha = float(alpha)
        self.slice_id = np.asarray(slice_id, np.int32)
        self.num_slices = int(self.slice_id.max()) + 1 if (self.slice_id >= 0).any() else 0
        self._rows = slicing.RowSampler(self.slice_id, self.num_slices)
        self.slicing_info = dict(info)
        self.lane_cost = float(info.get("lane_cost", 0.0))
        # the near field (vrl/near.h) of clustered passes, in mean free paths; 0: none
        self.near_field = float(info.get("chosen_near_field", 0.0)) if s.method != "unclustered" else 0.0
        self.eye.set_slices(self.slice_id)
        # each pixel's CSR list in the gather: its slice, S for the fallback; 0 when unclustered
        lists = (np.zeros(self.slice_id.size, np.int32) if s.method == "unclustered" else
                 np.where(self.slice_id >= 0, self.slice_id, self.num_slices).astype(np.int32))
        self._pixel_list = self.gather.pixel_lists(lists) if self.gather is not None else None

    def _pilot_slicing(self, pos, nrm, valid, diag, P, alpha, info, slices=None, near=None):
        """The slice count and near field whose convergence constant, as the variance model
        predicts it from pilot passes, is lowest (C.3): candidate counts 1, 2, 4, … (or the
        given ``slices``) and near fields NEAR_CANDIDATES mean free paths (or the given
        ``near``); per pilot pass one matrix of its own light paths and eye rays on rows drawn
        uniformly (2·R_MIN per slice of the finest candidate); each candidate clustered on as
        many rows as a render gives it, without its near pairs, and its variance measured on the
        other rows (slicing.slicing_cost). The near field is chosen first, at the slicing
        closest to NEAR_PILOT_SLICES, then the slice count at that near field. A pass' VRLs and
        a split's held-out rows are heavy-tailed, so the prediction is the median over
        PILOT_PASSES × PILOT_SPLITS. The pilots are never rendered. Returns (slice id per pixel,
        near field)."""
        s = self.settings
        candidates = [slices] if slices else slicing.slicing_candidates(P)
        nears = [near] if near is not None else list(self.NEAR_CANDIDATES)
        levels = slicing.build_slice_levels(pos, nrm, valid, diag, candidates)
        sampler = slicing.RowSampler(levels[max(candidates)])
        finest = int(levels[max(candidates)].max()) + 1
        pilots = []
        for p in range(self.PILOT_PASSES):
            k = self.PILOT_PASS - p
            self.eye.trace(s.seed, k)
            vrls = self.lights.trace(s.seed, k, self.num_paths)
            if len(vrls) == 0:
                continue
            buf = read_only_buffer(self.dctx.ctx, vrls, vrls.dtype)
            rng = np.random.default_rng([s.seed, k, 0xC1])
            rows, _, _ = sampler.pick(max(1.0, P / (finest * 2 * slicing.R_MIN)), rng)
            self.near.set_vrls(vrls)
            A, xi2, nearness = self.matrix.evaluate(buf, len(vrls), rows, s.seed, k, s.k_vv, s.k_vs,
                                                    self.near.geometry)
            pilots.append((A.astype(np.float64), xi2.astype(np.float64), nearness, rows, len(vrls), rng))
        self.matrix.nonfinite = 0
        if not pilots:
            return None, (near or 0.0)
        costs = {}

        def predict(S, r):                  # median over the pilots of (c, clusters per pixel)
            if (S, r) not in costs:
                costs[S, r] = tuple(np.median(np.array([slicing.slicing_cost(
                    A, xi2, rows, levels[S], n, rng, alpha=alpha, prep_cost=self.prep_cost,
                    method=s.method, beta=s.beta, debiased=s.debiased_cost, kappa=self.kappa,
                    defensive=s.defensive, near=nearness < r * r if r > 0 else None,
                    lane_cost=self.lane_cost)
                    for A, xi2, nearness, rows, n, rng in pilots for _ in range(self.PILOT_SPLITS)]),
                    axis=0))
            return costs[S, r][0]
        # near field first, at a middle slicing (the tails it removes dominate every slicing's
        # prediction), then the slice count at that near field: the coarsest slicing within
        # PILOT_TIE of the lowest c (the predictions of neighbouring counts differ by less than
        # their spread between pilot seeds, ~10 %, and a coarser slicing has the cheaper matrix
        # and rests on more rows). A smaller near field within the tie was tried and not kept:
        # on the glass it chose 0.5 where the lowest c was at 2–3 (bench variance 4.7 against
        # 8.0 × unclustered).
        mid = min(candidates, key=lambda S: abs(np.log2(S) - np.log2(self.NEAR_PILOT_SLICES)))
        r_best = min(nears, key=lambda r: (predict(mid, r), r))
        low = min(predict(S, r_best) for S in candidates)
        S_best = min(S for S in candidates if predict(S, r_best) <= (1.0 + self.PILOT_TIE) * low)
        best = (S_best, r_best)
        info.update(pilot_rows=int(len(pilots[-1][3])), pilot_passes=len(pilots),
                    predicted_c={f"{S}@{r:g}": float(c) for (S, r), (c, _) in costs.items()},
                    clusters_per_pixel=float(costs[best][1]))
        return levels[best[0]], best[1]

    # --- samples per layer (allocation.py) ---------------------------------------------------------
    SAMPLES_PILOT_PASS = 0xFFFFFF00     # pilot j is pass SAMPLES_PILOT_PASS - j (not the film's)

    def _calibrate_samples(self):
        """Render the sample allocator's pilot passes at the default counts, outside the film,
        and let it choose the counts of every pass (allocation.py); where that changed a count,
        as many pilot passes again at the counts chosen, for the final choice."""
        n = calibration_passes(self.width * self.height)

        def pilots(first):
            out = []
            for j in range(n):
                images, _, st = self.render_images(self.SAMPLES_PILOT_PASS - first - j,
                                                   self.allocator.counts())
                out.append((images, st.samples, st.queries))
            return out
        self.allocator.calibrate(pilots(0))
        if self.allocator.second_round():
            self.allocator.recalibrate(pilots(n))
        self._forget_pilot_counts()
        log.info("samples per pass: %s (from %d pilot passes)", self.allocator.chosen,
                 self.allocator.pilot_passes)

    def _forget_pilot_counts(self):
        """The counters that report render passes only (NaN/Inf samples, thinned segments)."""
        self.eye.thinned_segments = 0
        for stage in (self.direct, self.residual, self.matrix, self.gather):
            if stage is not None:
                stage.nonfinite = 0
        if self.direct is not None:
            self.direct.thinned_segments = 0
        if self.lights is not None:
            self.lights.nonfinite_paths = 0

    # --- one pass ---------------------------------------------------------------------------------
    def render_pass(self):
        """Render one pass and add it to the film; returns its :class:`PassStats`.

        The device works through an in-order queue: light tracing, eye pass, the sample
        matrix (and the near field's tiles), then the direct and residual layers, which it
        renders while the host clusters the matrix; then the gather. Only the light tracing,
        the matrix and the end of the pass wait for the device."""
        images, nonfinite, st = self.render_images(self.film.passes, self.allocator.counts())
        return self.add_pass(images, nonfinite, st)

    def render_images(self, k, counts):
        """Render pass ``k`` with ``counts`` direct/residual samples without touching the film:
        returns (images per layer (H, W, 3) float32, NaN/Inf counts per layer, PassStats). A
        pass depends only on (seed, k) and the render's plan, so any process can render it."""
        t_pass = time.perf_counter()
        seed = self.settings.seed
        clock = _Clock()
        st = PassStats()
        rays0 = (self.eye.rays, self.direct.eye_rays if self.direct is not None else 0)
        # light tracing first: its host part (read-back, ordering, uploads) then waits for its
        # own kernel only, not for the eye pass queued before it
        N = self._trace_vrls(seed, k, clock, st) if "vrl" in self.layers else 0
        clock.device("eye_pass", self.eye.trace(seed, k))
        vrl = self._vrl_prepare(seed, k, clock, st, N) if "vrl" in self.layers else None
        pending = {}
        if self.direct is not None:
            pending["direct"] = self.direct.enqueue(seed, k, samples=counts["direct"])
        if self.residual is not None:
            pending["residual"] = self.residual.enqueue(seed, k, samples=counts["residual"])
        for name, p in pending.items():
            for ev in getattr(p, "events", [p.event]):
                clock.device(name, ev)
        if vrl is not None:
            pending["vrl"] = self._vrl_gather(seed, k, clock, st, *vrl)
        images, nonfinite = {}, {}
        for name in self.layers:
            images[name], nonfinite[name] = pending[name].result(), pending[name].nonfinite
        if "vrl" in pending and st.vrls:
            st.n_rend, st.rays_rend = pending["vrl"].work, pending["vrl"].rays
            st.n_near = pending["vrl"].near
        st.queries = self._queries(st, pending, rays0)
        st.seconds = clock.finish()
        st.wall = time.perf_counter() - t_pass
        st.samples = dict(counts)
        return images, nonfinite, st

    def _queries(self, st, pending, rays0):
        """Ray queries per layer of the pass just rendered: what the allocator weighs samples
        by. ``fixed``: the shared eye pass and the VRL layer (its shadow rays, its pairs at
        allocation.PAIR_COST each, a light-tracing query per path and per VRL)."""
        q = {"fixed": (self.eye.rays - rays0[0]) + st.rays_prep + st.rays_rend
             + PAIR_COST * (st.n_prep + st.n_rend) + (self.num_paths + st.vrls if st.vrls else 0)}
        if "direct" in pending:
            q["direct"] = pending["direct"].rays + self.direct.eye_rays - rays0[1]
        if "residual" in pending:
            q["residual"] = pending["residual"].rays
        return q

    def add_pass(self, images, nonfinite, st, worker="this process"):
        """Add the next pass (rendered by :meth:`render_images`, here or by ``worker``) to the
        film, the sample allocator and the history; returns its PassStats."""
        t0 = time.perf_counter()
        self.film.add_pass(images, nonfinite=nonfinite)
        film = time.perf_counter() - t0
        st.seconds["film"] = st.seconds.get("film", 0.0) + film
        st.wall += film
        self.last_pass_images = images      # this pass' own estimate per layer (H, W, 3)
        st.worker = worker
        self.history.append(st)
        self.worker_passes[worker] = self.worker_passes.get(worker, 0) + 1
        return st

    def _trace_vrls(self, seed, k, clock, st):
        """Light tracing (Part B §2): the pass' VRLs on the device; returns their number."""
        with clock.host("light_tracing"):
            vrls = self.lights.trace(seed, k, self.num_paths) if self.num_paths else np.zeros(0)
            self.last_vrls = vrls           # this pass' VRLs (structured array of dtypes.VRL)
            if len(vrls):
                self._vrl_buf = read_only_buffer(self.dctx.ctx, vrls, vrls.dtype)
                if self.near is not None:
                    self.near.set_vrls(vrls)
        st.vrls = len(vrls)
        return st.vrls

    def _vrl_prepare(self, seed, k, clock, st, N):
        """The VRL term's first half (Part B §12), after light tracing (N VRLs): the
        representatives and the sample matrix enqueued. Returns what _vrl_gather needs."""
        s = self.settings
        if N == 0 or s.method == "unclustered":
            return N, None, None
        P = self.width * self.height
        rng = np.random.default_rng([seed, k, 0xC1])
        with clock.host("representatives"):
            rows, row_slice, sizes = self._rows.pick(self.alpha, rng)
            if (self.slice_id < 0).any() and len(rows) < 2:
                # every pixel missed: the fallback rows come from all pixels
                rows, row_slice, sizes = slicing.pick_representatives(
                    np.zeros(P, np.int32), self.alpha, rng, num_slices=1)
                row_slice[:] = -1
        st.rows = len(rows)
        pm = self.matrix.enqueue(self._vrl_buf, N, rows, seed, k, s.k_vv, s.k_vs, self.near.geometry)
        clock.device("matrix", pm.event)
        if self.near_field > 0:             # the tiles' near candidates, while the host clusters
            clock.device("near_field", self.near.enqueue_tiles(self.near_field))
        return N, pm, (rng, row_slice, sizes)

    def _vrl_gather(self, seed, k, clock, st, N, pm, prep):
        """The VRL term's second half: clustering on the host (while the device renders the other
        layers), then the gather enqueued; returns its stage.Pending."""
        s = self.settings
        if N == 0:
            return Black(self.height, self.width)
        if pm is None:                      # unclustered: every VRL for every pixel
            offsets = np.array([0, N], np.int32)
            list_vrl = np.arange(N, dtype=np.int32)
            list_weight = np.ones(N, np.float32)
            st.mean_clusters = float(N)
        else:
            rng, row_slice, sizes = prep
            A, xi2, nearness = pm.result()
            near_counts = None
            if self.near_field > 0:         # the gather evaluates the near pairs exactly
                near = nearness < self.near_field ** 2
                A[near] = 0.0
                xi2[near] = 0.0
                near_counts = near.sum(axis=1)
            need_fallback = self.eye.unsliced_work() > 0
            with clock.host("clustering"):
                c = cluster_pass(A, xi2, row_slice, sizes, N, method=s.method, beta=s.beta,
                                 rng=rng, debiased=s.debiased_cost, need_fallback=need_fallback,
                                 kappa=self.kappa, prep_cost=self.prep_cost,
                                 defensive=s.defensive, near_counts=near_counts,
                                 lane_cost=self.lane_cost)
            S = len(sizes)
            offsets, list_vrl, list_weight = c.offsets, c.vrl, c.weight
            # pairs counted on the device: pixels without an eye segment in a medium or a
            # surface end cost nothing in the matrix or the gather (the sky around the box)
            st.n_prep = N * pm.work       # rows whose pixel has work, counted on the device
            st.rays_prep = pm.rays
            st.mean_clusters = float(np.mean(c.clusters_per_slice[:S])) if S else 0.0
            st.c_estimate = float(np.sum(c.c[:S] * sizes)) if S else 0.0
            self.last_clustering = c
        p = self.gather.enqueue(self._vrl_buf, self._pixel_list, offsets, list_vrl, list_weight,
                                seed, k, s.gather_k, s.gather_k, s.visibility_rr,
                                near=self.near if pm is not None and self.near_field > 0 else None)
        clock.device("gather", p.event)
        return p

    # --- driving ----------------------------------------------------------------------------------
    def run(self, passes=None, seconds=None, progress=None, callback=None, client=None,
            worker_device=None):
        """Render ``passes`` passes, or for ``seconds`` seconds (whichever is given; both: the
        first reached). ``progress``: None = on a terminal or notebook only, False = never.
        ``callback(renderer, stats)`` runs after every pass. Ctrl-C stops after whole passes:
        the film holds every finished pass. With a ``distributed.Client`` the passes are
        rendered on its workers (on ``worker_device``, see :mod:`vrlcl.workers`) and added here
        in pass order: the same image as rendering them here."""
        if client is not None:
            from .workers import run_on_cluster
            return run_on_cluster(self, client, passes=passes, seconds=seconds, progress=progress,
                                  callback=callback, device=worker_device)
        if passes is None and seconds is None:
            passes = 1
        bar = Progress(total=passes, seconds=seconds, desc="render", work_unit="pairs",
                       enable=None if progress is None else bool(progress))
        t0 = time.perf_counter()
        done = 0
        with bar:
            while True:
                if passes is not None and done >= passes:
                    break
                if seconds is not None and time.perf_counter() - t0 >= seconds:
                    break
                st = self.render_pass()
                done += 1
                bar.update(1, work=st.n_prep + st.n_rend)
                if callback is not None:
                    callback(self, st)
        return self

    # --- results ----------------------------------------------------------------------------------
    COUNTERS = ("light_paths", "matrix_entries", "gather_pairs", "eye_segments_thinned")

    def counters(self):
        """NaN/Inf samples left out per stage and eye segments thinned, over this object's life."""
        return dict(zip(self.COUNTERS, (
            self.nonfinite_paths, self.matrix.nonfinite if self.matrix else 0,
            self.gather.nonfinite if self.gather else 0, self.thinned_segments)))

    def add_counters(self, delta):
        """Add the counters of passes rendered elsewhere (workers.py)."""
        if self.lights:
            self.lights.nonfinite_paths += delta["light_paths"]
        if self.matrix:
            self.matrix.nonfinite += delta["matrix_entries"]
        if self.gather:
            self.gather.nonfinite += delta["gather_pairs"]
        self.eye.thinned_segments = self.eye.thinned_segments + delta["eye_segments_thinned"]

    @property
    def thinned_segments(self):
        """Eye segments beyond the eye pass' max_segments, over the passes (the shared eye pass'
        and the direct layer's further samples'): a chain with more keeps max_segments of them
        at random, weighted to stand for all (trace_eye.cl), so V and D stay unbiased."""
        return self.eye.thinned_segments + (self.direct.thinned_segments if self.direct else 0)

    @property
    def nonfinite_paths(self):
        return self.lights.nonfinite_paths if self.lights else 0

    def totals(self):
        """Sums over every pass in the film (a resumed render includes the saved ones): pair
        evaluations, VRLs and seconds per stage."""
        prior = self.prior_totals
        secs = dict(prior.get("seconds", {}))
        workers = dict(prior.get("worker_passes", {}))
        for w, n in self.worker_passes.items():
            workers[w] = workers.get(w, 0) + n
        for h in self.history:
            for k, v in h.seconds.items():
                secs[k] = secs.get(k, 0.0) + v
        return {"passes": self.film.passes,
                "n_prep": int(prior.get("n_prep", 0) + sum(h.n_prep for h in self.history)),
                "n_rend": int(prior.get("n_rend", 0) + sum(h.n_rend for h in self.history)),
                "rays_prep": int(prior.get("rays_prep", 0) + sum(h.rays_prep for h in self.history)),
                "rays_rend": int(prior.get("rays_rend", 0) + sum(h.rays_rend for h in self.history)),
                "n_near": int(prior.get("n_near", 0) + sum(h.n_near for h in self.history)),
                "vrls": int(prior.get("vrls", 0) + sum(h.vrls for h in self.history)),
                "wall": float(prior.get("wall", 0.0) + sum(h.wall for h in self.history)),
                "seconds": secs, "worker_passes": workers}

    def sidecar(self):
        t = self.totals()
        return {
            "scene": self.scene_info,
            "settings": asdict(self.settings),
            "device": self.dctx.description,
            "resolution": [self.width, self.height],
            "passes": self.film.passes,
            "workers": len(t["worker_passes"]),           # processes that rendered passes
            "passes_per_worker": t["worker_passes"],
            "cluster_tasks": self.cluster_tasks,          # Dask tasks of this run's passes
            "light_paths_per_pass": self.num_paths,
            "vrls_total": t["vrls"],
            "pair_evaluations": {"preprocessing": t["n_prep"], "rendering": t["n_rend"],
                                 "near_field": t["n_near"], "total": t["n_prep"] + t["n_rend"]},
            "shadow_rays": {"preprocessing": t["rays_prep"], "rendering": t["rays_rend"],
                            "per_pair_preprocessing": t["rays_prep"] / max(t["n_prep"], 1),
                            "per_pair_rendering": t["rays_rend"] / max(t["n_rend"], 1),
                            "clear_media": list(self.dscene.clear_media)},
            "seconds": {"setup": self.setup_seconds, "stages": t["seconds"], "passes": t["wall"],
                        **({"cluster": dict(self.cluster_seconds, worker_setup=self.worker_setup)}
                           if self.cluster_seconds else {})},
            "slicing": self.slicing_info,
            "samples": self.allocator.report(),
            "tail": self.film.tail(),
            "eye_segments_thinned": self.thinned_segments,
            "nonfinite": {"film": self.film.stats(), "light_paths": self.nonfinite_paths,
                          "matrix_entries": self.matrix.nonfinite if self.matrix else 0,
                          "gather_pairs": self.gather.nonfinite if self.gather else 0},
            "per_pass": [{"vrls": h.vrls, "n_prep": h.n_prep, "n_rend": h.n_rend,
                          "n_near": h.n_near, "rows": h.rows,
                          "rays_prep": h.rays_prep, "rays_rend": h.rays_rend,
                          "mean_clusters_per_slice": h.mean_clusters, "c_estimate": h.c_estimate,
                          "samples": h.samples, "seconds": h.seconds, "wall": h.wall,
                          "worker": h.worker}
                         for h in self.history],
        }

    def save(self, path, png=True, sidecar=True, aux=False, exposure=0.0):
        """Write the EXR (beauty, layers, variances), a PNG preview (scaled by 2**exposure) and
        a JSON sidecar; returns the paths written."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        if aux:
            self.aux_layers()
        self.film.write_exr(path, aux=aux, metadata={"vrlcl.passes": self.film.passes})
        written = [path]
        if png:
            p = path.with_suffix(".png")
            imageio.write_png(p, self.film.beauty(), exposure=exposure)
            written.append(p)
        if aux and png:
            for name in self.film.aux_names:
                cmap = "categorical" if name == "slice_id" else "viridis"
                p = path.with_name(f"{path.stem}.{name}.png")
                imageio.write_png(p, imageio.false_colour(self.film.aux(name), cmap=cmap,
                                                          log=name.startswith("v_")))
                written.append(p)
        if sidecar:
            p = path.with_suffix(".json")
            imageio.write_sidecar(p, self.sidecar())
            written.append(p)
        return written

    def aux_layers(self):
        """The inspection layers of the last pass, (H, W) each: ``slice_id``, and from its
        clustering ``clusters``, ``v_trace``, ``v_clust``, ``v_int`` (per slice, broadcast to
        the slice's pixels). They are also put on the film (``film.aux(name)``) and written by
        ``save(..., aux=True)``."""
        sid = self.slice_id.reshape(self.height, self.width).astype(np.float32)
        self.film.set_aux("slice_id", sid)
        c = getattr(self, "last_clustering", None)
        if c is not None:
            S = c.num_slices
            lst = np.where(self.slice_id >= 0, self.slice_id, S)
            for name, arr in (("clusters", c.clusters_per_slice), ("v_trace", c.v_trace),
                              ("v_clust", c.v_clust), ("v_int", c.v_int)):
                self.film.set_aux(name, np.asarray(arr, np.float64)[lst].reshape(self.height, self.width))
        return {name: self.film.aux(name) for name in self.film.aux_names}

    # --- resume -----------------------------------------------------------------------------------
    def save_state(self, path):
        self.film.metadata.update({"settings": asdict(self.settings), "num_paths": self.num_paths,
                                   "scene": self.scene_info, "totals": self.totals(),
                                   "samples_chosen": self.allocator.chosen,
                                   "resolution": [self.width, self.height]})
        self.film.save_state(path)

    @classmethod
    def resume(cls, path, scene, device=None):
        """Continue the render saved at ``path`` (by :meth:`save_state`) of the same scene."""
        film = Film.load_state(path)
        meta = film.metadata
        settings = Settings(**meta["settings"])
        if [scene.camera.width, scene.camera.height] != list(meta.get("resolution", [])):
            raise VrlclError(f"{path}: saved render is {meta.get('resolution')}, the scene is "
                             f"{scene.camera.width}x{scene.camera.height}")
        r = cls(scene, settings, device=device, scene_info=meta.get("scene"))
        if r.num_paths != meta["num_paths"]:
            log.info("resume: keeping the saved N_p = %d light paths per pass", meta["num_paths"])
            r.num_paths = meta["num_paths"]
        r.film = film
        r.prior_totals = meta.get("totals", {})
        r.allocator.restore(meta.get("samples_chosen"))
        return r
