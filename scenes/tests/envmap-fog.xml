<?xml version="1.0" encoding="utf-8"?>
<!--
    envmap-fog: a fog ball under an image sky. The environment map textures/sunset.exr (64 x 32:
    a blue-to-warm gradient, a dark ground below the horizon and a small bright sun; written by
    tests/data/make_envmap_images.py), turned by to_world and scaled, is the only light. It
    lights a ball of isotropic fog (radius 0.45, sigma_t 2, albedo 0.85, bounded by a null
    sphere) on a finite diffuse floor, beside a rough plastic sphere (GGX, alpha 0.15) and a
    diffuse box. The camera sees the map around the floor (E, its bilinear interpolation), the
    map lighting the floor, the plastic and the fog (D: light sampling by the image and BSDF
    sampling under MIS at surfaces), the map's light paths entering the fog (V) and the rest
    (R: the map reached from later vertices under MIS). Box pixel filter, no medium outside
    the ball.
-->
<scene version="3.0.0">
    <default name="res" value="48"/>
    <default name="spp" value="64"/>
    <default name="max_depth" value="-1"/>

    <integrator type="volpath">
        <integer name="max_depth" value="$max_depth"/>
    </integrator>

    <medium type="homogeneous" id="fog">
        <float name="sigma_t" value="2"/>
        <float name="albedo" value="0.85"/>
        <phase type="isotropic"/>
    </medium>

    <sensor type="perspective">
        <float name="fov" value="50"/>
        <transform name="to_world">
            <lookat origin="1.6, 1.0, 2.6" target="-0.1, 0.35, 0" up="0, 1, 0"/>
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
        <float name="scale" value="1.5"/>
        <transform name="to_world"><rotate y="1" angle="-60"/></transform>
    </emitter>

    <shape type="rectangle" id="floor">
        <transform name="to_world"><scale value="1.3"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.6, 0.55, 0.5"/></bsdf>
    </shape>

    <shape type="sphere" id="plastic">
        <point name="center" x="0.55" y="0.3" z="-0.45"/>
        <float name="radius" value="0.3"/>
        <bsdf type="roughplastic">
            <string name="distribution" value="ggx"/>
            <float name="alpha" value="0.15"/>
            <rgb name="diffuse_reflectance" value="0.2, 0.35, 0.6"/>
        </bsdf>
    </shape>

    <shape type="cube" id="box">
        <transform name="to_world"><scale x="0.2" y="0.25" z="0.2"/><rotate y="1" angle="20"/><translate x="0.6" y="0.25" z="0.5"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.7, 0.3, 0.2"/></bsdf>
    </shape>

    <shape type="sphere" id="ball">
        <point name="center" x="-0.35" y="0.45" z="0"/>
        <float name="radius" value="0.45"/>
        <bsdf type="null"/>
        <ref name="interior" id="fog"/>
    </shape>
</scene>
