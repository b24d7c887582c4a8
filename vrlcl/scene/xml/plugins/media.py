"""Medium plugins: ``homogeneous`` (a :class:`model.Medium`) and its phase functions
``isotropic`` and ``hg`` (each a ``(name, g)`` pair)."""
from ... import model
from ..params import Args, Bool, Color, Float
from ..report import err

HOMOGENEOUS = {
    "sigma_t": Color(1.0, allow_int=False),
    "albedo": Color(0.75, hi=1.0, allow_int=False),
    "scale": Float(1.0),
    "sample_emitters": Bool(True),      # ignored
}


def homogeneous(b, obj):
    args = Args(obj, HOMOGENEOUS)
    sigma_t, albedo, scale = args["sigma_t"], args["albedo"], args["scale"]
    if scale < 0:
        raise err(f"'scale' of {obj.desc} must not be negative (got {scale:g})",
                  args.where("scale"))
    args.ignore_rest()
    args.finish()
    phase, g = "isotropic", 0.0
    for i, (kid, _, where) in enumerate(b.kids(obj)):
        b.check_kid(obj, kid, where)
        if i > 0:
            raise err("a medium can have only one phase function", where)
        phase, g = b.build(kid)
    return model.Medium(sigma_t=sigma_t * scale, albedo=albedo, phase=phase, g=g, id=obj.id,
                        source=obj.source)


def _args(b, obj, params):
    b.no_kids(obj, "a <phase> cannot contain nested objects")
    return Args(obj, params)


def isotropic(b, obj):
    _args(b, obj, {}).finish()
    return "isotropic", 0.0


HG = {"g": Float(0.8)}


def hg(b, obj):
    args = _args(b, obj, HG)
    g = args["g"]
    if not -1.0 < g < 1.0:
        raise err(f"hg 'g' must lie in (-1, 1) (got {g:g})", args.where("g"))
    args.finish()
    return "hg", g
