<?xml version="1.0" encoding="utf-8"?>
<!--
    sky-fog: a fog ball under a constant sky. A uniform environment (constant, bluish radiance)
    and a small warm area lamp light a ball of isotropic fog (radius 0.45, sigma_t 2,
    albedo 0.85, bounded by a null sphere) standing on a finite diffuse floor, beside a rough
    gold sphere (roughconductor, GGX, alpha 0.2, "Au") and a diffuse box. The camera sees the
    sky around and below the floor's edge (E), the sky lighting the floor, the metal and the fog
    (D: light sampling of the sky and BSDF sampling under MIS at surfaces, the sky's uniform
    directions in the fog), the sky's light paths entering the fog (V) and the rest (R: sky
    reached from later vertices under MIS). Box pixel filter, no medium outside the ball.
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
            <lookat origin="1.6, 1.1, 2.6" target="-0.1, 0.35, 0" up="0, 1, 0"/>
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

    <emitter type="constant">
        <rgb name="radiance" value="0.5, 0.6, 0.8"/>
    </emitter>

    <shape type="rectangle" id="floor">
        <transform name="to_world"><scale value="1.3"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.6, 0.55, 0.5"/></bsdf>
    </shape>

    <shape type="sphere" id="gold">
        <point name="center" x="0.55" y="0.3" z="-0.45"/>
        <float name="radius" value="0.3"/>
        <bsdf type="roughconductor">
            <string name="distribution" value="ggx"/>
            <float name="alpha" value="0.2"/>
            <string name="material" value="Au"/>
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

    <shape type="rectangle" id="lamp">
        <transform name="to_world"><scale value="0.2"/><rotate x="1" angle="90"/><translate x="-0.1" y="1.4" z="-0.5"/></transform>
        <emitter type="area">
            <rgb name="radiance" value="10, 8, 6"/>
        </emitter>
    </shape>
</scene>
