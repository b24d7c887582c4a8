"""BSDF plugins: ``diffuse``, ``dielectric`` and ``thindielectric`` (with Mitsuba's table of
named IORs), ``conductor`` (a named material from Mitsuba's table, explicit ``eta``/``k``, or the
perfect mirror), ``twosided`` and ``null``; each builds a :class:`model.Bsdf`."""
import numpy as np

from ... import model
from ..params import Args, Color, Param, String
from ..report import err, fmt, warn

# Mitsuba 3's table (include/mitsuba/render/ior.h): Hecht, Optics, ~589 nm.
IOR_TABLE = {
    "vacuum": 1.0, "helium": 1.000036, "hydrogen": 1.000132, "air": 1.000277,
    "carbon dioxide": 1.00045, "water": 1.3330, "acetone": 1.36, "ethanol": 1.361,
    "carbon tetrachloride": 1.461, "glycerol": 1.4729, "benzene": 1.501,
    "silicone oil": 1.52045, "bromine": 1.661, "water ice": 1.31, "fused quartz": 1.458,
    "pyrex": 1.470, "acrylic glass": 1.49, "polypropylene": 1.49, "bk7": 1.5046,
    "sodium chloride": 1.544, "amber": 1.55, "pet": 1.5750, "diamond": 2.419,
}


class Ior(Param):
    """An index of refraction: a positive <float> or a name from :data:`IOR_TABLE` (the default
    is a name)."""
    kinds, what = ("float", "string"), "a <float> or a <string> name"

    def absent(self):
        return IOR_TABLE[self.default]

    def value(self, prop, name, obj):
        if prop.kind == "string":
            key = prop.value.strip().lower()
            if key not in IOR_TABLE:
                raise err(f"unknown {name} '{prop.value}' (Mitsuba's names: "
                          f"{', '.join(IOR_TABLE)})", prop)
            return IOR_TABLE[key]
        if not float(prop.value) > 0:
            raise err(f"'{name}' must be positive (got {prop.value:g})", prop)
        return float(prop.value)


def _args(b, obj, params):
    b.no_kids(obj, f"{obj.desc} cannot contain nested objects (only 'twosided' wraps a bsdf)")
    return Args(obj, params)


def _bsdf(args, type, **kw):
    args.finish()
    return model.Bsdf(type, id=args.obj.id, source=args.obj.source, **kw)


DIFFUSE = {"reflectance": Color(0.5)}


def diffuse(b, obj):
    args = _args(b, obj, DIFFUSE)
    refl = args["reflectance"]
    if np.any(refl > 1):
        warn(f"diffuse reflectance {fmt(refl)} exceeds 1 (the surface creates energy)",
             obj.file, args.where("reflectance").line, stacklevel=2)
    return _bsdf(args, "diffuse", reflectance=refl)


DIELECTRIC = {"int_ior": Ior("bk7"), "ext_ior": Ior("air")}


def dielectric(b, obj):
    args = _args(b, obj, DIELECTRIC)
    return _bsdf(args, "dielectric", reflectance=np.ones(3), int_ior=args["int_ior"],
                 ext_ior=args["ext_ior"])


def thindielectric(b, obj):
    args = _args(b, obj, DIELECTRIC)
    return _bsdf(args, "thindielectric", reflectance=np.ones(3), int_ior=args["int_ior"],
                 ext_ior=args["ext_ior"])


# eta and k are unbounded spectra (an <rgb> above 1 is fine, as for an emitter's)
CONDUCTOR = {"material": String("none"), "eta": Color(0.0, emitter=True),
             "k": Color(1.0, emitter=True), "specular_reflectance": Color(1.0)}


def conductor(b, obj):
    """Mitsuba 3's smooth conductor: ``specular_reflectance`` × the Fresnel reflectance of the
    complex IOR eta + i·k, from ``material`` (Mitsuba's named spectra reduced to RGB by its RGB
    mode: :mod:`.conductor_table`) or from ``eta`` and ``k``; material "none" (the default,
    as in Mitsuba) is the perfect mirror."""
    from .conductor_table import CONDUCTORS
    args = _args(b, obj, CONDUCTOR)
    material = args["material"].strip()
    explicit = args.has("eta") or args.has("k")
    eta, k = args["eta"], args["k"]
    if explicit and material.lower() != "none":
        raise err("a conductor takes either 'material' or 'eta' and 'k', not both (as in "
                  "Mitsuba 3)", args.where("material"))
    if material.lower() != "none":
        names = {n.lower(): n for n in CONDUCTORS}
        if material.lower() not in names:
            raise err(f"unknown conductor material '{material}' (Mitsuba's names: "
                      f"{', '.join(CONDUCTORS)}, none)", args.where("material"))
        eta, k = (np.array(v, np.float64) for v in CONDUCTORS[names[material.lower()]])
        explicit = True
    return _bsdf(args, "conductor", reflectance=args["specular_reflectance"],
                 eta=eta if explicit else None, k=k if explicit else None)


def null(b, obj):
    return _bsdf(_args(b, obj, {}), "null", reflectance=np.zeros(3))


def twosided(b, obj):
    args = Args(obj, {})
    kids = b.kids(obj)
    if len(kids) != 1:
        where = kids[1][2] if kids else obj
        raise err("a twosided bsdf must wrap exactly one bsdf (vrlcl does not support different "
                  "front and back materials)", where)
    inner, _, where = kids[0]
    b.check_kid(obj, inner, where)
    base = b.build(inner)
    if base.type not in ("diffuse", "conductor") or base.twosided:
        raise err(f"a twosided bsdf can only wrap a diffuse or conductor bsdf, not "
                  f"'{inner.type}'", where)
    return _bsdf(args, base.type, reflectance=base.reflectance.copy(), int_ior=base.int_ior,
                 ext_ior=base.ext_ior, eta=base.eta, k=base.k, twosided=True)
