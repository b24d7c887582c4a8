"""Flatten a host :class:`vrlcl.scene.model.Scene` into the device buffers of
``kernels/common/scene.h`` (``SCENE_ARGS``), and keep numpy host copies of every table.

Indices: shapes in ``Scene.shapes`` order; BSDFs in ``Scene.bsdfs`` order and media in
``Scene.media`` order (both looked up by object identity); emitters: one area emitter per
emitting shape (shape order), then the point emitters (``Scene.point_emitters`` order).

Geometry: every mesh's triangles go into one BVH (:mod:`vrlcl.bvh`) in their original winding
(a mesh with ``flip_normals`` has its winding reversed here, so its geometric normal flips as in
Mitsuba; the loader should therefore not flip faces itself); spheres are stored as
(cx, cy, cz, r) with r < 0 for ``flip_normals``; disks and cylinders in one quadric table of 16
floats a row, laid out as kernels/geometry/intersect.h says.

Emitters (dtypes.EMITTER):
  * area, mesh: its triangles in ``emit_tris[first_tri : first_tri + num_tri]`` with the running
    area CDF, ``area`` their total, ``power = luminance(radiance)·area·π``, ``medium`` the shape's
    exterior medium (the emitting side is the normal's side);
  * area, sphere: ``num_tri = 0``, ``first_tri`` = its index in the sphere table, ``p`` its centre,
    ``area = 4πr²`` (sampled analytically on the device);
  * area, disk or cylinder: ``num_tri = 0``, ``first_tri`` = its row in the quadric table, ``p``
    its centre, ``area`` π|u||v| or 2π r L (the shape's kind tells the device which);
  * point: ``p`` the position, ``radiance`` the intensity, ``power = 4π·luminance(intensity)``,
    ``medium`` its medium; ``b``, ``bound_om`` the cone of directions that can meet a shape
    (:func:`emission_cone`), the only ones its light paths take.
``emitter_cdf`` is the running CDF of the emitters by power (uniform if every power is 0), last 1.

Textures (kernels/surface/texture.h): the BSDFs' textures in ``textures`` (dtypes.TEXTURE), their
bitmaps' texels one after another in ``texels``; where any BSDF has a texture, ``tri_uv`` holds
each BVH slot's corner uv and ``shape_uv`` each shape's world → object map (else both are one
dummy element: nothing reads them).

OpenCL cannot allocate zero-size buffers: an empty table is uploaded as one zeroed dummy element
(the counts in SceneInfo say how many are real).
"""
import numpy as np
import pyopencl as cl

from ..bvh import build_bvh
from ..cl import dtypes
from ..errors import VrlclError
from . import model
from .convex import clear_media
from .envmap import tables as envmap_tables
from .plastic_tables import fresnel_diffuse_reflectance, rough_plastic_tables
from .shapes import corner_uv, object_frame

E = dtypes.ENUMS
BSDF_TYPES = {"diffuse": E["BSDF_DIFFUSE"], "conductor": E["BSDF_CONDUCTOR"],
              "dielectric": E["BSDF_DIELECTRIC"], "null": E["BSDF_NULL"],
              "thindielectric": E["BSDF_THINDIELECTRIC"], "roughconductor": E["BSDF_ROUGHCONDUCTOR"],
              "roughplastic": E["BSDF_ROUGHPLASTIC"], "roughdielectric": E["BSDF_ROUGHDIELECTRIC"],
              "plastic": E["BSDF_PLASTIC"]}
MICROFACETS = {"beckmann": E["MF_BECKMANN"], "ggx": E["MF_GGX"]}
PHASES = {"isotropic": E["PHASE_ISOTROPIC"], "hg": E["PHASE_HG"]}
LUM = model.LUMINANCE
RR_DEPTH = 5
BOUND_MARGIN = 1e-3     # relative margin of the bounding sphere
HULL_MARGIN = 1e-5      # relative tolerance of "lies on a face of the scene's AABB"


def _grown(c, r):
    """A bounding sphere's radius r about centre c grown by BOUND_MARGIN (relative, and relative
    to the centre's coordinates, so that float32 rounding there stays inside)."""
    return r * (1.0 + BOUND_MARGIN) + BOUND_MARGIN * (1.0 + float(np.abs(c).max()))


def shapes_bounding_sphere(scene):
    """(centre, radius) of a sphere that holds every shape, about the centre of the shapes' AABB:
    the farthest vertex of each mesh, and bounds of the analytic shapes (an analytic sphere
    exactly), grown by BOUND_MARGIN; None without shapes."""
    if not scene.shapes:
        return None
    lo, hi = scene.bounds(shapes_only=True)
    c = 0.5 * (np.asarray(lo, np.float64) + np.asarray(hi, np.float64))
    r = 0.0
    for sh in scene.shapes:
        if sh.kind == "mesh":
            far = float(np.sqrt(((np.asarray(sh.vertices, np.float64) - c) ** 2).sum(1)).max())
        elif sh.kind == "disk":
            ax = np.asarray(sh.axes, np.float64)
            far = float(np.linalg.norm(sh.center - c) + np.sqrt((ax ** 2).sum()))
        elif sh.kind == "cylinder":
            a = np.asarray(sh.axes[0], np.float64)
            far = max(float(np.linalg.norm(e - c)) for e in (sh.center, sh.center + sh.length * a))
            far += abs(sh.radius)
        else:
            far = float(np.linalg.norm(np.asarray(sh.center, np.float64) - c)) + abs(sh.radius)
        r = max(r, far)
    return c, _grown(c, r)


def emission_cone(position, medium, sphere):
    """(unit axis, 1 − cos of the half-angle) of the directions from a point light at ``position``
    that can meet a shape: those toward ``sphere`` = (centre, radius), which holds every shape
    (shapes_bounding_sphere). In vacuum (``medium`` None) a light path in any other direction
    meets nothing and escapes, so sampling the cone alone, with its solid angle as the weight,
    is exact. Inside a medium, inside the sphere, or with no shape (``sphere`` None): (+z, 2),
    every direction. fog-ball's light, 3 units from its unit ball, sends 2.9 % of all directions
    at it. 1 − cos θ = s² / (1 + √(1 − s²)), s = radius / distance, keeps a narrow cone's
    precision."""
    if sphere is None or medium is not None:
        return (0.0, 0.0, 1.0), 2.0
    c, r = sphere
    v = np.asarray(c, np.float64) - np.asarray(position, np.float64)
    dist = float(np.linalg.norm(v))
    if not dist > r:
        return (0.0, 0.0, 1.0), 2.0
    s2 = (r / dist) ** 2
    return tuple(v / dist), float(s2 / (1.0 + np.sqrt(1.0 - s2)))


def luminance(rgb):
    return float(np.dot(LUM, np.asarray(rgb, dtype=np.float64).reshape(3)))


def _quadric_row(sh):
    """The 16 floats of a disk or cylinder (kernels/geometry/intersect.h has the layout)."""
    if sh.kind == "disk":
        u, v = np.asarray(sh.axes, dtype=np.float64)
        return [*sh.center, np.pi * np.linalg.norm(u) * np.linalg.norm(v), *(u / (u @ u)), 0.0,
                *(v / (v @ v)), 0.0, *sh.normal, E["QUADRIC_DISK"]]
    a, e1, e2 = np.asarray(sh.axes, dtype=np.float64)
    r, length = float(sh.radius), float(sh.length)
    return [*sh.center, 2.0 * np.pi * r * length, *a, length, *e1, -r if sh.flip_normals else r,
            *e2, E["QUADRIC_CYLINDER"]]


def _rgb(x):
    a = np.asarray(x, dtype=np.float64).reshape(-1)
    return np.repeat(a, 3) if a.size == 1 else a[:3]


class DeviceScene:
    """The scene on one device. Host copies: ``shapes``, ``bsdfs``, ``media``, ``emitters``,
    ``emitter_cdf``, ``emit_tris``, ``info``, ``camera`` (numpy structured arrays of the dtypes),
    ``bvh`` (:class:`vrlcl.bvh.Bvh`), ``tri_shape`` (shape per stored slot), ``triangles``
    (T, 3, 3) in input order with ``tri_shape_input`` / ``tri_face`` (shape and face per input
    triangle), ``spheres`` (S, 4), ``sphere_shape``."""

    def __init__(self, dctx, scene):
        self.dctx = dctx
        self.scene = scene
        self._media = {id(m): i for i, m in enumerate(scene.media)}
        self._bsdfs = {id(b): i for i, b in enumerate(scene.bsdfs)}
        self._flatten_geometry()
        self.shapes = self._shape_table()
        self.textures, self.texels = self._texture_tables()
        self.bsdfs = self._bsdf_table()
        self.media = self._medium_table()
        self._emitter_tables()
        self.info = self._scene_info()
        self.camera = self._camera()
        self._upload()

    # --- lookups ----------------------------------------------------------------------------------
    def medium_index(self, m):
        """Index of medium ``m`` in ``media`` (NO_MEDIUM for None)."""
        if m is None:
            return E["NO_MEDIUM"]
        try:
            return self._media[id(m)]
        except KeyError:
            raise VrlclError("a medium is used that no shape, camera or emitter of the scene names",
                             *(getattr(m, "source", (None, None)) or (None, None))) from None

    def bsdf_index(self, b):
        return self._bsdfs[id(b)]

    # --- geometry ---------------------------------------------------------------------------------
    def _flatten_geometry(self):
        tris, tuv, tshape, tface, sph, sshape, quadrics, qshape = [], [], [], [], [], [], [], []
        self.sphere_of_shape, self.quadric_of_shape = {}, {}
        need_uv = any(b.textures for b in self.scene.bsdfs)     # else no table of corner uv
        for si, sh in enumerate(self.scene.shapes):
            if sh.kind == "mesh":
                if sh.faces is None or len(sh.faces) == 0:
                    continue
                f = np.asarray(sh.faces, dtype=np.int64)
                if sh.flip_normals:
                    f = f[:, [0, 2, 1]]
                tris.append(np.asarray(sh.vertices, dtype=np.float64)[f])
                if need_uv:
                    tuv.append(corner_uv(sh.uv, len(f), sh.flip_normals))
                tshape.append(np.full(len(f), si, dtype=np.int32))
                tface.append(np.arange(len(f), dtype=np.int32))
            elif sh.kind == "sphere":
                r = abs(float(sh.radius))
                self.sphere_of_shape[si] = len(sph)
                sph.append([*np.asarray(sh.center, dtype=np.float64), -r if sh.flip_normals else r])
                sshape.append(si)
            elif sh.kind in ("disk", "cylinder"):
                self.quadric_of_shape[si] = len(quadrics)
                quadrics.append(_quadric_row(sh))
                qshape.append(si)
            else:
                raise VrlclError(f"unknown shape kind '{sh.kind}'", *sh.source)
        self.triangles = np.concatenate(tris) if tris else np.zeros((0, 3, 3))
        self.triangle_uv = np.concatenate(tuv) if tuv else np.zeros((0, 3, 2))
        self.tri_shape_input = np.concatenate(tshape) if tshape else np.zeros(0, np.int32)
        self.tri_face = np.concatenate(tface) if tface else np.zeros(0, np.int32)
        self.spheres = np.array(sph, dtype=np.float64).reshape(-1, 4)
        self.sphere_shape = np.array(sshape, dtype=np.int32)
        self.quadrics = np.array(quadrics, dtype=np.float64).reshape(-1, 16)
        self.quadric_shape = np.array(qshape, dtype=np.int32)
        self.bvh = build_bvh(self.triangles, self.spheres)
        # the inner BVH: every triangle except those lying on a face of the hull box
        self.hull_lo, self.hull_hi, on_hull = self._hull_triangles()
        inner = np.flatnonzero(~on_hull)
        self.inner_bvh = build_bvh(self.triangles[inner], self.spheres)
        ii = self.inner_bvh.tri_index
        self.inner_tri_shape = np.where(ii >= 0, self.tri_shape_input[inner][np.maximum(ii, 0)]
                                        if len(ii) and len(inner) else -1, -1).astype(np.int32)
        ti = self.bvh.tri_index
        self.tri_shape = np.where(ti >= 0, self.tri_shape_input[np.maximum(ti, 0)] if len(ti) else ti,
                                  -1).astype(np.int32)

    def _hull_triangles(self):
        """The shapes' AABB (lo, hi) and which triangles lie on one of its faces. A segment whose
        two ends are strictly inside the box shrunk by HULL_MARGIN cannot meet those triangles
        (the box is convex), so its shadow ray may skip them (geometry/visibility.h)."""
        lo, hi = self.scene.bounds(shapes_only=True)
        ext = float(np.max(hi - lo)) if np.all(np.isfinite(hi - lo)) else 0.0
        eps = HULL_MARGIN * max(ext, 1e-12)
        t = self.triangles
        if len(t) == 0 or ext == 0.0:
            return lo, hi, np.zeros(len(t), dtype=bool)
        on = np.zeros(len(t), dtype=bool)
        for axis in range(3):
            c = t[:, :, axis]
            on |= np.all(np.abs(c - lo[axis]) <= eps, axis=1) | np.all(np.abs(c - hi[axis]) <= eps, axis=1)
        return lo + 2 * eps, hi - 2 * eps, on

    def _shape_table(self):
        shapes = self.scene.shapes
        t = np.zeros(len(shapes), dtype=dtypes.SHAPE)
        for i, sh in enumerate(shapes):
            t[i]["kind"] = E[f"SHAPE_{sh.kind.upper()}"]
            t[i]["bsdf"] = self.bsdf_index(sh.bsdf)
            t[i]["interior"] = self.medium_index(sh.interior)
            t[i]["exterior"] = self.medium_index(sh.exterior)
            t[i]["emitter"] = E["NO_INDEX"]
            t[i]["has_media"] = int(sh.interior is not None or sh.exterior is not None)
        return t

    def _texture_tables(self):
        """The Texture table and the texels of every BSDF's textures, in ``Scene.bsdfs`` order,
        each texture once; ``self._texture_index`` maps a texture's id() to its row."""
        self._texture_index, rows, texels, offset = {}, [], [], 0
        for b in self.scene.bsdfs:
            for tex in b.textures.values():
                if id(tex) in self._texture_index:
                    continue
                self._texture_index[id(tex)] = len(rows)
                t = np.zeros((), dtype=dtypes.TEXTURE)
                t["to_uv"] = np.asarray(tex.to_uv, np.float64)[:2].reshape(-1)
                if tex.kind == "checkerboard":
                    t["kind"] = E["TEX_CHECKERBOARD"]
                    t["c0"], t["c1"] = _rgb(tex.color0), _rgb(tex.color1)
                else:
                    img = np.asarray(tex.image, np.float32)
                    t["kind"] = E["TEX_BITMAP"]
                    t["height"], t["width"] = img.shape[:2]
                    t["offset"] = offset
                    t["filter"] = E["FILTER_" + tex.filter.upper()]
                    t["wrap"] = E["WRAP_" + tex.wrap.upper()]
                    texels.append(img.reshape(-1))
                    offset += img.size
                rows.append(t)
        table = np.array(rows, dtype=dtypes.TEXTURE).reshape(-1)
        return table, (np.concatenate(texels) if texels else np.zeros(0, np.float32))

    def _uv_tables(self):
        """(tri_uv per BVH slot, shape_uv per shape) where a BSDF has a texture, else None."""
        if len(self.textures) == 0:
            return None, None
        ti = self.bvh.tri_index
        tri_uv = np.zeros((len(ti), 3, 2), np.float32)
        if len(self.triangle_uv):
            tri_uv[ti >= 0] = self.triangle_uv[ti[ti >= 0]]
        shape_uv = np.zeros((len(self.scene.shapes), 3, 4), np.float32)
        for i, sh in enumerate(self.scene.shapes):
            if sh.kind != "mesh":
                shape_uv[i] = sh.to_object if sh.to_object is not None else object_frame(sh)
        return tri_uv, shape_uv

    def _bsdf_table(self):
        bs = self.scene.bsdfs
        t = np.zeros(len(bs), dtype=dtypes.BSDF)
        for i, b in enumerate(bs):
            if b.type not in BSDF_TYPES:
                raise VrlclError(f"unsupported bsdf type '{b.type}'", *b.source)
            t[i]["type"] = BSDF_TYPES[b.type]
            t[i]["twosided"] = int(bool(b.twosided))
            r = _rgb(b.reflectance) if b.reflectance is not None else np.zeros(3)
            t[i]["r"], t[i]["g"], t[i]["b"] = r
            tex = b.textures
            t[i]["tex_kd"] = self._texture_index[id(tex["reflectance"])] \
                if "reflectance" in tex else E["NO_INDEX"]
            t[i]["tex_ks"] = self._texture_index[id(tex["specular_reflectance"])] \
                if "specular_reflectance" in tex else E["NO_INDEX"]
            t[i]["eta"] = (float(b.int_ior) / float(b.ext_ior)
                           if b.type in ("dielectric", "thindielectric", "roughdielectric") else 1.0)
            if b.type in ("conductor", "roughconductor") and b.eta is not None:
                t[i]["fresnel"] = 1
                t[i]["cond_eta"], t[i]["cond_k"] = _rgb(b.eta), _rgb(b.k)
            if b.type in ("roughconductor", "roughplastic", "roughdielectric"):
                t[i]["distribution"] = MICROFACETS[b.distribution]
                t[i]["alpha"] = float(b.alpha)
                t[i]["visible"] = int(bool(b.sample_visible))
            if b.type == "roughdielectric":      # r, g, b: specular_transmittance
                t[i]["spec"] = _rgb(b.specular_reflectance)
            if b.type in ("roughplastic", "plastic"):
                eta = float(b.int_ior) / float(b.ext_ior)
                spec = _rgb(b.specular_reflectance)
                t[i]["eta"], t[i]["spec"], t[i]["nonlinear"] = eta, spec, int(bool(b.nonlinear))
                # Mitsuba 3: the specular lobe's share of the samples from the mean reflectances
                # (a texture's own mean(): model.Texture.sampling_mean)
                d_mean, s_mean = (tex[k].sampling_mean() if k in tex else float(np.mean(v))
                                  for k, v in (("reflectance", r), ("specular_reflectance", spec)))
                total = d_mean + s_mean
                t[i]["spec_weight"] = float(s_mean / total) if total > 0 else 0.5
                if b.type == "plastic":
                    t[i]["internal"] = fresnel_diffuse_reflectance(1.0 / eta)
                else:
                    t[i]["ext_t"], t[i]["internal"] = rough_plastic_tables(b.distribution, b.alpha,
                                                                           eta)
        return t

    def _medium_table(self):
        ms = self.scene.media
        t = np.zeros(len(ms), dtype=dtypes.MEDIUM)
        for i, m in enumerate(ms):
            st = _rgb(m.sigma_t)
            t[i]["sigma_t"] = st
            t[i]["sigma_s"] = _rgb(m.albedo) * st
            if m.phase not in PHASES:
                raise VrlclError(f"unsupported phase function '{m.phase}'", *m.source)
            t[i]["phase"] = PHASES[m.phase]
            t[i]["g"] = float(m.g) if m.phase == "hg" else 0.0
        return t

    # --- emitters ---------------------------------------------------------------------------------
    def _emitter_tables(self):
        em, etris = [], []
        n_etri = 0
        for si, sh in enumerate(self.scene.shapes):
            if sh.emitter is None:
                continue
            rad = _rgb(sh.emitter.radiance)
            e = np.zeros((), dtype=dtypes.EMITTER)
            e["type"] = E["EMITTER_AREA"]
            e["shape"] = si
            e["radiance"] = rad
            e["medium"] = self.medium_index(sh.exterior)
            if sh.kind == "mesh":
                f = np.asarray(sh.faces, dtype=np.int64)
                if sh.flip_normals:
                    f = f[:, [0, 2, 1]]
                v = np.asarray(sh.vertices, dtype=np.float64)[f]
                e1 = v[:, 1] - v[:, 0]
                e2 = v[:, 2] - v[:, 0]
                c = np.cross(e1, e2)
                ln = np.linalg.norm(c, axis=1)
                area = 0.5 * ln
                n = np.where(ln[:, None] > 0, c / np.where(ln > 0, ln, 1.0)[:, None], [0.0, 0.0, 1.0])
                total = float(area.sum())
                cdf = np.cumsum(area) / total if total > 0 else (np.arange(len(f)) + 1.0) / max(1, len(f))
                if len(cdf):
                    cdf[-1] = 1.0
                et = np.zeros(len(f), dtype=dtypes.EMIT_TRI)
                for k, name in enumerate("xyz"):
                    et["p0" + name] = v[:, 0, k]
                    et["e1" + name] = e1[:, k]
                    et["e2" + name] = e2[:, k]
                    et["n" + name] = n[:, k]
                et["cdf"] = cdf
                et["emitter"] = len(em)
                e["first_tri"] = n_etri
                e["num_tri"] = len(f)
                e["area"] = total
                etris.append(et)
                n_etri += len(f)
            elif sh.kind in ("disk", "cylinder"):
                k = self.quadric_of_shape[si]
                e["first_tri"] = k
                e["num_tri"] = 0
                e["area"] = self.quadrics[k, 3]
                e["px"], e["py"], e["pz"] = np.asarray(sh.center, dtype=np.float64)
            else:
                r = abs(float(sh.radius))
                e["first_tri"] = self.sphere_of_shape[si]
                e["num_tri"] = 0
                e["area"] = 4.0 * np.pi * r * r
                e["px"], e["py"], e["pz"] = np.asarray(sh.center, dtype=np.float64)
            e["power"] = luminance(rad) * float(e["area"]) * np.pi
            self.shapes[si]["emitter"] = len(em)
            em.append(e)
        sphere = shapes_bounding_sphere(self.scene)
        for pe in self.scene.point_emitters:
            e = np.zeros((), dtype=dtypes.EMITTER)
            e["type"] = E["EMITTER_POINT"]
            e["shape"] = E["NO_INDEX"]
            e["first_tri"] = E["NO_INDEX"]
            e["num_tri"] = 0
            inten = _rgb(pe.intensity)
            e["radiance"] = inten
            e["px"], e["py"], e["pz"] = np.asarray(pe.position, dtype=np.float64)
            e["power"] = 4.0 * np.pi * luminance(inten)
            e["medium"] = self.medium_index(pe.medium)
            axis, bound_om = emission_cone(pe.position, pe.medium, sphere)
            e["bx"], e["by"], e["bz"] = axis
            e["bound_om"] = bound_om
            if isinstance(pe, model.SpotEmitter):
                c, b = float(pe.cutoff), float(pe.beam)
                e["type"] = E["EMITTER_SPOT"]
                e["ax"], e["ay"], e["az"] = np.asarray(pe.direction, dtype=np.float64)
                e["cos_cutoff"], e["cos_beam"], e["cutoff"] = np.cos(c), np.cos(b), c
                e["inv_transition"] = 1.0 / (c - b) if c > b else 0.0
                e["power"] = pe.solid_angle() * luminance(inten)
            em.append(e)
        env = self.scene.environment
        if self.scene.directional_emitters or env is not None:
            # light from infinitely far: its paths start on a disk of the radius of the shapes'
            # bounding sphere, tangent to the sphere on the light's side (trace_lights.cl)
            lo, hi = self.scene.bounds(shapes_only=True)
            centre = 0.5 * (lo + hi)
            radius = 1.01 * max(0.5 * float(np.linalg.norm(hi - lo)), 1e-6)
        def far(kind, value, solid_angle):
            # flux through the disk: irradiance E · πR², or radiance L · 4π · πR² (the disk's
            # area for each direction of the sphere)
            e = np.zeros((), dtype=dtypes.EMITTER)
            e["type"] = E[kind]
            e["shape"] = e["first_tri"] = E["NO_INDEX"]
            e["radiance"] = _rgb(value)
            e["px"], e["py"], e["pz"] = centre
            e["area"] = np.pi * radius * radius
            e["power"] = luminance(_rgb(value)) * solid_angle * float(e["area"])
            e["medium"] = E["NO_MEDIUM"]
            return e
        for de in self.scene.directional_emitters:
            e = far("EMITTER_DIRECTIONAL", de.irradiance, 1.0)
            e["ax"], e["ay"], e["az"] = np.asarray(de.direction, dtype=np.float64)
            em.append(e)
        self.env_index = E["NO_INDEX"]
        self.env_table = np.zeros(1, np.float32)
        if isinstance(env, model.ConstantEmitter):      # uniform radiance from every direction
            self.env_index = len(em)
            em.append(far("EMITTER_CONSTANT", env.radiance, 4.0 * np.pi))
        elif env is not None:                           # an image (vrlcl/scene/envmap.py)
            self.env_index = len(em)
            self.env_table, integral = envmap_tables(env.image)
            e = far("EMITTER_ENVMAP", 0.0, 1.0)
            e["power"] = integral * float(e["area"])
            em.append(e)
        self.emitters = np.array(em, dtype=dtypes.EMITTER).reshape(-1)
        self.emit_tris = np.concatenate(etris) if etris else np.zeros(0, dtype=dtypes.EMIT_TRI)
        p = self.emitters["power"].astype(np.float64)
        if len(p) and p.sum() > 0:
            cdf = np.cumsum(p) / p.sum()
        else:
            cdf = (np.arange(len(p)) + 1.0) / max(1, len(p))
        if len(cdf):
            cdf[-1] = 1.0
        self.emitter_cdf = cdf.astype(np.float32)

    # --- scene-wide -------------------------------------------------------------------------------
    def _scene_info(self):
        info = np.zeros((), dtype=dtypes.SCENE_INFO)
        info["num_tris"] = self.bvh.num_slots
        info["num_spheres"] = len(self.spheres)
        info["num_quadrics"] = len(self.quadrics)
        info["num_nodes"] = self.bvh.num_nodes
        info["num_emitters"] = len(self.emitters)
        info["num_emit_tris"] = len(self.emit_tris)
        info["max_depth"] = int(self.scene.max_depth)
        info["rr_depth"] = RR_DEPTH
        lo, hi = self.scene.bounds()
        c = 0.5 * (lo + hi)
        r = 0.5 * float(np.linalg.norm(hi - lo))
        info["bcx"], info["bcy"], info["bcz"] = c
        info["br"] = _grown(c, r)
        info["inner_num_tris"] = self.inner_bvh.num_slots
        info["hlx"], info["hly"], info["hlz"] = self.hull_lo
        info["hhx"], info["hhy"], info["hhz"] = self.hull_hi
        self.clear_media = [i for i in clear_media(self.scene, self.scene.media) if i < 32]
        info["clear_media"] = sum(1 << i for i in self.clear_media)
        info["env"] = self.env_index
        env = self.scene.environment
        if isinstance(env, model.EnvMapEmitter):
            info["env_h"], info["env_w"] = env.image.shape[:2]
            info["env_to_world"] = np.asarray(env.to_world, np.float64).reshape(-1)
            info["env_to_local"] = np.asarray(env.to_world, np.float64).T.reshape(-1)
        return info

    def _camera(self):
        cam = self.scene.camera
        o, d, r, u = cam.basis()
        c = np.zeros((), dtype=dtypes.CAMERA)
        for k, name in enumerate("xyz"):
            c["o" + name], c["d" + name], c["r" + name], c["u" + name] = o[k], d[k], r[k], u[k]
        c["width"], c["height"] = cam.width, cam.height
        c["medium"] = self.medium_index(cam.medium)
        return c

    # --- device buffers ---------------------------------------------------------------------------
    def _buf(self, arr, dtype):
        a = np.ascontiguousarray(np.asarray(arr, dtype=dtype).reshape(-1))
        if a.size == 0:
            a = np.zeros(1, dtype=dtype)
        return cl.Buffer(self.dctx.ctx, cl.mem_flags.READ_ONLY | cl.mem_flags.COPY_HOST_PTR, hostbuf=a)

    def _upload(self):
        b = self.bvh
        self.buffers = {
            "nodes": self._buf(b.nodes, np.float32),
            "tris": self._buf(b.tris, np.float32),
            "tri_shape": self._buf(self.tri_shape, np.int32),
            "spheres": self._buf(b.spheres, np.float32),
            "sphere_shape": self._buf(self.sphere_shape, np.int32),
            "quadrics": self._buf(self.quadrics, np.float32),
            "quadric_shape": self._buf(self.quadric_shape, np.int32),
            "shapes": self._buf(self.shapes, dtypes.SHAPE),
            "bsdfs": self._buf(self.bsdfs, dtypes.BSDF),
            "media": self._buf(self.media, dtypes.MEDIUM),
            "emitters": self._buf(self.emitters, dtypes.EMITTER),
            "emitter_cdf": self._buf(self.emitter_cdf, np.float32),
            "emit_tris": self._buf(self.emit_tris, dtypes.EMIT_TRI),
            "inner_nodes": self._buf(self.inner_bvh.nodes, np.float32),
            "inner_tris": self._buf(self.inner_bvh.tris, np.float32),
            "inner_tri_shape": self._buf(self.inner_tri_shape, np.int32),
            "info": self._buf(self.info, dtypes.SCENE_INFO),
            "env": self._buf(self.env_table, np.float32),
            "textures": self._buf(self.textures, dtypes.TEXTURE),
            "texels": self._buf(self.texels, np.float32),
        }
        tri_uv, shape_uv = self._uv_tables()
        self.buffers["tri_uv"] = self._buf(tri_uv if tri_uv is not None else [], np.float32)
        self.buffers["shape_uv"] = self._buf(shape_uv if shape_uv is not None else [], np.float32)
        self.camera_buffer = self._buf(self.camera, dtypes.CAMERA)

    ARG_ORDER = ("nodes", "tris", "tri_shape", "spheres", "sphere_shape", "quadrics",
                 "quadric_shape", "shapes", "bsdfs", "media", "emitters", "emitter_cdf",
                 "emit_tris", "inner_nodes", "inner_tris", "inner_tri_shape", "info", "env",
                 "textures", "texels", "tri_uv", "shape_uv")

    def args(self):
        """The buffers in ``SCENE_ARGS`` order."""
        return [self.buffers[k] for k in self.ARG_ORDER]
