"""End-to-end tests of the pass pipeline on PoCL: light-tracing energy, reproducibility, and the
three methods (adaptive, fixed-β, unclustered) converging to the same VRL image."""
from pathlib import Path

import numpy as np
import pytest

import vrlcl
from vrlcl.integrator import Renderer, Settings
from vrlcl.lighttrace import LightTracer
from vrlcl.scene.device import DeviceScene

CORNELL = str(Path(__file__).resolve().parents[1] / "scenes" / "cornell-fog.xml")

FURNACE_XML = """<scene version="3.0.0">
    <medium type="homogeneous" id="fog">
        <rgb name="sigma_t" value="{st}"/>
        <float name="scale" value="2"/>
        <rgb name="albedo" value="{alb}"/>
    </medium>
    <sensor type="perspective">
        <float name="fov" value="40"/>
        <transform name="to_world"><lookat origin="0, 0, 2" target="0, 0, 0" up="0, 1, 0"/></transform>
        <ref id="fog"/>
        <film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="8"/></film>
    </sensor>
    <shape type="sphere">
        <float name="radius" value="{radius}"/>
        <bsdf type="null"/>
        <ref name="interior" id="fog"/>
    </shape>
    {emitter}
</scene>
"""


def _short_vrl_integral(vrls, sigma_t, nodes=48):
    """Σ_l Φ_l ∫_0^ℓ T_l(v) dv per channel, T_l = T_c / P_surv of the channel mixture (§3),
    by Gauss–Legendre quadrature on each VRL."""
    x, w = np.polynomial.legendre.leggauss(nodes)
    L = vrls["length"].astype(np.float64)
    v = 0.5 * (x[None, :] + 1.0) * L[:, None]                      # (V, nodes)
    T = np.exp(-sigma_t[None, None, :] * v[..., None])             # (V, nodes, 3)
    tl = T / T.mean(axis=-1, keepdims=True)                        # T_c / P_surv
    integ = 0.5 * L[:, None] * np.einsum("n,vnc->vc", w, tl)
    phi = np.stack([vrls["pr"], vrls["pg"], vrls["pb"]], 1).astype(np.float64)
    return phi * integ


POINT_LIGHT = """<emitter type="point">
        <point name="position" x="0" y="0" z="0"/><rgb name="intensity" value="1, 2, 3"/><ref id="fog"/>
    </emitter>"""
SPOT_LIGHT = """<emitter type="spot">
        <float name="cutoff_angle" value="40"/><float name="beam_width" value="25"/>
        <rgb name="intensity" value="1, 2, 3"/><ref id="fog"/>
        <transform name="to_world"><lookat origin="0, 0, 0" target="1, 2, 3" up="0, 0, 1"/></transform>
    </emitter>"""


@pytest.mark.parametrize("light", ["point", "spot"])
def test_light_tracing_energy_in_an_absorbing_furnace(tmp_path, dctx, light):
    """A point or spot light of intensity I deep inside a medium ball (escape ~ e^-30): every watt
    is absorbed, so ∫ fluence dV = I Ω / σa per channel (Ω = 4π for a point light, the spot's
    ∫ falloff dω = 2π(1 − (sin c − sin b)/(c − b)) for cutoff c and beam b), and the short-VRL
    track-length sum Σ Φ_l ∫ T_l dv is an unbiased estimator of it (ALGORITHM.md §2–§3)."""
    st = np.array([1.0, 1.5, 2.0])
    alb = np.array([0.5, 0.6, 0.7])
    radius = 40.0
    path = tmp_path / "furnace.xml"
    path.write_text(FURNACE_XML.format(st=", ".join(map(str, st / 2)), alb=", ".join(map(str, alb)),
                                       radius=radius, emitter=POINT_LIGHT if light == "point" else SPOT_LIGHT))
    scene = vrlcl.load_scene(path)
    ds = DeviceScene(dctx, scene)
    lt = LightTracer(dctx, ds)
    n_paths, batches = 4096, 8
    per_batch = []
    for b in range(batches):
        v = lt.trace(seed=7, pass_index=b, num_paths=n_paths)
        per_batch.append(_short_vrl_integral(v, st).sum(axis=0))
    per_batch = np.array(per_batch)                                   # each already / N_p
    mean = per_batch.mean(0)
    se = per_batch.std(0, ddof=1) / np.sqrt(batches)
    c, b = np.radians(40.0), np.radians(25.0)
    omega = 4 * np.pi if light == "point" else 2 * np.pi * (1 - (np.sin(c) - np.sin(b)) / (c - b))
    expected = omega * np.array([1.0, 2.0, 3.0]) / ((1 - alb) * st)
    # 4 standard errors per channel (3 channels): a false alarm rate below 2e-4
    assert np.all(np.abs(mean - expected) < 4 * se), (mean, expected, se)
    assert np.all(se / expected < 0.05), "the test has too little power"
    assert lt.nonfinite_paths == 0


def _renderer(method, seed=3, res=24, **kw):
    scene = vrlcl.load_scene(CORNELL, {"res": str(res)})
    return Renderer(scene, Settings(method=method, seed=seed, vrls=100, components=("vrl",), **kw))


def test_render_is_reproducible_bit_for_bit():
    a = _renderer("adaptive").run(passes=2, progress=False)
    b = _renderer("adaptive").run(passes=2, progress=False)
    assert np.array_equal(a.film.mean("vrl"), b.film.mean("vrl"))
    assert np.array_equal(a.film.variance("vrl"), b.film.variance("vrl"))
    c = _renderer("adaptive", seed=4).run(passes=2, progress=False)
    assert not np.array_equal(a.film.mean("vrl"), c.film.mean("vrl"))


@pytest.fixture(scope="module")
def three_methods():
    """Renders with independent seeds (shared VRLs and random numbers would correlate the
    images and make the Z test lenient); "auto" is the adaptive method at its defaults,
    automatic α and slices (C.3) and the K = 1+1 gather (C.4)."""
    out = {}
    for seed, (name, method, kw) in enumerate((
            ("unclustered", "unclustered", {}), ("adaptive", "adaptive", {"alpha": 16, "slices": 16}),
            ("fixed", "fixed", {"beta": 10, "alpha": 16, "slices": 16}), ("auto", "adaptive", {}),
            ("near", "adaptive", {"alpha": 16, "slices": 16, "near_field": 0.5, "defensive": 0.0}))):
        r = _renderer(method, seed=11 + seed, res=24, **kw)
        r.pass_means = []
        r.run(passes=24, progress=False,
              callback=lambda rr, st: rr.pass_means.append(rr.last_pass_images["vrl"].mean()))
        out[name] = r
    return out


@pytest.mark.parametrize("method", ["adaptive", "fixed", "auto", "near"])
def test_clustered_methods_converge_to_the_unclustered_image(three_methods, method):
    """Per-pixel test of the clustered image against the unclustered one (independent
    renders), with the variance of both means estimated from their 24 passes: Welch's t with
    its Satterthwaite degrees of freedom (vrlcl.experiments.reference.compare; a normal
    quantile would be too lax for variances estimated from 24 passes), Bonferroni-corrected over
    pixels and channels at α = 0.01 overall. Plus the image mean: within 4 combined standard
    errors."""
    from vrlcl.experiments import reference
    a, b = three_methods[method].film, three_methods["unclustered"].film
    r = reference.compare(*({"beauty": f.mean("vrl"), "variance": f.variance_of_mean("vrl"),
                             "passes": f.passes} for f in (a, b)), alpha=0.01)
    assert r["agree"], reference.format_report(r)
    # the image means, with standard errors from the spread of the per-pass image means (the
    # pixels of a pass share its VRLs, so their errors are correlated: per-pixel variances
    # divided by the pixel count would understate it)
    pa, pb = (np.array(three_methods[k].pass_means) for k in (method, "unclustered"))
    ma, mb = a.mean("vrl").mean(), b.mean("vrl").mean()
    assert np.isclose(pa.mean(), ma, rtol=1e-5) and np.isclose(pb.mean(), mb, rtol=1e-5)
    se = np.sqrt(pa.var(ddof=1) / pa.size + pb.var(ddof=1) / pb.size)
    assert abs(ma - mb) < 4 * se, (ma, mb, se)


def test_auto_alpha_and_slices_show_in_the_sidecar(three_methods):
    info = three_methods["auto"].sidecar()["slicing"]
    assert info["alpha"] == "auto" and info["slices"] == "auto"
    assert info["clusters_per_pixel"] >= 1 and info["chosen_slices"] >= 1
    sc = three_methods["auto"].sidecar()
    # R_MIN = 8 rows per slice: each slice rounds P_s/α to a whole number of rows (≥ 2)
    S = info["chosen_slices"]
    assert all(abs(p["rows"] - 8 * S) <= S / 2 + 1 for p in sc["per_pass"]), [p["rows"] for p in sc["per_pass"]]
    rows_with_work = sc["pair_evaluations"]["preprocessing"] / sc["vrls_total"]      # per pass
    assert 0 < rows_with_work <= np.mean([p["rows"] for p in sc["per_pass"]])
    fixed = three_methods["adaptive"].sidecar()["slicing"]
    assert fixed["chosen_alpha"] == 16 and fixed["chosen_slices"] == 16


def test_near_field_pairs_are_counted_and_only_where_asked(three_methods):
    """The "near" render of the Z test above evaluated a real share of its gather pairs in the
    near field (so that test covers both parts of the estimator); unclustered and fixed
    renders have none."""
    sc = three_methods["near"].sidecar()
    assert sc["slicing"]["chosen_near_field"] == 0.5
    pe = sc["pair_evaluations"]
    assert 0.05 * pe["rendering"] < pe["near_field"] < 0.95 * pe["rendering"], pe
    assert all(p["n_near"] <= p["n_rend"] for p in sc["per_pass"])
    for name in ("unclustered", "adaptive", "fixed"):
        r = three_methods[name]
        assert r.sidecar()["pair_evaluations"]["near_field"] == (0 if name == "unclustered" else
                                                                  r.totals()["n_near"])
    assert three_methods["unclustered"].near_field == 0.0


def test_adaptive_has_a_lower_convergence_constant_than_unclustered(three_methods):
    """c = pair evaluations per pass × mean per-pixel variance of one pass (passes are
    independent, so the variance over passes estimates the MSE of an unbiased pass)."""
    def c(r):
        t = r.totals()
        return (t["n_prep"] + t["n_rend"]) / t["passes"] * r.film.variance("vrl").mean()
    ca, cu = c(three_methods["adaptive"]), c(three_methods["unclustered"])
    assert ca < cu, (ca, cu)


def test_sidecar_counts_pairs_per_stage(three_methods):
    r = three_methods["adaptive"]
    sc = r.sidecar()
    assert sc["pair_evaluations"]["preprocessing"] > 0
    assert sc["pair_evaluations"]["rendering"] > 0
    assert sc["passes"] == 24 and len(sc["per_pass"]) == 24
    assert all(p["mean_clusters_per_slice"] >= 1 for p in sc["per_pass"])
    assert {"matrix", "clustering", "gather", "light_tracing", "eye_pass"} <= set(sc["seconds"]["stages"])
    u = three_methods["unclustered"].sidecar()
    assert u["pair_evaluations"]["preprocessing"] == 0


def test_pixels_that_see_nothing_cost_no_pairs(dctx):
    """The default camera sees a little of the empty space around the open box: those pixels
    have neither an eye segment in the fog nor a surface end, the gather skips them, and the
    pair count (the work in the convergence constant) leaves them out."""
    scene = vrlcl.load_scene(CORNELL, {"res": "24"})
    r = Renderer(scene, Settings(method="unclustered", vrls=40, components=("vrl",)), device=dctx)
    st = r.render_pass()
    seen = r.eye.gather_mask()
    assert 0 < seen.sum() < seen.size                   # some pixels look past the box
    assert st.n_rend == st.vrls * seen.sum()
    edge = ~seen.reshape(24, 24)
    assert np.all(r.film.mean("vrl")[edge] == 0)
    a = Renderer(scene, Settings(method="adaptive", vrls=40, alpha=8, slices=6, near_field=0,
                                 components=("vrl",)), device=dctx)
    st = a.render_pass()
    counts = np.diff(a.last_clustering.offsets)
    lst = np.where(a.slice_id >= 0, a.slice_id, a.last_clustering.num_slices)
    assert st.n_rend == counts[lst][a.eye.gather_mask()].sum() < counts[lst].sum()
    assert st.n_near == 0
    # with a near field, a pixel's near VRLs replace its list's draws of them: the pixels
    # without work still cost nothing, and every pixel with work costs its far list entries
    # plus its near VRLs (at most every VRL and the whole list)
    b = Renderer(scene, Settings(method="adaptive", vrls=40, alpha=8, slices=6, near_field=1.0,
                                 components=("vrl",)), device=dctx)
    st = b.render_pass()
    counts = np.diff(b.last_clustering.offsets)
    lst = np.where(b.slice_id >= 0, b.slice_id, b.last_clustering.num_slices)
    work = b.eye.gather_mask()
    assert 0 < st.n_near <= st.n_rend <= (counts[lst][work] + st.vrls).sum()
    assert np.all(b.film.mean("vrl")[~work.reshape(24, 24)] == 0)


FOG_BALL = str(Path(__file__).resolve().parents[1] / "scenes" / "tests" / "fog-ball.xml")


def test_a_medium_only_view_is_sliced_and_stays_unbiased(dctx):
    """fog-ball shows no surface: every pixel that sees the ball has eye segments and no hit.
    Such pixels are sliced by where their eye path enters the medium (the first segment's
    origin and direction) instead of all taking the fallback's fixed N/5 clusters, and the
    adaptive VRL image still matches the unclustered one within noise (Welch, Bonferroni)."""
    from vrlcl.experiments import reference
    scene = vrlcl.load_scene(FOG_BALL, {"res": "16"})
    out = {}
    for seed, method in enumerate(("adaptive", "unclustered")):
        r = Renderer(scene, Settings(method=method, seed=21 + seed, vrls=60, components=("vrl",)),
                     device=dctx)
        out[method] = r.run(passes=24, progress=False)
    a = out["adaptive"]
    a.eye.trace(a.settings.seed, 0, centre=True)       # the pixel-centre rays the slices used
    h = a.eye.read_hits()
    ball = h["nseg"] > 0
    assert ball.any() and not (h["shape"] >= 0).any()
    info = a.sidecar()["slicing"]
    assert info["chosen_slices"] >= 1 and info["sliced_pixels"] == ball.sum()
    assert np.all(a.slice_id[ball] >= 0) and np.all(a.slice_id[~ball] < 0)
    r = reference.compare(*({"beauty": f.mean("vrl"), "variance": f.variance_of_mean("vrl"),
                             "passes": f.passes} for f in (a.film, out["unclustered"].film)),
                          alpha=0.01)
    assert r["agree"], reference.format_report(r)


SLABS_XML = """<scene version="3.0.0">
    <sensor type="perspective">
        <float name="fov" value="20"/>
        <transform name="to_world"><lookat origin="0, 0, 8" target="0, 0, 0" up="0, 1, 0"/></transform>
        <film type="hdrfilm"><integer name="width" value="12"/><integer name="height" value="12"/>
            <rfilter type="box"/></film>
    </sensor>
    <medium type="homogeneous" id="fog">
        <float name="sigma_t" value="1.2"/><float name="albedo" value="0.8"/>
    </medium>
    <shape type="cube"><transform name="to_world"><scale x="1" y="1" z="0.25"/>
        <translate z="1.5"/></transform><bsdf type="null"/><ref name="interior" id="fog"/></shape>
    <shape type="cube"><transform name="to_world"><scale x="1" y="1" z="0.25"/></transform>
        <bsdf type="null"/><ref name="interior" id="fog"/></shape>
    <shape type="cube"><transform name="to_world"><scale x="1" y="1" z="0.25"/>
        <translate z="-1.5"/></transform><bsdf type="null"/><ref name="interior" id="fog"/></shape>
    <emitter type="point"><point name="position" x="2.5" y="1" z="0"/>
        <rgb name="intensity" value="20, 20, 20"/></emitter>
</scene>"""


def test_eye_segments_beyond_max_segments_are_thinned_unbiased(tmp_path):
    """Every eye ray through three separate fog slabs in vacuum has three segments. With
    max_segments = 1 the eye pass keeps one of them at random, weighted by 3, so D + V keep the
    mean of max_segments = 3 (a Z test on the per-pass image means, which are independent across
    passes); the sidecar counts the segments thinned. Dropping the two others instead (as before)
    loses about half of the image."""
    path = tmp_path / "slabs.xml"
    path.write_text(SLABS_XML)
    means, thinned = {}, {}
    for ms in (1, 3):
        r = Renderer(vrlcl.load_scene(path), Settings(method="adaptive", vrls=40, max_segments=ms,
                                                      seed=20 + ms, components=("direct", "vrl")))
        per_pass = []
        r.run(passes=60, progress=False, callback=lambda rr, st: per_pass.append(
            sum(img.mean() for img in rr.last_pass_images.values())))
        per_pass = np.array(per_pass)
        means[ms] = (per_pass.mean(), per_pass.std(ddof=1) / np.sqrt(len(per_pass)))
        thinned[ms] = r.sidecar()["eye_segments_thinned"]
    assert thinned[1] > 0 and thinned[3] == 0
    (m1, s1), (m3, s3) = means[1], means[3]
    assert s3 < 0.05 * m3, "too noisy to be a test"
    assert abs(m1 - m3) < 4.5 * np.hypot(s1, s3), (means, thinned)


SPOT_FLOOR_XML = """<scene version="3.0.0">
    <sensor type="perspective">
        <float name="fov" value="60"/>
        <transform name="to_world"><lookat origin="0, 3, 0" target="0, 0, 0" up="0, 0, -1"/></transform>
        <film type="hdrfilm"><integer name="width" value="24"/><integer name="height" value="24"/>
              <rfilter type="box"/></film>
    </sensor>
    <shape type="rectangle">
        <transform name="to_world"><rotate x="1" angle="-90"/><scale value="3"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.5, 0.5, 0.5"/></bsdf>
    </shape>
    <emitter type="spot">
        <float name="cutoff_angle" value="35"/><float name="beam_width" value="15"/>
        <rgb name="intensity" value="4, 5, 6"/>
        <transform name="to_world"><lookat origin="0.3, 1, 0.2" target="-0.2, 0, 0.1" up="0, 0, 1"/></transform>
    </emitter>
</scene>"""


def test_spot_light_on_a_floor_matches_the_falloff_formula(tmp_path):
    """Direct light of Mitsuba 3's spot on a diffuse floor in vacuum against the closed form
    L = ρ/π · I · falloff(θ) · cos θ_floor / d², averaged over each pixel on a 64×64 grid (a
    16×16 grid's error, at the cone's edge, exceeded the noise of the 256 stratified samples
    that auto chooses here): a Z test per pixel on the film's variance of the mean (pixel jitter
    is the only noise), plus the image mean within 4 standard errors."""
    path = tmp_path / "spot.xml"
    path.write_text(SPOT_FLOOR_XML)
    scene = vrlcl.load_scene(path)
    r = Renderer(scene, Settings(components=("direct",)))
    r.run(passes=48, progress=False)
    img, var = r.film.mean("direct"), r.film.variance_of_mean("direct")
    o, fwd, right, up = scene.camera.basis()
    g = (np.arange(64) + 0.5) / 64
    u = ((np.arange(24)[:, None] + g[None, :]) / 24).reshape(-1)           # film x, 24·64
    su, sv = np.meshgrid(u, u)                                              # (rows v, cols u)
    d = fwd + (2 * su - 1)[..., None] * right + (1 - 2 * sv)[..., None] * up
    x = o + (-o[1] / d[..., 1])[..., None] * d                             # on the floor y = 0
    sp = scene.point_emitters[0]
    v = x - sp.position
    dist = np.linalg.norm(v, axis=-1)
    theta = np.arccos(np.clip(v @ sp.direction / dist, -1, 1))
    c, b = sp.cutoff, sp.beam
    fall = np.where(theta <= b, 1.0, np.clip((c - theta) / (c - b), 0.0, 1.0))
    fall = np.where(np.cos(theta) > np.cos(c), fall, 0.0)
    cos_floor = sp.position[1] / dist
    L = (0.5 / np.pi) * fall * cos_floor / dist ** 2
    expected = L.reshape(24, 64, 24, 64).mean((1, 3))[..., None] * np.asarray(sp.intensity)
    assert expected.max() > 0 and (expected == 0).mean() > 0.1        # the cone's edge is in view
    lit = var > 0
    z = (img[lit] - expected[lit]) / np.sqrt(var[lit])
    assert np.abs(z).max() < 5.5, np.abs(z).max()
    se = np.sqrt(var.sum()) / img.size
    assert abs(img.mean() - expected.mean()) < 4 * se + 1e-4 * expected.mean()
    assert np.all(img[~lit] == 0) and np.all(expected[~lit] < 1e-3 * expected.max())


def test_emission_cone_holds_the_shapes_and_keeps_a_narrow_cones_precision():
    """scene/device.py emission_cone: from a light in vacuum outside the shapes' bounding sphere,
    the cone of directions tangent to it (a narrow one's 1 − cos θ to float64 precision); every
    direction from inside it, from inside a medium, or without shapes."""
    from vrlcl.scene import model
    from vrlcl.scene.device import emission_cone, shapes_bounding_sphere
    scene = vrlcl.load_scene(str(Path(__file__).resolve().parents[1] / "scenes" / "tests" / "fog-ball.xml"))
    c, r = shapes_bounding_sphere(scene)
    assert np.allclose(c, 0.0, atol=1e-12) and 1.0 < r < 1.01         # the ball itself, + margin
    axis, om = emission_cone((2.0, 2.0, 1.0), None, (c, r))
    assert np.allclose(axis, -np.array([2.0, 2.0, 1.0]) / 3.0)
    assert om == pytest.approx(1.0 - np.sqrt(1.0 - (r / 3.0) ** 2), rel=1e-12)
    assert 0.028 < om / 2.0 < 0.03                                    # 2.9 % of the sphere
    far = emission_cone((1e4, 0.0, 0.0), None, ((0.0, 0.0, 0.0), 1.0))[1]
    assert far == pytest.approx(0.5e-8 * (1 + 0.25e-8), rel=1e-6)      # θ²/2, not 0 by cancellation
    assert emission_cone((0.5, 0.0, 0.0), None, (c, r))[1] == 2.0      # inside the sphere
    fog = model.Medium(sigma_t=np.ones(3), albedo=np.ones(3))
    assert emission_cone((2.0, 2.0, 1.0), fog, (c, r))[1] == 2.0       # paths cross the medium
    assert emission_cone((2.0, 2.0, 1.0), None, None)[1] == 2.0


def test_point_light_paths_toward_the_shapes_alone_render_the_same_vrl_layer(dctx, monkeypatch):
    """fog-ball's point light sends its light paths into the cone of its ball only (trace_lights.cl,
    weight: the cone's solid angle): against paths over the whole sphere, the VRL layer's image
    mean agrees by a Z test over independent passes, with 10× fewer light paths per pass."""
    from vrlcl.scene import device as device_mod
    path = Path(__file__).resolve().parents[1] / "scenes" / "tests" / "fog-ball.xml"
    stats, paths = {}, {}
    for name in ("cone", "sphere"):
        if name == "sphere":
            monkeypatch.setattr(device_mod, "emission_cone", lambda *a, **k: ((0.0, 0.0, 1.0), 2.0))
        scene = vrlcl.load_scene(str(path), {"res": "16"})
        r = Renderer(scene, Settings(method="unclustered", components=("vrl",), vrls=100,
                                     seed=11 if name == "cone" else 12), device=dctx)
        per_pass = []
        r.run(passes=60, progress=False,
              callback=lambda rr, st: per_pass.append(rr.last_pass_images["vrl"].mean()))
        stats[name] = (np.mean(per_pass), np.std(per_pass, ddof=1) / np.sqrt(len(per_pass)))
        paths[name] = r.num_paths
    (m1, s1), (m2, s2) = stats["cone"], stats["sphere"]
    assert abs(m1 - m2) < 4.0 * np.hypot(s1, s2), stats
    assert s1 < 0.05 * m1                                   # the test can see a 20 % bias
    assert paths["cone"] * 10 < paths["sphere"], paths


def test_lane_cost_is_timed_or_taken_as_given(dctx):
    """--lane-cost auto times the gather's batches at setup (T(0) <= T(1) <= T(8) up to timing
    noise, X clamped to [0, 8]) and the sidecar records it; a number is used as given."""
    scene = vrlcl.load_scene(CORNELL, {"res": "24"})
    r = Renderer(scene, Settings(method="adaptive", vrls=40, alpha=8, slices=6, lane_cost="auto",
                                 components=("vrl",)), device=dctx)
    info = r.sidecar()["slicing"]
    assert 0.0 <= info["lane_cost"] <= Renderer.LANE_COST_MAX and info["lane_cost"] == r.lane_cost
    assert set(info["lane_cost_ms"]) == {"T0", "T1", "T8"}
    st = r.render_pass()
    assert st.n_rend > 0 and np.isfinite(r.film.mean("vrl")).all()
    g = Renderer(scene, Settings(method="adaptive", vrls=40, alpha=8, slices=6, lane_cost=2.5,
                                 components=("vrl",)), device=dctx)
    assert g.lane_cost == 2.5 and "lane_cost_ms" not in g.sidecar()["slicing"]
    with pytest.raises(vrlcl.VrlclError):
        Settings(lane_cost=-1).validate()


GALLERY = sorted((Path(__file__).resolve().parents[1] / "scenes" / "gallery").glob("*.xml"))


@pytest.mark.parametrize("path", GALLERY, ids=[p.stem for p in GALLERY])
def test_gallery_scenes_render(dctx, path):
    """Every gallery scene loads and renders a small adaptive pass of every layer: finite, lit,
    and with light in every layer (the plugins they combine all reach the image)."""
    scene = vrlcl.load_scene(str(path), {"res": "24"})
    r = Renderer(scene, Settings(vrls=60, seed=3), device=dctx).run(passes=2, progress=False)
    for layer in ("direct", "vrl", "residual"):
        img = r.film.mean(layer)
        assert np.all(np.isfinite(img)) and img.mean() > 0, layer
