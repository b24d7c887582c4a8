<?xml version="1.0" encoding="utf-8"?>
<!--
    mirror-fog: a ball of isotropic fog (radius 0.5, sigma_t 2, albedo 0.85, bounded by a null
    sphere) next to a perfect mirror wall, on a diffuse floor, lit by an area light; no medium
    outside. The camera sees the fog directly and in the mirror: eye chains with a delta event
    before their eye segments (D and V on them), light reaching the fog via the mirror
    (v1 -> mirror -> light: R's), and the floor's mirror-reflected light (caustic, R's).
    The light is an area light on purpose: light reflected by a mirror from a *point* light can
    be reached from the light side (V) but not by Mitsuba's volpath. Box pixel filter.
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
            <lookat origin="1.6, 1.3, 2.6" target="-0.2, 0.45, 0" up="0, 1, 0"/>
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
        <transform name="to_world"><scale value="2"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.6, 0.6, 0.55"/>
        </bsdf>
    </shape>

    <!-- mirror wall at x = -1, facing +x -->
    <shape type="rectangle" id="mirror">
        <transform name="to_world"><scale x="1" y="1"/><rotate y="1" angle="90"/><translate x="-1" y="1"/></transform>
        <bsdf type="conductor">
            <string name="material" value="none"/>
        </bsdf>
    </shape>

    <shape type="sphere" id="ball">
        <point name="center" x="-0.25" y="0.6" z="0"/>
        <float name="radius" value="0.5"/>
        <bsdf type="null"/>
        <ref name="interior" id="fog"/>
    </shape>

    <shape type="rectangle" id="light">
        <transform name="to_world"><scale value="0.5"/><rotate x="1" angle="90"/><translate x="0.6" y="2.5" z="0.3"/></transform>
        <emitter type="area">
            <rgb name="radiance" value="8, 8, 8"/>
        </emitter>
    </shape>
</scene>
