"""Shape plugins: meshes ``obj``, ``ply``, ``serialized``, ``rectangle``, ``cube`` and the
analytic ``sphere``, ``disk`` and ``cylinder``.
Each is a geometry function under :func:`shape`, which reads the parameters every shape has and
the nested bsdf, area emitter and interior/exterior media into a :class:`model.Shape`."""
import numpy as np

from ... import model
from ... import shapes as shp
from ... import transform as tf
from ..params import Args, Bool, Float, Int, Point, String, Transform
from ..parse import Ref
from ..report import err

SHAPE = {"to_world": Transform(), "flip_normals": Bool(False)}


def shape(params):
    """Decorator: a shape plugin from its parameter table and its geometry function
    ``(b, obj, args, to_world, flip_normals) -> geometry fields of model.Shape``."""
    def plugin(geometry):
        def build(b, obj):
            return _shape(b, obj, Args(obj, params), geometry)
        build.__doc__ = geometry.__doc__
        return build
    return plugin


def _shape(b, obj, args, geometry):
    geom = geometry(b, obj, args, args["to_world"], args["flip_normals"])
    if geom["kind"] == "mesh" and not np.all(np.isfinite(geom["vertices"])):
        raise err("the shape's transformed vertices are not finite", obj)
    args.finish()
    bsdf = emitter = None
    media = {"interior": None, "exterior": None}
    for kid, name, where in b.kids(obj):
        b.check_kid(obj, kid, where)
        if name in media and kid.tag != "medium":
            what = f"'{kid.id}' is a <{kid.tag}>" if isinstance(where, Ref) \
                else f"this is a <{kid.tag}>"
            raise err(f"{what}, but the shape's {name} must be a <medium>", where)
        if kid.tag == "bsdf":
            if bsdf is not None:
                raise err("a shape can have only one bsdf", where)
            bsdf = b.build(kid)
        elif kid.tag == "emitter":
            if emitter is not None:
                raise err("a shape can have only one emitter", where)
            if kid.type != "area":
                raise err(f"only an area emitter can be nested in a shape, not '{kid.type}'",
                          where)
            emitter = b.build(kid)
        else:
            if name not in media:
                raise err("a medium inside a shape must be named \"interior\" or \"exterior\" "
                          "(e.g. <ref name=\"interior\" id=\"...\"/>)", where)
            medium = b.build(kid)
            if media[name] is not None:
                raise err(f"the shape already has an {name} medium", where)
            media[name] = medium
    if emitter is not None and geom["kind"] == "mesh" and not _area(geom) > 0:
        after = " after its to_world" if args.has("to_world") else ""
        raise err(f"{obj.desc} has zero area{after}, so its area emitter would emit nothing",
                  args.where("to_world"))
    if bsdf is None:
        bsdf = b.default_emitter_bsdf if emitter is not None else b.default_bsdf
    if geom.get("uv") is not None and np.isnan(geom["uv"]).any():
        if bsdf.textures:       # an OBJ whose faces name no vt: their uv are undefined
            raise err(f"{obj.desc}'s mesh has faces without texture coordinates, which its "
                      "bsdf's texture would need", obj)
        # Mitsuba's default (b1, b2) instead, permuted as _mesh permutes flipped faces
        geom["uv"] = (shp.corner_uv(None, len(geom["faces"]), True) if args["flip_normals"]
                      else None)
    return model.Shape(bsdf=bsdf, emitter=emitter, id=obj.id, source=obj.source, **media,
                       **geom)


def _area(geom):
    return 0.5 * np.linalg.norm(shp.face_normals(geom["vertices"], geom["faces"]), axis=1).sum()


def _mesh(vertices, faces, to_world, flip, uv=None):
    """World-space mesh fields; ``uv`` (m, 3, 2) per face corner, permuted with the faces where
    flip reverses their winding, and the default (b1, b2) made explicit then."""
    v, f = shp.place_mesh(vertices, faces, to_world, flip)
    return dict(kind="mesh", vertices=v, faces=f,
                uv=shp.corner_uv(uv, len(f), True) if flip else uv)


def _mesh_file(b, obj, args, to_world, flip):
    """An obj/ply/serialized file, found as Mitsuba finds files (Builder.named_file); of a
    serialized file the shape ``shape_index``."""
    index = args["shape_index"] if obj.type == "serialized" else 0
    if index < 0:
        raise err(f"shape_index must be >= 0 (got {index})", args.where("shape_index"))
    fn, path, p = b.named_file(obj, args, "mesh")
    args.ignore_rest()
    v, f, uv = shp.load_mesh_file(path, obj.type, p.file, p.line, fn, index=index)
    if uv is not None and obj.type == "obj" and args["flip_tex_coords"]:
        uv = np.stack([uv[..., 0], 1.0 - uv[..., 1]], axis=-1)       # Mitsuba's default
    return _mesh(v, f, to_world, flip, uv)


PLY = {**SHAPE, "filename": String(None), "face_normals": Bool(False)}   # face_normals ignored
OBJ = {**PLY, "flip_tex_coords": Bool(True)}
SERIALIZED = {**PLY, "shape_index": Int(0)}

obj_file = shape(OBJ)(_mesh_file)
ply_file = shape(PLY)(_mesh_file)
serialized_file = shape(SERIALIZED)(_mesh_file)


@shape(SHAPE)
def rectangle(b, obj, args, to_world, flip):
    """[-1, 1]^2 in the XY plane, facing +Z."""
    return _mesh(shp.RECT_VERTICES, shp.RECT_FACES, to_world, flip, shp.RECT_UV)


@shape(SHAPE)
def cube(b, obj, args, to_world, flip):
    """[-1, 1]^3, normals outwards."""
    return _mesh(shp.CUBE_VERTICES, shp.CUBE_FACES, to_world, flip, shp.CUBE_UV)


@shape({**SHAPE, "center": Point(), "radius": Float(1.0)})
def sphere(b, obj, args, to_world, flip):
    """to_world · translate(center) · scale(radius) of the unit sphere (uniform scales only)."""
    center, radius = args["center"], args["radius"]
    if not radius > 0:
        raise err(f"sphere radius must be positive (got {radius:g})", args.where("radius"))
    where = args.where("to_world")
    c, r, mirrored = shp.sphere_params(center, radius, to_world, where.file, where.line)
    m = to_world @ tf.translate(center) @ tf.scale(radius)
    return dict(kind="sphere", center=c, radius=r, flip_normals=flip != mirrored,
                to_object=shp.to_object(m))


@shape(SHAPE)
def disk(b, obj, args, to_world, flip):
    """The unit disk in the XY plane, facing +Z, under to_world (an ellipse under unequal scales,
    as in Mitsuba 3; shear is an error)."""
    where = args.where("to_world")
    c, axes, n = shp.disk_params(to_world, flip, where.file, where.line)
    return dict(kind="disk", center=c, axes=axes, normal=n, to_object=shp.to_object(to_world))


@shape({**SHAPE, "p0": Point(), "p1": Point((0.0, 0.0, 1.0)), "radius": Float(1.0)})
def cylinder(b, obj, args, to_world, flip):
    """The open tube of ``radius`` around the segment p0 → p1 under to_world, normals outwards
    (inwards with flip_normals), no end caps: Mitsuba 3's cylinder."""
    where = args.where("to_world")
    p0, axes, r, length = shp.cylinder_params(args["p0"], args["p1"], args["radius"], to_world,
                                              where.file, where.line)
    m = np.eye(4)                       # the tube's object space: e1, e2, axis, z ∈ [0, 1]
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = r * axes[1], r * axes[2], length * axes[0], p0
    return dict(kind="cylinder", center=p0, axes=axes, radius=r, length=length, flip_normals=flip,
                to_object=shp.to_object(m))
