"""Emitter plugins: ``area`` (nested in a shape; a :class:`model.AreaEmitter`) and ``point``
(a :class:`model.PointEmitter`, in the medium nested in it)."""
from ... import model
from ..params import Args, Color, Point, Transform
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
