"""Device structs, declared once: these numpy dtypes are the single source of every struct shared
between host and device. :func:`c_declarations` generates the C ``typedef``s that kernels get from
the virtual header ``"types.h"``; ``tests/test_layout.py`` probes ``sizeof``/``offsetof`` on the
device and checks them against these dtypes.

Rules: only 4-byte scalars (float32, int32, uint32) and fixed arrays of them; vectors are explicit
``x, y, z`` fields (never ``float3``, which is 16 bytes in OpenCL); structs padded to 16 bytes where
kernels load them as vectors. Units: scene units (whatever the XML uses), radiance in W/(m² sr)
RGB, coefficients in 1/scene-unit.
"""
import numpy as np

F, I, U = np.float32, np.int32, np.uint32


def _xyz(prefix):
    return [(prefix + "x", F), (prefix + "y", F), (prefix + "z", F)]


def _struct(fields):
    return np.dtype(fields, align=True)


# Enumerations shared with the kernels (emitted as #defines).
ENUMS = {
    "BSDF_DIFFUSE": 0, "BSDF_CONDUCTOR": 1, "BSDF_DIELECTRIC": 2, "BSDF_NULL": 3,
    "BSDF_THINDIELECTRIC": 4, "BSDF_ROUGHCONDUCTOR": 5, "BSDF_ROUGHPLASTIC": 6,
    "BSDF_ROUGHDIELECTRIC": 7, "BSDF_PLASTIC": 8,
    "MF_BECKMANN": 0, "MF_GGX": 1,
    # cosines of roughplastic's transmittance table (Mitsuba's MI_ROUGH_TRANSMITTANCE_RES)
    "ROUGH_T_RES": 64,
    "EMITTER_AREA": 0, "EMITTER_POINT": 1, "EMITTER_SPOT": 2, "EMITTER_DIRECTIONAL": 3,
    "EMITTER_CONSTANT": 4, "EMITTER_ENVMAP": 5,
    "PHASE_ISOTROPIC": 0, "PHASE_HG": 1,
    "SHAPE_MESH": 0, "SHAPE_SPHERE": 1, "SHAPE_DISK": 2, "SHAPE_CYLINDER": 3,
    # the kind of a row of the quadric table (kernels/geometry/intersect.h)
    "QUADRIC_DISK": 0, "QUADRIC_CYLINDER": 1,
    "NO_MEDIUM": -1, "NO_INDEX": -1,
    # textures (kernels/surface/texture.h): kind, filter and wrap mode (Mitsuba 3's names)
    "TEX_BITMAP": 0, "TEX_CHECKERBOARD": 1, "FILTER_NEAREST": 0, "FILTER_BILINEAR": 1,
    "WRAP_REPEAT": 0, "WRAP_MIRROR": 1, "WRAP_CLAMP": 2,
    # VRLs one work-item evaluates at once in vector lanes (kernels/common/lanes.h, float8)
    "PAIR_LANES": 8,
    # the near field (vrlcl/nearfield.py, kernels/vrl/near.h): rows of its VRL geometry, and the
    # side in pixels of the tiles whose anchors near_tiles.cl bounds
    "NEAR_ROWS": 9, "NEAR_TILE": 8,
}
PAIR_LANES = ENUMS["PAIR_LANES"]

STRUCTS = {}


def struct(name, fields):
    dt = _struct(fields)
    STRUCTS[name] = dt
    return dt


# --- scene ----------------------------------------------------------------------------------------
# Perspective camera. A pixel at normalised film position (u, v) in [0,1]² (v down) looks along
#   d + (2u-1)·r + (1-2v)·up, where r and up are already scaled by tan(fov/2) and the aspect ratio.
CAMERA = struct("Camera", _xyz("o") + _xyz("d") + _xyz("r") + _xyz("u") + [
    ("width", I), ("height", I), ("medium", I), ("_pad", I)])

# One shape (a mesh, an analytic sphere, disk or cylinder). Media follow Mitsuba 3: `exterior` on the side the
# geometric normal points to, `interior` on the other; NO_MEDIUM (-1) where unnamed.
SHAPE = struct("Shape", [("kind", I), ("bsdf", I), ("interior", I), ("exterior", I),
                         ("emitter", I), ("has_media", I), ("_pad0", I), ("_pad1", I)])

# BSDF. reflectance: diffuse albedo / conductor specular reflectance; eta = int_ior / ext_ior
# (dielectric, thindielectric). fresnel = 1: a conductor whose reflectance is also multiplied by
# the complex Fresnel term of cond_eta + i cond_k (per RGB channel); 0: Fresnel 1 (a perfect
# mirror when smooth). roughconductor: microfacet `distribution` (MF_BECKMANN | MF_GGX) of
# isotropic roughness `alpha`; visible = 1 samples the visible normals (Mitsuba's sample_visible).
# roughplastic (the same microfacet fields, eta = int_ior / ext_ior): reflectance is the diffuse
# base's, spec the coating's specular_reflectance, spec_weight Mitsuba's specular sampling weight,
# internal the coating's internal diffuse reflectance, nonlinear Mitsuba's flag, ext_t the
# coating's transmittance at the cosines linspace(0, 1, ROUGH_T_RES) (vrlcl/scene/plastic_tables.py).
# plastic (smooth): eta, spec, spec_weight and nonlinear as roughplastic's, internal the
# coating's internal diffuse reflectance (Mitsuba's fresnel_diffuse_reflectance(1 / eta)).
# tex_kd, tex_ks: the Texture (index into the scene's `textures`) that replaces r, g, b resp. spec
# at each surface point, NO_INDEX where they are constant; r, g, b and spec then hold the
# texture's mean.
BSDF = struct("Bsdf", [("type", I), ("twosided", I), ("fresnel", I), ("distribution", I)] + [
    ("r", F), ("g", F), ("b", F), ("eta", F), ("cond_eta", F, (3,)), ("cond_k", F, (3,)),
    ("alpha", F), ("visible", I), ("spec", F, (3,)), ("spec_weight", F), ("internal", F),
    ("nonlinear", I), ("tex_kd", I), ("tex_ks", I), ("ext_t", F, (ENUMS["ROUGH_T_RES"],))])

# A texture (Mitsuba 3's bitmap or checkerboard) of uv = to_uv · (u, v, 1) (2×3 row-major, the
# affine part of its to_uv). Bitmap: width × height linear RGB texels at texels[offset + 3 (row ·
# width + column)], row 0 the image's top, looked up with `filter` and `wrap`; checkerboard: c0
# where the fractional parts of u and v are both ≤ 1/2 or both above, else c1.
TEXTURE = struct("Texture", [("kind", I), ("width", I), ("height", I), ("offset", I),
                             ("filter", I), ("wrap", I), ("_pad0", I), ("_pad1", I),
                             ("to_uv", F, (6,)), ("c0", F, (3,)), ("c1", F, (3,))])

# Homogeneous medium. sigma_s = albedo·sigma_t, sigma_t already multiplied by `scale`.
MEDIUM = struct("Medium", [("sigma_s", F, (3,)), ("phase", I), ("sigma_t", F, (3,)), ("g", F)])

# Emitter. Area: `radiance` over the triangles [first_tri, first_tri + num_tri) of the emitter
# triangle table (EmitTri), `area` their total area. Point: `position`, `intensity` (in `radiance`).
# Spot: a point whose intensity falls off away from the unit axis `a`: 1 where cos θ ≥ cos_beam,
# (cutoff − θ)·inv_transition down to cos_cutoff, 0 beyond (Mitsuba 3's spot).
# Directional: irradiance (in `radiance`) along the unit direction `a`; constant: an environment of
# uniform `radiance` around the scene; envmap: the environment of SceneInfo's env_* fields (its
# `radiance` unused). For the three, p is the centre of the shapes' bounding sphere and `area` the
# area π R² of the disk, of its radius R, on which their light paths start.
# `power` is the emitted flux's luminance (used to sample emitters by power).
# Point and spot: light paths leave within the cone of unit axis `b` and 1 − cos θ < bound_om about
# it, the directions that meet the shapes' bounding sphere, where the light lies in vacuum outside
# it (every other direction escapes: trace_lights.cl); bound_om = 2 elsewhere (every direction).
EMITTER = struct("Emitter", [("type", I), ("shape", I), ("first_tri", I), ("num_tri", I)] + [
    ("radiance", F, (3,)), ("area", F)] + _xyz("p") + [("power", F), ("medium", I),
    ("cos_cutoff", F), ("cos_beam", F), ("cutoff", F)] + _xyz("a") + [("inv_transition", F)]
    + _xyz("b") + [("bound_om", F)])

# A triangle of an area emitter: p0 and edges e1 = p1 - p0, e2 = p2 - p0; n is the unit geometric
# normal (the emitting side, Mitsuba's one-sided area light), cdf the running area CDF within its
# emitter (last one 1.0). Spheres that emit are sampled analytically instead (num_tri = 0).
EMIT_TRI = struct("EmitTri", _xyz("p0") + _xyz("e1") + _xyz("e2") + _xyz("n") + [("cdf", F),
                  ("emitter", I), ("_pad0", I), ("_pad1", I)])

# Scene-wide numbers. The bounding sphere (bc, br) cuts rays that escape inside an unbounded
# medium. The hull box (hl, hh: the scene's AABB shrunk by a margin) bounds the region where a
# connection with both ends inside the box cannot touch the triangles lying on the AABB's faces
# (the walls of a closed room): such connections use the smaller "inner" BVH without them.
# clear_media: bit m set where medium m < 32 fills the inside of one convex shape that holds no
# other geometry, so two points in it see each other (vrlcl/scene/convex.py). env: the index of the
# environment emitter (constant or envmap), seen by every ray that leaves the scene (NO_INDEX:
# none). An envmap's image, env_w × env_h texels, lies in the scene's `env` buffer
# (vrlcl/scene/envmap.py): the row CDF (env_h − 1 floats), the column CDFs within each row
# ((env_h − 1)·env_w), then the RGB texels with the first column repeated ((env_w + 1)·env_h·3).
# env_to_local and env_to_world are its rotation's row-major 3×3 matrices (Mitsuba's to_world).
# num_quadrics: the rows of the quadric table, disks and cylinders (vrlcl/scene/device.py).
SCENE_INFO = struct("SceneInfo", [("num_tris", I), ("num_spheres", I), ("num_nodes", I),
                                  ("num_emitters", I), ("num_emit_tris", I), ("max_depth", I),
                                  ("rr_depth", I), ("inner_num_tris", I)] + _xyz("bc") + [("br", F)]
                    + _xyz("hl") + [("clear_media", U)] + _xyz("hh") + [("env", I)]
                    + [("env_w", I), ("env_h", I), ("env_to_local", F, (9,)),
                       ("env_to_world", F, (9,)), ("num_quadrics", I), ("_pad3", I, (3,))])

# --- light tracing --------------------------------------------------------------------------------
# A Virtual Ray Light (§2): segment start s, unit direction d, length, medium, RGB power Φ
# already divided by the number of light paths N_p of the pass.
VRL = struct("Vrl", _xyz("s") + _xyz("d") + [("length", F), ("medium", I), ("pr", F), ("pg", F),
                                              ("pb", F), ("_pad", I)])

# --- eye pass -------------------------------------------------------------------------------------
# A straight piece of the eye chain inside a scattering medium (Part A.1): origin, unit direction,
# length, medium and the chain throughput up to its origin (delta weights and earlier
# transmittance), RGB.
EYE_SEGMENT = struct("EyeSegment", _xyz("o") + _xyz("d") + [("length", F), ("medium", I),
                                                            ("tr", F), ("tg", F), ("tb", F), ("pixel", I)])

# The end of the eye chain of one pixel: the first non-delta surface hit x_s (shape >= 0) with
# geometric normal n, direction wo towards the eye, the medium the chain arrives in, the chain
# throughput up to x_s (transmittance included), and the number of eye segments of the pixel.
EYE_HIT = struct("EyeHit", _xyz("p") + _xyz("n") + _xyz("wo") + [("shape", I), ("medium", I),
                 ("nseg", I)] + [("tr", F), ("tg", F), ("tb", F), ("prim", I)])


_CTYPE = {np.dtype(F): "float", np.dtype(I): "int", np.dtype(U): "uint"}


def c_struct(name, dt):
    lines = ["typedef struct {"]
    for fname in dt.names:
        sub, _off = dt.fields[fname][:2]
        if sub.subdtype is not None:
            base, shape = sub.subdtype
            dims = "".join(f"[{n}]" for n in shape)
            lines.append(f"    {_CTYPE[base]} {fname}{dims};")
        else:
            lines.append(f"    {_CTYPE[sub]} {fname};")
    lines.append(f"}} {name};")
    return "\n".join(lines)


def c_declarations():
    """The C text of the virtual header ``types.h``: enums as #defines plus every struct."""
    out = ["/* Generated from vrlcl/cl/dtypes.py: do not edit. Host and device share these. */",
           "#pragma once"]
    out += [f"#define {k} ({v})" for k, v in ENUMS.items()]
    out += [c_struct(n, dt) for n, dt in STRUCTS.items()]
    return "\n".join(out) + "\n"
