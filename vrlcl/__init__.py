"""vrlcl: an OpenCL renderer for participating media with Virtual Ray Lights and adaptive
LightSlice clustering."""
__version__ = "0.1.0"
