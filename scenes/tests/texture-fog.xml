<?xml version="1.0" encoding="utf-8"?>
<!--
    texture-fog: textures on every kind of surface uv. A checkerboard floor (a rectangle, diffuse,
    to_uv scale 11, its edges out of view), a tiled cube (diffuse, textures/tiles.png, sRGB, nearest filtering), a rough
    plastic sphere whose diffuse base is textures/marble.exr (GGX, alpha 0.2; the bitmap's mean
    sets the lobe choice), a rough metal pillar (an open cylinder, twosided, Beckmann, alpha 0.2,
    Fresnel 1) striped by a checkerboard specular_reflectance, and a ball of isotropic fog (radius 0.35,
    sigma_t 2, albedo 0.85, bounded by a null sphere), under a square lamp. The camera sees the
    textured surfaces lit by light sampling and BSDF sampling (D), the fog (D, V) and the VRLs
    that the textured surfaces colour (V at surface ends and the light paths' bounces), and the
    rest (R). Box pixel filter, no medium outside the ball.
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

    <texture type="checkerboard" id="floor_checks">
        <rgb name="color0" value="0.7, 0.65, 0.55"/>
        <rgb name="color1" value="0.2, 0.25, 0.35"/>
        <transform name="to_uv"><scale value="11"/></transform>
    </texture>

    <sensor type="perspective">
        <float name="fov" value="50"/>
        <transform name="to_world">
            <lookat origin="0.4, 1.5, 2.8" target="0, 0.35, 0" up="0, 1, 0"/>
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
        <transform name="to_world"><scale value="3"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="diffuse"><ref name="reflectance" id="floor_checks"/></bsdf>
    </shape>

    <shape type="cube" id="block">
        <transform name="to_world"><scale value="0.25"/><rotate y="1" angle="30"/><translate x="0.55" y="0.25" z="0.15"/></transform>
        <bsdf type="diffuse">
            <texture type="bitmap" name="reflectance">
                <string name="filename" value="textures/tiles.png"/>
                <string name="filter_type" value="nearest"/>
            </texture>
        </bsdf>
    </shape>

    <shape type="sphere" id="marble">
        <point name="center" x="-0.3" y="0.3" z="-0.5"/>
        <float name="radius" value="0.3"/>
        <bsdf type="roughplastic">
            <string name="distribution" value="ggx"/>
            <float name="alpha" value="0.2"/>
            <texture type="bitmap" name="diffuse_reflectance">
                <string name="filename" value="textures/marble.exr"/>
            </texture>
        </bsdf>
    </shape>

    <shape type="cylinder" id="pillar">
        <point name="p0" x="-0.7" y="0" z="0.3"/>
        <point name="p1" x="-0.7" y="0.8" z="0.3"/>
        <float name="radius" value="0.12"/>
        <bsdf type="twosided">
            <bsdf type="roughconductor">
                <float name="alpha" value="0.2"/>
                <texture type="checkerboard" name="specular_reflectance">
                    <rgb name="color0" value="0.9, 0.7, 0.3"/>
                    <rgb name="color1" value="0.3, 0.3, 0.3"/>
                    <transform name="to_uv"><scale x="8" y="4"/></transform>
                </texture>
            </bsdf>
        </bsdf>
    </shape>

    <shape type="rectangle" id="lamp">
        <transform name="to_world"><scale value="0.35"/><rotate x="1" angle="90"/><translate y="1.4"/></transform>
        <emitter type="area">
            <rgb name="radiance" value="10, 9, 8"/>
        </emitter>
    </shape>

    <shape type="sphere" id="ball">
        <point name="center" x="0.2" y="0.4" z="0.6"/>
        <float name="radius" value="0.35"/>
        <bsdf type="null"/>
        <ref name="interior" id="fog"/>
    </shape>
</scene>
