"""OpenCL layer: device choice, program building with a persistent cache, device struct dtypes."""
from .device import choose_device, list_devices, DeviceContext
from .program import build_program, kernel_dir

__all__ = ["choose_device", "list_devices", "DeviceContext", "build_program", "kernel_dir"]
