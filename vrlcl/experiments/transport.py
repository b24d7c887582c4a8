"""The renderer against Mitsuba 3 on the test scenes (``vrlcl bench transport``): for every scene
in scenes/tests with a stored Mitsuba reference in tests/data/reference, :func:`transport`
renders it with vrlcl for a fixed time and reports the difference of the image means from the
reference and, where Mitsuba is installed, the equal-time efficiency 1/(MSE × seconds) of vrlcl
against Mitsuba 3 ``volpath`` rendered in the same run; :func:`reference_scene_names` lists the
scenes that have a reference. It needs the source checkout (scenes/ and tests/data/).
"""
from pathlib import Path

import numpy as np

from ..errors import VrlclError

ROOT = Path(__file__).resolve().parents[2]            # the checkout: vrlcl/experiments/ -> .
SCENE_DIR = ROOT / "scenes" / "tests"
REFERENCE_DIR = ROOT / "tests" / "data" / "reference"


def reference_scene_names():
    """The test scenes (names in scenes/tests) that have a stored Mitsuba reference, sorted."""
    return sorted(p.stem for p in REFERENCE_DIR.glob("*.exr")
                  if (SCENE_DIR / f"{p.stem}.xml").is_file())


RESOLVED = 2.0      # an MSE is measured where it is this many standard errors above 0 or more


def _mse(img, ref, ref_var):
    """(MSE, resolved, squared difference) of ``img`` against a reference mean: the mean squared
    difference less the reference's own variance of the mean (E[(a − r)²] = MSE(a) + Var(r) for
    an independent reference), whether that estimate is RESOLVED standard errors (over the pixels
    and channels) above 0 or more, and the squared difference itself, which bounds the MSE from
    above whatever the reference's variance. Where the reference is much noisier than the image,
    or heavy-tailed so that its own variance estimate is off (spot-fog: MSEs below 0,
    efficiencies of −30 and 1867), the estimate is not resolved, and no efficiency is computed
    from it."""
    sq = (np.asarray(img, np.float64) - ref) ** 2
    d = sq - ref_var
    mse = float(d.mean())
    return mse, mse > RESOLVED * float(d.std()) / np.sqrt(d.size), float(sq.mean())


def _median(values):
    """The median of the values that are not None; None if there are none."""
    v = [x for x in values if x is not None]
    return float(np.median(v)) if v else None


def layer_shares(film, layers):
    """Each layer's share of the image's variance of the mean (mean over pixels and channels),
    the layers taken as independent: which term limits a render at equal time."""
    v = {k: float(film.variance_of_mean(k).mean()) for k in layers}
    total = sum(v.values())
    return {k: (x / total if total > 0 else 0.0) for k, x in v.items()}


def transport(names, seconds=20.0, device=None, repeats=1, direct_samples="auto",
              residual_samples="auto"):
    """Per test scene (scenes/tests with a stored Mitsuba reference): vrlcl's image-mean
    difference from the reference per channel, and the equal-time efficiency
    (MSE × seconds of Mitsuba 3 volpath) / (MSE × seconds of vrlcl, adaptive, every layer, the
    render's default VRLs per pass), both
    rendered now in one run, ``repeats`` times with other seeds; vrlcl's seconds are its passes'
    wall time (host and device) after a warm-up pass, Mitsuba's its render time after an
    untimed render that compiles its kernels (reference.render_mitsuba's ``warm_up``: without
    it the first repeat of each scene paid Dr.Jit's compile, sky-fog's Mitsuba went 6.1 → 1.35
    in efficiency between a first run and a second). Rows hold the medians over repeats
    (``efficiency_vs_mitsuba``), every repeat's value and the Mitsuba variant used; each repeat
    also has vrlcl's ``samples`` per pass (VRLs, direct and residual samples) and every layer's
    ``layer_share`` of its variance (:func:`layer_shares`), the row the median share.
    ``direct_samples``, ``residual_samples``: vrlcl's samples per pixel and pass (Settings; the
    pilots of "auto" are setup, like the slicing's, outside vrlcl's seconds). A repeat whose MSE
    the reference does not resolve (:func:`_mse`) has efficiency None, and the row's median is
    over the others (None if none). Where Mitsuba's MSE is resolved and vrlcl's is not, the
    repeat has ``efficiency_at_least``, from vrlcl's squared difference, which bounds its MSE;
    a row none of whose repeats is resolved has the smallest of those bounds."""
    import tempfile
    from .. import imageio
    from ..integrator import Renderer, Settings
    from ..scene import load_scene
    from . import reference
    try:
        reference.mitsuba_python()
        have_mitsuba = True
    except VrlclError:
        have_mitsuba = False
    out = {}
    for name in names:
        xml = SCENE_DIR / f"{name}.xml"
        ref = imageio.read_exr(REFERENCE_DIR / f"{name}.exr")
        reps = []
        for rep in range(repeats):
            r = Renderer(load_scene(xml), Settings(method="adaptive", seed=77 + rep,
                                                 direct_samples=direct_samples,
                                                 residual_samples=residual_samples), device=device)
            r.render_pass()                              # warm-up: first-launch compiles
            r.film = type(r.film)(r.width, r.height, layers=r.layers)
            r.history.clear()
            r.run(seconds=seconds, progress=False)
            img = r.film.beauty()
            mse, resolved, sq = _mse(img, ref["beauty"], ref["variance"])
            row = {"vrlcl_seconds": r.totals()["wall"], "vrlcl_passes": r.film.passes,
                   "vrlcl_mse": mse,
                   "mean_rel_diff": (img.reshape(-1, 3).mean(0) / ref["beauty"].reshape(-1, 3).mean(0) - 1).tolist(),
                   "layer_share": layer_shares(r.film, r.layers),
                   "samples": {"vrls": r.settings.vrls, **r.allocator.counts()}}
            if have_mitsuba:
                with tempfile.TemporaryDirectory() as tmp:
                    probe = reference.render_mitsuba(xml, Path(tmp) / "p.exr", 64, passes=2,
                                                     seed=901 + 2 * rep, warm_up=True)
                    spp = max(2, int(64 * seconds / max(probe["seconds"], 1e-3)) // 2 * 2)
                    info = reference.render_mitsuba(xml, Path(tmp) / "m.exr", spp, passes=2,
                                                    seed=902 + 2 * rep, warm_up=True)
                    m = imageio.read_exr(Path(tmp) / "m.exr")
                m_mse, m_resolved, _ = _mse(m["beauty"], ref["beauty"], ref["variance"])
                row.update({"mitsuba_seconds": info["seconds"], "mitsuba_spp": info["spp"],
                            "mitsuba_variant": info["variant"], "mitsuba_mse": m_mse})
                m_cost = m_mse * row["mitsuba_seconds"]
                row["efficiency_vs_mitsuba"] = (m_cost / (mse * row["vrlcl_seconds"])
                                                if resolved and m_resolved else None)
                if m_resolved and not resolved and sq > 0:    # vrlcl's MSE is at most sq
                    row["efficiency_at_least"] = m_cost / (sq * row["vrlcl_seconds"])
            reps.append(row)
        med = {k: (_median([x[k] for x in reps]) if k == "efficiency_vs_mitsuba"
                   else float(np.median([x[k] for x in reps])) if isinstance(reps[0][k], (int, float))
                   else reps[0][k])
               for k in reps[0] if k not in ("mean_rel_diff", "efficiency_at_least", "layer_share",
                                             "samples")}
        bounds = [x["efficiency_at_least"] for x in reps if "efficiency_at_least" in x]
        if med.get("efficiency_vs_mitsuba", 0) is None and len(bounds) == len(reps):
            med["efficiency_at_least"] = float(min(bounds))
        med["mean_rel_diff"] = np.median([x["mean_rel_diff"] for x in reps], axis=0).tolist()
        med["layer_share"] = {k: float(np.median([x["layer_share"][k] for x in reps]))
                              for k in reps[0]["layer_share"]}
        med["repeats"] = reps
        out[name] = med
    return out
