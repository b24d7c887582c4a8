<?xml version="1.0" encoding="utf-8"?>
<!--
    sun-fog: a directional light (irradiance 3 W/m², slanting down) over a diffuse floor, with a
    ball of isotropic fog (radius 0.5, sigma_t 2, albedo 0.85, bounded by a null sphere) and a
    diffuse box that both cast shadows; no medium outside. The light's paths start on a disk
    that covers the scene (its VRLs in the ball); the floor's shadow of the fog is soft from
    multiple scattering. Box pixel filter.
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
            <lookat origin="1.8, 1.6, 2.8" target="-0.1, 0.35, 0" up="0, 1, 0"/>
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

    <emitter type="directional">
        <vector name="direction" value="0.45, -1, -0.3"/>
        <rgb name="irradiance" value="3, 2.9, 2.6"/>
    </emitter>

    <shape type="rectangle" id="floor">
        <transform name="to_world"><scale value="2"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.6, 0.6, 0.55"/>
        </bsdf>
    </shape>

    <shape type="sphere" id="ball">
        <point name="center" x="-0.3" y="0.7" z="0"/>
        <float name="radius" value="0.5"/>
        <bsdf type="null"/>
        <ref name="interior" id="fog"/>
    </shape>

    <shape type="cube" id="box">
        <transform name="to_world"><scale value="0.2"/><translate x="0.6" y="0.2" z="0.5"/></transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.5, 0.3, 0.2"/>
        </bsdf>
    </shape>
</scene>
