"""Per-slice VRL clustering with an adaptive number of clusters (host side, float64, no OpenCL).

ALGORITHM.md §8–§12 and the paper's §3, Eq. (1). The device builds the reduced matrices Â, ξ̂²
(float32); everything here runs in float64 (§7, §15.7).

- model.py: the variance model by its direct formulas (the reference the tests check against);
- refine.py: the compiled refinement (numba): local tables, splits, stopping rule, draws;
- passes.py: one pass (cluster_pass → Clustering, the gather's CSR lists), the fallback;
- synthetic.py: a synthetic pass and a timing helper for benchmarks.
"""
from .model import (FLOOR, LocalMatrix, best_split, cluster_cost, column_weights,
                    representative_table, sample_representatives, split_costs, trace_variance)
from .passes import (FALLBACK_UNDERSAMPLING, Clustering, Refinement, cluster_pass,
                     refine_adaptive, refine_fixed)
from .synthetic import benchmark_cluster_pass, synthetic_pass



def compiled():
    """Whether numba's cache holds the compiled refinement (else the first use compiles it)."""
    from pathlib import Path
    from . import refine
    try:                                # numba's cache folder for this module (its own API)
        folder = Path(refine.refine_slices._cache._cache_path)
    except (AttributeError, TypeError):
        return False
    return any(folder.glob("refine.refine_slices-*.nbi"))


def warm_up():
    """Compile (or load from numba's cache) the compiled parts of the host pipeline: the
    refinement, the row sampler, the BVH builder, the scene's convexity test and the film's
    accumulation. The first
    compile takes about a minute on 2 cores; ``./vrl`` runs this once right after installing,
    so that no render waits for it."""
    import time
    import numpy as np
    from ..slicing import RowSampler
    t0 = time.perf_counter()
    A, xi2, rows_slice, sizes = synthetic_pass(np.random.default_rng(0), R=24, N=16, S=3, pixels=300)
    for method in ("adaptive", "fixed", "unclustered"):
        cluster_pass(A, xi2, rows_slice, sizes, 16, method=method, beta=4.0,
                     rng=np.random.default_rng(0))
    RowSampler(np.repeat(np.arange(3), 100)).pick(10.0, np.random.default_rng(0))
    from ..bvh import warm_up as bvh_warm_up
    from ..scene.convex import _all_separated
    _all_separated(np.zeros((1, 3, 3)), np.eye(3)[:1], np.zeros(1), 0.0)
    bvh_warm_up()
    from ..film import Film
    for dtype in (np.float32, np.float64):
        Film(2, 1, layers=("vrl",)).add_pass({"vrl": np.zeros((1, 2, 3), dtype)})
    return time.perf_counter() - t0


__all__ = ["warm_up", 
    "Clustering", "LocalMatrix", "Refinement", "column_weights", "trace_variance",
    "cluster_cost", "split_costs", "best_split", "refine_adaptive", "refine_fixed",
    "representative_table", "sample_representatives", "cluster_pass", "benchmark_cluster_pass",
    "synthetic_pass", "FLOOR", "FALLBACK_UNDERSAMPLING",
]
