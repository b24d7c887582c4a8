<?xml version="1.0" encoding="utf-8"?>
<!--
    fog-ball: a medium-only scene. A ball of chromatic, forward-scattering fog (radius 1 at the
    origin, bounded by a null sphere that names it as its interior) in vacuum, lit by a point
    light outside it. No other surfaces: E = 0 and R = 0 (no surface, no delta event), so the
    image is D (single scattering) + V (multiple scattering).

    Medium: sigma_t = (0.5, 0.75, 1.0) x scale 2 = (1, 1.5, 2), albedo (0.9, 0.8, 0.7),
    Henyey-Greenstein g = 0.4. Box pixel filter, so Mitsuba samples pixels as vrlcl does.
    Mitsuba:  mitsuba -m scalar_rgb -D res=48 -D spp=1024 fog-ball.xml
-->
<scene version="3.0.0">
    <default name="res" value="48"/>
    <default name="spp" value="64"/>
    <default name="max_depth" value="-1"/>

    <integrator type="volpath">
        <integer name="max_depth" value="$max_depth"/>
    </integrator>

    <medium type="homogeneous" id="fog">
        <rgb name="sigma_t" value="0.5, 0.75, 1.0"/>
        <float name="scale" value="2"/>
        <rgb name="albedo" value="0.9, 0.8, 0.7"/>
        <phase type="hg">
            <float name="g" value="0.4"/>
        </phase>
    </medium>

    <sensor type="perspective">
        <float name="fov" value="40"/>
        <transform name="to_world">
            <lookat origin="0, 0, 4" target="0, 0, 0" up="0, 1, 0"/>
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

    <shape type="sphere" id="ball">
        <float name="radius" value="1"/>
        <bsdf type="null"/>
        <ref name="interior" id="fog"/>
    </shape>

    <emitter type="point">
        <point name="position" x="2" y="2" z="1"/>
        <rgb name="intensity" value="10, 10, 10"/>
    </emitter>
</scene>
