"""Mitsuba 3 reference renders and statistical image comparison (ALGORITHM.md Part A.2: "the sum
against Mitsuba 3 ``volpath`` on the same XML").

    vrlcl reference SCENE.xml -o REF.exr --spp N [--batches M] [-D name=value] [--variant V]
    vrlcl compare A.exr B.exr [--png diff.png] [--alpha 0.01] [--block B] [--json]

:func:`render_mitsuba` renders a scene file with Mitsuba 3's ``volpath`` integrator (the scene's
``max_depth``, ``rr_depth`` 5) in a subprocess of a Python that has Mitsuba:
``$VRLCL_MITSUBA_PYTHON`` if set, else this interpreter if ``import mitsuba`` works here;
otherwise it raises a :class:`~vrlcl.errors.VrlclError` (``pip install vrlcl[reference]``).
Variant: ``llvm_ad_rgb``, the one users run, when it works on this machine's LLVM (Dr.Jit needs
LLVM 16 or newer in practice: Debian's ``libllvm19``, which :func:`mitsuba_env` points
``DRJIT_LIBLLVM_PATH`` at), else ``scalar_rgb`` (or the one given); the variant used is in
the header and printed. It renders M
independent batches of spp/M samples with different seeds and writes, in vrlcl's EXR layout
(:mod:`vrlcl.imageio`), the mean over batches as the beauty ``R, G, B`` and the variance of
that mean, ``var_over_batches / M``, as ``variance.R/G/B``. The header holds
``vrlcl.passes`` = M (so :func:`compare` knows the degrees of freedom of the variance, as for a
vrlcl render with M passes) and ``vrlcl.reference`` (JSON: variant, spp, batches, seconds,
Mitsuba version, max_depth).

Mitsuba's ``hdrfilm`` uses a Gaussian reconstruction filter unless the scene names
``<rfilter type="box"/>``; vrlcl samples each pixel with a box filter, so per-pixel comparisons
need the box filter in the XML (the render info reports which filter Mitsuba used).

:func:`compare` tests two such EXRs against each other: per channel the image means and their
relative difference, the standard error of the difference of the means (pixels independent), and
per pixel and channel Z = (a − b) / sqrt(va + vb) with a two-sided p-value. The p-value uses
Student's t with Welch–Satterthwaite degrees of freedom when both files say how many passes
their variance came from (``vrlcl.passes``), the normal distribution otherwise. Verdict
(Bonferroni): the images agree at level α when min p · (number of tests) ≥ α.
"""
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

DEFAULT_BATCHES = 16
MAX_LANES = 1 << 22          # llvm wavefront size cap per mi.render call (pixels × spp)


# ------------------------------------------------------------------------------------------------
# Mitsuba side (runs in the Python that has Mitsuba; only numpy and the standard library here)
# ------------------------------------------------------------------------------------------------
def _worker(job):
    """Render job["batches"] batches (or, with job["probe"], one 1-spp image to prove that the
    variant works: an LLVM that cannot compile Dr.Jit's kernels aborts the whole process)."""
    import mitsuba as mi
    variant = job["variant"]
    defines = {k: str(v) for k, v in (job.get("defines") or {}).items()}
    mi.set_variant(variant)
    scene = mi.load_file(job["xml"], **defines)
    integrator = mi.load_dict({"type": "volpath", "max_depth": int(job["max_depth"]), "rr_depth": 5})
    sensor = scene.sensors()[0]
    w, h = (int(x) for x in sensor.film().size())
    rfilter = str(sensor.film().rfilter()).split("[")[0].strip()   # e.g. "BoxFilter"
    if job.get("probe"):
        np.array(mi.render(scene, integrator=integrator, spp=1, seed=0xFFFF0000))
        print("probe ok")
        return
    spp, batches = int(job["spp"]), int(job["batches"])
    first, last = job.get("batch_range") or (0, batches)     # a worker's share (vrlcl.workers)
    per_batch = max(1, spp // batches)
    chunk = per_batch if variant.startswith("scalar") else max(1, min(per_batch, MAX_LANES // (w * h)))
    calls = -(-per_batch // chunk)          # mi.render calls per batch, one seed each
    seed = int(job.get("seed", 0)) * 1000003 + first * calls
    s1 = np.zeros((h, w, 3))
    s2 = np.zeros((h, w, 3))
    if job.get("warm_up"):      # compile the timed calls' kernels first (Dr.Jit caches them)
        for n in {min(chunk, per_batch), per_batch % chunk or chunk}:
            np.array(mi.render(scene, integrator=integrator, spp=n, seed=0xFFFF0001))
    t0 = time.perf_counter()
    for b in range(first, last):
        acc = np.zeros((h, w, 3))
        done = 0
        while done < per_batch:
            n = min(chunk, per_batch - done)
            img = np.array(mi.render(scene, integrator=integrator, spp=n, seed=seed), dtype=np.float64)
            seed += 1
            acc += img[..., :3] * n
            done += n
        acc /= per_batch
        s1 += acc
        s2 += acc * acc
        if job.get("verbose"):
            print(f"batch {b + 1}/{batches}: {time.perf_counter() - t0:.1f} s", file=sys.stderr, flush=True)
    info = {"variant": variant, "spp": per_batch * batches, "batches": batches,
            "seconds": time.perf_counter() - t0, "mitsuba": mi.__version__,
            "max_depth": int(job["max_depth"]), "rfilter": rfilter, "resolution": [w, h],
            "defines": defines}
    np.savez(job["out"], s1=s1, s2=s2, info=np.array(json.dumps(info)))


# ------------------------------------------------------------------------------------------------
# vrlcl side
# ------------------------------------------------------------------------------------------------
def mitsuba_python():
    """The interpreter that runs Mitsuba (see the module docstring): ``$VRLCL_MITSUBA_PYTHON``
    if set (it must exist), else this one if it has Mitsuba."""
    import importlib.util
    from ..errors import VrlclError
    env = os.environ.get("VRLCL_MITSUBA_PYTHON")
    if env:
        if not os.path.exists(env):
            raise VrlclError(f"VRLCL_MITSUBA_PYTHON={env} does not exist")
        return env
    if importlib.util.find_spec("mitsuba") is not None:
        return sys.executable
    raise VrlclError("Mitsuba 3 is not installed for this Python: `pip install vrlcl[reference]` "
                     "(or `pip install mitsuba`), or set VRLCL_MITSUBA_PYTHON to a Python that has it")


_LIBLLVM_GLOBS = ("/usr/lib/*-linux-gnu/libLLVM-19.so", "/usr/lib/*-linux-gnu/libLLVM.so.19*",
                  "/usr/lib/llvm-19/lib/libLLVM*.so*")


def libllvm19():
    """Debian's libLLVM 19 (package ``libllvm19``) if installed, else None."""
    import glob
    for pattern in _LIBLLVM_GLOBS:
        for path in sorted(glob.glob(pattern)):
            if os.path.isfile(path):
                return path
    return None


def mitsuba_env():
    """The environment of a Mitsuba subprocess: ``DRJIT_LIBLLVM_PATH`` set to libLLVM 19 where it
    is unset and :func:`libllvm19` finds one. Dr.Jit's llvm backend (the llvm_ad_rgb variant users
    run) refuses LLVM 14 and aborts on this Debian's LLVM 15 (``Cannot select ... fminimum``)."""
    env = dict(os.environ)
    if not env.get("DRJIT_LIBLLVM_PATH"):
        path = libllvm19()
        if path:
            env["DRJIT_LIBLLVM_PATH"] = path
    return env


def _run_worker(py, job, verbose=False, timeout=None):
    cmd = [py, str(Path(__file__).resolve()), "--mitsuba-worker", json.dumps(job)]
    return subprocess.run(cmd, stdout=subprocess.PIPE, stderr=None if verbose else subprocess.PIPE,
                          text=True, timeout=timeout, env=mitsuba_env())


_VARIANT_CACHE = {}


def choose_variant(py, job):
    """``llvm_ad_rgb`` if a 1-spp render of the job's scene works with it in a separate process
    (an LLVM that cannot compile Dr.Jit's code aborts the process, which no try/except
    catches), else ``scalar_rgb``. Cached per interpreter."""
    if py not in _VARIANT_CACHE:
        probe = dict(job, variant="llvm_ad_rgb", probe=True)
        try:
            proc = _run_worker(py, probe, timeout=600)
            ok = proc.returncode == 0 and "probe ok" in proc.stdout
        except subprocess.TimeoutExpired:
            ok = False
        _VARIANT_CACHE[py] = "llvm_ad_rgb" if ok else "scalar_rgb"
    return _VARIANT_CACHE[py]


def mitsuba_variant(job):
    """:func:`choose_variant` in the Mitsuba of this process' machine (a Dask task)."""
    return choose_variant(mitsuba_python(), job)


def mitsuba_batches(job):
    """Render the job's batches (``batch_range``, default all) in a Mitsuba subprocess; returns
    {s1, s2: sums of the batch means and of their squares, info}. A Dask task of
    :func:`render_mitsuba` with a client: the scene file must be at the same path there."""
    import tempfile
    from ..errors import VrlclError
    py = mitsuba_python()
    with tempfile.TemporaryDirectory(prefix="vrlcl-ref-") as tmp:
        job = dict(job, out=os.path.join(tmp, "out.npz"))
        if job["variant"] is None:
            job["variant"] = choose_variant(py, job)
        proc = _run_worker(py, job, job.get("verbose", False))
        if proc.returncode != 0:
            tail = (proc.stderr or "").strip().splitlines()[-5:]
            raise VrlclError(f"Mitsuba render of {job['xml']} failed ({py}): " + " | ".join(tail))
        r = np.load(job["out"])
        return {"s1": r["s1"], "s2": r["s2"], "info": json.loads(str(r["info"]))}


def render_mitsuba(xml, out_exr, spp, variant=None, defines=None, passes=DEFAULT_BATCHES, seed=0,
                   max_depth=None, verbose=False, client=None, warm_up=False):
    """Render ``xml`` with Mitsuba 3 ``volpath`` at ``spp`` samples per pixel split into
    ``passes`` batches; write the mean and its variance to ``out_exr``; return the render info
    (dict: variant, spp, batches, seconds, mitsuba, max_depth, rfilter, resolution, workers).
    ``warm_up``: render once, untimed, at the batches' spp first, so that ``seconds`` leaves out
    Dr.Jit's compile of the kernels as vrlcl's timings leave out its kernel builds (an
    equal-time comparison; otherwise only a process that finds them in Dr.Jit's disk cache
    skips the compile).
    With a ``distributed.Client`` the batches are split into contiguous ranges rendered on its
    workers (each seeded as in one process, so the image is the same up to summation order)."""
    from ..errors import VrlclError
    from .. import imageio
    spp, passes = int(spp), int(passes)
    if passes < 2:
        raise VrlclError("a reference needs at least 2 batches for its variance")
    if spp < passes:
        raise VrlclError(f"--spp ({spp}) must be at least the number of batches ({passes})")
    xml = str(Path(xml).resolve())
    if not os.path.isfile(xml):
        raise VrlclError(f"{xml}: no such scene file")
    defines = {k: str(v) for k, v in (defines or {}).items()}
    if max_depth is None:
        from ..scene import load_scene
        max_depth = load_scene(xml, defines).max_depth
    job = {"xml": xml, "spp": spp, "batches": passes, "variant": variant, "defines": defines,
           "seed": int(seed), "max_depth": int(max_depth), "verbose": bool(verbose),
           "warm_up": bool(warm_up)}
    t0 = time.perf_counter()
    if client is None:
        parts = [mitsuba_batches(job)]
    else:                               # contiguous batch ranges, one task per worker thread
        if job["variant"] is None:
            job["variant"] = client.submit(mitsuba_variant, job, pure=False).result()
        n = min(passes, max(1, sum(client.nthreads().values())))
        edges = np.linspace(0, passes, n + 1).round().astype(int)
        parts = client.gather([client.submit(mitsuba_batches, dict(job, batch_range=(int(a), int(b))),
                                             pure=False) for a, b in zip(edges[:-1], edges[1:])])
    s1 = sum(p["s1"] for p in parts)
    s2 = sum(p["s2"] for p in parts)
    info = dict(parts[0]["info"], workers=len(parts))
    if client is not None:              # seconds: the wall time here; and the workers' sum
        info.update(seconds=time.perf_counter() - t0,
                    worker_seconds=sum(p["info"]["seconds"] for p in parts))
    mean = s1 / passes
    var = np.maximum(s2 - passes * mean * mean, 0.0) / max(1, passes - 1) / passes
    out_exr = Path(out_exr)
    out_exr.parent.mkdir(parents=True, exist_ok=True)
    imageio.write_exr(out_exr, {"beauty": mean, "variance": var},
                      metadata={"vrlcl.passes": str(info["batches"]), "vrlcl.reference": info})
    return info


def _header_passes(header):
    v = header.get("vrlcl.passes")
    if v is None:
        return None
    if isinstance(v, bytes):
        v = v.decode()
    try:
        v = int(str(v).strip().strip('"'))
    except ValueError:
        return None
    return v if v >= 2 else None


def _load(path_or_layers):
    """(mean, variance or None, passes or None, image-mean variance or None) from an EXR path or
    a dict of layers."""
    from .. import imageio
    if isinstance(path_or_layers, dict):
        d = path_or_layers
        mv = d.get("mean_var")
        return (np.asarray(d["beauty"], np.float64),
                None if d.get("variance") is None else np.asarray(d["variance"], np.float64),
                d.get("passes"), None if mv is None else np.asarray(mv, np.float64).reshape(3))
    layers, header = imageio.read_exr(path_or_layers, with_header=True)
    if "beauty" not in layers:
        from ..errors import VrlclError
        raise VrlclError(f"{path_or_layers}: no R, G, B beauty channels")
    var = layers.get("variance")
    return (layers["beauty"].astype(np.float64), None if var is None else var.astype(np.float64),
            _header_passes(header), None)


def two_sided_p(z, dof=None):
    """Two-sided p-value of |z| under N(0, 1) (dof None) or Student's t with ``dof``."""
    z = np.abs(np.asarray(z, np.float64))
    if dof is None:
        from math import sqrt
        erfc = np.vectorize(math.erfc, otypes=[np.float64])
        return erfc(z / sqrt(2.0))
    from scipy import stats
    return 2.0 * stats.t.sf(z, np.asarray(dof, np.float64))


def block_mean(img, block):
    """Mean over ``block`` × ``block`` pixel blocks of an (H, W, C) image (H, W cropped to
    multiples of ``block``)."""
    img = np.asarray(img, np.float64)
    b = int(block)
    h, w = (img.shape[0] // b) * b, (img.shape[1] // b) * b
    x = img[:h, :w].reshape(h // b, b, w // b, b, *img.shape[2:])
    return x.mean(axis=(1, 3))


def compare(a_exr, b_exr, png=None, alpha=0.01, crop=None, block=1):
    """Statistical comparison of two renders of the same scene (see the module docstring).

    ``a_exr``/``b_exr``: EXR paths, or dicts with ``beauty``, ``variance`` (of the mean) and
    optionally ``passes`` and ``mean_var``: the variance of the image mean per channel, for a
    render whose pixel errors are correlated (a vrlcl pass shares one set of VRLs between all
    pixels, so the default, which assumes independent pixels, Σ var / n², underestimates it; pass
    the variance over passes of the per-pass image means divided by the number of passes).
    ``png``: write a false-colour map of the per-pixel Z (mean over the channels,
    blue-white-red, ±5). ``crop``: optional (y0, y1, x0, x1). ``block`` > 1: test
    block × block pixel blocks instead of pixels (means averaged, variances averaged and divided
    by block², i.e. pixels taken as independent, which holds for Mitsuba and for vrlcl's E, D
    and R but not for its V term; the Z statistic of a block mean is closer to normal than a
    pixel's when the estimator is heavy-tailed, e.g. path-traced caustics). Returns a dict:
    ``mean_a``, ``mean_b`` (per channel), ``rel_diff`` (per channel, (a − b)/b), ``mean_se``
    (the standard error of the difference of the image means), ``mean_z`` (per channel, the
    difference of the means over ``mean_se``), ``frac_z_gt_3``,
    ``max_abs_z``, ``tests``, ``min_p``, ``bonferroni_p`` (= min(1, min_p · tests)), ``alpha``,
    ``agree`` (bonferroni_p ≥ alpha), ``dof`` ("t" or "normal"), ``block``."""
    from ..errors import VrlclError
    a, va, na, mva = _load(a_exr)
    b, vb, nb, mvb = _load(b_exr)
    if a.shape != b.shape:
        raise VrlclError(f"images differ in size: {a.shape[1]}x{a.shape[0]} vs {b.shape[1]}x{b.shape[0]}")
    if va is None and vb is None:
        raise VrlclError("neither image has a variance layer; a Z test needs at least one")
    va = np.zeros_like(a) if va is None else va
    vb = np.zeros_like(b) if vb is None else vb
    if crop is not None:
        y0, y1, x0, x1 = crop
        a, b, va, vb = (x[y0:y1, x0:x1] for x in (a, b, va, vb))
    whole = crop is None and a.shape[0] % int(block) == 0 and a.shape[1] % int(block) == 0
    if int(block) > 1:
        k = int(block)
        a, b = block_mean(a, k), block_mean(b, k)
        va, vb = block_mean(va, k) / k ** 2, block_mean(vb, k) / k ** 2
    # a tiny variance floor keeps exactly reproducible pixels (e.g. a fully covered emitter or
    # the constant sky, both variances 0) from giving Z = ±inf over float rounding: a float32
    # mean of thousands of samples rounds at up to 1e-5 relative (Mitsuba 3's sky pixels of
    # sky-fog: 5.2e-6 off the exact radiance)
    floor = (1e-5 * np.maximum(np.abs(a), np.abs(b))) ** 2 + 1e-30
    var = va + vb + floor
    z = (a - b) / np.sqrt(var)
    if na and nb:
        # Welch–Satterthwaite degrees of freedom per pixel and channel
        den = va ** 2 / (na - 1) + vb ** 2 / (nb - 1)
        dof = np.where(den > 0, (va + vb) ** 2 / np.where(den > 0, den, 1.0), 1e9)
        dof = np.clip(dof, 1.0, 1e9)
        p = two_sided_p(z, dof)
        kind = "t"
    else:
        p = two_sided_p(z)
        kind = "normal"
    finite = np.isfinite(z)
    p = np.where(finite, p, 0.0)
    n = a.shape[0] * a.shape[1]
    ma, mb = a.reshape(-1, 3).mean(0), b.reshape(-1, 3).mean(0)
    if not whole:                       # the given image-mean variances no longer apply
        mva = mvb = None
    mva = va.reshape(-1, 3).sum(0) / n ** 2 if mva is None else mva
    mvb = vb.reshape(-1, 3).sum(0) / n ** 2 if mvb is None else mvb
    se = np.sqrt(mva + mvb)
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.where(mb != 0, (ma - mb) / mb, np.where(ma == mb, 0.0, np.inf))
        mz = np.where(se > 0, (ma - mb) / se, np.where(ma == mb, 0.0, np.inf))
    tests = int(z.size)
    min_p = float(p.min()) if tests else 1.0
    bonf = min(1.0, min_p * tests)
    absz = np.where(finite, np.abs(z), np.inf)
    out = {"mean_a": ma.tolist(), "mean_b": mb.tolist(), "rel_diff": rel.tolist(),
           "mean_se": se.tolist(), "mean_z": mz.tolist(),
           "frac_z_gt_3": float(np.mean(absz > 3.0)), "max_abs_z": float(absz.max()),
           "tests": tests, "min_p": min_p, "bonferroni_p": bonf, "alpha": float(alpha),
           "agree": bool(bonf >= alpha), "dof": kind, "block": int(block)}
    if png is not None:
        from .. import imageio
        zz = np.where(finite, z, np.sign(np.nan_to_num(a - b)) * 5.0).mean(axis=2)
        imageio.write_png(png, imageio.false_colour(zz, vmin=-5.0, vmax=5.0, cmap="diverging"))
        out["png"] = str(png)
    return out


def format_report(r):
    """A few human-readable lines for :func:`compare`'s result."""
    ch = "RGB"
    lines = ["channel   mean A        mean B        rel. diff    diff/SE"]
    for i in range(3):
        lines.append(f"   {ch[i]}    {r['mean_a'][i]:<12.6g}  {r['mean_b'][i]:<12.6g}  "
                     f"{r['rel_diff'][i]:+.4%}   {r['mean_z'][i]:+.2f}")
    unit = "pixel" if r.get("block", 1) == 1 else f"{r['block']}x{r['block']} block"
    lines.append(f"Z per {unit} ({r['dof']}): |Z|>3 in {r['frac_z_gt_3']:.3%} of {r['tests']} tests, "
                 f"max |Z| {r['max_abs_z']:.2f}, Bonferroni p {r['bonferroni_p']:.3g} -> "
                 + ("AGREE" if r["agree"] else "DIFFER") + f" at alpha {r['alpha']:g}")
    return "\n".join(lines)


if __name__ == "__main__" and len(sys.argv) == 3 and sys.argv[1] == "--mitsuba-worker":
    # run as a script, Python put this file's folder (vrlcl/experiments/) first on sys.path:
    # drop it, so that none of vrlcl's module names can shadow what Mitsuba imports
    _here = os.path.dirname(os.path.abspath(__file__))
    sys.path[:] = [p for p in sys.path if os.path.abspath(p or os.curdir) != _here]
    _worker(json.loads(sys.argv[2]))
