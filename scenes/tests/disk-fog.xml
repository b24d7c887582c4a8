<?xml version="1.0" encoding="utf-8"?>
<!--
    disk-fog: analytic disks. An elliptical disk lamp (0.3 x 0.15, tilted 20 degrees) lights a
    ball of isotropic fog (radius 0.45, sigma_t 2, albedo 0.85, bounded by a null sphere) on an
    elliptical diffuse disk floor (1.3 x 1.0, its normal turned down by to_world and back up by
    flip_normals), beside an upright rough gold disk (GGX, alpha 0.25) that mirrors the ball.
    A second, small lamp disk faces up from the floor into the fog. The camera sees the lamps'
    fronts (E), the floor, the metal and the fog lit by light sampled on the disks (D), the
    lamps' light paths in the fog (V) and the rest (R). Box pixel filter, no medium outside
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

    <shape type="disk" id="floor">
        <transform name="to_world"><scale x="1.3" y="1.0"/><rotate x="1" angle="90"/></transform>
        <boolean name="flip_normals" value="true"/>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.6, 0.55, 0.5"/></bsdf>
    </shape>

    <shape type="disk" id="lamp">
        <transform name="to_world"><scale x="0.3" y="0.15"/><rotate x="1" angle="110"/><translate x="0.2" y="1.35" z="-0.2"/></transform>
        <emitter type="area">
            <rgb name="radiance" value="12, 10, 8"/>
        </emitter>
    </shape>

    <shape type="disk" id="glow">
        <transform name="to_world"><scale value="0.08"/><rotate x="1" angle="-90"/><translate x="-0.65" y="0.002" z="0.35"/></transform>
        <emitter type="area">
            <rgb name="radiance" value="2, 6, 12"/>
        </emitter>
    </shape>

    <shape type="disk" id="mirror">
        <transform name="to_world"><scale value="0.35"/><rotate y="1" angle="-25"/><translate x="0.55" y="0.38" z="-0.55"/></transform>
        <bsdf type="roughconductor">
            <string name="distribution" value="ggx"/>
            <float name="alpha" value="0.25"/>
            <string name="material" value="Au"/>
        </bsdf>
    </shape>

    <shape type="sphere" id="ball">
        <point name="center" x="-0.25" y="0.45" z="0"/>
        <float name="radius" value="0.45"/>
        <bsdf type="null"/>
        <ref name="interior" id="fog"/>
    </shape>
</scene>
