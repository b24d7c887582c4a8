"""Plugin parameter tables: the parameter kinds (:class:`Float`, :class:`Color`, ...: which
property tags each accepts, its default, its checks) and :class:`Args`, the typed, tracked reader
a plugin builder reads its properties through.

A table maps parameter names to kinds, e.g. ``{"radius": Float(1.0)}``; ``args["radius"]`` reads
one (the default when the scene does not give it) and :meth:`Args.finish` rejects every property
the builder did not read, as Mitsuba rejects unused properties.
"""
import numpy as np

from .report import err, fmt


class Param:
    """One parameter: the property tags it accepts (``kinds``, named ``what`` in messages), how a
    given value is converted, and its default."""
    kinds, what = (), ""
    convert = staticmethod(lambda v: v)

    def __init__(self, default=None):
        self.default = default

    def absent(self):
        """The value when the scene does not give the property."""
        return self.default

    def value(self, prop, name, obj):
        """The value of a given property ``prop`` (of an accepted kind) named ``name`` of
        ``obj``."""
        return self.convert(prop.value)


class Float(Param):
    kinds, what, convert = ("float", "integer"), "a <float>", float


class Int(Param):
    kinds, what, convert = ("integer",), "an <integer>", int


class Bool(Param):
    kinds, what, convert = ("boolean",), "a <boolean>", bool


class String(Param):
    kinds, what = ("string",), "a <string>"


class Point(Param):
    """A <point> or <vector>; the origin unless another default is given."""
    kinds, what, convert = ("point", "vector"), "a <point>", staticmethod(np.copy)

    def __init__(self, default=(0.0, 0.0, 0.0)):
        super().__init__(default)

    def absent(self):
        return np.array(self.default, dtype=np.float64)


class Transform(Param):
    """A <transform>; the identity when absent."""
    kinds, what, convert = ("transform",), "a <transform>", staticmethod(np.copy)

    def absent(self):
        return np.eye(4)


class Color(Param):
    """A colour/texture property as RGB (3,), at least ``lo`` and at most ``hi`` (None: no
    bound). As in Mitsuba 3 an <rgb> outside an emitter (``emitter``) is a reflectance and must lie
    in [0, 1]; media reject <integer> (``allow_int``)."""
    what = "a <float>, <rgb> or constant <spectrum>"

    def __init__(self, default, lo=0.0, hi=None, allow_int=True, emitter=False):
        super().__init__(default)
        self.lo, self.hi, self.emitter = lo, hi, emitter
        self.kinds = ("float", "integer", "rgb", "spectrum") if allow_int else \
            ("float", "rgb", "spectrum")

    def absent(self):
        return np.full(3, float(self.default))

    def value(self, prop, name, obj):
        v = np.broadcast_to(np.asarray(prop.value, dtype=np.float64), (3,)).copy()
        if self.lo is not None and np.any(v < self.lo):
            raise err(f"'{name}' of {obj.desc} must not be negative (got {fmt(prop.value)})",
                      prop)
        if self.hi is not None and np.any(v > self.hi):
            raise err(f"'{name}' of {obj.desc} must lie in [{self.lo:g}, {self.hi:g}] "
                      f"(got {fmt(prop.value)})", prop)
        if prop.kind == "rgb" and not self.emitter and np.any(v > 1):
            raise err(f"<rgb> '{name}' of {obj.desc} must lie in [0, 1] (got {fmt(v)}): outside "
                      "emitters Mitsuba 3 reads an <rgb> as a reflectance; give a "
                      "<float>/<spectrum>, or (in a medium) scale it with <float name=\"scale\">",
                      prop)
        return v


class Args:
    """Typed, tracked access to one object's properties, by the names in its parameter table;
    :meth:`finish` rejects the ones not read."""

    def __init__(self, obj, params):
        self.obj, self.params = obj, params
        self.asked = []

    def __getitem__(self, name):
        param = self.params[name]
        self.asked.append(name)
        p = self.obj.props.get(name)
        if p is None:
            return param.absent()
        if p.kind not in param.kinds:
            raise err(f"property '{name}' of {self.obj.desc} must be {param.what}, not "
                      f"<{p.kind}>", p)
        return param.value(p, name, self.obj)

    def has(self, name):
        return name in self.obj.props

    def where(self, name):
        """The property (or, when it is not given, the object) to name in an error."""
        return self.obj.props.get(name) or self.obj

    def ignore_rest(self):
        """Read (check and accept) the table's parameters not read yet: Mitsuba settings vrlcl
        accepts and ignores."""
        for name in self.params:
            if name not in self.asked:
                self[name]

    def finish(self):
        for name, p in self.obj.props.items():
            if name not in self.asked:
                acc = ", ".join(dict.fromkeys(self.asked)) or "none"
                raise err(f"unused property '{name}' in {self.obj.desc} (Mitsuba rejects unused "
                          f"properties; {self.obj.desc} accepts: {acc})", p)
