<?xml version="1.0" encoding="utf-8"?>
<!--
    metal-glass-fog: mirror-fog with its mirror wall made of gold (conductor, Mitsuba's named
    material "Au": its spectral eta and k reduced to RGB), a copper-tinted conductor given by
    explicit eta and k on the floor's far edge, and a pane of thin glass (thindielectric, ior
    1.5) between the camera and the fog ball. The camera sees the fog through the pane (a
    reflection or a straight transmission: eye chains with a delta event before their eye
    segments), and in the gold wall; the pane and the gold shadow and reflect the light
    (caustics, R's). Area light, box pixel filter, no medium outside the ball.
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
            <lookat origin="1.6, 1.3, 2.6" target="-0.2, 0.45, 0" up="0, 1, 0"/>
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
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.6, 0.6, 0.55"/>
        </bsdf>
    </shape>

    <!-- gold wall at x = -1, facing +x -->
    <shape type="rectangle" id="gold">
        <transform name="to_world"><scale x="1" y="1"/><rotate y="1" angle="90"/><translate x="-1" y="1"/></transform>
        <bsdf type="conductor">
            <string name="material" value="Au"/>
        </bsdf>
    </shape>

    <!-- a low copper-like strip standing at the back edge of the floor, facing +z -->
    <shape type="rectangle" id="strip">
        <transform name="to_world"><scale x="1" y="0.15"/><translate y="0.15" z="-1"/></transform>
        <bsdf type="conductor">
            <rgb name="eta" value="0.27, 0.68, 1.3"/>
            <rgb name="k" value="3.6, 2.6, 2.3"/>
            <rgb name="specular_reflectance" value="0.9, 0.8, 0.7"/>
        </bsdf>
    </shape>

    <!-- thin glass pane between the camera and the ball, turned towards the camera -->
    <shape type="rectangle" id="pane">
        <transform name="to_world"><scale x="0.35" y="0.45"/><rotate y="1" angle="32"/><translate x="0.55" y="0.6" z="1.1"/></transform>
        <bsdf type="thindielectric">
            <float name="int_ior" value="1.5"/>
        </bsdf>
    </shape>

    <shape type="sphere" id="ball">
        <point name="center" x="-0.25" y="0.6" z="0"/>
        <float name="radius" value="0.5"/>
        <bsdf type="null"/>
        <ref name="interior" id="fog"/>
    </shape>

    <shape type="rectangle" id="light">
        <transform name="to_world"><scale value="0.5"/><rotate x="1" angle="90"/><translate x="0.6" y="2.5" z="0.3"/></transform>
        <emitter type="area">
            <rgb name="radiance" value="8, 8, 8"/>
        </emitter>
    </shape>
</scene>
