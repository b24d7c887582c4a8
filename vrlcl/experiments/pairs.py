"""VRL pair evaluations per second (``vrlcl bench pairs``): :func:`pair_rate` times the
unclustered gather of a scene, :func:`mesh_fog_scene` writes the geometry-heavy scene it is also
run on (a fog-filled box around a 20k-triangle bumpy sphere), and :func:`mitsuba_ray_rates`
measures Mitsuba 3's Embree closest-hit and shadow ray rates on the same mesh in a subprocess, so
that a pair rate can be read beside the ray rate of a production ray tracer.
"""
import json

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
    import trimesh
    from .geometry import bumpy_sphere_triangles
    from pathlib import Path
    tris = bumpy_sphere_triangles()
    mesh = trimesh.Trimesh(vertices=tris.reshape(-1, 3), faces=np.arange(len(tris) * 3).reshape(-1, 3),
                           process=True)
    folder = Path(folder)
    mesh.export(folder / "mesh.ply")
    xml = folder / "mesh-fog.xml"
    xml.write_text(MESH_FOG_XML.format(res=res))
    return xml, len(mesh.faces)


def pair_rate(scene, passes=3, device=None):
    """Median VRL pair evaluations per second of the unclustered gather (K = 2+2 samples per
    pair, every sample with its shadow ray, as in the matrix and the earlier figures; the render
    default gathers with 1+1), after a warm-up pass."""
    from ..integrator import Renderer, Settings
    r = Renderer(scene, Settings(method="unclustered", components=("vrl",), gather_k=2), device=device)
    r.render_pass()
    rates = [st.n_rend / st.seconds["gather"] for st in (r.render_pass() for _ in range(passes))]
    return float(np.median(rates)), r.dctx.description


MITSUBA_RATES = r"""
import json, sys, time
import mitsuba as mi
mi.set_variant("scalar_rgb")
ply, spp, res = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
def scene(integrator):
    return mi.load_dict({"type": "scene", "integrator": integrator,
        "sensor": {"type": "perspective", "fov": 50,
                   "to_world": mi.ScalarTransform4f().look_at([0, 0, 2.9], [0, 0, 0], [0, 1, 0]),
                   "film": {"type": "hdrfilm", "width": res, "height": res, "rfilter": {"type": "box"}},
                   "sampler": {"type": "independent", "sample_count": spp}},
        "mesh": {"type": "ply", "filename": ply, "bsdf": {"type": "diffuse"}},
        "light": {"type": "point", "position": [1.5, 2.0, 1.5]}})
def timed(sc):
    mi.render(sc, spp=1)
    best = 1e30
    for _ in range(3):
        t = time.perf_counter(); mi.render(sc, spp=spp); best = min(best, time.perf_counter() - t)
    return best
import numpy as np
sd = scene({"type": "aov", "aovs": "d:depth"})
hit = float((np.array(mi.render(sd, spp=4))[..., 0] > 0).mean())   # only hits cast shadow rays
t_depth = timed(sd)
t1 = timed(scene({"type": "direct", "emitter_samples": 1, "bsdf_samples": 0}))
t9 = timed(scene({"type": "direct", "emitter_samples": 9, "bsdf_samples": 0}))
n = res * res * spp
print(json.dumps({"closest_rays_per_s": n / t_depth, "shadow_rays_per_s": 8 * n * hit / max(t9 - t1, 1e-9),
                  "hit_fraction": hit,
                  "t_depth": t_depth, "t_direct1": t1, "t_direct9": t9, "rays": n}))
"""


def mitsuba_ray_rates(ply, spp=64, res=256):
    """Mitsuba 3 (scalar_rgb, Embree inside) on the same mesh: closest-hit rays/s from an `aov`
    depth render, shadow rays/s from the extra time of a `direct` render with 9 emitter samples
    over one with 1 (8 more shadow rays per sample, each with its light sample and BSDF
    evaluation). The closest-hit rate includes Mitsuba's per-sample overhead (sampler, film), so
    Embree's raw rate is higher. None if no Mitsuba."""
    import subprocess
    from .reference import mitsuba_python
    try:
        py = mitsuba_python()
    except VrlclError:
        return None
    p = subprocess.run([py, "-c", MITSUBA_RATES, str(ply), str(spp), str(res)],
                       capture_output=True, text=True, timeout=600)
    if p.returncode != 0:
        raise VrlclError(f"Mitsuba ray-rate run failed: {p.stderr.strip().splitlines()[-1:]}")
    return json.loads(p.stdout.strip().splitlines()[-1])
