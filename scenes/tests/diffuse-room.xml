<?xml version="1.0" encoding="utf-8"?>
<!--
    diffuse-room: no-media.xml without its mirror and glass spheres: only diffuse surfaces (no
    delta event, no medium), so every path has the same vertex count in vrlcl's E/D/R split and
    in Mitsuba, which makes it the scene for checking max_depth (Mitsuba's depth counting):
    max_depth 1 = the light only, 2 = direct light, 3 = one indirect bounce.
    Box pixel filter, so Mitsuba samples pixels as vrlcl does.
-->
<scene version="3.0.0">
    <default name="res" value="48"/>
    <default name="spp" value="64"/>
    <default name="max_depth" value="-1"/>

    <integrator type="volpath">
        <integer name="max_depth" value="$max_depth"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="40"/>
        <transform name="to_world">
            <lookat origin="0, 0, 1.9" target="0, -0.02, 0" up="0, 1, 0"/>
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

    <bsdf type="diffuse" id="white">
        <rgb name="reflectance" value="0.75, 0.75, 0.7"/>
    </bsdf>
    <bsdf type="diffuse" id="red">
        <rgb name="reflectance" value="0.65, 0.1, 0.07"/>
    </bsdf>
    <bsdf type="diffuse" id="green">
        <rgb name="reflectance" value="0.15, 0.5, 0.1"/>
    </bsdf>

    <shape type="rectangle" id="floor">
        <transform name="to_world"><scale value="0.5"/><rotate x="1" angle="-90"/><translate y="-0.5"/></transform>
        <ref id="white"/>
    </shape>
    <shape type="rectangle" id="ceiling">
        <transform name="to_world"><scale value="0.5"/><rotate x="1" angle="90"/><translate y="0.5"/></transform>
        <ref id="white"/>
    </shape>
    <shape type="rectangle" id="back">
        <transform name="to_world"><scale value="0.5"/><translate z="-0.5"/></transform>
        <ref id="white"/>
    </shape>
    <shape type="rectangle" id="left">
        <transform name="to_world"><scale value="0.5"/><rotate y="1" angle="90"/><translate x="-0.5"/></transform>
        <ref id="red"/>
    </shape>
    <shape type="rectangle" id="right">
        <transform name="to_world"><scale value="0.5"/><rotate y="1" angle="-90"/><translate x="0.5"/></transform>
        <ref id="green"/>
    </shape>

    <shape type="rectangle" id="light">
        <transform name="to_world"><scale value="0.3"/><rotate x="1" angle="90"/><translate y="0.499"/></transform>
        <emitter type="area">
            <rgb name="radiance" value="5, 5, 5"/>
        </emitter>
    </shape>

    <!-- a thin twosided diffuse panel standing at the back right, turned towards the camera -->
    <shape type="rectangle" id="panel">
        <transform name="to_world">
            <scale x="0.12" y="0.2"/>
            <rotate y="1" angle="-35"/>
            <translate x="0.25" y="-0.3" z="-0.32"/>
        </transform>
        <bsdf type="twosided">
            <bsdf type="diffuse">
                <rgb name="reflectance" value="0.3, 0.4, 0.7"/>
            </bsdf>
        </bsdf>
    </shape>
</scene>
