"""A synthetic pass shaped like VRL contributions, and a timing helper for cluster_pass (used by
benchmarks, never by timed tests)."""
import time

import numpy as np

from .passes import cluster_pass


def synthetic_pass(rng, R=1024, N=300, S=100, pixels=256 * 256, rel=0.5, K=2):
    """R representative rows in S slices, N VRLs: Â is a positive low-rank matrix (8 transport
    factors; the rows of one slice share a profile), times heavy-tailed VRL powers (Pareto: a
    few dominant VRLs, many small), with ~30% of the VRLs occluded per slice and ~5% reaching
    no row at all; ξ̂² and Â carry K-sample integration noise of relative size `rel`. float32,
    like the device output. Returns (A, xi2, rows_slice, slice_sizes)."""
    rows_slice = np.repeat(np.arange(S), np.diff(np.linspace(0, R, S + 1).astype(int)))
    factors = 8
    rows = rng.gamma(2.0, 1.0, (S, factors))[rows_slice] * rng.lognormal(0.0, 0.2, (R, factors))
    vrls = rng.gamma(0.5, 1.0, (factors, N)) * (rng.pareto(1.5, N) + 0.05)
    A = np.einsum("rf,fn->rn", rows, vrls) / N
    A *= (rng.random((S, N)) >= 0.3)[rows_slice]              # occlusion per slice
    A[:, rng.random(N) < 0.05] = 0.0                          # VRLs that reach nothing
    xi2 = (rel * A) ** 2 / K * rng.chisquare(K - 1, A.shape) / (K - 1)
    A = np.maximum(A * (1.0 + rel / np.sqrt(K) * rng.standard_normal(A.shape)), 0.0)
    sizes = np.full(S, pixels // S)
    return A.astype(np.float32), xi2.astype(np.float32), rows_slice, sizes


def benchmark_cluster_pass(R=1024, N=300, S=100, repeats=5, seed=0, need_fallback=True):
    """Time cluster_pass on a synthetic pass: dict of 'cpu' and 'wall' seconds per repeat, their
    minima 'cpu_min' / 'wall_min' (other processes share the CPUs) and the mean clusters per
    slice. The first call of a process also compiles (or loads) the refinement: it is not
    counted."""
    A, xi2, rows_slice, sizes = synthetic_pass(np.random.default_rng(seed), R, N, S)
    cluster_pass(A[:4], xi2[:4], rows_slice[:4], sizes, N, rng=np.random.default_rng(0))
    out = {"cpu": [], "wall": []}
    for rep in range(repeats):
        t_cpu, t_wall = time.process_time(), time.perf_counter()
        cl = cluster_pass(A, xi2, rows_slice, sizes, N, rng=np.random.default_rng([seed, rep]),
                          need_fallback=need_fallback)
        out["cpu"].append(time.process_time() - t_cpu)
        out["wall"].append(time.perf_counter() - t_wall)
    out["cpu_min"], out["wall_min"] = min(out["cpu"]), min(out["wall"])
    out["clusters_per_slice"] = float(np.mean(cl.clusters_per_slice[:S]))
    return out
