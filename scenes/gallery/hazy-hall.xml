<?xml version="1.0" encoding="utf-8"?>
<!--
    hazy-hall (gallery): the new user's scene of issue 13. A hall filled with thin haze, a spot
    light high on the left wall aimed at a rough gold sphere (roughconductor, GGX, alpha 0.2,
    Mitsuba's "Au"), a red plastic block (smooth plastic at Mitsuba's defaults: polypropylene)
    and a rough copper pillar (GGX, alpha 0.08, "Cu") on a floor of stone checks (checkerboard,
    1 m squares) before a tiled back wall (bitmap textures/tiles.png, nearest, 6 x 4 repeats),
    and a dim skylight panel in the ceiling. The haze shows the spot's cone; the metals and the
    plastic's coat reflect it and each other. Box pixel filter, so that Mitsuba 3 samples pixels as vrlcl does. The commands
    are in scenes/README.md (an XML comment cannot hold a double hyphen).
-->
<scene version="3.0.0">
    <default name="res" value="256"/>
    <default name="spp" value="256"/>
    <default name="max_depth" value="-1"/>

    <integrator type="volpath">
        <integer name="max_depth" value="$max_depth"/>
    </integrator>

    <medium type="homogeneous" id="haze">
        <float name="sigma_t" value="0.08"/>
        <float name="albedo" value="0.9"/>
        <phase type="hg">
            <float name="g" value="0.3"/>
        </phase>
    </medium>

    <sensor type="perspective">
        <float name="fov" value="50"/>
        <transform name="to_world">
            <lookat origin="0, 1.5, 5.5" target="0, 1.1, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="independent">
            <integer name="sample_count" value="$spp"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="$res"/>
            <integer name="height" value="$res"/>
            <rfilter type="box"/>
        </film>
        <ref id="haze"/>
    </sensor>

    <!-- the hall: x in [-3, 3], y in [0, 4], z in [-3, 6]; the haze fills it -->
    <shape type="cube">
        <transform name="to_world"><scale x="3" y="2" z="4.5"/><translate y="2" z="1.5"/></transform>
        <bsdf type="null"/>
        <ref name="interior" id="haze"/>
    </shape>
    <shape type="rectangle" id="floor">
        <transform name="to_world"><scale x="3" y="4.5"/><rotate x="1" angle="-90"/><translate z="1.5"/></transform>
        <bsdf type="diffuse">
            <texture type="checkerboard" name="reflectance">
                <rgb name="color0" value="0.5, 0.47, 0.42"/>
                <rgb name="color1" value="0.3, 0.28, 0.25"/>
                <transform name="to_uv"><scale x="3" y="4.5"/></transform>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="back">
        <transform name="to_world"><scale x="3" y="2"/><translate y="2" z="-3"/></transform>
        <bsdf type="diffuse">
            <texture type="bitmap" name="reflectance">
                <string name="filename" value="textures/tiles.png"/>
                <string name="filter_type" value="nearest"/>
                <transform name="to_uv"><scale x="6" y="4"/></transform>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="left">
        <transform name="to_world"><scale x="4.5" y="2"/><rotate y="1" angle="90"/><translate x="-3" y="2" z="1.5"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.6, 0.35, 0.3"/></bsdf>
    </shape>
    <shape type="rectangle" id="right">
        <transform name="to_world"><scale x="4.5" y="2"/><rotate y="1" angle="-90"/><translate x="3" y="2" z="1.5"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.3, 0.45, 0.6"/></bsdf>
    </shape>
    <shape type="rectangle" id="ceiling">
        <transform name="to_world"><scale x="3" y="4.5"/><rotate x="1" angle="90"/><translate y="4" z="1.5"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.5, 0.5, 0.5"/></bsdf>
    </shape>
    <shape type="rectangle" id="skylight">
        <transform name="to_world"><scale x="1.5" y="1"/><rotate x="1" angle="90"/><translate y="3.99" z="-0.5"/></transform>
        <emitter type="area"><rgb name="radiance" value="5, 5.5, 6.5"/></emitter>
    </shape>

    <shape type="sphere" id="gold">
        <point name="center" x="0.4" y="0.7" z="-0.6"/>
        <float name="radius" value="0.7"/>
        <bsdf type="roughconductor">
            <string name="distribution" value="ggx"/>
            <float name="alpha" value="0.2"/>
            <string name="material" value="Au"/>
        </bsdf>
    </shape>
    <shape type="cube" id="block">
        <transform name="to_world"><scale x="0.5" y="0.4" z="0.5"/><rotate y="1" angle="30"/><translate x="-1.4" y="0.4" z="0.2"/></transform>
        <bsdf type="plastic">
            <rgb name="diffuse_reflectance" value="0.7, 0.12, 0.08"/>
        </bsdf>
    </shape>
    <shape type="cube" id="pillar">
        <transform name="to_world"><scale x="0.25" y="1.3" z="0.25"/><translate x="1.9" y="1.3" z="-1.6"/></transform>
        <bsdf type="roughconductor">
            <string name="distribution" value="ggx"/>
            <float name="alpha" value="0.08"/>
            <string name="material" value="Cu"/>
        </bsdf>
    </shape>

    <emitter type="spot">
        <float name="cutoff_angle" value="25"/>
        <float name="beam_width" value="18"/>
        <rgb name="intensity" value="600, 520, 400"/>
        <transform name="to_world">
            <lookat origin="-2.6, 3.4, 1.2" target="0.4, 0.7, -0.6" up="0, 1, 0"/>
        </transform>
        <ref id="haze"/>
    </emitter>
</scene>
