"""Emitter plugins: ``area`` (nested in a shape; a :class:`model.AreaEmitter`), ``point`` (a
:class:`model.PointEmitter`) and ``spot`` (a :class:`model.SpotEmitter`), the last two in the
medium nested in them, ``directional`` (a :class:`model.DirectionalEmitter`), and the
environments ``constant`` and ``envmap`` (a :class:`model.ConstantEmitter`,
:class:`model.EnvMapEmitter`), the last three outside every medium."""
import numpy as np

from ... import model
from ...bitmap import read_rgb
from ..params import Args, Bool, Color, Float, Point, String, Transform
from ..report import err

AREA = {"radiance": Color(1.0, emitter=True)}


def area(b, obj):
    b.no_kids(obj, "an area emitter cannot contain nested objects (its medium comes from the "
                   "shape)")
    args = Args(obj, AREA)
    radiance = args["radiance"]
    args.finish()
    return model.AreaEmitter(radiance=radiance, source=obj.source)


POINT = {
    "intensity": Color(1.0, emitter=True),
    "position": Point(),
    "to_world": Transform(),            # instead of position: its translation
}


def point(b, obj):
    args = Args(obj, POINT)
    kids = b.kids(obj)
    for kid, _, where in kids:
        b.check_kid(obj, kid, where)
    intensity = args["intensity"]
    if args.has("position") and args.has("to_world"):
        raise err("a point emitter takes 'position' or 'to_world', not both",
                  args.where("to_world"))
    position, to_world = args["position"], args["to_world"]
    if args.has("to_world"):
        position = to_world[:3, 3].copy()
    args.finish()
    return model.PointEmitter(position=position, intensity=intensity,
                              medium=b.endpoint_medium(obj, kids), source=obj.source)


SPOT = {
    "intensity": Color(1.0, emitter=True),
    "cutoff_angle": Float(20.0),        # degrees
    "beam_width": Float(None),          # degrees; default 3/4 of cutoff_angle
    "to_world": Transform(),            # the light sits at the origin and points along +Z
}


def spot(b, obj):
    """Mitsuba 3's spot light: intensity I in the beam (angle < beam_width), falling linearly in
    the angle to 0 at cutoff_angle. The spot's ``texture`` is not read (an error, as every
    unknown property). to_world must be rigid (rotation and translation: a lookat), since
    Mitsuba measures the falloff in the transformed frame and vrlcl on the world axis."""
    args = Args(obj, SPOT)
    kids = b.kids(obj)
    for kid, _, where in kids:
        b.check_kid(obj, kid, where)
    intensity, cutoff, to_world = args["intensity"], args["cutoff_angle"], args["to_world"]
    beam = args["beam_width"]
    beam = 0.75 * cutoff if beam is None else beam
    if not (0.0 < cutoff < 90.0):
        raise err(f"'cutoff_angle' of {obj.desc} must lie in (0, 90) degrees (got {cutoff:g})",
                  args.where("cutoff_angle"))
    if not (0.0 <= beam <= cutoff):
        raise err(f"'beam_width' of {obj.desc} must lie in [0, cutoff_angle = {cutoff:g}] degrees "
                  f"(got {beam:g})", args.where("beam_width"))
    lin = to_world[:3, :3]
    if not np.allclose(lin.T @ lin, np.eye(3), atol=1e-5):
        raise err(f"the to_world of {obj.desc} scales or shears; vrlcl reads a spot light's "
                  "transform as a rotation and translation only (use lookat)", args.where("to_world"))
    args.finish()
    axis = lin @ np.array([0.0, 0.0, 1.0])
    return model.SpotEmitter(position=to_world[:3, 3].copy(), intensity=intensity,
                             medium=b.endpoint_medium(obj, kids), source=obj.source,
                             direction=axis / np.linalg.norm(axis), cutoff=np.radians(cutoff),
                             beam=np.radians(beam))


DIRECTIONAL = {
    "irradiance": Color(1.0, emitter=True),
    "direction": Point((0.0, 0.0, 1.0)),    # a <vector>; instead: to_world's +Z
    "to_world": Transform(),
}


def directional(b, obj):
    """Mitsuba 3's directional light: ``irradiance`` arriving along ``direction`` (or the +Z axis
    of ``to_world``, not both), from outside the scene: it cannot sit in a medium."""
    b.no_kids(obj, "a directional emitter cannot contain nested objects (it lies outside every "
                   "medium)")
    args = Args(obj, DIRECTIONAL)
    if args.has("direction") and args.has("to_world"):
        raise err("a directional emitter takes 'direction' or 'to_world', not both (as in "
                  "Mitsuba 3)", args.where("to_world"))
    irradiance, direction, to_world = args["irradiance"], args["direction"], args["to_world"]
    if not args.has("direction"):
        direction = to_world[:3, :3] @ np.array([0.0, 0.0, 1.0])
    direction = np.asarray(direction, np.float64)
    norm = float(np.linalg.norm(direction))
    if not (norm > 0 and np.isfinite(norm)):
        raise err(f"the direction of {obj.desc} must be a non-zero vector",
                  args.where("direction" if args.has("direction") else "to_world"))
    args.finish()
    return model.DirectionalEmitter(direction=direction / norm, irradiance=irradiance,
                                    source=obj.source)


CONSTANT = {"radiance": Color(1.0, emitter=True)}


def constant(b, obj):
    """Mitsuba 3's constant environment: uniform ``radiance`` from every direction, outside the
    scene (so it cannot sit in a medium)."""
    b.no_kids(obj, "a constant emitter cannot contain nested objects (it lies outside every "
                   "medium)")
    args = Args(obj, CONSTANT)
    radiance = args["radiance"]
    args.finish()
    return model.ConstantEmitter(radiance=radiance, source=obj.source)


ENVMAP = {
    "filename": String(None),
    "scale": Float(1.0),
    "to_world": Transform(),
    "mis_compensation": Bool(False),    # Mitsuba's sampling only: it does not change the image
}


def envmap(b, obj):
    """Mitsuba 3's envmap: radiance from a latitude-longitude image (OpenEXR, or an sRGB PNG or
    JPEG: vrlcl/scene/bitmap.py), times ``scale``, turned by ``to_world`` (a rotation), outside
    the scene (so it cannot sit in a medium)."""
    b.no_kids(obj, "an envmap emitter cannot contain nested objects (it lies outside every "
                   "medium)")
    args = Args(obj, ENVMAP)
    scale, to_world = args["scale"], args["to_world"]
    args["mis_compensation"]
    if not (scale >= 0 and np.isfinite(scale)):
        raise err(f"'scale' of {obj.desc} must be finite and not negative (got {scale:g})",
                  args.where("scale"))
    lin = to_world[:3, :3]
    if not np.allclose(lin.T @ lin, np.eye(3), atol=1e-5) or np.linalg.det(lin) < 0:
        raise err(f"the to_world of {obj.desc} must be a rotation (Mitsuba 3 turns the map's "
                  "directions by it without renormalising them)", args.where("to_world"))
    fn, path, p = b.named_file(obj, args, "image")
    args.finish()
    image = read_rgb(path, fn, p.file, p.line)
    h, w = image.shape[:2]
    if w < 2 or h < 3:
        raise err(f"the environment map '{fn}' must be at least 2×3 pixels (it is {w}×{h}; as "
                  "in Mitsuba 3)", p)
    return model.EnvMapEmitter(image=image * scale, to_world=lin.copy(), filename=fn,
                               source=obj.source)
