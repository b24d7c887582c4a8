"""The plugins vrlcl reads, as in Mitsuba 3 one builder per plugin type, each with its parameter
table beside it: :data:`PLUGINS` maps an object tag and a plugin type name to the builder
``(builder, obj) -> value``, so adding a plugin is one entry here (every other type is an error
that lists these). Builders read their properties through :class:`..params.Args` and build what
is nested in them through the :class:`..build.Builder` they get."""
from . import bsdfs, emitters, integrators, media, sensors, shapes, textures

PLUGINS = {
    "shape": {"obj": shapes.obj_file, "ply": shapes.ply_file,
              "serialized": shapes.serialized_file, "rectangle": shapes.rectangle,
              "cube": shapes.cube, "sphere": shapes.sphere, "disk": shapes.disk,
              "cylinder": shapes.cylinder},
    "bsdf": {"diffuse": bsdfs.diffuse, "dielectric": bsdfs.dielectric,
             "thindielectric": bsdfs.thindielectric, "conductor": bsdfs.conductor,
             "roughconductor": bsdfs.roughconductor, "roughplastic": bsdfs.roughplastic,
             "plastic": bsdfs.plastic,
             "roughdielectric": bsdfs.roughdielectric,
             "twosided": bsdfs.twosided, "null": bsdfs.null},
    "texture": {"bitmap": textures.bitmap, "checkerboard": textures.checkerboard},
    "medium": {"homogeneous": media.homogeneous},
    "phase": {"isotropic": media.isotropic, "hg": media.hg},
    "emitter": {"area": emitters.area, "point": emitters.point, "spot": emitters.spot,
                "directional": emitters.directional, "constant": emitters.constant,
                "envmap": emitters.envmap},
    "sensor": {"perspective": sensors.perspective},
    "film": {"hdrfilm": sensors.hdrfilm},
    "sampler": dict.fromkeys(sensors.SAMPLERS, sensors.sampler),
    "integrator": dict.fromkeys(integrators.INTEGRATORS, integrators.integrator),
    "rfilter": dict.fromkeys(sensors.RFILTERS, sensors.rfilter),
}
