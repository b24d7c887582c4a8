<?xml version="1.0" encoding="utf-8"?>
<!--
    gloss-fog: smooth plastic (Mitsuba's plastic: a delta coat over a diffuse base). The fog ball
    and lights of plastic-fog (radius 0.45, sigma_t 2, albedo 0.85, null boundary; a large light
    above and a small lamp behind the ball) over a smooth plastic floor at Mitsuba's defaults but
    for its colour, which mirrors the ball and the lamp by its Fresnel term; a smooth plastic
    block with a higher index, nonlinear colours, a tinted specular_reflectance and the tiles of
    textures/tiles.png as its base; a twosided smooth plastic back wall. The camera sees the fog
    directly and in the coat's mirror images (eye chains through the specular lobe: E, D, V), the
    diffuse bases (D, V at the surface ends after the lobe choice) and the light the coats and
    bases pass on (R). Box pixel filter, no medium outside the ball.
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
        <float name="fov" value="45"/>
        <transform name="to_world">
            <lookat origin="1.5, 1.2, 2.6" target="-0.1, 0.45, 0" up="0, 1, 0"/>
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

    <shape type="rectangle" id="floor">
        <transform name="to_world"><scale value="2"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="plastic">
            <rgb name="diffuse_reflectance" value="0.2, 0.35, 0.6"/>
        </bsdf>
    </shape>

    <shape type="cube" id="block">
        <transform name="to_world"><scale x="0.25" y="0.3" z="0.25"/><rotate y="1" angle="25"/><translate x="0.55" y="0.3" z="-0.3"/></transform>
        <bsdf type="plastic">
            <float name="int_ior" value="1.7"/>
            <boolean name="nonlinear" value="true"/>
            <texture type="bitmap" name="diffuse_reflectance">
                <string name="filename" value="textures/tiles.png"/>
            </texture>
            <rgb name="specular_reflectance" value="0.9, 0.85, 0.7"/>
        </bsdf>
    </shape>

    <!-- back wall at z = -1, facing +z -->
    <shape type="rectangle" id="back">
        <transform name="to_world"><scale x="2" y="1"/><translate y="1" z="-1"/></transform>
        <bsdf type="twosided">
            <bsdf type="plastic">
                <rgb name="diffuse_reflectance" value="0.6, 0.6, 0.55"/>
            </bsdf>
        </bsdf>
    </shape>

    <shape type="sphere" id="ball">
        <point name="center" x="-0.3" y="0.5" z="0.1"/>
        <float name="radius" value="0.45"/>
        <bsdf type="null"/>
        <ref name="interior" id="fog"/>
    </shape>

    <shape type="rectangle" id="light">
        <transform name="to_world"><scale value="0.5"/><rotate x="1" angle="90"/><translate x="0.6" y="2.5" z="0.3"/></transform>
        <emitter type="area">
            <rgb name="radiance" value="8, 8, 8"/>
        </emitter>
    </shape>

    <shape type="rectangle" id="lamp">
        <transform name="to_world"><scale value="0.3"/><rotate x="1" angle="90"/><translate x="-0.3" y="1.5" z="-0.7"/></transform>
        <emitter type="area">
            <rgb name="radiance" value="6, 5, 4"/>
        </emitter>
    </shape>
</scene>
