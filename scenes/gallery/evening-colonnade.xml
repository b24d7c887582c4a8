<?xml version="1.0" encoding="utf-8"?>
<!--
    evening-colonnade (gallery): a colonnade in evening haze under an image sky. The
    environment map textures/sunset.exr (512 x 256, written by tests/data/make_envmap_images.py:
    a blue-to-warm gradient, a dark ground and a low sun) lights the scene from behind the
    columns, turned by to_world so that the sun stands in view. Six columns (cylinders) stand on a round terrace (a disk) inside
    a slab of isotropic haze (a null cube), with a warm disk lamp hanging over a rough plastic
    sphere and a rough gold sphere (roughconductor, GGX, "Au"). The haze shows the columns'
    shadows in the low sun. Box pixel filter.
-->
<scene version="3.0.0">
    <default name="res" value="256"/>
    <default name="spp" value="256"/>
    <default name="max_depth" value="-1"/>

    <integrator type="volpath">
        <integer name="max_depth" value="$max_depth"/>
    </integrator>

    <medium type="homogeneous" id="haze">
        <float name="sigma_t" value="0.1"/>
        <float name="albedo" value="0.9"/>
        <phase type="isotropic"/>
    </medium>

    <sensor type="perspective">
        <float name="fov" value="50"/>
        <transform name="to_world">
            <lookat origin="2.2, 1.3, 5.2" target="-0.3, 1.0, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="independent">
            <integer name="sample_count" value="$spp"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="$res"/>
            <integer name="height" value="$res"/>
            <rfilter type="box"/>
        </film>
    </sensor>

    <emitter type="envmap">
        <string name="filename" value="textures/sunset.exr"/>
        <float name="scale" value="1.2"/>
        <transform name="to_world"><rotate y="1" angle="133"/></transform>
    </emitter>

    <shape type="disk" id="terrace">
        <transform name="to_world"><scale value="4"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.55, 0.5, 0.45"/></bsdf>
    </shape>

    <shape type="cube" id="haze-slab">
        <transform name="to_world"><scale x="3.5" y="1.6" z="3.5"/><translate y="1.6"/></transform>
        <bsdf type="null"/>
        <ref name="interior" id="haze"/>
    </shape>

    <bsdf type="diffuse" id="stone"><rgb name="reflectance" value="0.75, 0.7, 0.62"/></bsdf>
    <shape type="cylinder"><point name="p0" x="-2.4" y="0" z="-1.2"/><point name="p1" x="-2.4" y="2.6" z="-1.2"/><float name="radius" value="0.16"/><ref id="stone"/></shape>
    <shape type="cylinder"><point name="p0" x="-1.4" y="0" z="-1.2"/><point name="p1" x="-1.4" y="2.6" z="-1.2"/><float name="radius" value="0.16"/><ref id="stone"/></shape>
    <shape type="cylinder"><point name="p0" x="-0.4" y="0" z="-1.2"/><point name="p1" x="-0.4" y="2.6" z="-1.2"/><float name="radius" value="0.16"/><ref id="stone"/></shape>
    <shape type="cylinder"><point name="p0" x="0.6" y="0" z="-1.2"/><point name="p1" x="0.6" y="2.6" z="-1.2"/><float name="radius" value="0.16"/><ref id="stone"/></shape>
    <shape type="cylinder"><point name="p0" x="1.6" y="0" z="-1.2"/><point name="p1" x="1.6" y="2.6" z="-1.2"/><float name="radius" value="0.16"/><ref id="stone"/></shape>
    <shape type="cylinder"><point name="p0" x="2.6" y="0" z="-1.2"/><point name="p1" x="2.6" y="2.6" z="-1.2"/><float name="radius" value="0.16"/><ref id="stone"/></shape>

    <shape type="disk" id="lamp">
        <transform name="to_world"><scale value="0.22"/><rotate x="1" angle="90"/><translate x="-0.2" y="2.2" z="0.6"/></transform>
        <emitter type="area"><rgb name="radiance" value="30, 22, 12"/></emitter>
    </shape>

    <shape type="sphere">
        <point name="center" x="-0.6" y="0.45" z="0.7"/>
        <float name="radius" value="0.45"/>
        <bsdf type="roughplastic">
            <string name="distribution" value="ggx"/>
            <float name="alpha" value="0.12"/>
            <rgb name="diffuse_reflectance" value="0.15, 0.3, 0.6"/>
        </bsdf>
    </shape>

    <shape type="sphere">
        <point name="center" x="0.55" y="0.35" z="0.9"/>
        <float name="radius" value="0.35"/>
        <bsdf type="roughconductor">
            <string name="distribution" value="ggx"/>
            <float name="alpha" value="0.15"/>
            <string name="material" value="Au"/>
        </bsdf>
    </shape>
</scene>
