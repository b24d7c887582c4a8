<?xml version="1.0" encoding="utf-8"?>
<!--
    no-media: a room without any medium (open at the front), white floor, ceiling and back wall,
    red and green side walls, a mirror sphere, a glass sphere (ior 1.5) and a twosided diffuse
    panel, lit by a 0.6 x 0.6 area light under the ceiling. V is zero here, so E + D + R must
    equal Mitsuba: E (the light, directly and in the mirror and glass), D (direct light at the
    first non-delta hit, through delta chains too), R (indirect light, caustics of the mirror
    and the glass sphere). Box pixel filter, so Mitsuba samples pixels as vrlcl does.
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

    <shape type="sphere" id="mirror">
        <point name="center" x="-0.22" y="-0.34" z="-0.2"/>
        <float name="radius" value="0.16"/>
        <bsdf type="conductor">
            <string name="material" value="none"/>
        </bsdf>
    </shape>

    <shape type="sphere" id="glass">
        <point name="center" x="0.2" y="-0.34" z="0.05"/>
        <float name="radius" value="0.16"/>
        <bsdf type="dielectric">
            <float name="int_ior" value="1.5"/>
            <float name="ext_ior" value="1.0"/>
        </bsdf>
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
