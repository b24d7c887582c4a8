<?xml version="1.0" encoding="utf-8"?>
<!--
    rough-fog: mirror-fog with rough metals (roughconductor). A ball of isotropic fog (radius 0.5,
    sigma_t 2, albedo 0.85, bounded by a null sphere) stands on a floor of rough gold (GGX,
    alpha 0.2, Mitsuba's named material "Au"), beside a wall of roughconductor at Mitsuba's
    defaults (Beckmann, alpha 0.1, material "none": Fresnel 1), before a diffuse back wall with a
    strip of rough copper-like metal (GGX, alpha 0.15, explicit eta and k, sampled by its full
    microfacet distribution: sample_visible false). Two area lights: a large one high above, and
    a small lamp behind the ball whose glossy reflection in the floor the camera sees (where D's
    BSDF sampling matters). Box pixel filter, no medium outside the ball. The camera sees the fog directly and in the rough metals (eye chains that
    end on a glossy surface: V's medium-to-surface term and D's light sampling with BSDF
    sampling under MIS), light reaching the fog and the back wall via the metals (R's).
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
        <bsdf type="roughconductor">
            <string name="distribution" value="ggx"/>
            <float name="alpha" value="0.2"/>
            <string name="material" value="Au"/>
        </bsdf>
    </shape>

    <!-- rough mirror wall at x = -1, facing +x: every parameter at Mitsuba's default -->
    <shape type="rectangle" id="wall">
        <transform name="to_world"><scale x="1" y="1"/><rotate y="1" angle="90"/><translate x="-1" y="1"/></transform>
        <bsdf type="roughconductor"/>
    </shape>

    <!-- diffuse back wall at z = -1, facing +z, with a rough copper-like strip before it -->
    <shape type="rectangle" id="back">
        <transform name="to_world"><scale x="2" y="1"/><translate y="1" z="-1"/></transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.5, 0.55, 0.6"/>
        </bsdf>
    </shape>
    <shape type="rectangle" id="strip">
        <transform name="to_world"><scale x="1" y="0.2"/><translate x="0.4" y="0.5" z="-0.98"/></transform>
        <bsdf type="roughconductor">
            <string name="distribution" value="ggx"/>
            <float name="alpha" value="0.15"/>
            <rgb name="eta" value="0.27, 0.68, 1.3"/>
            <rgb name="k" value="3.6, 2.6, 2.3"/>
            <boolean name="sample_visible" value="false"/>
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

    <shape type="rectangle" id="lamp">
        <transform name="to_world"><scale value="0.3"/><rotate x="1" angle="90"/><translate x="-0.2" y="1.6" z="-0.6"/></transform>
        <emitter type="area">
            <rgb name="radiance" value="6, 5, 4"/>
        </emitter>
    </shape>
</scene>
