"""VRL pair evaluations per second (``vrlcl bench pairs``): :func:`pair_rate` times the
unclustered gather of a scene, :func:`mesh_fog_scene` writes the geometry-heavy scene it is also
run on (a fog-filled box around a 20k-triangle bumpy sphere), and :func:`mitsuba_ray_rates`
measures Mitsuba 3's Embree closest-hit and shadow ray rates on the same mesh and the same rays
in a subprocess, so that a pair rate (and vrlcl's own ray rates, ``vrlcl bench rays``) can be
read beside the ray rate of a production ray tracer measured in the same run.

Mitsuba runs in the Python named by ``$VRLCL_MITSUBA_PYTHON`` (else this one, if it has
Mitsuba; :func:`vrlcl.experiments.reference.mitsuba_python`). The rays are vrlcl's (:func:`vrlcl.experiments.geometry.random_rays`), handed over as
``.npy`` files. In the ``llvm_ad_rgb`` variant they are traced as one wavefront each
(``scene.ray_intersect_preliminary``, i.e. Embree's closest hit; ``scene.ray_intersect``, the
same plus Mitsuba's SurfaceInteraction; ``scene.ray_test`` for the shadow segments, maxt = 1),
timed around ``dr.eval`` + ``dr.sync_thread`` after a warm-up launch that holds the JIT compile,
median of the repeats. The llvm variant needs an LLVM that can compile Dr.Jit's code: LLVM 15
aborts (``LLVM ERROR: Cannot select: ... fminimum``), 14 is refused as too old; Debian's
``libllvm19`` works, and :func:`vrlcl.experiments.reference.mitsuba_env` points
``DRJIT_LIBLLVM_PATH`` at it when unset.
Where llvm cannot run, the comparison says why in one line and is skipped (``scalar_rgb`` has no
wavefront API, so it could only be timed through renders, which is not a ray rate).
"""
import json
import os
from pathlib import Path

import numpy as np

from ..errors import VrlclError


MESH_FOG_XML = """<scene version="3.0.0">
    <medium type="homogeneous" id="fog">
        <float name="sigma_t" value="2.2"/><float name="albedo" value="0.909"/>
    </medium>
    <sensor type="perspective">
        <float name="fov" value="50"/>
        <transform name="to_world"><lookat origin="0, 0, 2.9" target="0, 0, 0" up="0, 1, 0"/></transform>
        <ref id="fog"/>
        <film type="hdrfilm"><integer name="width" value="{res}"/><integer name="height" value="{res}"/></film>
    </sensor>
    <shape type="cube">
        <transform name="to_world"><scale value="3"/></transform>
        <bsdf type="diffuse"/><ref name="interior" id="fog"/>
    </shape>
    <shape type="ply">
        <string name="filename" value="mesh.ply"/>
        <bsdf type="diffuse"/><ref name="exterior" id="fog"/>
    </shape>
    <emitter type="point">
        <point name="position" x="1.5" y="2.0" z="1.5"/><rgb name="intensity" value="1, 1, 1"/>
        <ref id="fog"/>
    </emitter>
</scene>
"""


def mesh_fog_scene(folder, res=96):
    """A fog-filled box around a 20k-triangle bumpy sphere (written as PLY), lit by a point light:
    the pair-rate benchmark's geometry-heavy scene. Returns the XML path."""
    from .geometry import bumpy_sphere_triangles
    folder = Path(folder)
    faces = write_ply(bumpy_sphere_triangles(), folder / "mesh.ply")
    xml = folder / "mesh-fog.xml"
    xml.write_text(MESH_FOG_XML.format(res=res))
    return xml, faces


def pair_rate(scene, passes=3, device=None, visibility_rr=None, gather_k=2):
    """VRL pair evaluations per second of the unclustered gather (``gather_k`` + ``gather_k``
    samples per pair, with visibility; 2 as in the matrix and the earlier figures, the render
    default gathers with 1 + 1; ``visibility_rr`` the gather's roulette, default the renderer's):
    median over ``passes`` passes after a warm-up pass. Returns a dict: ``pairs_per_s``,
    ``device``, ``pairs_per_pass``, ``shadow_rays_per_pair`` and ``visibility_rr``."""
    from ..integrator import Renderer, Settings
    s = Settings(method="unclustered", components=("vrl",), gather_k=gather_k)
    if visibility_rr is not None:
        s.visibility_rr = visibility_rr
    r = Renderer(scene, s, device=device)
    r.render_pass()
    stats = [r.render_pass() for _ in range(passes)]
    n = sum(st.n_rend for st in stats)
    return {"pairs_per_s": float(np.median([st.n_rend / st.seconds["gather"] for st in stats])),
            "device": r.dctx.description, "pairs_per_pass": n / len(stats),
            "shadow_rays_per_pair": sum(st.rays_rend for st in stats) / max(n, 1),
            "visibility_rr": s.visibility_rr}


def write_ply(triangles, path):
    """(T, 3, 3) triangles as a PLY mesh (vertices merged) at ``path``; returns the face count."""
    import trimesh
    tri = np.asarray(triangles, np.float64).reshape(-1, 3, 3)
    mesh = trimesh.Trimesh(vertices=tri.reshape(-1, 3), faces=np.arange(len(tri) * 3).reshape(-1, 3),
                           process=True)
    mesh.export(path)
    return len(mesh.faces)


# ------------------------------------------------------------------------------------------------
# Mitsuba 3 side: runs in the Python that has Mitsuba (numpy and the standard library only)
# ------------------------------------------------------------------------------------------------
VARIANT = "llvm_ad_rgb"

MITSUBA_RATES = r"""
import json, sys, time
job = json.loads(sys.argv[1])
def fail(msg):
    print("VRLCL-MITSUBA-ERROR " + msg, file=sys.stderr); sys.exit(3)
try:
    import numpy as np
    import drjit as dr
    import mitsuba as mi
except ImportError as e:
    fail(f"{sys.executable} cannot import Mitsuba 3 ({e}): pip install mitsuba")
try:
    mi.set_variant(job["variant"])
except (ImportError, AttributeError, ValueError) as e:
    fail(f"variant {job['variant']} unavailable: {str(e).strip().splitlines()[-1] if str(e).strip() else e!r}")
closest, shadow = np.load(job["closest"]), np.load(job["shadow"])
n, repeats = len(closest), int(job["repeats"])
scene = mi.load_dict({"type": "scene", "mesh": {"type": "ply", "filename": job["ply"]}})
def rays(a):
    col = lambda i: mi.Float(np.ascontiguousarray(a[:, i]))
    r = mi.Ray3f(mi.Point3f(col(0), col(1), col(2)), mi.Vector3f(col(4), col(5), col(6)))
    r.maxt = col(3)          # (Ray3f(o, d, x) would take x as the time)
    dr.eval(r); dr.sync_thread()
    return r
def timed(fn, ray):
    res = fn(ray); dr.eval(res); dr.sync_thread()     # warm-up: tracing + JIT compile
    ts = []
    for _ in range(repeats):
        t = time.perf_counter(); res = fn(ray); dr.eval(res); dr.sync_thread()
        ts.append(time.perf_counter() - t)
    return float(np.median(ts)), ts, res
rc, rs = rays(closest), rays(shadow)
t_pre, ts_pre, pi = timed(scene.ray_intersect_preliminary, rc)
t_si, ts_si, _ = timed(scene.ray_intersect, rc)
t_sh, ts_sh, occ = timed(scene.ray_test, rs)
try:
    libllvm = sorted({l.split()[-1] for l in open("/proc/self/maps") if "libLLVM" in l})
except OSError:
    libllvm = []
print("VRLCL-MITSUBA-RESULT " + json.dumps({
    "variant": job["variant"], "mitsuba": mi.__version__, "drjit": dr.__version__,
    "threads": dr.thread_count(), "rays": n, "libllvm": libllvm,
    "method": "one wavefront per query, median of %d launches after a warm-up" % repeats,
    "closest_rays_per_s": n / t_pre, "closest_si_rays_per_s": n / t_si, "shadow_rays_per_s": n / t_sh,
    "hit_fraction": dr.count(pi.is_valid())[0] / n, "occluded_fraction": dr.count(occ)[0] / n,
    "seconds": {"closest": ts_pre, "closest_si": ts_si, "shadow": ts_sh}}))
"""

def _why(proc):
    """One line saying why the Mitsuba subprocess failed."""
    lines = [l.strip() for l in (proc.stderr or "").splitlines() if l.strip()]
    llvm = [l for l in lines if l.startswith("LLVM ERROR") or l.startswith("jit_llvm_init()")]
    if llvm:     # the LLVM found cannot compile Dr.Jit's code (abort) or is refused as too old
        return (llvm[-1][:200] + " (the llvm variant needs a newer LLVM: install Debian's "
                "libllvm19, or name one with DRJIT_LIBLLVM_PATH)")
    for l in lines:
        if l.startswith("VRLCL-MITSUBA-ERROR "):
            return l[len("VRLCL-MITSUBA-ERROR "):]
    sig = f"killed by signal {-proc.returncode}" if proc.returncode < 0 else f"exit status {proc.returncode}"
    return sig + (f": {lines[-1][:200]}" if lines else "")


def mitsuba_ray_rates(ply, closest, shadow, repeats=3, timeout=600):
    """Mitsuba 3's Embree (llvm_ad_rgb, the variant users run) on the mesh ``ply`` and on vrlcl's
    rays ``closest`` and ``shadow`` ((n, 8) float32, :func:`~vrlcl.experiments.geometry.random_rays`
    layout), in a subprocess (see the module docstring). Returns a dict: ``variant``,
    ``method``, ``closest_rays_per_s`` (Embree's closest hit), ``closest_si_rays_per_s`` (with
    Mitsuba's SurfaceInteraction), ``shadow_rays_per_s``, ``hit_fraction``,
    ``occluded_fraction``, ``threads``, versions. Raises VrlclError with a one-line reason if
    there is no Mitsuba or it fails."""
    import subprocess
    import tempfile
    from .reference import mitsuba_env, mitsuba_python
    py = mitsuba_python()
    env = mitsuba_env()
    with tempfile.TemporaryDirectory() as tmp:
        job = {"ply": str(Path(ply).resolve()), "closest": os.path.join(tmp, "closest.npy"),
               "shadow": os.path.join(tmp, "shadow.npy"), "repeats": int(repeats), "variant": VARIANT}
        np.save(job["closest"], np.ascontiguousarray(closest, np.float32))
        np.save(job["shadow"], np.ascontiguousarray(shadow, np.float32))
        try:
            p = subprocess.run([py, "-c", MITSUBA_RATES, json.dumps(job)], capture_output=True,
                               text=True, timeout=timeout, env=env)
        except subprocess.TimeoutExpired:
            raise VrlclError(f"Mitsuba 3 ray rates ({py}): timed out after {timeout} s") from None
        except OSError as e:
            raise VrlclError(f"Mitsuba 3 ray rates: cannot run {py}: {e.strerror or e}") from None
    for line in reversed(p.stdout.splitlines() if p.returncode == 0 else []):
        if line.startswith("VRLCL-MITSUBA-RESULT "):
            return json.loads(line[len("VRLCL-MITSUBA-RESULT "):])
    raise VrlclError(f"Mitsuba 3 ray rates ({py}): {_why(p)}")


def describe_mitsuba(mi):
    """One line naming Mitsuba's variant, threads, LLVM and how its rates were measured."""
    s = f"Mitsuba {mi['mitsuba']} {mi['variant']}, {mi['threads']} threads, {mi['method']}"
    if mi.get("libllvm"):
        s += f", {', '.join(os.path.basename(p) for p in mi['libllvm'])}"
    return s


def roulette(scene_factory, taus, passes=12, method="adaptive"):
    """The visibility roulette's trade (``vrlcl bench roulette``): one renderer per threshold τ in
    ``taus`` (VRL layer, the same seed, so the same VRLs in every pass), their passes
    interleaved so that load on the machine hits all alike. ``scene_factory()`` makes a fresh
    scene. Returns one dict per τ: ``tau``, the mean per-pixel variance of one pass over the
    passes (``var``), gather and pass wall seconds, gather shadow rays per pair, and
    ``wall_x_var`` and ``gather_x_var`` relative to the first τ (above 1: better)."""
    from ..integrator import Renderer, Settings
    rs = []
    for tau in taus:
        r = Renderer(scene_factory(), Settings(method=method, components=("vrl",), visibility_rr=tau))
        r.render_pass()                      # warm-up (first-launch compiles), not counted
        rs.append(r)
    imgs = [[] for _ in rs]
    acc = np.zeros((len(rs), 4))             # gather s, wall s, rays, pairs
    for _ in range(passes):
        for i, r in enumerate(rs):
            st = r.render_pass()
            imgs[i].append(r.last_pass_images["vrl"].mean(2).astype(np.float64))
            acc[i] += (st.seconds.get("gather", 0.0), st.wall, st.rays_rend, st.n_rend)
    var = np.array([np.var(np.array(im), axis=0, ddof=1).mean() for im in imgs])
    out = []
    for i, tau in enumerate(taus):
        out.append({"tau": float(tau), "var": float(var[i]), "gather_seconds": float(acc[i, 0]),
                    "wall_seconds": float(acc[i, 1]), "rays_per_pair": float(acc[i, 2] / max(acc[i, 3], 1)),
                    "wall_x_var": float(var[0] * acc[0, 1] / (var[i] * acc[i, 1])),
                    "gather_x_var": float(var[0] * acc[0, 0] / (var[i] * acc[i, 0]))})
    return out
