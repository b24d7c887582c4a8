<?xml version="1.0" encoding="utf-8"?>
<!--
    frosted-fog: fog behind frosted glass. A rough glass sphere (roughdielectric, GGX, alpha 0.3,
    bk7 against air) filled with isotropic fog (sigma_t 1.5, albedo 0.9) sits on a diffuse floor
    beside a rough glass slab (a cube, Beckmann, alpha 0.4, no medium), under a wide area lamp out
    of view (wide, so that paths leaving the glass find it by BSDF sampling: light sampling
    cannot see it through a rough interface, in vrlcl's R as in Mitsuba's volpath).
    Every eye chain that meets the glass ends there (a non-delta vertex), so the fog inside is
    reached only through the rough interface: V connects the VRLs inside to the glass surface by
    rough transmission, D samples the lamp from the glass and the floor, R carries the rest (paths
    through the glass, out again). Box pixel filter.
-->
<scene version="3.0.0">
    <default name="res" value="48"/>
    <default name="spp" value="64"/>
    <default name="max_depth" value="-1"/>

    <integrator type="volpath">
        <integer name="max_depth" value="$max_depth"/>
    </integrator>

    <medium type="homogeneous" id="fog">
        <float name="sigma_t" value="1.5"/>
        <float name="albedo" value="0.9"/>
        <phase type="isotropic"/>
    </medium>

    <sensor type="perspective">
        <float name="fov" value="45"/>
        <transform name="to_world">
            <lookat origin="0.2, 1.1, 2.8" target="0, 0.35, 0" up="0, 1, 0"/>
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
        <transform name="to_world"><scale value="1.5"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.6, 0.55, 0.5"/></bsdf>
    </shape>

    <shape type="sphere" id="ball">
        <point name="center" x="-0.25" y="0.4" z="0"/>
        <float name="radius" value="0.4"/>
        <bsdf type="roughdielectric">
            <string name="distribution" value="ggx"/>
            <float name="alpha" value="0.3"/>
        </bsdf>
        <ref name="interior" id="fog"/>
    </shape>

    <shape type="cube" id="slab">
        <transform name="to_world"><scale x="0.25" y="0.3" z="0.06"/><rotate y="1" angle="-30"/><translate x="0.5" y="0.3" z="0.25"/></transform>
        <bsdf type="roughdielectric">
            <float name="alpha" value="0.4"/>
        </bsdf>
    </shape>

    <shape type="rectangle" id="lamp">
        <transform name="to_world"><scale value="0.7"/><rotate x="1" angle="90"/><translate x="0.1" y="1.9" z="-0.2"/></transform>
        <emitter type="area">
            <rgb name="radiance" value="3.2, 2.8, 2.4"/>
        </emitter>
    </shape>
</scene>
