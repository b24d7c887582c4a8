"""Sensor plugins: the ``perspective`` camera (a ``(model.Camera, sample_count)`` pair) with its
``hdrfilm`` (``(width, height)``), samplers (``sample_count``; the rest is read and ignored) and
reconstruction filters (read and ignored)."""
import numpy as np

from ... import model
from ..params import Args, Bool, Float, Int, String, Transform
from ..report import err

PERSPECTIVE = {
    "to_world": Transform(),
    "fov": Float(None),     # default: Mitsuba's 50 mm lens on a 36x24 mm film (diagonal fov)
    "fov_axis": String("x"),                # read only with fov
    "near_clip": Float(1e-2),
    "far_clip": Float(1e4),
}
FOV_AXES = ("x", "y", "diagonal", "smaller", "larger")


def perspective(b, obj):
    args = Args(obj, PERSPECTIVE)
    m = args["to_world"]
    if not np.allclose(np.linalg.norm(m[:3, :3], axis=0), 1.0, atol=1e-3):
        raise err("the camera's to_world must not contain a scale (Mitsuba rejects it too)",
                  args.where("to_world"))
    if args.has("fov"):
        fov = args["fov"]
        axis = args["fov_axis"].strip().lower()
        if axis not in FOV_AXES:
            raise err(f"unknown fov_axis '{axis}' (supported: {', '.join(FOV_AXES)})",
                      args.where("fov_axis"))
    else:
        fov, axis = float(np.degrees(2 * np.arctan(np.hypot(36.0, 24.0) / 100.0))), "diagonal"
    if not 0.0 < fov < 180.0:
        raise err(f"fov must lie in (0, 180) degrees (got {fov:g})", args.where("fov"))
    near, far = args["near_clip"], args["far_clip"]
    if not 0.0 < near < far:
        raise err(f"need 0 < near_clip < far_clip (got {near:g}, {far:g})",
                  args.where("near_clip"))
    args.finish()
    kids = b.kids(obj)
    w, h = HDRFILM["width"].default, HDRFILM["height"].default      # without a film
    spp, seen = None, set()
    for kid, _, where in kids:
        b.check_kid(obj, kid, where)
        if kid.tag in seen and kid.tag != "medium":
            raise err(f"a sensor can have only one <{kid.tag}>", where)
        seen.add(kid.tag)
        if kid.tag == "film":
            w, h = b.build(kid)
        elif kid.tag == "sampler":
            spp = b.build(kid)
    cam = model.Camera(to_world=m, fov=fov, fov_axis=axis, width=w, height=h,
                       medium=b.endpoint_medium(obj, kids), near_clip=near, source=obj.source)
    return cam, spp


HDRFILM = {
    "width": Int(768),
    "height": Int(576),
    "file_format": String(""),              # this and the rest: ignored
    "pixel_format": String(""),
    "component_format": String(""),
    "sample_border": Bool(False),
}


def hdrfilm(b, obj):
    args = Args(obj, HDRFILM)
    size = args["width"], args["height"]
    for n, v in zip(("width", "height"), size):
        if v <= 0:
            raise err(f"film {n} must be positive (got {v})", args.where(n))
    args.ignore_rest()
    args.finish()
    for kid, _, where in b.kids(obj):
        b.check_kid(obj, kid, where)
        b.build(kid)
    return size


SAMPLER = {"sample_count": Int(4), "seed": Int(0)}      # seed and the rest: ignored
JITTERED = {**SAMPLER, "jitter": Bool(True)}
SAMPLERS = {"independent": SAMPLER, "stratified": JITTERED, "multijitter": JITTERED,
            "orthogonal": {**JITTERED, "strength": Int(2)}, "ldsampler": SAMPLER}


def sampler(b, obj):
    """Any of :data:`SAMPLERS`: vrlcl only reads the sample count."""
    args = Args(obj, SAMPLERS[obj.type])
    spp = args["sample_count"]
    if spp <= 0:
        raise err(f"sample_count must be positive (got {spp})", args.where("sample_count"))
    args.ignore_rest()
    args.finish()
    return spp


RFILTERS = {"box": {"radius": Float(0.5)}, "tent": {"radius": Float(1.0)},
            "gaussian": {"stddev": Float(0.5)}}


def rfilter(b, obj):
    """Any of :data:`RFILTERS`, checked and ignored."""
    args = Args(obj, RFILTERS[obj.type])
    args.ignore_rest()
    args.finish()
    return obj.type
