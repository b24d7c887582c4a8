<?xml version="1.0" encoding="utf-8"?>
<!--
    tube-fog: analytic cylinders (open tubes, no caps). A thin glowing tube (radius 0.04,
    length 0.9, turned by to_world) is the only light. It lights a ball of isotropic fog
    (radius 0.4, sigma_t 2, albedo 0.85, bounded by a null sphere) on a diffuse floor
    (rectangle), beside a diffuse pillar (p0, p1 and radius) and a short wide ring whose
    normals point inwards (flip_normals), so that only its inner wall, seen over its rim,
    reflects. The camera sees the tube (E), the floor, the pillar, the ring's inside and the fog
    lit by light sampled on the tube (D), the tube's light paths in the fog (V) and the rest
    (R). Box pixel filter, no medium outside the ball.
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
            <lookat origin="0.3, 1.6, 2.7" target="0, 0.3, 0" up="0, 1, 0"/>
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
        <transform name="to_world"><scale value="1.4"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.6, 0.55, 0.5"/></bsdf>
    </shape>

    <shape type="cylinder" id="tube">
        <transform name="to_world"><scale x="0.04" y="0.04" z="0.9"/><rotate y="1" angle="100"/><translate x="-0.45" y="1.15" z="-0.35"/></transform>
        <emitter type="area">
            <rgb name="radiance" value="14, 11, 8"/>
        </emitter>
    </shape>

    <shape type="cylinder" id="pillar">
        <point name="p0" x="0.55" y="0" z="-0.35"/>
        <point name="p1" x="0.55" y="0.8" z="-0.35"/>
        <float name="radius" value="0.16"/>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.7, 0.3, 0.2"/></bsdf>
    </shape>

    <shape type="cylinder" id="ring">
        <point name="p0" x="0.45" y="0" z="0.55"/>
        <point name="p1" x="0.45" y="0.18" z="0.55"/>
        <float name="radius" value="0.28"/>
        <boolean name="flip_normals" value="true"/>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.3, 0.6, 0.7"/></bsdf>
    </shape>

    <shape type="sphere" id="ball">
        <point name="center" x="-0.3" y="0.4" z="0"/>
        <float name="radius" value="0.4"/>
        <bsdf type="null"/>
        <ref name="interior" id="fog"/>
    </shape>
</scene>
