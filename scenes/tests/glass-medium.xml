<?xml version="1.0" encoding="utf-8"?>
<!--
    glass-medium: a dielectric sphere (ior 1.5, radius 0.5) filled with a dense scattering medium
    (sigma_t 4, albedo 0.9, isotropic) resting on a diffuse floor, under a 2 x 2 area light;
    no medium outside. Light reaches the medium only through the glass, so its single scattering
    (v1 in the medium, v2 the light, separated by the refraction) is R's, the floor's caustic
    is R's, the medium's multiple scattering inside the sphere is V's, and the floor's direct
    light and shadow are D's. Box pixel filter, so Mitsuba samples pixels as vrlcl does.
-->
<scene version="3.0.0">
    <default name="res" value="48"/>
    <default name="spp" value="64"/>
    <default name="max_depth" value="-1"/>

    <integrator type="volpath">
        <integer name="max_depth" value="$max_depth"/>
    </integrator>

    <medium type="homogeneous" id="milk">
        <float name="sigma_t" value="4"/>
        <float name="albedo" value="0.9"/>
        <phase type="isotropic"/>
    </medium>

    <sensor type="perspective">
        <float name="fov" value="40"/>
        <transform name="to_world">
            <lookat origin="0, 1.6, 3.2" target="0, 0.35, 0" up="0, 1, 0"/>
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
            <rgb name="reflectance" value="0.7, 0.7, 0.7"/>
        </bsdf>
    </shape>

    <shape type="sphere" id="glass">
        <point name="center" x="0" y="0.5" z="0"/>
        <float name="radius" value="0.5"/>
        <bsdf type="dielectric">
            <float name="int_ior" value="1.5"/>
            <float name="ext_ior" value="1.0"/>
        </bsdf>
        <ref name="interior" id="milk"/>
    </shape>

    <shape type="rectangle" id="light">
        <transform name="to_world"><scale value="1"/><rotate x="1" angle="90"/><translate x="0.6" y="3"/></transform>
        <emitter type="area">
            <rgb name="radiance" value="3, 3, 3"/>
        </emitter>
    </shape>
</scene>
