"""``vrlcl devices``: list the OpenCL devices, the one a render picks by default marked ``*``
(``--device`` of the other commands takes an index or a name substring from this list).
"""
NAME = "devices"


def add_parser(sub):
    sub.add_parser(NAME, help="list OpenCL devices")


def run(args):
    from ..cl import list_devices, choose_device
    default = choose_device(None)
    for i, desc in list_devices():
        mark = "*" if default.name in desc else " "
        print(f"{mark} {i}: {desc}")
    return 0
