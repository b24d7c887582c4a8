"""BSDF plugins: ``diffuse``, ``dielectric`` and ``thindielectric`` (with Mitsuba's table of
named IORs), ``conductor`` and ``roughconductor`` (a named material from Mitsuba's table,
explicit ``eta``/``k``, or Fresnel 1), ``roughplastic``, ``roughdielectric``, ``twosided`` and
``null``; each builds a
:class:`model.Bsdf`."""
import dataclasses

import numpy as np

from ... import model
from ..params import Args, Bool, Color, Float, Param, String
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


def _args(b, obj, params, textured=()):
    """Args of ``obj``; ``textured``: its colour properties that a nested or referenced <texture>
    may give instead (``args.textures`` maps them to the built textures)."""
    textures = {}
    for kid, name, where in b.kids(obj):
        if kid.tag != "texture" or not textured:
            if kid.tag == "texture":
                raise err(f"{obj.desc} has no property that a texture can give", where)
            raise err(f"{obj.desc} cannot contain nested objects (only 'twosided' wraps a bsdf)",
                      where)
        if name not in textured:
            raise err(f"a texture can give {obj.desc}'s {' or '.join(textured)}, not "
                      f"'{name}' (name it with name=\"...\")", where)
        if name in textures or name in obj.props:
            raise err(f"{obj.desc}'s '{name}' is given twice", where)
        textures[name] = b.build(kid)
    args = Args(obj, params)
    args.textures = textures
    return args


def _color(args, name):
    """(RGB, texture or None) of colour property ``name``: a texture gives its mean as the RGB."""
    tex = args.textures.get(name)
    if tex is None:
        return args[name], None
    args.asked.append(name)
    return tex.mean(), tex


def _bsdf(args, type, textures=None, **kw):
    args.finish()
    return model.Bsdf(type, id=args.obj.id, source=args.obj.source,
                      textures={k: v for k, v in (textures or {}).items() if v is not None}, **kw)


DIFFUSE = {"reflectance": Color(0.5)}


def diffuse(b, obj):
    args = _args(b, obj, DIFFUSE, textured=("reflectance",))
    refl, tex = _color(args, "reflectance")
    if tex is None and np.any(refl > 1):
        warn(f"diffuse reflectance {fmt(refl)} exceeds 1 (the surface creates energy)",
             obj.file, args.where("reflectance").line, stacklevel=2)
    return _bsdf(args, "diffuse", reflectance=refl, textures={"reflectance": tex})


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


def _conductor_ior(args):
    """(eta, k) of a conductor's table: from ``material`` (Mitsuba's named spectra reduced to RGB
    by its RGB mode: :mod:`.conductor_table`) or ``eta`` and ``k``; (None, None) for material
    "none" (the default, as in Mitsuba): Fresnel reflectance 1."""
    from .conductor_table import CONDUCTORS
    material = args["material"].strip()
    explicit = args.has("eta") or args.has("k")
    eta, k = args["eta"], args["k"]
    if explicit and material.lower() != "none":
        raise err(f"a {args.obj.type} takes either 'material' or 'eta' and 'k', not both (as in "
                  "Mitsuba 3)", args.where("material"))
    if material.lower() != "none":
        names = {n.lower(): n for n in CONDUCTORS}
        if material.lower() not in names:
            raise err(f"unknown conductor material '{material}' (Mitsuba's names: "
                      f"{', '.join(CONDUCTORS)}, none)", args.where("material"))
        return tuple(np.array(v, np.float64) for v in CONDUCTORS[names[material.lower()]])
    return (eta, k) if explicit else (None, None)


def conductor(b, obj):
    """Mitsuba 3's smooth conductor: ``specular_reflectance`` × the Fresnel reflectance of the
    complex IOR eta + i·k (:func:`_conductor_ior`); material "none" is the perfect mirror."""
    args = _args(b, obj, CONDUCTOR, textured=("specular_reflectance",))
    eta, k = _conductor_ior(args)
    spec, tex = _color(args, "specular_reflectance")
    return _bsdf(args, "conductor", reflectance=spec, eta=eta, k=k,
                 textures={"reflectance": tex})


MICROFACET = {"distribution": String("beckmann"), "alpha": Float(0.1), "alpha_u": Float(0.1),
              "alpha_v": Float(0.1), "sample_visible": Bool(True)}
MICROFACETS = ("beckmann", "ggx")
ALPHA_MIN = 1e-4        # Mitsuba 3 clamps the roughness to at least this


def _microfacets(args, obj):
    """Mitsuba 3's microfacet parameters of ``obj``: (distribution, alpha, sample_visible). The
    roughness is isotropic (``alpha_u`` = ``alpha_v`` is accepted as ``alpha``); anisotropic
    roughness is refused: it needs tangent frames, which vrlcl's shapes do not carry."""
    dist = args["distribution"].strip().lower()
    if dist not in MICROFACETS:
        raise err(f"unknown microfacet distribution '{args['distribution']}' (Mitsuba's names: "
                  f"{', '.join(MICROFACETS)})", args.where("distribution"))
    alpha, au, av = args["alpha"], args["alpha_u"], args["alpha_v"]
    if args.has("alpha_u") or args.has("alpha_v"):
        if args.has("alpha"):
            raise err(f"a {obj.type} takes either 'alpha' or 'alpha_u' and 'alpha_v', not "
                      "both", args.where("alpha"))
        if au != av:
            raise err(f"anisotropic roughness (alpha_u {au:g} != alpha_v {av:g}) is not "
                      "supported: vrlcl's shapes carry no tangent frames; give one 'alpha'",
                      args.where("alpha_u"))
        alpha = au
    if not alpha > 0:
        raise err(f"'alpha' of {obj.desc} must be positive (got {alpha:g})", args.where("alpha"))
    return dist, max(float(alpha), ALPHA_MIN), bool(args["sample_visible"])


ROUGHCONDUCTOR = dict(CONDUCTOR, **MICROFACET)


def roughconductor(b, obj):
    """Mitsuba 3's rough conductor: a Beckmann or GGX microfacet distribution of roughness
    ``alpha`` (:func:`_microfacets`), Smith's separable shadowing (Beckmann's with Mitsuba's
    rational approximation), the conductor's Fresnel term (:func:`_conductor_ior`) ×
    ``specular_reflectance``."""
    args = _args(b, obj, ROUGHCONDUCTOR, textured=("specular_reflectance",))
    dist, alpha, visible = _microfacets(args, obj)
    eta, k = _conductor_ior(args)
    spec, tex = _color(args, "specular_reflectance")
    return _bsdf(args, "roughconductor", reflectance=spec, eta=eta, k=k, distribution=dist,
                 alpha=alpha, sample_visible=visible, textures={"reflectance": tex})


PLASTIC = dict(int_ior=Ior("polypropylene"), ext_ior=Ior("air"), diffuse_reflectance=Color(0.5),
               specular_reflectance=Color(1.0), nonlinear=Bool(False))
ROUGHPLASTIC = dict(MICROFACET, **PLASTIC)


def _plastic_fields(args):
    """The model.Bsdf fields plastic and roughplastic share: base, coat, indices, nonlinear."""
    refl, tex = _color(args, "diffuse_reflectance")
    if tex is None and np.any(refl > 1):
        warn(f"diffuse reflectance {fmt(refl)} exceeds 1 (the surface creates energy)",
             args.obj.file, args.where("diffuse_reflectance").line, stacklevel=3)
    spec, spec_tex = _color(args, "specular_reflectance")
    return dict(reflectance=refl, specular_reflectance=spec, int_ior=args["int_ior"],
                ext_ior=args["ext_ior"], nonlinear=bool(args["nonlinear"]),
                textures={"reflectance": tex, "specular_reflectance": spec_tex})


def plastic(b, obj):
    """Mitsuba 3's smooth plastic: a diffuse base (``diffuse_reflectance``) under a smooth
    dielectric coating (``int_ior`` / ``ext_ior``) that reflects like a mirror by its Fresnel
    term × ``specular_reflectance`` and passes the rest to the base and back, with Mitsuba's
    internal reflectance and ``nonlinear``. Its delta lobe makes it part delta, part diffuse:
    kernels/surface/bsdf.h plastic_lobe."""
    args = _args(b, obj, PLASTIC, textured=("diffuse_reflectance", "specular_reflectance"))
    return _bsdf(args, "plastic", **_plastic_fields(args))


def roughplastic(b, obj):
    """Mitsuba 3's rough plastic: a diffuse base (``diffuse_reflectance``) under a rough
    dielectric coating (``int_ior`` / ``ext_ior``, microfacets as :func:`_microfacets`): the
    coating's specular lobe × ``specular_reflectance``, plus the base seen through it, with the
    coating's transmittance and internal reflectance precomputed as Mitsuba does
    (vrlcl/scene/plastic_tables.py); ``nonlinear`` as in Mitsuba."""
    args = _args(b, obj, ROUGHPLASTIC, textured=("diffuse_reflectance", "specular_reflectance"))
    dist, alpha, visible = _microfacets(args, obj)
    if args["int_ior"] == args["ext_ior"]:
        raise err(f"the interior and exterior indices of refraction of {obj.desc} must differ "
                  f"(both {args['int_ior']:g})", args.where("int_ior"))
    return _bsdf(args, "roughplastic", distribution=dist, alpha=alpha, sample_visible=visible,
                 **_plastic_fields(args))


ROUGHDIELECTRIC = dict(MICROFACET, int_ior=Ior("bk7"), ext_ior=Ior("air"),
                       specular_reflectance=Color(1.0), specular_transmittance=Color(1.0))


def roughdielectric(b, obj):
    """Mitsuba 3's rough dielectric interface (Walter et al. 2007): reflection and refraction
    through microfacets (:func:`_microfacets`) between ``int_ior`` and ``ext_ior``, times
    ``specular_reflectance`` and ``specular_transmittance``; two-sided, and the media on its two
    sides are the shape's interior and exterior, as for ``dielectric``."""
    args = _args(b, obj, ROUGHDIELECTRIC,
                 textured=("specular_reflectance", "specular_transmittance"))
    dist, alpha, visible = _microfacets(args, obj)
    if args["int_ior"] == args["ext_ior"]:
        raise err(f"the interior and exterior indices of refraction of {obj.desc} must differ "
                  f"(both {args['int_ior']:g})", args.where("int_ior"))
    trans, trans_tex = _color(args, "specular_transmittance")
    spec, spec_tex = _color(args, "specular_reflectance")
    return _bsdf(args, "roughdielectric", reflectance=trans, specular_reflectance=spec,
                 textures={"reflectance": trans_tex, "specular_reflectance": spec_tex},
                 int_ior=args["int_ior"],
                 ext_ior=args["ext_ior"], distribution=dist, alpha=alpha, sample_visible=visible)


def null(b, obj):
    return _bsdf(_args(b, obj, {}), "null", reflectance=np.zeros(3))


ONE_SIDED = ("diffuse", "conductor", "roughconductor", "plastic", "roughplastic")


def twosided(b, obj):
    args = Args(obj, {})
    kids = b.kids(obj)
    if len(kids) != 1:
        where = kids[1][2] if kids else obj
        raise err("a twosided bsdf must wrap exactly one bsdf (vrlcl does not support different "
                  "front and back materials)", where)
    inner, _, where = kids[0]
    b.check_kid(obj, inner, where)
    if inner.tag != "bsdf":
        raise err(f"a twosided bsdf wraps a bsdf, not a <{inner.tag}>", where)
    base = b.build(inner)
    if base.type not in ONE_SIDED or base.twosided:
        raise err(f"a twosided bsdf can only wrap a {', '.join(ONE_SIDED[:-1])} or "
                  f"{ONE_SIDED[-1]} bsdf, not '{inner.type}'", where)
    args.finish()
    return dataclasses.replace(base, reflectance=base.reflectance.copy(), twosided=True,
                               id=obj.id, source=obj.source)
