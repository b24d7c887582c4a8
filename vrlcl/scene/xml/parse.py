"""The parse pass: expat reads each file with line numbers into a tree of :class:`Obj` (plugin
elements with their typed properties) and :class:`Ref`; ``$name`` parameters are substituted
(``<default>`` values, overridden by ``defines``, Mitsuba's ``-D``), ``<include>`` files spliced
in, transforms composed and ids registered. Every problem is a :class:`VrlclError` naming file
and line."""
import os
import re
from xml.parsers import expat

import numpy as np

from ...errors import VrlclError
from .. import transform as tf
from .report import err, fmt, warn

# which object tags may be nested (or referenced) inside which
NESTING = {
    "scene": ("shape", "bsdf", "texture", "medium", "phase", "emitter", "sensor", "integrator"),
    "shape": ("bsdf", "emitter", "medium"),
    "bsdf": ("bsdf", "texture"),
    "texture": (),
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
    "volume": "volume data (heterogeneous media) is not supported by vrlcl",
    "alias": "<alias> is not supported by vrlcl",
    "path": "<path> is not supported by vrlcl (paths are relative to the scene file)",
}

_FLOAT_RE = re.compile(r"^[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?$")
_INT_RE = re.compile(r"^[+-]?\d+$")
_NONFINITE_RE = re.compile(r"^[+-]?(?:nan|inf|infinity)$", re.IGNORECASE)
_PARAM_RE = re.compile(r"\$[A-Za-z_][A-Za-z0-9_]*")
_MAX_INCLUDE_DEPTH = 15


class _El:
    """One XML element with its position."""
    __slots__ = ("tag", "attrs", "file", "line", "children", "dir", "_subst")

    def __init__(self, tag, attrs, file, line, dir):
        self.tag, self.attrs, self.file, self.line, self.dir = tag, attrs, file, line, dir
        self.children = []
        self._subst = None


class Prop:
    """A typed property value and where it was given."""
    __slots__ = ("kind", "value", "file", "line")

    def __init__(self, kind, value, file, line):
        self.kind, self.value, self.file, self.line = kind, value, file, line


class Ref:
    """A ``<ref id=... name=...>`` to an object, resolved by the build pass."""
    __slots__ = ("id", "name", "file", "line")

    def __init__(self, id, name, file, line):
        self.id, self.name, self.file, self.line = id, name, file, line


class Obj:
    """A parsed plugin element: tag (category), type, id, name, properties and children."""

    def __init__(self, tag, type, id, name, file, line, dir):
        self.tag, self.type, self.id, self.name = tag, type, id, name
        self.file, self.line, self.dir = file, line, dir
        self.props = {}         # name -> Prop
        self.children = []      # [Obj | Ref] in document order

    @property
    def desc(self):
        return f"{self.tag} '{self.type}'" if self.type else self.tag

    @property
    def source(self):
        return (self.file, self.line)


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
                warn(f"'{fn}' was found next to {where.file}; Mitsuba 3 resolves file names "
                     f"relative to the main scene file ({main_display}) and would not find it",
                     where.file, where.line, stacklevel=3)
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


class Parser:
    """First pass: document-order walk with substitution, includes, ids and typed properties.
    ``plugins`` maps each object tag to the plugin type names it accepts."""

    def __init__(self, path, defines, plugins):
        self.plugins = plugins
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
        self.ids = {}               # id -> Obj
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
                        raise err(f"undefined parameter {what} in {k}=\"{el.attrs[k]}\" "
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
                raise err(f"unexpected attribute '{k}' in <{el.tag}> (allowed: {allowed})", el)
        for k in required:
            if k not in a:
                raise err(f"<{el.tag}> is missing the attribute '{k}'", el)
        return a

    # -- numbers --------------------------------------------------------------------------------
    def float_(self, s, el, what="value"):
        t = s.strip()
        if _FLOAT_RE.match(t):
            v = float(t)
            if np.isfinite(v):
                return v
        if _NONFINITE_RE.match(t) or _FLOAT_RE.match(t):
            raise err(f"{what} '{s}' in <{el.tag}> is NaN or infinite", el)
        raise err(f"could not parse {what} '{s}' in <{el.tag}> as a number", el)

    def floats(self, s, el, counts, what="value"):
        toks = [t for t in re.split(r"[\s,;]+", s.strip()) if t]
        if len(toks) not in counts:
            n = " or ".join(str(c) for c in counts)
            raise err(f"{what} \"{s}\" in <{el.tag}> must have {n} numbers, "
                       f"not {len(toks)}", el)
        return [self.float_(t, el, what) for t in toks]

    def xyz(self, el, default, extra_required=(), all_xyz=False):
        """A 3-vector from value="a b c" / value="a" or x/y/z attributes (missing ones take
        ``default``, unless ``all_xyz``: Mitsuba 3 requires all three for <point>/<vector>)."""
        a = self.check_attrs(el, extra_required, ("value", "x", "y", "z"))
        if "value" in a:
            if any(k in a for k in "xyz"):
                raise err(f"<{el.tag}> can't mix the 'value' and 'x'/'y'/'z' attributes", el)
            v = self.floats(a["value"], el, (1, 3))
            return np.array(v * 3 if len(v) == 1 else v)
        if all_xyz:
            for k in "xyz":
                if k not in a:
                    raise err(f"<{el.tag}> is missing the attribute '{k}' (give x, y and z, or "
                               "value)", el)
        return np.array([self.float_(a[k], el, k) if k in a else default for k in "xyz"])

    # -- document walk ----------------------------------------------------------------------
    def parse_file(self, path, display):
        root = _read_xml(path, display)
        if root.tag != "scene":
            raise err(f"the root element must be <scene>, not <{root.tag}>", root)
        a = self.check_attrs(root, optional=("version",))
        if "version" not in a:
            raise err("<scene> is missing the attribute 'version' (e.g. version=\"3.0.0\")", root)
        self._check_version(a["version"], root)
        scene = Obj("scene", None, None, None, display, root.line, root.dir)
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
            raise err(f"could not parse the version number '{v}' (expected e.g. \"3.0.0\")", el)
        if int(parts[0]) < 2:
            raise err(f"scene version {v} is Mitsuba 0.x syntax; vrlcl reads Mitsuba 2/3 scenes "
                       "(version=\"3.0.0\")", el)

    def children(self, el, parent):
        for ch in el.children:
            self.element(ch, parent)

    def element(self, el, parent):
        tag = el.tag
        if tag == "default":
            a = self.check_attrs(el, ("name", "value"))
            if not a["name"]:
                raise err("<default> needs a non-empty name", el)
            self.params.setdefault(a["name"], a["value"])
        elif tag == "include":
            self.include(el, parent)
        elif tag in NESTING and tag != "scene":
            self.object(el, parent)
        elif tag == "ref":
            a = self.check_attrs(el, ("id",), ("name",))
            if parent.tag == "scene":
                raise err("<ref> cannot appear directly in <scene>", el)
            parent.children.append(Ref(a["id"], a.get("name"), el.file, el.line))
        elif tag in PROPERTY_TAGS:
            if parent.tag == "scene":
                raise err(f"a property (<{tag}>) cannot appear directly in <scene>", el)
            self.property(el, parent)
        elif tag in TRANSFORM_OPS:
            raise err(f"<{tag}> can only appear inside a <transform>", el)
        elif tag == "scene":
            raise err("<scene> can only be the root element", el)
        elif tag in UNSUPPORTED_TAGS:
            raise err(UNSUPPORTED_TAGS[tag], el)
        else:
            raise err(f"unknown tag <{tag}>", el)

    def include(self, el, parent):
        a = self.check_attrs(el, ("filename",))
        fn = a["filename"]
        path, display = find_file(fn, el, self.main_dir, self.main_display)
        if path is None:
            raise err(f"included file '{fn}' not found", el)
        ap = os.path.abspath(path)
        if ap in self.include_stack:
            raise err(f"'{fn}' includes itself (include cycle)", el)
        if len(self.include_stack) > _MAX_INCLUDE_DEPTH:
            raise err("includes nested too deeply", el)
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
            raise err(f"a <{tag}> cannot appear {where}{hint}", el)
        typ = a["type"]
        if typ not in self.plugins[tag]:
            raise err(f"unknown {tag} type '{typ}' (supported: {', '.join(self.plugins[tag])})",
                      el)
        obj = Obj(tag, typ, a.get("id"), a.get("name"), el.file, el.line, el.dir)
        if obj.id is not None:
            if not obj.id:
                raise err("empty id", el)
            prev = self.ids.get(obj.id)
            if prev is not None:
                raise err(f"duplicate id '{obj.id}' (first defined at {prev.file}:{prev.line})",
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
                raise err(f"<{tag}> is missing the attribute 'name'", el)
            value = self.xyz(el, 0.0, extra_required=("name",), all_xyz=True)
        else:
            if tag == "spectrum" and "filename" in self.attrs(el):
                raise err("<spectrum filename=...> is not supported by vrlcl (only a constant "
                           "value)", el)
            a = self.check_attrs(el, ("name", "value"))
            s = a["value"]
            if tag == "float":
                value = self.float_(s, el)
            elif tag == "integer":
                if not _INT_RE.match(s.strip()):
                    raise err(f"could not parse integer value '{s}'", el)
                value = int(s)
            elif tag == "boolean":
                low = s.strip().lower()
                if low not in ("true", "false"):
                    raise err(f"could not parse boolean value '{s}' (must be true or false)", el)
                value = low == "true"
            elif tag == "string":
                value = s
            elif tag == "rgb":
                value = np.array(self.floats(s, el, (1, 3)))
                value = np.repeat(value, 3) if value.size == 1 else value
            elif tag == "spectrum":
                if ":" in s:
                    raise err("only constant spectra are supported by vrlcl (got wavelength:value "
                               "pairs; use <rgb>)", el)
                value = np.repeat(self.floats(s, el, (1,)), 3)
        name = a["name"]
        if not name:
            raise err(f"<{tag}> needs a non-empty name", el)
        prev = parent.props.get(name)
        if prev is not None:
            raise err(f"property '{name}' of {parent.desc} is given twice (first at line "
                       f"{prev.line})", el)
        parent.props[name] = Prop(tag, value, el.file, el.line)

    def transform(self, el):
        m = np.eye(4)
        for op in el.children:
            t = op.tag
            if t not in TRANSFORM_OPS:
                raise err(f"<{t}> cannot appear inside a <transform> (allowed: "
                           f"{', '.join('<%s>' % o for o in TRANSFORM_OPS)})", op)
            if op.children:
                raise err(f"<{t}> cannot have child elements", op.children[0])
            if t == "translate":
                step = tf.translate(self.xyz(op, 0.0))
            elif t == "scale":
                step = tf.scale(self.xyz(op, 1.0))
            elif t == "rotate":
                axis = self.xyz(op, 0.0, extra_required=("angle",))
                angle = self.float_(self.attrs(op)["angle"], op, "angle")
                if not np.linalg.norm(axis) > 0:
                    raise err("<rotate> needs a non-zero axis (x/y/z or value)", op)
                n = np.linalg.norm(axis)
                if abs(n - 1.0) > 1e-6:
                    warn(f"<rotate> axis ({fmt(axis)}) has length {n:.6g}; Mitsuba 3 does not "
                         "normalise it, so this is not a pure rotation (vrlcl does the same; give "
                         "a unit axis)", op.file, op.line, stacklevel=2)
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
                    raise err("<matrix> must be affine (last row 0 0 0 1)", op)
            else:  # lookat
                a = self.check_attrs(op, ("origin", "target"), ("up",))
                origin = self.floats(a["origin"], op, (3,), "origin")
                target = self.floats(a["target"], op, (3,), "target")
                up = self.floats(a["up"], op, (3,), "up") if "up" in a else None
                try:
                    step = tf.look_at(origin, target, up)
                except ValueError as e:
                    raise err(f"invalid <lookat>: {e}", op) from None
            m = step @ m
        return m


