"""The host-side scene: what the Mitsuba XML loader produces and what
:class:`vrlcl.scene.device.DeviceScene` flattens into device buffers.

All geometry is in world space (transforms applied), float64. Colours are linear RGB.
``source`` fields hold ``(file, line)`` of the XML element, for error messages.
"""
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

# Mitsuba 3's luminance of linear sRGB (its ``luminance()``): emitters are chosen by it
LUMINANCE = np.array([0.212671, 0.715160, 0.072169])


@dataclass(eq=False)
class Medium:
    """Homogeneous medium (Mitsuba ``homogeneous``); sigma_t already multiplied by ``scale``."""
    sigma_t: np.ndarray                 # (3,) 1/scene-unit
    albedo: np.ndarray                  # (3,) in [0, 1]
    phase: str = "isotropic"            # "isotropic" | "hg"
    g: float = 0.0
    id: Optional[str] = None
    source: tuple = (None, None)

    @property
    def sigma_s(self):
        return self.albedo * self.sigma_t

    @property
    def sigma_a(self):
        return (1.0 - self.albedo) * self.sigma_t


@dataclass(eq=False)
class Texture:
    """Mitsuba 3's ``bitmap`` (``image``: (H, W, 3) linear RGB, row 0 the image's top, looked up
    with ``filter`` "bilinear" | "nearest" and ``wrap`` "repeat" | "mirror" | "clamp") or
    ``checkerboard`` (``color0`` and ``color1``), at the texture coordinates ``to_uv`` · (u, v, 1)
    of a surface point (``to_uv`` (3, 3), the affine 2-D part of Mitsuba's to_uv).
    kernels/surface/texture.h evaluates it."""
    kind: str                           # "bitmap" | "checkerboard"
    image: Optional[np.ndarray] = None
    filter: str = "bilinear"
    wrap: str = "repeat"
    to_uv: np.ndarray = field(default_factory=lambda: np.eye(3))
    color0: np.ndarray = field(default_factory=lambda: np.full(3, 0.4))
    color1: np.ndarray = field(default_factory=lambda: np.full(3, 0.2))
    filename: str = ""
    source: tuple = (None, None)

    def mean(self):
        """The mean RGB over the texture's unit square: its texels' mean, or the mean of the
        two colours."""
        if self.kind == "checkerboard":
            return 0.5 * (np.asarray(self.color0) + np.asarray(self.color1))
        return np.asarray(self.image, np.float64).reshape(-1, 3).mean(0)

    def sampling_mean(self):
        """Mitsuba 3's ``mean()``, which its sampling weights use: a bitmap's mean luminance,
        a checkerboard's mean over the channels of its two colours (as a constant's)."""
        m = self.mean()
        return float(np.mean(m)) if self.kind == "checkerboard" else float(m @ LUMINANCE)


@dataclass(eq=False)
class Bsdf:
    """``diffuse`` | ``conductor`` | ``roughconductor`` | ``plastic`` | ``roughplastic`` |
    ``dielectric`` |
    ``roughdielectric`` | ``thindielectric`` | ``null``. A roughdielectric keeps its
    ``specular_transmittance`` in ``reflectance``. A conductor with ``eta`` and ``k`` (RGB) reflects
    ``reflectance`` × its Fresnel term; without them its Fresnel term is 1 (a perfect mirror when
    smooth). A roughconductor has microfacets of ``distribution`` ("beckmann" | "ggx") and
    isotropic roughness ``alpha``, sampled by their visible normals where ``sample_visible``. A
    roughplastic is a diffuse base of ``reflectance`` under a rough dielectric coating of those
    microfacets (``int_ior`` / ``ext_ior``), its specular lobe × ``specular_reflectance``; a
    ``plastic`` the same under a smooth coating (no microfacets).
    ``textures`` maps ``"reflectance"`` or ``"specular_reflectance"`` (these fields) to a
    :class:`Texture` that varies them over the surface; the field then holds the texture's mean."""
    type: str
    reflectance: np.ndarray = field(default_factory=lambda: np.full(3, 0.5))
    int_ior: float = 1.5046
    ext_ior: float = 1.000277
    twosided: bool = False
    eta: Optional[np.ndarray] = None     # conductor: real part of the complex IOR, (3,)
    k: Optional[np.ndarray] = None       # conductor: imaginary part (extinction), (3,)
    distribution: str = "beckmann"       # roughconductor, roughplastic: microfacets
    alpha: float = 0.1                   # their roughness (Beckmann / GGX alpha)
    sample_visible: bool = True          # theirs: sample the visible normals
    specular_reflectance: np.ndarray = field(default_factory=lambda: np.ones(3))  # roughplastic
    nonlinear: bool = False              # roughplastic: Mitsuba's nonlinear colour shift
    textures: dict = field(default_factory=dict)
    id: Optional[str] = None
    source: tuple = (None, None)


@dataclass(eq=False)
class AreaEmitter:
    radiance: np.ndarray                # (3,) one-sided, on the side of the geometric normal
    source: tuple = (None, None)


@dataclass(eq=False)
class PointEmitter:
    position: np.ndarray                # (3,)
    intensity: np.ndarray               # (3,) W/sr
    medium: Optional[Medium] = None
    source: tuple = (None, None)


@dataclass(eq=False)
class SpotEmitter(PointEmitter):
    """A point emitter whose intensity in direction ω is ``intensity`` × falloff(θ), θ the angle
    between ω and ``direction``: 1 for θ ≤ beam, (cutoff − θ)/(cutoff − beam) up to cutoff, 0
    beyond (Mitsuba 3's spot; angles in radians)."""
    direction: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    cutoff: float = np.radians(20.0)
    beam: float = np.radians(15.0)

    def solid_angle(self):
        """∫ falloff dω (sr): 2π(1 − (sin c − sin b)/(c − b)), or 2π(1 − cos c) for b = c."""
        c, b = float(self.cutoff), float(self.beam)
        if c - b < 1e-9:
            return 2.0 * np.pi * (1.0 - np.cos(c))
        return 2.0 * np.pi * (1.0 - (np.sin(c) - np.sin(b)) / (c - b))


@dataclass(eq=False)
class Shape:
    """A triangle mesh (``kind == "mesh"``: vertices (n,3), faces (m,3), geometric normals from the
    winding, cross(p1-p0, p2-p0)), an analytic sphere (``kind == "sphere"``: center, radius;
    ``flip_normals`` points its normal inwards), an analytic disk (``kind == "disk"``: the
    points center + a·axes[0] + b·axes[1] with a² + b² ≤ 1, unit ``normal``, flip_normals
    already applied; vrlcl/scene/shapes.py disk_params) or an open cylinder (``kind ==
    "cylinder"``: the tube of ``radius`` around center + z·axes[0], z ∈ [0, length], axes the
    orthonormal (axis, e1, e2); normals outwards unless ``flip_normals``).
    Texture coordinates: a mesh's ``uv`` (m, 3, 2), per corner of each face (None: Mitsuba's
    default, the barycentric coordinates (b1, b2) of each face); the analytic shapes'
    ``to_object`` (3, 4), the affine map from world space to the object space of their Mitsuba
    uv (kernels/surface/texture.h surface_uv)."""
    kind: str
    bsdf: Bsdf
    vertices: Optional[np.ndarray] = None
    faces: Optional[np.ndarray] = None
    center: Optional[np.ndarray] = None
    radius: float = 0.0
    axes: Optional[np.ndarray] = None   # disk: (2, 3); cylinder: (3, 3)
    length: float = 0.0                 # cylinder
    normal: Optional[np.ndarray] = None     # disk: (3,) unit
    uv: Optional[np.ndarray] = None         # mesh: (m, 3, 2)
    to_object: Optional[np.ndarray] = None  # sphere, disk, cylinder: (3, 4)
    flip_normals: bool = False
    interior: Optional[Medium] = None
    exterior: Optional[Medium] = None
    emitter: Optional[AreaEmitter] = None
    id: Optional[str] = None
    source: tuple = (None, None)

    @property
    def num_triangles(self):
        return 0 if self.faces is None else len(self.faces)


@dataclass(eq=False)
class Camera:
    """Perspective camera; ``to_world`` maps camera space (+Z forward, +Y up, +X left, as in
    Mitsuba 3) to world space."""
    to_world: np.ndarray                # (4,4)
    fov: float                          # degrees, along fov_axis
    fov_axis: str = "x"                 # x | y | diagonal | smaller | larger
    width: int = 256
    height: int = 256
    medium: Optional[Medium] = None
    near_clip: float = 0.01
    source: tuple = (None, None)

    def basis(self):
        """Return (origin, forward, right, up) with right/up scaled so that the pixel at normalised
        film position (u, v) (v down) looks along forward + (2u-1)·right + (1-2v)·up."""
        w, h = self.width, self.height
        axis = self.fov_axis
        if axis == "smaller":
            axis = "x" if w <= h else "y"
        elif axis == "larger":
            axis = "x" if w >= h else "y"
        t = np.tan(np.radians(self.fov) / 2.0)
        if axis == "x":
            tx, ty = t, t * h / w
        elif axis == "y":
            tx, ty = t * w / h, t
        else:  # diagonal
            diag = np.hypot(w, h)
            tx, ty = t * w / diag, t * h / diag
        m = np.asarray(self.to_world, dtype=np.float64)
        # Camera space is +X left, +Y up, +Z forward; film x grows to the right, film y downwards.
        return m[:3, 3].copy(), m[:3, 2].copy(), -m[:3, 0] * tx, m[:3, 1] * ty


@dataclass(eq=False)
class DirectionalEmitter:
    """Mitsuba 3's ``directional``: light of ``irradiance`` (W/m², on a plane facing it) arriving
    from infinitely far along the unit propagation ``direction``."""
    direction: np.ndarray               # (3,) unit, the direction the light travels
    irradiance: np.ndarray              # (3,)
    source: tuple = (None, None)


@dataclass(eq=False)
class ConstantEmitter:
    """Mitsuba 3's ``constant``: an environment of uniform ``radiance`` (W/(m² sr)) around the
    scene, seen by every ray that leaves it."""
    radiance: np.ndarray                # (3,)
    source: tuple = (None, None)


@dataclass(eq=False)
class EnvMapEmitter:
    """Mitsuba 3's ``envmap``: an environment whose radiance comes from a latitude-longitude image
    (vrlcl/scene/envmap.py says how it is looked up), seen by every ray that leaves the scene."""
    image: np.ndarray                   # (H, W, 3) linear RGB radiance, ``scale`` applied
    to_world: np.ndarray                # (3, 3) rotation: map frame -> world
    filename: str = ""
    source: tuple = (None, None)


@dataclass(eq=False)
class Scene:
    shapes: list
    camera: Camera
    point_emitters: list = field(default_factory=list)
    directional_emitters: list = field(default_factory=list)
    environment: Optional[object] = None    # a ConstantEmitter or an EnvMapEmitter
    max_depth: int = -1                 # from the <integrator>, -1 = unlimited
    path: Optional[str] = None

    @property
    def media(self):
        """Every distinct medium referenced by shapes, the camera or emitters, in first-use order."""
        seen, out = set(), []
        for m in ([s.interior for s in self.shapes] + [s.exterior for s in self.shapes]
                  + [self.camera.medium] + [e.medium for e in self.point_emitters]):
            if m is not None and id(m) not in seen:
                seen.add(id(m))
                out.append(m)
        return out

    @property
    def bsdfs(self):
        seen, out = set(), []
        for s in self.shapes:
            if id(s.bsdf) not in seen:
                seen.add(id(s.bsdf))
                out.append(s.bsdf)
        return out

    def bounds(self, shapes_only=False):
        """(lo, hi) world AABB of every shape, point emitter and the camera (of the shapes
        alone with ``shapes_only``)."""
        pts = []
        for s in self.shapes:
            if s.kind == "mesh":
                pts.append(s.vertices.min(0)); pts.append(s.vertices.max(0))
            elif s.kind == "disk":
                half = np.sqrt((np.asarray(s.axes) ** 2).sum(0))
                pts.append(s.center - half); pts.append(s.center + half)
            elif s.kind == "cylinder":
                a = np.asarray(s.axes[0])
                half = s.radius * np.sqrt(np.maximum(1.0 - a * a, 0.0))
                for end in (s.center, s.center + s.length * a):
                    pts.append(end - half); pts.append(end + half)
            else:
                pts.append(s.center - abs(s.radius)); pts.append(s.center + abs(s.radius))
        if not shapes_only or not pts:
            for e in self.point_emitters:
                pts.append(e.position)
            pts.append(self.camera.to_world[:3, 3])
        pts = np.array(pts)
        return pts.min(0), pts.max(0)
