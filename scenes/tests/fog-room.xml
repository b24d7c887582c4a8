<?xml version="1.0" encoding="utf-8"?>
<!--
    fog-room: a closed unit room [-0.5, 0.5]^3 filled with a homogeneous isotropic fog
    (sigma_t 1, albedo 0.8), white/red/green diffuse walls facing inwards (the fog is their
    exterior), a diffuse box and a diffuse sphere, and a 0.5 x 0.5 area light under the ceiling
    facing down. The camera sits inside the fog near the front wall. Every term is non-zero:
    E (the light), D (single scattering, direct surface light), V (medium-medium and
    medium-surface), R (surface-surface and longer paths that leave v1 towards a surface).
    Box pixel filter, so Mitsuba samples pixels as vrlcl does.
-->
<scene version="3.0.0">
    <default name="res" value="48"/>
    <default name="spp" value="64"/>
    <default name="max_depth" value="-1"/>

    <integrator type="volpath">
        <integer name="max_depth" value="$max_depth"/>
    </integrator>

    <medium type="homogeneous" id="fog">
        <float name="sigma_t" value="1.0"/>
        <float name="albedo" value="0.8"/>
        <phase type="isotropic"/>
    </medium>

    <sensor type="perspective">
        <float name="fov" value="60"/>
        <transform name="to_world">
            <lookat origin="0, 0, 0.45" target="0, -0.05, -0.5" up="0, 1, 0"/>
        </transform>
        <ref id="fog"/>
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
        <ref name="exterior" id="fog"/>
    </shape>
    <shape type="rectangle" id="ceiling">
        <transform name="to_world"><scale value="0.5"/><rotate x="1" angle="90"/><translate y="0.5"/></transform>
        <ref id="white"/>
        <ref name="exterior" id="fog"/>
    </shape>
    <shape type="rectangle" id="back">
        <transform name="to_world"><scale value="0.5"/><translate z="-0.5"/></transform>
        <ref id="white"/>
        <ref name="exterior" id="fog"/>
    </shape>
    <shape type="rectangle" id="front">
        <transform name="to_world"><scale value="0.5"/><rotate y="1" angle="180"/><translate z="0.5"/></transform>
        <ref id="white"/>
        <ref name="exterior" id="fog"/>
    </shape>
    <shape type="rectangle" id="left">
        <transform name="to_world"><scale value="0.5"/><rotate y="1" angle="90"/><translate x="-0.5"/></transform>
        <ref id="red"/>
        <ref name="exterior" id="fog"/>
    </shape>
    <shape type="rectangle" id="right">
        <transform name="to_world"><scale value="0.5"/><rotate y="1" angle="-90"/><translate x="0.5"/></transform>
        <ref id="green"/>
        <ref name="exterior" id="fog"/>
    </shape>

    <shape type="rectangle" id="light">
        <transform name="to_world"><scale value="0.25"/><rotate x="1" angle="90"/><translate y="0.499"/></transform>
        <emitter type="area">
            <rgb name="radiance" value="6, 6, 6"/>
        </emitter>
        <ref name="interior" id="fog"/>
        <ref name="exterior" id="fog"/>
    </shape>

    <shape type="sphere" id="sphere">
        <point name="center" x="-0.2" y="-0.32" z="-0.2"/>
        <float name="radius" value="0.18"/>
        <ref id="white"/>
        <ref name="exterior" id="fog"/>
    </shape>

    <shape type="cube" id="box">
        <transform name="to_world">
            <scale x="0.12" y="0.22" z="0.12"/>
            <rotate y="1" angle="-25"/>
            <translate x="0.2" y="-0.28" z="-0.15"/>
        </transform>
        <ref id="white"/>
        <ref name="exterior" id="fog"/>
    </shape>
</scene>
