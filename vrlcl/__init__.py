"""vrlcl: an OpenCL renderer for participating media with Virtual Ray Lights and adaptive
LightSlice clustering.

    import vrlcl
    scene = vrlcl.load_scene("scenes/cornell-fog.xml", {"res": "128"})
    r = vrlcl.Renderer(scene, method="adaptive", vrls=300, seed=1)
    r.run(passes=16)
    image = r.film.mean("vrl")          # numpy (H, W, 3)
    r.save("cornell.exr")

The names below, and the submodules, are imported on first use, so that the numpy-only parts
(``vrlcl.clustering``, ``vrlcl.scene``, ``vrlcl.experiments.reference``, ...) import without
OpenCL.
"""
__version__ = "0.1.0"

from .errors import VrlclError
from .runtimes import register_pip_runtimes

register_pip_runtimes()     # before any OpenCL call of this process (vrlcl/runtimes.py)

_LAZY = {"load_scene": "scene", "Renderer": "integrator", "Settings": "integrator",
         "list_devices": "cl"}          # name -> the submodule that defines it


def __getattr__(name):
    import importlib
    import importlib.util
    if name in _LAZY:
        value = getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    elif not name.startswith("_") and importlib.util.find_spec(f"{__name__}.{name}") is not None:
        value = importlib.import_module(f".{name}", __name__)   # a submodule, e.g. integrator
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_LAZY))


__all__ = ["load_scene", "Renderer", "Settings", "VrlclError", "list_devices", "__version__"]
