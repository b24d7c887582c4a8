"""Scene description: the Mitsuba 3 XML loader and the host-side scene model.

``load_scene(path, defines=None)`` reads a Mitsuba 3 scene file (the subset in CONVENTIONS.md) into
a :class:`Scene`; ``medium_at(scene, point)`` tells which medium a point lies in.
"""
from .model import AreaEmitter, Bsdf, Camera, Medium, PointEmitter, Scene, Shape
from .xml import IOR_TABLE, SceneWarning, load_scene, medium_at

__all__ = ["load_scene", "medium_at", "SceneWarning", "IOR_TABLE", "Scene", "Shape", "Camera",
           "Medium", "Bsdf", "AreaEmitter", "PointEmitter"]
