"""Mitsuba 3 XML scene loader: the subset vrlcl renders (see CONVENTIONS.md), strict like Mitsuba.

Usage::

    scene = load_scene("scenes/cornell-fog.xml", defines={"res": "64"})

Reading happens in two passes, as in Mitsuba's own parser:

1. *parse* (:mod:`.parse`): expat reads each file with line numbers; elements are visited in
   document order, ``$name`` parameters substituted (``<default>`` values, overridden by
   ``defines``, Mitsuba's ``-D``), ``<include>`` files spliced in, properties parsed and
   type-checked, ids registered.
2. *build* (:mod:`.build`): the scene's objects are instantiated into :mod:`vrlcl.scene.model`
   dataclasses by their plugins (:mod:`.plugins`: one builder per plugin type, its parameter table
   beside it), resolving ``<ref>`` ids (forward references are fine), applying plugin defaults and
   checking values. Every property a plugin does not read is an error, as in Mitsuba.

Then :mod:`.placement` checks that the camera and point emitters sit in the media they name.

The plugins read (:data:`.plugins.PLUGINS`; every other Mitsuba 3 plugin type is an error that
lists these, and so is every property a plugin does not read):

=========  ==================================================================================
shape      obj, ply, serialized (shape_index), rectangle, cube, sphere, disk (an ellipse under
           unequal scales, as in Mitsuba; shear is refused), cylinder (p0, p1, radius; an open
           tube; shear, unequal scales across its axis and mirroring are refused); all with
           Mitsuba's texture coordinates (OBJ: v flipped unless flip_tex_coords is false)
bsdf       diffuse, dielectric, thindielectric, conductor (a named material from Mitsuba 3's
           table of spectral eta and k reduced to RGB as its RGB mode does, explicit eta and k,
           or material "none", a mirror), roughconductor (beckmann or ggx, isotropic alpha, the
           conductor's materials, sample_visible: the visible normals, or the full
           distribution), plastic (smooth: int_ior, ext_ior, diffuse_reflectance,
           specular_reflectance, nonlinear), roughplastic (the same microfacets, int_ior, ext_ior,
           diffuse_reflectance, specular_reflectance, nonlinear), roughdielectric (the same
           microfacets, int_ior, ext_ior, specular_reflectance, specular_transmittance), twosided,
           null
emitter    area (nested in a shape), point, spot (intensity, cutoff_angle, beam_width, a rigid
           to_world; no texture), directional (irradiance, direction or to_world), constant
           (radiance), envmap (filename: OpenEXR, or sRGB PNG, JPEG, BMP, TGA; scale, a rotation
           to_world; mis_compensation read and ignored, it changes only Mitsuba's sampling);
           one environment per scene
texture    bitmap (filename: OpenEXR, or sRGB PNG, JPEG, BMP, TGA unless raw; filter_type,
           wrap_mode, to_uv; accel and format read and ignored), checkerboard (color0, color1,
           to_uv): for diffuse's reflectance, conductor's and roughconductor's
           specular_reflectance, plastic's and roughplastic's diffuse_reflectance and
           specular_reflectance, roughdielectric's specular_reflectance and
           specular_transmittance; nested or referenced
medium     homogeneous; phase isotropic, hg
sensor     perspective, with hdrfilm; the samplers and rfilters are read and ignored (vrlcl
           samples each pixel with a box filter: use rfilter box to compare with Mitsuba)
=========  ==================================================================================

Every other Mitsuba 3 plugin is refused; the ones converted scenes use most are principled, bumpmap/normalmap and anisotropic roughness; textures of anything but a bsdf's
reflectance-like properties, and textures of textures; the projector emitter; RGBE (.hdr)
images (convert them to OpenEXR); heterogeneous media.

Every problem raises one :class:`vrlcl.errors.VrlclError` naming the file and line. Suspicious but
legal scenes (a camera or point light inside a medium it does not name) give a
:class:`SceneWarning`.
"""
import os

from .build import Builder
from .parse import Parser
from .placement import check_placement, medium_at
from .plugins import PLUGINS
from .plugins.bsdfs import IOR_TABLE
from .report import SceneWarning

__all__ = ["load_scene", "medium_at", "SceneWarning", "IOR_TABLE", "PLUGINS"]


def load_scene(path, defines=None):
    """Load a Mitsuba 3 XML scene file into a :class:`vrlcl.scene.model.Scene`.

    ``defines`` maps parameter names to values (the CLI's ``-D name=value``); they override the
    scene's ``<default>`` values, and one the scene never substitutes is an error, as in Mitsuba.
    Raises :class:`VrlclError` (naming file and line) on any problem; warns
    (:class:`SceneWarning`) about a camera or point emitter that seems to sit in a medium it does
    not name. Besides the dataclass fields the returned scene carries ``rr_depth`` (integrator)
    and ``sample_count`` (sampler, None if absent), which vrlcl itself does not use.
    """
    display = os.fspath(path)
    parser = Parser(display, defines, PLUGINS)
    root = parser.parse_file(display, display)
    scene = Builder(parser).scene(root, display)
    check_placement(scene)
    return scene
