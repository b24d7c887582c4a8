"""Integrator plugins: ``volpath``, ``volpathmis`` and ``path``, all read as ``(max_depth,
rr_depth)`` (vrlcl renders with its own method and uses only ``max_depth``)."""
from ..params import Args, Int
from ..report import err

INTEGRATORS = {name: {"max_depth": Int(-1), "rr_depth": Int(5)}
               for name in ("volpath", "volpathmis", "path")}


def integrator(b, obj):
    """Any of :data:`INTEGRATORS`."""
    args = Args(obj, INTEGRATORS[obj.type])
    b.no_kids(obj, "an <integrator> cannot contain nested objects")
    max_depth = args["max_depth"]
    if max_depth < -1:
        raise err(f"max_depth must be -1 (unlimited) or >= 0 (got {max_depth})",
                  args.where("max_depth"))
    rr_depth = args["rr_depth"]
    if rr_depth <= 0:
        raise err(f"rr_depth must be positive (got {rr_depth})", args.where("rr_depth"))
    args.finish()
    return max_depth, rr_depth
