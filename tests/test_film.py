"""Film accumulation, render state, and image/sidecar I/O (numpy + OpenEXR, no OpenCL)."""

import json

import numpy as np
import pytest

from vrlcl.errors import VrlclError
from vrlcl.film import Film
from vrlcl.imageio import (false_colour, read_exr, read_sidecar, srgb_encode, to_jsonable,
                           write_exr, write_png, write_sidecar)

H, W = 5, 7   # deliberately not square, to catch transposes


def _passes(rng, n, layers=("direct", "vrl", "residual")):
    """n passes with correlated layers (vrl and residual share a term)."""
    out = []
    for _ in range(n):
        shared = rng.normal(size=(H, W, 3))
        out.append({
            "direct": 1.0 + 0.1 * rng.normal(size=(H, W, 3)),
            "vrl": 2.0 + shared + 0.2 * rng.normal(size=(H, W, 3)),
            "residual": -0.5 * shared + 0.3 * rng.normal(size=(H, W, 3)),
        })
    return [{k: p[k] for k in layers} for p in out]


# ---------------------------------------------------------------------------------------------
# Accumulation
# ---------------------------------------------------------------------------------------------
def test_mean_and_variance_match_numpy():
    rng = np.random.default_rng(1)
    passes = _passes(rng, 9)
    film = Film(W, H)
    for p in passes:
        film.add_pass({k: v.astype(np.float32) for k, v in p.items()})
    assert film.passes == 9 and film.rng_counter == 9
    for name in film.layers:
        stack = np.stack([p[name].astype(np.float32).astype(np.float64) for p in passes])
        np.testing.assert_allclose(film.mean(name), stack.mean(0), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(film.variance(name), stack.var(0, ddof=1), rtol=1e-10)
        np.testing.assert_allclose(film.variance_of_mean(name), stack.var(0, ddof=1) / 9,
                                   rtol=1e-10)
    beauty = np.stack([sum(p[k].astype(np.float32).astype(np.float64) for k in p)
                       for p in passes])
    np.testing.assert_allclose(film.beauty(), beauty.mean(0), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(film.variance("beauty"), beauty.var(0, ddof=1), rtol=1e-10)
    # Layers correlate (vrl and residual share a term): the beauty's variance is NOT the sum.
    summed = sum(film.variance(k) for k in film.layers)
    assert not np.allclose(film.variance("beauty"), summed, rtol=0.05)


def test_welford_is_stable_with_large_offset():
    rng = np.random.default_rng(2)
    film = Film(W, H, layers=("vrl",))
    xs = [1e6 + rng.normal(size=(H, W, 3)) for _ in range(50)]
    for x in xs:
        film.add_pass({"vrl": x})
    np.testing.assert_allclose(film.variance("vrl"), np.var(xs, axis=0, ddof=1), rtol=1e-6)


def test_variance_zero_before_two_passes_and_flat_input():
    film = Film(W, H, layers=("vrl",))
    assert not film.has_variance
    assert np.all(film.variance("vrl") == 0) and np.all(film.mean("vrl") == 0)
    film.add_pass({"vrl": np.ones((H * W, 3), np.float32)})     # (H*W, 3) accepted
    assert np.all(film.variance_of_mean("beauty") == 0)
    np.testing.assert_array_equal(film.beauty(), 1.0)


def test_bad_passes_are_rejected_without_side_effects():
    film = Film(W, H)
    p = _passes(np.random.default_rng(3), 1)[0]
    with pytest.raises(ValueError, match="missing"):
        film.add_pass({"direct": p["direct"], "vrl": p["vrl"]})
    with pytest.raises(ValueError, match="unknown"):
        film.add_pass({**p, "bogus": p["vrl"]})
    with pytest.raises(ValueError, match="shape"):
        film.add_pass({**p, "vrl": np.zeros((W, H, 3))})           # transposed
    with pytest.raises(ValueError):
        film.add_pass(p, nonfinite={"nope": 1})
    assert film.passes == 0 and film.rng_counter == 0
    with pytest.raises(KeyError):
        film.mean("nope")
    with pytest.raises(ValueError):
        Film(W, H, layers=("vrl", "beauty"))


def test_nonfinite_guard_and_kernel_counts():
    film = Film(W, H, layers=("direct", "vrl"))
    ok = np.ones((H, W, 3))
    bad = ok.copy()
    bad[1, 2, 0] = np.nan
    bad[3, 4, 2] = np.inf
    bad[0, 0, :] = -np.inf
    guarded = film.add_pass({"direct": ok, "vrl": bad}, nonfinite={"vrl": 5})
    assert guarded == {"direct": 0, "vrl": 3}
    film.add_pass({"direct": ok, "vrl": ok}, nonfinite={"direct": 2, "vrl": 1})
    assert np.all(np.isfinite(film.beauty())) and np.all(np.isfinite(film.variance("beauty")))
    m = film.mean("vrl")
    assert m[1, 2, 0] == 0.5 and m[1, 2, 1] == 0.5      # whole pixel zeroed in pass 1
    assert m[2, 2, 0] == 1.0
    assert bad[1, 2, 0] != bad[1, 2, 0]                  # caller's array not modified
    st = film.stats()
    assert st["nonfinite"]["vrl"] == {"kernel_samples": 6, "film_pixels": 3}
    assert st["nonfinite"]["direct"] == {"kernel_samples": 2, "film_pixels": 0}
    assert st["nonfinite_total"] == 11


def test_aux_layers():
    film = Film(W, H, layers=("vrl",))
    ids = np.arange(H * W, dtype=np.int32).reshape(H, W)
    film.set_aux("slice_id", ids)
    film.set_aux("v_trace", np.zeros((H, W, 3)))
    ids[0, 0] = 99                                       # stored as a copy
    assert film.aux("slice_id")[0, 0] == 0
    assert film.aux_names == ("slice_id", "v_trace")
    with pytest.raises(ValueError):
        film.set_aux("vrl", ids)
    with pytest.raises(ValueError):
        film.set_aux("x", np.zeros((W, H)))
    layers = film.exr_layers()
    assert set(layers) == {"beauty", "variance", "vrl", "vrl.variance", "slice_id", "v_trace"}


# ---------------------------------------------------------------------------------------------
# State / resume
# ---------------------------------------------------------------------------------------------
def test_state_roundtrip_and_resume_equals_uninterrupted(tmp_path):
    rng = np.random.default_rng(4)
    passes = _passes(rng, 6)
    full = Film(W, H)
    for p in passes:
        full.add_pass(p, nonfinite={"vrl": 1})

    part = Film(W, H)
    for p in passes[:4]:
        part.add_pass(p, nonfinite={"vrl": 1})
    part.set_aux("clusters", np.full((H, W), 3.0))
    part.metadata = {"scene": "box.xml", "hash": "abc", "elapsed": np.float64(1.5),
                     "spp": np.int32(4), "opts": {"alpha": 100}}
    path = tmp_path / "render.state"
    part.save_state(path)
    assert path.exists() and not list(tmp_path.glob("*.tmp"))

    resumed = Film.load_state(path)
    assert resumed.passes == 4 and resumed.rng_counter == 4
    assert resumed.metadata == {"scene": "box.xml", "hash": "abc", "elapsed": 1.5, "spp": 4,
                                "opts": {"alpha": 100}}
    np.testing.assert_array_equal(resumed.aux("clusters"), 3.0)
    for p in passes[4:]:
        resumed.add_pass(p, nonfinite={"vrl": 1})
    for name in ("beauty",) + full.layers:
        np.testing.assert_array_equal(resumed.mean(name), full.mean(name))
        np.testing.assert_array_equal(resumed.variance(name), full.variance(name))
    assert resumed.stats() == full.stats()
    assert resumed.tail() == full.tail()

    # In-memory state_dict / from_state, and an explicit rng counter survives.
    full.rng_counter = 1000
    again = Film.from_state(full.state_dict())
    assert again.rng_counter == 1000 and again.layers == full.layers


def test_save_state_overwrites_atomically(tmp_path):
    path = tmp_path / "s.npz"
    film = Film(W, H, layers=("vrl",))
    film.save_state(path)
    film.add_pass({"vrl": np.ones((H, W, 3))})
    film.save_state(path)
    assert Film.load_state(path).passes == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.npz"]


def test_written_files_get_the_usual_mode_not_the_temp_files_0600(tmp_path):
    import os
    from vrlcl import imageio
    umask = os.umask(0o022)
    try:
        imageio.write_png(tmp_path / "a.png", np.zeros((2, 2, 3)))
        Film(W, H).write_exr(tmp_path / "a.exr")
    finally:
        os.umask(umask)
    for name in ("a.png", "a.exr"):
        assert (tmp_path / name).stat().st_mode & 0o777 == 0o644, name


def test_load_state_errors(tmp_path):
    with pytest.raises(VrlclError, match="not found"):
        Film.load_state(tmp_path / "missing.npz")
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not a zip")
    with pytest.raises(VrlclError, match="junk.npz"):
        Film.load_state(junk)
    st = Film(W, H).state_dict()
    del st["layer/vrl/m2"]
    with pytest.raises(ValueError, match="missing"):
        Film.from_state(st)


# ---------------------------------------------------------------------------------------------
# OpenEXR
# ---------------------------------------------------------------------------------------------
def test_exr_roundtrip_every_layer_kind(tmp_path):
    rng = np.random.default_rng(5)
    base = rng.random((H, W, 4)).astype(np.float32)
    wide = rng.random((H, 2 * W, 3)).astype(np.float32)
    layers = {
        "beauty": rng.random((H, W, 3)).astype(np.float64),        # float64 input
        "variance": rng.random((H, W, 3)).astype(np.float32),
        "vrl": np.ascontiguousarray(base[..., :3]) * 3,
        "vrl.variance": base[..., 1:],                              # non-contiguous slice
        "direct": wide[:, ::2],                                     # strided columns
        "slice_id": np.arange(H * W, dtype=np.int32).reshape(H, W),  # single channel, int
        "v_trace": base[..., 0],                                    # non-contiguous single
        "mask": rng.random((W, H)).astype(np.float32).T,            # transposed single
        "one": rng.random((H, W, 1)).astype(np.float32),            # (H, W, 1) -> Y
    }
    path = tmp_path / "out.exr"
    write_exr(path, layers, metadata={"passes": 12, "scene": "box.xml"})
    back, header = read_exr(path, with_header=True)
    assert set(back) == set(layers)
    for name, arr in layers.items():
        expect = np.asarray(arr, dtype=np.float32)
        if expect.ndim == 3 and expect.shape[2] == 1:
            expect = expect[..., 0]
        assert back[name].shape == expect.shape, name
        assert back[name].dtype == np.float32
        np.testing.assert_array_equal(back[name], expect, err_msg=name)
    assert header["scene"] == "box.xml" and json.loads(header["passes"]) == 12


def test_exr_channel_names(tmp_path):
    import OpenEXR
    img = np.ones((H, W, 3), np.float32)
    path = tmp_path / "names.exr"
    write_exr(path, {"beauty": img, "variance": img, "vrl": img, "vrl.variance": img,
                     "slice_id": img[..., 0]})
    with OpenEXR.File(str(path), separate_channels=True) as f:
        names = set(f.channels())
    assert names == {"R", "G", "B", "variance.R", "variance.G", "variance.B",
                     "vrl.R", "vrl.G", "vrl.B", "vrl.variance.R", "vrl.variance.G",
                     "vrl.variance.B", "slice_id.Y"}


def test_read_exr_foreign_channels(tmp_path):
    """Files from other tools (alpha, odd channels) come back without losing channels."""
    import OpenEXR
    a = np.arange(H * W, dtype=np.float32).reshape(H, W)
    ch = {"R": a, "G": a + 1, "B": a + 2, "A": a + 3, "albedo.R": a, "albedo.G": a,
          "albedo.B": a, "depth.Z": a + 4}
    path = str(tmp_path / "foreign.exr")
    with OpenEXR.File({"compression": OpenEXR.ZIP_COMPRESSION,
                       "type": OpenEXR.scanlineimage}, ch) as f:
        f.write(path)
    back = read_exr(path)
    assert set(back) == {"beauty", "A", "albedo", "depth.Z"}
    np.testing.assert_array_equal(back["beauty"][..., 2], a + 2)
    np.testing.assert_array_equal(back["A"], a + 3)


def test_film_write_exr(tmp_path):
    film = Film(W, H)
    for p in _passes(np.random.default_rng(6), 3):
        film.add_pass(p)
    film.set_aux("clusters", np.full((H, W), 2.0))
    path = tmp_path / "film.exr"
    film.write_exr(path)
    back = read_exr(path)
    for name, arr in film.exr_layers().items():
        np.testing.assert_array_equal(back[name], np.asarray(arr, np.float32), err_msg=name)


def test_write_exr_rejects_mismatch(tmp_path):
    with pytest.raises(ValueError, match="others"):
        write_exr(tmp_path / "x.exr", {"beauty": np.zeros((H, W, 3)), "a": np.zeros((W, H))})
    with pytest.raises(ValueError, match="shape"):
        write_exr(tmp_path / "x.exr", {"beauty": np.zeros((H, W, 2))})
    assert not list(tmp_path.iterdir())


# ---------------------------------------------------------------------------------------------
# PNG (read back with Pillow), false colour, sidecar
# ---------------------------------------------------------------------------------------------
def _read_png(path):
    from PIL import Image
    with Image.open(path) as im:
        assert im.format == "PNG" and im.mode == "RGB" and im.info.get("srgb") == 0
        return np.asarray(im)


def test_srgb_transfer():
    np.testing.assert_allclose(srgb_encode([0.0, 1.0, 0.0031308, 0.18, 2.0, np.nan]),
                               [0.0, 1.0, 0.0031308 * 12.92, 0.4613561, 1.0, 0.0], rtol=1e-6)


def test_write_png(tmp_path):
    img = np.zeros((H, W, 3), np.float32)
    img[0, 0] = [1.0, 0.18, 0.0]
    img[0, 1] = [5.0, -1.0, np.nan]
    img[1, 0] = 0.25
    path = tmp_path / "p.png"
    write_png(path, img)
    px = _read_png(path)
    assert px.shape == (H, W, 3) and px.dtype == np.uint8
    assert tuple(px[0, 0]) == (255, 118, 0)
    assert tuple(px[0, 1]) == (255, 0, 0)
    assert tuple(px[1, 0]) == (137, 137, 137)
    write_png(path, img, exposure=2)                   # 0.25 * 4 = 1
    assert tuple(_read_png(path)[1, 0]) == (255, 255, 255)
    write_png(path, img[..., 1])                       # single channel -> grey
    assert tuple(_read_png(path)[0, 0]) == (118, 118, 118)
    fc = false_colour(np.arange(H * W, dtype=float).reshape(H, W))
    write_png(path, fc)                                # uint8 written unchanged
    np.testing.assert_array_equal(_read_png(path), fc)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.png"]   # no temporary left
    with pytest.raises(ValueError):
        write_png(path, fc, exposure=1)                # exposure is for linear images


def test_false_colour():
    from matplotlib import colormaps

    def mpl(name, t):
        return tuple(int(c) for c in colormaps[name](t, bytes=True)[:3])

    v = np.linspace(0, 1, W)[None, :].repeat(H, 0)
    v[2, 3] = np.nan
    rgb = false_colour(v)
    assert rgb.shape == (H, W, 3) and rgb.dtype == np.uint8 and rgb.flags.c_contiguous
    assert tuple(rgb[0, 0]) == mpl("viridis", 0.0) == (68, 1, 84)     # viridis ends
    assert tuple(rgb[0, -1]) == mpl("viridis", 1.0) == (253, 231, 36)
    assert tuple(rgb[0, 2]) == mpl("viridis", v[0, 2])
    assert tuple(rgb[2, 3]) == (255, 0, 255)                          # NaN is magenta
    np.testing.assert_array_equal(false_colour(np.repeat(v[..., None], 3, 2)), rgb)  # RGB: mean
    fixed = false_colour(np.array([[0.0, 5.0, 10.0, 20.0]]), vmin=0.0, vmax=10.0)
    assert [tuple(c) for c in fixed[0]] == [mpl("viridis", 0.0), mpl("viridis", 0.5),
                                            mpl("viridis", 1.0), mpl("viridis", 1.0)]
    s = false_colour(np.array([[-2.0, 0.0, 1.0, np.inf]]), cmap="diverging")
    assert [tuple(c) for c in s[0]] == [mpl("coolwarm", 0.0), mpl("coolwarm", 0.5),
                                        mpl("coolwarm", 0.75), (255, 0, 255)]
    assert s[0, 0, 2] > s[0, 0, 0] and s[0, 2, 0] > s[0, 2, 2]        # blue < 0 < red
    assert s[0, 1].min() > 200                                       # light at 0
    z = false_colour(np.array([[-10.0, 2.5]]), vmin=-5, vmax=5, cmap="diverging")
    assert [tuple(c) for c in z[0]] == [mpl("coolwarm", 0.0), mpl("coolwarm", 0.75)]
    ids = np.array([[0, 1, 2, 1, -1, 20, np.nan]])
    c = false_colour(ids, cmap="categorical")
    assert [tuple(x) for x in c[0, :3]] == [mpl("tab20", i) for i in range(3)]
    assert tuple(c[0, 1]) == tuple(c[0, 3]) and tuple(c[0, 0]) != tuple(c[0, 1])
    assert tuple(c[0, 4]) == (0, 0, 0)                               # no id: black
    assert tuple(c[0, 5]) == tuple(c[0, 0])                          # 20 colours, then again
    assert tuple(c[0, 6]) == (255, 0, 255)
    lg = false_colour(np.array([[1e-3, 1.0, 1e3, 0.0, -1.0]]), log=True)
    assert [tuple(x) for x in lg[0]] == [mpl("viridis", t) for t in (0.0, 0.5, 1.0, 0.0, 0.0)]
    with pytest.raises(ValueError):
        false_colour(v, cmap="jet")
    with pytest.raises(ValueError):
        false_colour(v, cmap="diverging", log=True)


def test_sidecar(tmp_path):
    data = {"passes": np.int64(3), "time": np.float32(1.5), "ok": np.bool_(True),
            "arr": np.arange(3), "path": tmp_path, "bad": float("nan"), "inf": np.inf,
            "t": (1, 2), "nested": {"x": np.float64(2.0)}}
    path = tmp_path / "out.json"
    write_sidecar(path, data)
    text = path.read_text()
    assert "NaN" in text
    back = json.loads(text)     # standard JSON (strict parser would fail on bare NaN too)
    assert back == read_sidecar(path)
    assert back == {"passes": 3, "time": 1.5, "ok": True, "arr": [0, 1, 2],
                    "path": str(tmp_path), "bad": "NaN", "inf": "Infinity", "t": [1, 2],
                    "nested": {"x": 2.0}}
    with pytest.raises(TypeError):
        to_jsonable(object())


def test_tail_statistic():
    """The largest single-pass luminance relative to the pixel's mean (issue 11): 1 for a pixel
    that never changes, the pass count for a pixel that only one pass lit; a state written before
    the statistic existed loads with the mean as its (lower-bound) peak."""
    film = Film(W, H, layers=("direct", "vrl"))
    passes = 10
    for p in range(passes):
        img = {"direct": np.full((H, W, 3), 0.5), "vrl": np.full((H, W, 3), 0.1)}
        if p == 3:
            img["vrl"][1, 2] = 50.0
        film.add_pass(img)
    t = film.tail()
    assert t["passes"] == passes
    assert t["direct"] == {"peak_over_image_mean": pytest.approx(1.0),
                           "pixel_ratio_p999": pytest.approx(1.0)}
    # the spiked pixel: its pass value 50 over the image mean, and over its own mean
    image_mean = 0.1 + (50.0 - 0.1) / passes / (W * H)
    assert t["vrl"]["peak_over_image_mean"] == pytest.approx(50.0 / image_mean)
    assert np.quantile(np.r_[np.ones(W * H - 1), 50.0 / (50.9 / passes)], 0.999) == \
        pytest.approx(t["vrl"]["pixel_ratio_p999"])
    st = film.state_dict()
    old = {k: v for k, v in st.items() if not k.endswith("/peak")}
    assert Film.from_state(old).tail()["direct"]["pixel_ratio_p999"] == pytest.approx(1.0)
    assert Film.from_state(st).tail() == t
