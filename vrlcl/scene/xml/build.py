"""The build pass: turns the parsed tree into a :class:`vrlcl.scene.model.Scene`. Resolves
``<ref>`` ids (forward references are fine), builds each object once through its plugin builder
(:data:`plugins.PLUGINS`), with a guard against objects that reference themselves, checks what is
nested in what, and assembles the scene from its top-level objects."""
import os

import numpy as np

from ... import errors
from .. import model
from .parse import NESTING, Ref, find_file
from .plugins import PLUGINS
from .report import err, warn

_BUILDING = object()        # cache mark of an object being built (cycle guard)


class Builder:
    """What plugin builders get as ``b``: builds nested objects and knows the scene's ids and
    files."""

    def __init__(self, parser):
        self.ids = parser.ids
        self.main_dir = parser.main_dir
        self.main_display = parser.main_display
        self.cache = {}
        # the bsdfs of the shapes that name none, one each per scene (black for emitters)
        self.default_bsdf = model.Bsdf("diffuse", reflectance=np.full(3, 0.5))
        self.default_emitter_bsdf = model.Bsdf("diffuse", reflectance=np.zeros(3))

    def build(self, obj):
        """The value of a parsed object, built once by its plugin."""
        key = id(obj)
        if key not in self.cache:
            self.cache[key] = _BUILDING
            self.cache[key] = PLUGINS[obj.tag][obj.type](self, obj)
        elif self.cache[key] is _BUILDING:
            raise err(f"{obj.desc} references itself", obj)
        return self.cache[key]

    # -- nested objects -----------------------------------------------------------------------
    def resolve(self, child):
        """(Obj, name, where) for a child that is an object or a <ref>."""
        if isinstance(child, Ref):
            obj = self.ids.get(child.id)
            if obj is None:
                raise err(f"reference to unknown id '{child.id}'", child)
            return obj, child.name, child
        return child, child.name, child

    def kids(self, obj):
        return [self.resolve(c) for c in obj.children]

    def named_file(self, obj, args, what):
        """The file that ``obj``'s ``filename`` property names, found as Mitsuba finds files
        (:func:`.parse.find_file`): (the name as given, its path, where the property is). A
        missing property or file is a one-line error that calls it a ``what`` file."""
        fn = args["filename"]
        if fn is None:
            raise err(f"{obj.desc} needs a <string name=\"filename\" .../>", obj)
        where = args.where("filename")
        path, display = find_file(fn, obj, self.main_dir, self.main_display)
        if path is None:
            raise err(f"{what} file '{fn}' not found (looked next to {display})"
                      if not os.path.isabs(fn) else f"{what} file '{fn}' not found", where)
        return fn, path, where

    def no_kids(self, obj, msg):
        """Refuse nested objects in ``obj`` with ``msg``, at the first one."""
        if obj.children:
            raise err(msg, self.kids(obj)[0][2])

    def check_kid(self, parent, kid, where):
        """Refuse a (possibly referenced) ``kid`` that cannot be nested in ``parent``."""
        allowed = NESTING[parent.tag]
        if kid.tag not in allowed:
            what = f"'{kid.id}' is a <{kid.tag}>" if isinstance(where, Ref) \
                else f"a <{kid.tag}>"
            raise err(f"{what}, which cannot be used inside {parent.desc} (expected "
                      f"{' or '.join('<%s>' % a for a in allowed)})", where)

    def endpoint_medium(self, obj, kids):
        """The single medium nested in (or referenced by) a sensor or point emitter."""
        med = None
        for kid, _, where in kids:
            if kid.tag == "medium":
                if med is not None:
                    raise err(f"{obj.desc} can name only one medium", where)
                med = self.build(kid)
        return med

    # -- the scene ------------------------------------------------------------------------------
    def scene(self, root, path):
        shapes, points, suns, camera, integ, env = [], [], [], None, None, None
        for kid, _, where in self.kids(root):
            t = kid.tag
            if t == "emitter" and kid.type == "area":
                raise err("an area emitter must be nested in a <shape>", where)
            if t == "sensor" and camera is not None:
                warn("only the first <sensor> is used", kid.file, kid.line, stacklevel=2)
            if t == "integrator" and integ is not None:
                raise err("the scene can have only one <integrator>", where)
            value = self.build(kid)        # bsdfs, media and phases: checked, used where named
            if t == "shape":
                shapes.append(value)
            elif t == "emitter" and isinstance(value, model.DirectionalEmitter):
                suns.append(value)
            elif t == "emitter" and isinstance(value, (model.ConstantEmitter,
                                                       model.EnvMapEmitter)):
                if env is not None:
                    raise err("only one environment emitter (constant or envmap) can be "
                              "specified per scene (as in Mitsuba 3)", where)
                env = value
            elif t == "emitter":
                points.append(value)
            elif t == "sensor" and camera is None:
                camera = value
            elif t == "integrator":
                integ = value
        if camera is None:
            raise err("the scene has no <sensor> (vrlcl needs a perspective camera)", root)
        cam, spp = camera
        max_depth, rr_depth = integ if integ else (-1, 5)
        scene = model.Scene(shapes=shapes, camera=cam, point_emitters=points,
                            directional_emitters=suns, environment=env, max_depth=max_depth,
                            path=path)
        _check_exact(scene)
        # extra, informative attributes (not dataclass fields): Mitsuba settings vrlcl ignores
        scene.rr_depth = rr_depth
        scene.sample_count = spp
        return scene


def _check_exact(scene):
    """Refuse the plugin combinations vrlcl would render differently from Mitsuba 3 (a clear
    error instead of a silent approximation)."""
    fail = errors.VrlclError
    thin = next((b for b in scene.bsdfs if b.type == "thindielectric"), None)
    if thin is not None and (scene.point_emitters or scene.directional_emitters):
        raise fail("a thindielectric with point, spot or directional emitters: Mitsuba 3 passes "
                   "their shadow rays through the thin pane (weighted by its transmission), "
                   "vrlcl does not, so light from them through the pane would be missing; use "
                   "area emitters with thin glass", *thin.source)
    if thin is not None and scene.max_depth >= 0:
        raise fail("a thindielectric with a finite max_depth: Mitsuba 3 does not count crossing "
                   "a thin pane as a bounce, vrlcl does; use max_depth -1", *thin.source)
    far = scene.directional_emitters + ([scene.environment] if scene.environment else [])
    if far:
        inside = {id(s.interior) for s in scene.shapes if s.interior is not None}
        outside = [m for m in [scene.camera.medium] + [s.exterior for s in scene.shapes]
                   if m is not None and id(m) not in inside]
        if outside:
            raise fail("a directional, constant or envmap emitter in a scene with a medium outside "
                       "its shapes (the camera's or a shape's exterior medium that no shape "
                       "encloses): its light would cross an unbounded medium; bound the medium "
                       "by a shape", *far[0].source)
