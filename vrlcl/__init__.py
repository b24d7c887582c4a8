"""vrlcl: an OpenCL renderer for participating media with Virtual Ray Lights and adaptive
LightSlice clustering.

    import vrlcl
    scene = vrlcl.load_scene("scenes/cornell-fog.xml", {"res": "128"})
    r = vrlcl.Renderer(scene, method="adaptive", vrls=300, seed=1)
    r.run(passes=16)
    image = r.film.mean("vrl")          # numpy (H, W, 3)
    r.save("cornell.exr")
"""
__version__ = "0.1.0"

from .errors import VrlclError
from .scene import load_scene
from .integrator import Renderer, Settings
from .cl import list_devices

__all__ = ["load_scene", "Renderer", "Settings", "VrlclError", "list_devices", "__version__"]
