<?xml version="1.0" encoding="utf-8"?>
<!--
    spot-fog: a spot light (Mitsuba 3's `spot`: cutoff 30°, beam 20°, intensity 15) inside a box
    of isotropic fog (σt 1.2, albedo 0.8, bounded by a null cube over y in [0.02, 1.2]), aimed
    down and to the right at a diffuse floor (reflectance 0.6) just below the fog; vacuum
    outside, camera outside the fog. The visible cone of scattered light and its footprint on the
    floor test the spot's falloff in every term: D (single scattering and the lit floor, through
    the spot's NEE), V (VRLs start from the spot's cone) and R (the floor's bounce back into the
    fog). The spot names the fog it sits in (Mitsuba's nested medium). Box pixel filter.

    Mitsuba:  mitsuba -D res=48 -D spp=1024 spot-fog.xml
-->
<scene version="3.0.0">
    <default name="res" value="48"/>
    <default name="spp" value="64"/>
    <default name="max_depth" value="-1"/>

    <integrator type="volpath">
        <integer name="max_depth" value="$max_depth"/>
    </integrator>

    <medium type="homogeneous" id="fog">
        <float name="sigma_t" value="1.2"/>
        <float name="albedo" value="0.8"/>
        <phase type="isotropic"/>
    </medium>

    <sensor type="perspective">
        <float name="fov" value="45"/>
        <transform name="to_world">
            <lookat origin="0, 0.8, 3.2" target="0, 0.45, 0" up="0, 1, 0"/>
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
        <transform name="to_world">
            <rotate x="1" angle="-90"/>
            <scale value="2"/>
        </transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.6, 0.6, 0.6"/>
        </bsdf>
    </shape>

    <shape type="cube" id="fog-box">
        <transform name="to_world">
            <scale x="1" y="0.59" z="1"/>
            <translate x="0" y="0.61" z="0"/>
        </transform>
        <bsdf type="null"/>
        <ref name="interior" id="fog"/>
    </shape>

    <emitter type="spot">
        <float name="cutoff_angle" value="30"/>
        <float name="beam_width" value="20"/>
        <rgb name="intensity" value="15, 15, 15"/>
        <transform name="to_world">
            <lookat origin="-0.4, 1.0, 0" target="0.3, 0, 0" up="0, 0, 1"/>
        </transform>
        <ref id="fog"/>
    </emitter>
</scene>
