"""``vrlcl devices``: list the OpenCL devices, the one a render picks by default marked ``*``
(``--device`` of the other commands takes an index or a name substring from this list).
"""
NAME = "devices"


def add_parser(sub):
    sub.add_parser(NAME, help="list OpenCL devices")


def run(args):
    from ..cl import device
    default = device.describe((d := device.choose_device(None)).platform, d)
    for i, desc in device.list_devices():
        print(f"{'*' if desc == default else ' '} {i}: {desc}")
    for desc in device.CANNOT_COMPILE:
        print(f"(not the default: {desc} cannot compile OpenCL C for this CPU)")
    return 0
