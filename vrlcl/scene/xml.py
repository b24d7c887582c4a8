"""Mitsuba 3 XML scene loader: the subset vrlcl renders (see CONVENTIONS.md), strict like Mitsuba.

Usage::

    scene = load_scene("scenes/cornell-fog.xml", defines={"res": "64"})

Reading happens in two passes, as in Mitsuba's own parser:

1. *parse*: expat reads each file with line numbers; elements are visited in document order,
   ``$name`` parameters substituted (``<default>`` values, overridden by ``defines``, Mitsuba's
   ``-D``), ``<include>`` files spliced in, properties parsed and type-checked, ids registered.
2. *build*: the scene's objects are instantiated into :mod:`vrlcl.scene.model` dataclasses,
   resolving ``<ref>`` ids (forward references are fine), applying plugin defaults and checking
   values. Every property a plugin does not read is an error, as in Mitsuba.

Every problem raises one :class:`vrlcl.errors.VrlclError` naming the file and line. Suspicious but
legal scenes (a camera or point light inside a medium it does not name) give a
:class:`SceneWarning`.

Supported plugins (everything else is an error that lists these):

=========== ===================================================================================
shape       ``obj``, ``ply`` (filename, to_world, flip_normals, face_normals[, flip_tex_coords]),
            ``rectangle``, ``cube`` (to_world, flip_normals), ``sphere`` (center, radius, to_world,
            flip_normals); nested bsdf, area emitter, media named interior/exterior
bsdf        ``diffuse`` (reflectance 0.5), ``dielectric`` (int_ior "bk7", ext_ior "air"),
            ``conductor`` (material "none" only = mirror, specular_reflectance 1), ``twosided``,
            ``null``
medium      ``homogeneous`` (sigma_t 1, albedo 0.75, scale 1, sample_emitters); nested phase
phase       ``isotropic``, ``hg`` (g 0.8)
emitter     ``area`` (radiance 1), ``point`` (intensity 1, position | to_world, nested medium)
sensor      ``perspective`` (fov, fov_axis x, near_clip 0.01, far_clip, to_world; nested film,
            sampler, medium); film ``hdrfilm`` (width 768, height 576, *_format, sample_border;
            rfilter box/tent/gaussian, ignored); sampler independent/stratified/multijitter/
            orthogonal/ldsampler (sample_count, seed, jitter, strength, ignored)
integrator  ``volpath``, ``volpathmis``, ``path`` (max_depth -1, rr_depth 5)
=========== ===================================================================================
"""
import os
import re
import warnings
from xml.parsers import expat

import numpy as np

from ..errors import VrlclError
from . import model
from . import shapes as shp
from . import transform as tf


class SceneWarning(UserWarning):
    """A scene that loads but probably does not render what its author meant."""


# Mitsuba 3's table (include/mitsuba/render/ior.h): Hecht, Optics, ~589 nm.
IOR_TABLE = {
    "vacuum": 1.0, "helium": 1.000036, "hydrogen": 1.000132, "air": 1.000277,
    "carbon dioxide": 1.00045, "water": 1.3330, "acetone": 1.36, "ethanol": 1.361,
    "carbon tetrachloride": 1.461, "glycerol": 1.4729, "benzene": 1.501,
    "silicone oil": 1.52045, "bromine": 1.661, "water ice": 1.31, "fused quartz": 1.458,
    "pyrex": 1.470, "acrylic glass": 1.49, "polypropylene": 1.49, "bk7": 1.5046,
    "sodium chloride": 1.544, "amber": 1.55, "pet": 1.5750, "diamond": 2.419,
}

PLUGINS = {
    "shape": ("obj", "ply", "rectangle", "cube", "sphere"),
    "bsdf": ("diffuse", "dielectric", "conductor", "twosided", "null"),
    "medium": ("homogeneous",),
    "phase": ("isotropic", "hg"),
    "emitter": ("area", "point"),
    "sensor": ("perspective",),
    "film": ("hdrfilm",),
    "sampler": ("independent", "stratified", "multijitter", "orthogonal", "ldsampler"),
    "integrator": ("volpath", "volpathmis", "path"),
    "rfilter": ("box", "tent", "gaussian"),
}
# which object tags may be nested (or referenced) inside which
NESTING = {
    "scene": ("shape", "bsdf", "medium", "phase", "emitter", "sensor", "integrator"),
    "shape": ("bsdf", "emitter", "medium"),
    "bsdf": ("bsdf",),
    "medium": ("phase",),
    "phase": (),
    "emitter": ("medium",),
    "sensor": ("film", "sampler", "medium"),
    "film": ("rfilter",),
    "sampler": (),
    "integrator": (),
    "rfilter": (),
}
PROPERTY_TAGS = ("integer", "float", "boolean", "string", "point", "vector", "rgb", "spectrum",
                 "transform")
TRANSFORM_OPS = ("translate", "rotate", "scale", "matrix", "lookat")
UNSUPPORTED_TAGS = {
    "texture": "textures are not supported by vrlcl (use a constant <rgb>/<float>)",
    "volume": "volume data (heterogeneous media) is not supported by vrlcl",
    "alias": "<alias> is not supported by vrlcl",
    "path": "<path> is not supported by vrlcl (paths are relative to the scene file)",
}
_KIND_NAMES = {"float": "<float>", "integer": "<integer>", "boolean": "<boolean>",
               "string": "<string>", "point": "<point>", "vector": "<vector>",
               "rgb": "<rgb>", "spectrum": "<spectrum>", "transform": "<transform>"}

_FLOAT_RE = re.compile(r"^[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?$")
_INT_RE = re.compile(r"^[+-]?\d+$")
_NONFINITE_RE = re.compile(r"^[+-]?(?:nan|inf|infinity)$", re.IGNORECASE)
_PARAM_RE = re.compile(r"\$[A-Za-z_][A-Za-z0-9_]*")
_MAX_INCLUDE_DEPTH = 15


# --- parse-pass data ------------------------------------------------------------------------

class _El:
    """One XML element with its position."""
    __slots__ = ("tag", "attrs", "file", "line", "children", "dir", "_subst")

    def __init__(self, tag, attrs, file, line, dir):
        self.tag, self.attrs, self.file, self.line, self.dir = tag, attrs, file, line, dir
        self.children = []
        self._subst = None


class _Prop:
    __slots__ = ("kind", "value", "file", "line")

    def __init__(self, kind, value, file, line):
        self.kind, self.value, self.file, self.line = kind, value, file, line


class _Ref:
    __slots__ = ("id", "name", "file", "line")

    def __init__(self, id, name, file, line):
        self.id, self.name, self.file, self.line = id, name, file, line


class _Obj:
    """A parsed plugin element: tag (category), type, id, name, properties and children."""

    def __init__(self, tag, type, id, name, file, line, dir):
        self.tag, self.type, self.id, self.name = tag, type, id, name
        self.file, self.line, self.dir = file, line, dir
        self.props = {}         # name -> _Prop
        self.children = []      # [_Obj | _Ref] in document order

    @property
    def desc(self):
        return f"{self.tag} '{self.type}'" if self.type else self.tag

    @property
    def source(self):
        return (self.file, self.line)


def _err(msg, where):
    return VrlclError(msg, where.file, where.line)


def _fmt(v):
    v = np.atleast_1d(np.asarray(v, dtype=np.float64))
    return ", ".join(f"{x:g}" for x in v)


def find_file(fn, where, main_dir, main_display):
    """Resolve a file name from the scene as Mitsuba's file resolver does: relative to the main
    scene file's directory; failing that (a vrlcl extension, with a warning, since Mitsuba would
    not find it) relative to the file that names it. Returns (path or None, name to show)."""
    if os.path.isabs(fn):
        return (fn if os.path.isfile(fn) else None), fn
    first = None
    for k, (d, shown) in enumerate(((main_dir, main_display), (where.dir, where.file))):
        disp = os.path.normpath(os.path.join(os.path.dirname(shown), fn))
        first = first or disp
        if os.path.isfile(os.path.join(d, fn)):
            if k == 1 and os.path.abspath(d) != os.path.abspath(main_dir):
                warnings.warn(f"{where.file}:{where.line}: '{fn}' was found next to "
                              f"{where.file}; Mitsuba 3 resolves file names relative to the main "
                              f"scene file ({main_display}) and would not find it",
                              SceneWarning, stacklevel=3)
            return os.path.join(d, fn), disp
    return None, first


def _read_xml(path, display):
    """Parse one file into an _El tree, keeping line numbers."""
    try:
        with open(path, "rb") as f:
            data = f.read()
    except OSError as e:
        raise VrlclError(f"cannot read scene file: {e.strerror}", display) from None
    parser = expat.ParserCreate()
    dir_ = os.path.dirname(os.path.abspath(path))
    stack, root = [], []

    def start(tag, attrs):
        el = _El(tag, attrs, display, parser.CurrentLineNumber, dir_)
        (stack[-1].children if stack else root).append(el)
        stack.append(el)

    def end(tag):
        stack.pop()

    def chars(text):
        if text.strip() and stack:
            t = text.strip()
            raise VrlclError(f"unexpected text {t[:40]!r} inside <{stack[-1].tag}>", display,
                             parser.CurrentLineNumber)

    parser.StartElementHandler = start
    parser.EndElementHandler = end
    parser.CharacterDataHandler = chars
    try:
        parser.Parse(data, True)
    except expat.ExpatError as e:
        raise VrlclError(f"malformed XML: {expat.ErrorString(e.code)} (column {e.offset + 1})",
                         display, e.lineno) from None
    return root[0]


class _Parser:
    """First pass: document-order walk with substitution, includes, ids and typed properties."""

    def __init__(self, path, defines):
        self.main_dir = os.path.dirname(os.path.abspath(path))
        self.main_display = os.fspath(path)
        self.params = {}            # name -> value (defines first, then <default>s)
        self.define_names = set()
        self.used_params = set()
        for k, v in (defines or {}).items():
            if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", str(k)):
                raise VrlclError(f"invalid define name {k!r} (expected -D name=value)")
            self.params[str(k)] = str(v)
            self.define_names.add(str(k))
        self.ids = {}               # id -> _Obj
        self.include_stack = []

    # -- attributes ---------------------------------------------------------------------------
    def attrs(self, el):
        """The element's attributes with $parameters substituted (Mitsuba's rule: longest names
        first, plain text replacement; any '$' left is an undefined parameter)."""
        if el._subst is None:
            out = {}
            names = sorted(self.params, key=len, reverse=True)
            for k, v in el.attrs.items():
                if "$" in v:
                    for n in names:
                        token = "$" + n
                        if token in v:
                            v = v.replace(token, self.params[n])
                            self.used_params.add(n)
                    if "$" in v:
                        m = _PARAM_RE.search(v)
                        what = m.group(0) if m else "$"
                        raise _err(f"undefined parameter {what} in {k}=\"{el.attrs[k]}\" "
                                   f"(declare it with <default name=\"{what[1:]}\" value=\"...\"/>"
                                   " or pass -D)", el)
                out[k] = v
            el._subst = out
        return el._subst

    def check_attrs(self, el, required=(), optional=()):
        a = self.attrs(el)
        for k in a:
            if k not in required and k not in optional:
                allowed = ", ".join(list(required) + list(optional)) or "none"
                raise _err(f"unexpected attribute '{k}' in <{el.tag}> (allowed: {allowed})", el)
        for k in required:
            if k not in a:
                raise _err(f"<{el.tag}> is missing the attribute '{k}'", el)
        return a

    # -- numbers --------------------------------------------------------------------------------
    def float_(self, s, el, what="value"):
        t = s.strip()
        if _FLOAT_RE.match(t):
            v = float(t)
            if np.isfinite(v):
                return v
        if _NONFINITE_RE.match(t) or _FLOAT_RE.match(t):
            raise _err(f"{what} '{s}' in <{el.tag}> is NaN or infinite", el)
        raise _err(f"could not parse {what} '{s}' in <{el.tag}> as a number", el)

    def floats(self, s, el, counts, what="value"):
        toks = [t for t in re.split(r"[\s,;]+", s.strip()) if t]
        if len(toks) not in counts:
            n = " or ".join(str(c) for c in counts)
            raise _err(f"{what} \"{s}\" in <{el.tag}> must have {n} numbers, "
                       f"not {len(toks)}", el)
        return [self.float_(t, el, what) for t in toks]

    def xyz(self, el, default, extra_required=(), all_xyz=False):
        """A 3-vector from value="a b c" / value="a" or x/y/z attributes (missing ones take
        ``default``, unless ``all_xyz``: Mitsuba 3 requires all three for <point>/<vector>)."""
        a = self.check_attrs(el, extra_required, ("value", "x", "y", "z"))
        if "value" in a:
            if any(k in a for k in "xyz"):
                raise _err(f"<{el.tag}> can't mix the 'value' and 'x'/'y'/'z' attributes", el)
            v = self.floats(a["value"], el, (1, 3))
            return np.array(v * 3 if len(v) == 1 else v)
        if all_xyz:
            for k in "xyz":
                if k not in a:
                    raise _err(f"<{el.tag}> is missing the attribute '{k}' (give x, y and z, or "
                               "value)", el)
        return np.array([self.float_(a[k], el, k) if k in a else default for k in "xyz"])

    # -- document walk ----------------------------------------------------------------------
    def parse_file(self, path, display):
        root = _read_xml(path, display)
        if root.tag != "scene":
            raise _err(f"the root element must be <scene>, not <{root.tag}>", root)
        a = self.check_attrs(root, optional=("version",))
        if "version" not in a:
            raise _err("<scene> is missing the attribute 'version' (e.g. version=\"3.0.0\")", root)
        self._check_version(a["version"], root)
        scene = _Obj("scene", None, None, None, display, root.line, root.dir)
        self.include_stack.append(os.path.abspath(path))
        self.children(root, scene)
        self.include_stack.pop()
        unused = sorted(self.define_names - self.used_params)
        if unused:
            raise VrlclError("unused define(s) " + ", ".join(f"-D {n}={self.params[n]}"
                                                            for n in unused)
                             + " (the scene substitutes no such $parameter)", display)
        return scene

    def _check_version(self, v, el):
        parts = v.strip().split(".")
        if len(parts) != 3 or not all(p.isdigit() for p in parts):
            raise _err(f"could not parse the version number '{v}' (expected e.g. \"3.0.0\")", el)
        if int(parts[0]) < 2:
            raise _err(f"scene version {v} is Mitsuba 0.x syntax; vrlcl reads Mitsuba 2/3 scenes "
                       "(version=\"3.0.0\")", el)

    def children(self, el, parent):
        for ch in el.children:
            self.element(ch, parent)

    def element(self, el, parent):
        tag = el.tag
        if tag == "default":
            a = self.check_attrs(el, ("name", "value"))
            if not a["name"]:
                raise _err("<default> needs a non-empty name", el)
            self.params.setdefault(a["name"], a["value"])
        elif tag == "include":
            self.include(el, parent)
        elif tag in NESTING and tag != "scene":
            self.object(el, parent)
        elif tag == "ref":
            a = self.check_attrs(el, ("id",), ("name",))
            if parent.tag == "scene":
                raise _err("<ref> cannot appear directly in <scene>", el)
            parent.children.append(_Ref(a["id"], a.get("name"), el.file, el.line))
        elif tag in PROPERTY_TAGS:
            if parent.tag == "scene":
                raise _err(f"a property (<{tag}>) cannot appear directly in <scene>", el)
            self.property(el, parent)
        elif tag in TRANSFORM_OPS:
            raise _err(f"<{tag}> can only appear inside a <transform>", el)
        elif tag == "scene":
            raise _err("<scene> can only be the root element", el)
        elif tag in UNSUPPORTED_TAGS:
            raise _err(UNSUPPORTED_TAGS[tag], el)
        else:
            raise _err(f"unknown tag <{tag}>", el)

    def include(self, el, parent):
        a = self.check_attrs(el, ("filename",))
        fn = a["filename"]
        path, display = find_file(fn, el, self.main_dir, self.main_display)
        if path is None:
            raise _err(f"included file '{fn}' not found", el)
        ap = os.path.abspath(path)
        if ap in self.include_stack:
            raise _err(f"'{fn}' includes itself (include cycle)", el)
        if len(self.include_stack) > _MAX_INCLUDE_DEPTH:
            raise _err("includes nested too deeply", el)
        root = _read_xml(path, display)
        self.include_stack.append(ap)
        if root.tag == "scene":
            ra = self.check_attrs(root, optional=("version",))
            if "version" in ra:
                self._check_version(ra["version"], root)
            self.children(root, parent)
        else:
            self.element(root, parent)
        self.include_stack.pop()

    def object(self, el, parent):
        tag = el.tag
        a = self.check_attrs(el, ("type",), ("id", "name"))
        allowed = NESTING[parent.tag]
        if tag not in allowed:
            where = "in <scene>" if parent.tag == "scene" else f"inside a <{parent.tag}>"
            hint = f" (allowed: {', '.join('<%s>' % t for t in allowed)})" if allowed else ""
            raise _err(f"a <{tag}> cannot appear {where}{hint}", el)
        typ = a["type"]
        if typ not in PLUGINS[tag]:
            raise _err(f"unknown {tag} type '{typ}' (supported: {', '.join(PLUGINS[tag])})", el)
        obj = _Obj(tag, typ, a.get("id"), a.get("name"), el.file, el.line, el.dir)
        if obj.id is not None:
            if not obj.id:
                raise _err("empty id", el)
            prev = self.ids.get(obj.id)
            if prev is not None:
                raise _err(f"duplicate id '{obj.id}' (first defined at {prev.file}:{prev.line})",
                           el)
            self.ids[obj.id] = obj
        self.children(el, obj)
        parent.children.append(obj)

    def property(self, el, parent):
        tag = el.tag
        if tag == "transform":
            a = self.check_attrs(el, ("name",))
            value = self.transform(el)
        elif tag in ("point", "vector"):
            a = self.attrs(el)
            if "name" not in a:
                raise _err(f"<{tag}> is missing the attribute 'name'", el)
            value = self.xyz(el, 0.0, extra_required=("name",), all_xyz=True)
        else:
            if tag == "spectrum" and "filename" in self.attrs(el):
                raise _err("<spectrum filename=...> is not supported by vrlcl (only a constant "
                           "value)", el)
            a = self.check_attrs(el, ("name", "value"))
            s = a["value"]
            if tag == "float":
                value = self.float_(s, el)
            elif tag == "integer":
                if not _INT_RE.match(s.strip()):
                    raise _err(f"could not parse integer value '{s}'", el)
                value = int(s)
            elif tag == "boolean":
                low = s.strip().lower()
                if low not in ("true", "false"):
                    raise _err(f"could not parse boolean value '{s}' (must be true or false)", el)
                value = low == "true"
            elif tag == "string":
                value = s
            elif tag == "rgb":
                value = np.array(self.floats(s, el, (1, 3)))
                value = np.repeat(value, 3) if value.size == 1 else value
            elif tag == "spectrum":
                if ":" in s:
                    raise _err("only constant spectra are supported by vrlcl (got wavelength:value "
                               "pairs; use <rgb>)", el)
                value = np.repeat(self.floats(s, el, (1,)), 3)
        name = a["name"]
        if not name:
            raise _err(f"<{tag}> needs a non-empty name", el)
        prev = parent.props.get(name)
        if prev is not None:
            raise _err(f"property '{name}' of {parent.desc} is given twice (first at line "
                       f"{prev.line})", el)
        parent.props[name] = _Prop(tag, value, el.file, el.line)

    def transform(self, el):
        m = np.eye(4)
        for op in el.children:
            t = op.tag
            if t not in TRANSFORM_OPS:
                raise _err(f"<{t}> cannot appear inside a <transform> (allowed: "
                           f"{', '.join('<%s>' % o for o in TRANSFORM_OPS)})", op)
            if op.children:
                raise _err(f"<{t}> cannot have child elements", op.children[0])
            if t == "translate":
                step = tf.translate(self.xyz(op, 0.0))
            elif t == "scale":
                step = tf.scale(self.xyz(op, 1.0))
            elif t == "rotate":
                axis = self.xyz(op, 0.0, extra_required=("angle",))
                angle = self.float_(self.attrs(op)["angle"], op, "angle")
                if not np.linalg.norm(axis) > 0:
                    raise _err("<rotate> needs a non-zero axis (x/y/z or value)", op)
                n = np.linalg.norm(axis)
                if abs(n - 1.0) > 1e-6:
                    warnings.warn(f"{op.file}:{op.line}: <rotate> axis ({_fmt(axis)}) has length "
                                  f"{n:.6g}; Mitsuba 3 does not normalise it, so this is not a "
                                  "pure rotation (vrlcl does the same; give a unit axis)",
                                  SceneWarning, stacklevel=2)
                step = tf.rotate(axis, angle, normalize=False)
            elif t == "matrix":
                a = self.check_attrs(op, ("value",))
                v = self.floats(a["value"], op, (16, 9))
                step = np.eye(4)
                if len(v) == 16:
                    step[:] = np.array(v).reshape(4, 4)
                else:
                    step[:3, :3] = np.array(v).reshape(3, 3)
                if not tf.is_affine(step):
                    raise _err("<matrix> must be affine (last row 0 0 0 1)", op)
            else:  # lookat
                a = self.check_attrs(op, ("origin", "target"), ("up",))
                origin = self.floats(a["origin"], op, (3,), "origin")
                target = self.floats(a["target"], op, (3,), "target")
                up = self.floats(a["up"], op, (3,), "up") if "up" in a else None
                try:
                    step = tf.look_at(origin, target, up)
                except ValueError as e:
                    raise _err(f"invalid <lookat>: {e}", op) from None
            m = step @ m
        return m


# --- build pass -----------------------------------------------------------------------------

class _Args:
    """Typed, tracked access to one object's properties; finish() rejects unread ones."""

    def __init__(self, obj):
        self.obj = obj
        self.asked = []

    def _get(self, name, kinds, what):
        self.asked.append(name)
        p = self.obj.props.get(name)
        if p is not None and p.kind not in kinds:
            raise _err(f"property '{name}' of {self.obj.desc} must be {what}, not "
                       f"{_KIND_NAMES[p.kind]}", p)
        return p

    def has(self, name):
        return name in self.obj.props

    def where(self, name):
        return self.obj.props.get(name) or self.obj

    def float(self, name, default):
        p = self._get(name, ("float", "integer"), "a <float>")
        return default if p is None else float(p.value)

    def int(self, name, default):
        p = self._get(name, ("integer",), "an <integer>")
        return default if p is None else int(p.value)

    def bool(self, name, default):
        p = self._get(name, ("boolean",), "a <boolean>")
        return default if p is None else bool(p.value)

    def string(self, name, default):
        p = self._get(name, ("string",), "a <string>")
        return default if p is None else p.value

    def point(self, name, default):
        p = self._get(name, ("point", "vector"), "a <point>")
        return np.asarray(default, dtype=np.float64) if p is None else p.value.copy()

    def transform(self, name):
        p = self._get(name, ("transform",), "a <transform>")
        return np.eye(4) if p is None else p.value.copy()

    def color(self, name, default, lo=0.0, hi=None, allow_int=True, emitter=False):
        """A colour/texture property as RGB (3,). As in Mitsuba 3 an <rgb> outside an emitter is
        a reflectance and must lie in [0, 1]; media reject <integer> (``allow_int``)."""
        kinds = ("float", "integer", "rgb", "spectrum") if allow_int else \
            ("float", "rgb", "spectrum")
        p = self._get(name, kinds, "a <float>, <rgb> or constant <spectrum>")
        if p is None:
            return np.full(3, float(default))
        v = np.broadcast_to(np.asarray(p.value, dtype=np.float64), (3,)).copy()
        if lo is not None and np.any(v < lo):
            raise _err(f"'{name}' of {self.obj.desc} must not be negative (got {_fmt(p.value)})",
                       p)
        if hi is not None and np.any(v > hi):
            raise _err(f"'{name}' of {self.obj.desc} must lie in [{lo:g}, {hi:g}] "
                       f"(got {_fmt(p.value)})", p)
        if p.kind == "rgb" and not emitter and np.any(v > 1):
            raise _err(f"<rgb> '{name}' of {self.obj.desc} must lie in [0, 1] (got {_fmt(v)}): "
                       "outside emitters Mitsuba 3 reads an <rgb> as a reflectance; give a "
                       "<float>/<spectrum>, or (in a medium) scale it with <float name=\"scale\">",
                       p)
        return v

    def finish(self):
        for name, p in self.obj.props.items():
            if name not in self.asked:
                acc = ", ".join(dict.fromkeys(self.asked)) or "none"
                raise _err(f"unused property '{name}' in {self.obj.desc} (Mitsuba rejects unused "
                           f"properties; {self.obj.desc} accepts: {acc})", p)


class _Builder:
    def __init__(self, parser, main_display):
        self.ids = parser.ids
        self.main_dir = parser.main_dir
        self.cache = {}
        self.default_bsdf = model.Bsdf("diffuse", reflectance=np.full(3, 0.5))
        self.default_emitter_bsdf = model.Bsdf("diffuse", reflectance=np.zeros(3))
        self.main_display = main_display

    # -- helpers --------------------------------------------------------------------------------
    def resolve(self, child):
        """(_Obj, name, where) for a child that is an object or a <ref>."""
        if isinstance(child, _Ref):
            obj = self.ids.get(child.id)
            if obj is None:
                raise _err(f"reference to unknown id '{child.id}'", child)
            return obj, child.name, child
        return child, child.name, child

    def kids(self, obj):
        return [self.resolve(c) for c in obj.children]

    def check_kid(self, parent, kid, where, allowed):
        if kid.tag not in allowed:
            what = f"'{kid.id}' is a <{kid.tag}>" if isinstance(where, _Ref) \
                else f"a <{kid.tag}>"
            raise _err(f"{what}, which cannot be used inside {parent.desc} (expected "
                       f"{' or '.join('<%s>' % a for a in allowed)})", where)

    def cached(self, obj, fn):
        key = id(obj)
        if key not in self.cache:
            self.cache[key] = None          # cycle guard
            self.cache[key] = fn(obj)
        elif self.cache[key] is None:
            raise _err(f"{obj.desc} references itself", obj)
        return self.cache[key]

    # -- bsdf -----------------------------------------------------------------------------------
    def bsdf(self, obj):
        return self.cached(obj, self._bsdf)

    def _ior(self, args, name, default):
        p = args._get(name, ("float", "string"), "a <float> or a <string> name")
        if p is None:
            return IOR_TABLE[default]
        if p.kind == "string":
            key = p.value.strip().lower()
            if key not in IOR_TABLE:
                raise _err(f"unknown {name} '{p.value}' (Mitsuba's names: "
                           f"{', '.join(IOR_TABLE)})", p)
            return IOR_TABLE[key]
        if not float(p.value) > 0:
            raise _err(f"'{name}' must be positive (got {p.value:g})", p)
        return float(p.value)

    def _bsdf(self, obj):
        args = _Args(obj)
        kids = self.kids(obj)
        if obj.type != "twosided" and kids:
            raise _err(f"{obj.desc} cannot contain nested objects (only 'twosided' wraps a "
                       "bsdf)", kids[0][2])
        t = obj.type
        if t == "diffuse":
            refl = args.color("reflectance", 0.5)
            if np.any(refl > 1):
                warnings.warn(f"{obj.file}:{args.where('reflectance').line}: diffuse reflectance "
                              f"{_fmt(refl)} exceeds 1 (the surface creates energy)",
                              SceneWarning, stacklevel=2)
            out = model.Bsdf("diffuse", reflectance=refl)
        elif t == "dielectric":
            out = model.Bsdf("dielectric", reflectance=np.ones(3),
                             int_ior=self._ior(args, "int_ior", "bk7"),
                             ext_ior=self._ior(args, "ext_ior", "air"))
        elif t == "conductor":
            p = args._get("material", ("string",), "a <string>")
            if p is not None and p.value.strip().lower() != "none":
                raise _err(f"conductor material '{p.value}' is not supported: vrlcl only renders "
                           "the perfect mirror (material=\"none\")", p)
            out = model.Bsdf("conductor", reflectance=args.color("specular_reflectance", 1.0))
        elif t == "null":
            out = model.Bsdf("null", reflectance=np.zeros(3))
        else:  # twosided
            if len(kids) != 1:
                where = kids[1][2] if kids else obj
                raise _err("a twosided bsdf must wrap exactly one bsdf (vrlcl does not support "
                           "different front and back materials)", where)
            inner, _, where = kids[0]
            self.check_kid(obj, inner, where, ("bsdf",))
            base = self.bsdf(inner)
            if base.type not in ("diffuse", "conductor") or base.twosided:
                raise _err(f"a twosided bsdf can only wrap a diffuse or conductor bsdf, not "
                           f"'{inner.type}'", where)
            out = model.Bsdf(base.type, reflectance=base.reflectance.copy(),
                             int_ior=base.int_ior, ext_ior=base.ext_ior, twosided=True)
        args.finish()
        out.id, out.source = obj.id, obj.source
        return out

    # -- medium ---------------------------------------------------------------------------------
    def medium(self, obj):
        return self.cached(obj, self._medium)

    def _phase(self, obj):
        args = _Args(obj)
        if obj.children:
            raise _err("a <phase> cannot contain nested objects", self.kids(obj)[0][2])
        g = 0.0
        if obj.type == "hg":
            g = args.float("g", 0.8)
            if not -1.0 < g < 1.0:
                raise _err(f"hg 'g' must lie in (-1, 1) (got {g:g})", args.where("g"))
        args.finish()
        return obj.type, g

    def _medium(self, obj):
        args = _Args(obj)
        sigma_t = args.color("sigma_t", 1.0, allow_int=False)
        albedo = args.color("albedo", 0.75, hi=1.0, allow_int=False)
        scale = args.float("scale", 1.0)
        if scale < 0:
            raise _err(f"'scale' of {obj.desc} must not be negative (got {scale:g})",
                       args.where("scale"))
        args.bool("sample_emitters", True)
        args.finish()
        phase, g = "isotropic", 0.0
        kids = self.kids(obj)
        for i, (kid, _, where) in enumerate(kids):
            self.check_kid(obj, kid, where, ("phase",))
            if i > 0:
                raise _err("a medium can have only one phase function", where)
            phase, g = self.cached(kid, self._phase)
        return model.Medium(sigma_t=sigma_t * scale, albedo=albedo, phase=phase, g=g, id=obj.id,
                            source=obj.source)

    def endpoint_medium(self, obj, kids):
        """The single medium nested in (or referenced by) a sensor or point emitter."""
        med = None
        for kid, _, where in kids:
            if kid.tag == "medium":
                if med is not None:
                    raise _err(f"{obj.desc} can name only one medium", where)
                med = self.medium(kid)
        return med

    # -- emitters -------------------------------------------------------------------------------
    def area_emitter(self, obj):
        args = _Args(obj)
        if obj.children:
            raise _err("an area emitter cannot contain nested objects (its medium comes from the "
                       "shape)", self.kids(obj)[0][2])
        rad = args.color("radiance", 1.0, emitter=True)
        args.finish()
        return model.AreaEmitter(radiance=rad, source=obj.source)

    def point_emitter(self, obj):
        args = _Args(obj)
        kids = self.kids(obj)
        for kid, _, where in kids:
            self.check_kid(obj, kid, where, ("medium",))
        intensity = args.color("intensity", 1.0, emitter=True)
        if args.has("position") and args.has("to_world"):
            raise _err("a point emitter takes 'position' or 'to_world', not both",
                       args.where("to_world"))
        pos = args.point("position", np.zeros(3))
        m = args.transform("to_world")
        if args.has("to_world"):
            pos = m[:3, 3].copy()
        args.finish()
        return model.PointEmitter(position=pos, intensity=intensity,
                                  medium=self.endpoint_medium(obj, kids), source=obj.source)

    # -- shapes ---------------------------------------------------------------------------------
    def shape(self, obj):
        return self.cached(obj, self._shape)

    def _mesh_path(self, obj, args):
        fn = args.string("filename", None)
        if fn is None:
            raise _err(f"{obj.desc} needs a <string name=\"filename\" .../>", obj)
        p = args.where("filename")
        path, display = find_file(fn, obj, self.main_dir, self.main_display)
        if path is None:
            raise _err(f"mesh file '{fn}' not found (looked next to {display})"
                       if not os.path.isabs(fn) else f"mesh file '{fn}' not found", p)
        return path, fn, p

    def _shape(self, obj):
        args = _Args(obj)
        t = obj.type
        to_world = args.transform("to_world")
        flip = args.bool("flip_normals", False)
        if t in ("obj", "ply"):
            path, display, p = self._mesh_path(obj, args)
            args.bool("face_normals", False)
            if t == "obj":
                args.bool("flip_tex_coords", True)
            v, f = shp.load_mesh_file(path, t, p.file, p.line, display)
            v, f = shp.place_mesh(v, f, to_world, flip)
            geom = dict(kind="mesh", vertices=v, faces=f)
        elif t == "rectangle":
            v, f = shp.place_mesh(shp.RECT_VERTICES, shp.RECT_FACES, to_world, flip)
            geom = dict(kind="mesh", vertices=v, faces=f)
        elif t == "cube":
            v, f = shp.place_mesh(shp.CUBE_VERTICES, shp.CUBE_FACES, to_world, flip)
            geom = dict(kind="mesh", vertices=v, faces=f)
        else:  # sphere
            center = args.point("center", np.zeros(3))
            radius = args.float("radius", 1.0)
            if not radius > 0:
                raise _err(f"sphere radius must be positive (got {radius:g})",
                           args.where("radius"))
            where = args.where("to_world") if args.has("to_world") else obj
            c, r, mirrored = shp.sphere_params(center, radius, to_world, where.file, where.line)
            geom = dict(kind="sphere", center=c, radius=r)
            flip = flip != mirrored
        if geom["kind"] == "mesh" and not np.all(np.isfinite(geom["vertices"])):
            raise _err("the shape's transformed vertices are not finite", obj)
        args.finish()
        bsdf = emitter = interior = exterior = None
        for kid, name, where in self.kids(obj):
            self.check_kid(obj, kid, where, ("bsdf", "emitter", "medium"))
            if name in ("interior", "exterior") and kid.tag != "medium":
                what = f"'{kid.id}' is a <{kid.tag}>" if isinstance(where, _Ref) \
                    else f"this is a <{kid.tag}>"
                raise _err(f"{what}, but the shape's {name} must be a <medium>", where)
            if kid.tag == "bsdf":
                if bsdf is not None:
                    raise _err("a shape can have only one bsdf", where)
                bsdf = self.bsdf(kid)
            elif kid.tag == "emitter":
                if emitter is not None:
                    raise _err("a shape can have only one emitter", where)
                if kid.type != "area":
                    raise _err(f"only an area emitter can be nested in a shape, not "
                               f"'{kid.type}'", where)
                emitter = self.cached(kid, self.area_emitter)
            else:
                if name not in ("interior", "exterior"):
                    raise _err("a medium inside a shape must be named \"interior\" or "
                               "\"exterior\" (e.g. <ref name=\"interior\" id=\"...\"/>)", where)
                med = self.medium(kid)
                if name == "interior":
                    if interior is not None:
                        raise _err("the shape already has an interior medium", where)
                    interior = med
                else:
                    if exterior is not None:
                        raise _err("the shape already has an exterior medium", where)
                    exterior = med
        if bsdf is None:
            bsdf = self.default_emitter_bsdf if emitter is not None else self.default_bsdf
        return model.Shape(bsdf=bsdf, flip_normals=flip if geom["kind"] == "sphere" else False,
                           interior=interior, exterior=exterior, emitter=emitter, id=obj.id,
                           source=obj.source, **geom)

    # -- sensor ---------------------------------------------------------------------------------
    def _film(self, obj):
        args = _Args(obj)
        w, h = args.int("width", 768), args.int("height", 576)
        for n in ("width", "height"):
            v = w if n == "width" else h
            if v <= 0:
                raise _err(f"film {n} must be positive (got {v})", args.where(n))
        for n in ("file_format", "pixel_format", "component_format"):
            args.string(n, "")
        args.bool("sample_border", False)
        args.finish()
        for kid, _, where in self.kids(obj):
            self.check_kid(obj, kid, where, ("rfilter",))
            fa = _Args(kid)
            if kid.type == "gaussian":
                fa.float("stddev", 0.5)
            else:
                fa.float("radius", 0.5 if kid.type == "box" else 1.0)
            fa.finish()
        return w, h

    def _sampler(self, obj):
        args = _Args(obj)
        spp = args.int("sample_count", 4)
        if spp <= 0:
            raise _err(f"sample_count must be positive (got {spp})", args.where("sample_count"))
        args.int("seed", 0)
        if obj.type in ("stratified", "multijitter", "orthogonal"):
            args.bool("jitter", True)
        if obj.type == "orthogonal":
            args.int("strength", 2)
        args.finish()
        return spp

    def sensor(self, obj):
        args = _Args(obj)
        m = args.transform("to_world")
        lin = m[:3, :3]
        if not np.allclose(np.linalg.norm(lin, axis=0), 1.0, atol=1e-3):
            raise _err("the camera's to_world must not contain a scale (Mitsuba rejects it too)",
                       args.where("to_world"))
        if args.has("fov"):
            fov = args.float("fov", 0.0)
            axis = args.string("fov_axis", "x").strip().lower()
            axes = ("x", "y", "diagonal", "smaller", "larger")
            if axis not in axes:
                raise _err(f"unknown fov_axis '{axis}' (supported: {', '.join(axes)})",
                           args.where("fov_axis"))
        else:
            # Mitsuba's default: a 50 mm lens on a 36x24 mm film, i.e. a diagonal field of view
            fov, axis = float(np.degrees(2 * np.arctan(np.hypot(36.0, 24.0) / 100.0))), "diagonal"
        if not 0.0 < fov < 180.0:
            raise _err(f"fov must lie in (0, 180) degrees (got {fov:g})", args.where("fov"))
        near = args.float("near_clip", 1e-2)
        far = args.float("far_clip", 1e4)
        if not 0.0 < near < far:
            raise _err(f"need 0 < near_clip < far_clip (got {near:g}, {far:g})",
                       args.where("near_clip"))
        args.finish()
        kids = self.kids(obj)
        w, h, spp, seen = 768, 576, None, set()
        for kid, _, where in kids:
            self.check_kid(obj, kid, where, ("film", "sampler", "medium"))
            if kid.tag in seen and kid.tag != "medium":
                raise _err(f"a sensor can have only one <{kid.tag}>", where)
            seen.add(kid.tag)
            if kid.tag == "film":
                w, h = self.cached(kid, self._film)
            elif kid.tag == "sampler":
                spp = self.cached(kid, self._sampler)
        cam = model.Camera(to_world=m, fov=fov, fov_axis=axis, width=w, height=h,
                           medium=self.endpoint_medium(obj, kids), near_clip=near,
                           source=obj.source)
        return cam, spp

    def integrator(self, obj):
        args = _Args(obj)
        if obj.children:
            raise _err("an <integrator> cannot contain nested objects", self.kids(obj)[0][2])
        md = args.int("max_depth", -1)
        if md < -1:
            raise _err(f"max_depth must be -1 (unlimited) or >= 0 (got {md})",
                       args.where("max_depth"))
        rr = args.int("rr_depth", 5)
        if rr <= 0:
            raise _err(f"rr_depth must be positive (got {rr})", args.where("rr_depth"))
        args.finish()
        return md, rr

    # -- scene ----------------------------------------------------------------------------------
    def scene(self, root, path):
        shapes, points, camera, integ = [], [], None, None
        for kid, _, where in self.kids(root):
            t = kid.tag
            if t == "shape":
                shapes.append(self.shape(kid))
            elif t == "emitter":
                if kid.type == "area":
                    raise _err("an area emitter must be nested in a <shape>", where)
                points.append(self.cached(kid, self.point_emitter))
            elif t == "sensor":
                if camera is not None:
                    warnings.warn(f"{kid.file}:{kid.line}: only the first <sensor> is used",
                                  SceneWarning, stacklevel=2)
                    self.sensor(kid)
                else:
                    camera = self.sensor(kid)
            elif t == "integrator":
                if integ is not None:
                    raise _err("the scene can have only one <integrator>", where)
                integ = (self.integrator(kid), kid)
            elif t == "bsdf":
                self.bsdf(kid)
            elif t == "medium":
                self.medium(kid)
            elif t == "phase":
                self.cached(kid, self._phase)
        if camera is None:
            raise _err("the scene has no <sensor> (vrlcl needs a perspective camera)", root)
        cam, spp = camera
        max_depth = integ[0][0] if integ else -1
        scene = model.Scene(shapes=shapes, camera=cam, point_emitters=points,
                            max_depth=max_depth, path=path)
        # extra, informative attributes (not dataclass fields): Mitsuba settings vrlcl ignores
        scene.rr_depth = integ[0][1] if integ else 5
        scene.sample_count = spp
        return scene


# --- placement check: which medium is a point in? ------------------------------------------

def _directions():
    d = []
    for x in (-1, 0, 1):
        for y in (-1, 0, 1):
            for z in (-1, 0, 1):
                if (x, y, z) != (0, 0, 0):
                    d.append((x + 0.0123 * (y + 2), y + 0.0171 * (z + 2), z + 0.0097 * (x + 2)))
    d = np.array(d)
    return d / np.linalg.norm(d, axis=1, keepdims=True)


_DIRS = _directions()
_MAX_CHECK_TRIANGLES = 200_000


def medium_at(scene, point, dirs=None):
    """The medium a point lies in, judged from the surfaces around it that name media.

    Casts a few rays and, for each, takes the nearest surface that names an interior or exterior
    medium (surfaces naming none do not change the medium, as in Mitsuba): arriving on the normal
    side means the point is in that surface's ``exterior``, else in its ``interior``. Returns
    ``(medium, shape, confident)``; ``medium`` is None for vacuum, ``shape`` the surface that
    decided, ``confident`` False when too few rays hit or they disagree (then ``medium`` is the
    majority answer, or None when nothing was hit). Cost: brute force, a few rays per triangle
    of the medium-naming shapes; skipped (confident False) above 200k triangles.
    """
    dirs = _DIRS if dirs is None else dirs
    point = np.asarray(point, dtype=np.float64)
    cand = [s for s in scene.shapes if s.interior is not None or s.exterior is not None]
    if not cand or sum(s.num_triangles for s in cand) > _MAX_CHECK_TRIANGLES:
        return None, None, False
    best = np.full(len(dirs), np.inf)
    side = [None] * len(dirs)
    for s in cand:
        if s.kind == "mesh":
            t, f = shp.ray_mesh_hits(point, dirs, s.vertices, s.faces)
            n = shp.face_normals(s.vertices, s.faces[np.maximum(f, 0)])
            normal_side = np.einsum("ij,ij->i", dirs, n) < 0
        else:
            t, inside = shp.ray_sphere_hits(point, dirs, s.center, s.radius)
            normal_side = ~inside if not s.flip_normals else inside
        for k in np.nonzero(t < best)[0]:
            best[k] = t[k]
            side[k] = (s.exterior if normal_side[k] else s.interior, s)
    hits = [x for x in side if x is not None]
    if not hits:
        return None, None, False
    votes = {}
    for med, s in hits:
        votes.setdefault(id(med), [med, s, 0])[2] += 1
    med, s, n = max(votes.values(), key=lambda v: v[2])
    confident = len(hits) * 2 >= len(dirs) and n >= 0.75 * len(hits)
    return med, s, confident


def _mname(m):
    if m is None:
        return "no medium"
    return f"medium '{m.id}'" if m.id else f"the medium defined at {m.source[0]}:{m.source[1]}"


def _check_placement(scene):
    items = [("the camera", scene.camera.to_world[:3, 3], scene.camera.medium, scene.camera.source,
              "<sensor>")]
    items += [("the point emitter", e.position, e.medium, e.source, "<emitter>")
              for e in scene.point_emitters]
    for what, pos, attached, src, tag in items:
        med, shape, confident = medium_at(scene, pos)
        if not confident or med is attached:
            continue
        at = f"{src[0]}:{src[1]}: " if src[0] else ""
        by = f"the surface at {shape.source[0]}:{shape.source[1]}"
        if attached is None:
            msg = (f"{at}{what} at ({_fmt(pos)}) appears to be inside {_mname(med)} (going by "
                   f"{by}) but names no medium, so Mitsuba renders it black; nest "
                   f"<ref id=\"{med.id or '...'}\"/> in its {tag}")
        elif med is None:
            msg = (f"{at}{what} names {_mname(attached)} but {by} puts it outside any medium; "
                   "check which side the surfaces name (exterior is the side the normal points "
                   "to)")
        else:
            msg = (f"{at}{what} names {_mname(attached)} but appears to be inside {_mname(med)} "
                   f"(going by {by})")
        warnings.warn(msg, SceneWarning, stacklevel=3)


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
    parser = _Parser(display, defines)
    root = parser.parse_file(display, display)
    builder = _Builder(parser, display)
    scene = builder.scene(root, display)
    _check_placement(scene)
    return scene
