<?xml version="1.0" encoding="utf-8"?>
<!--
    sunlit-fog (gallery): late sun through a bank of fog. A directional light (Mitsuba 3's
    directional, slanting low from the left) crosses a slab of isotropic fog (a null cube) that
    lies over a diffuse ground; inside it stand a rough copper sphere (roughconductor, GGX,
    alpha 0.15, "Cu"), a rough gold cube (Beckmann, alpha 0.3, "Au") and a polished silver sphere
    (smooth conductor, "Ag"). The fog shows the shafts that the objects' shadows cut in the
    sunlight. Box pixel filter.
-->
<scene version="3.0.0">
    <default name="res" value="256"/>
    <default name="spp" value="256"/>
    <default name="max_depth" value="-1"/>

    <integrator type="volpath">
        <integer name="max_depth" value="$max_depth"/>
    </integrator>

    <medium type="homogeneous" id="fog">
        <float name="sigma_t" value="0.12"/>
        <float name="albedo" value="0.95"/>
        <phase type="isotropic"/>
    </medium>

    <sensor type="perspective">
        <float name="fov" value="45"/>
        <transform name="to_world">
            <lookat origin="0, 1.2, 6" target="0, 0.6, 0" up="0, 1, 0"/>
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

    <shape type="rectangle" id="ground">
        <transform name="to_world"><scale value="8"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.45, 0.4, 0.33"/></bsdf>
    </shape>

    <!-- the fog bank: x in [-4, 4], y in [0.001, 4], z in [-3, 4] -->
    <shape type="cube">
        <transform name="to_world"><scale x="4" y="2" z="3.5"/><translate y="2.001" z="0.5"/></transform>
        <bsdf type="null"/>
        <ref name="interior" id="fog"/>
    </shape>

    <shape type="sphere" id="copper">
        <point name="center" x="-0.9" y="0.6" z="0"/>
        <float name="radius" value="0.6"/>
        <bsdf type="roughconductor">
            <string name="distribution" value="ggx"/>
            <float name="alpha" value="0.15"/>
            <string name="material" value="Cu"/>
        </bsdf>
        <ref name="exterior" id="fog"/>
    </shape>
    <shape type="cube" id="gold">
        <transform name="to_world"><scale value="0.4"/><rotate y="1" angle="35"/><translate x="0.5" y="0.4" z="-0.9"/></transform>
        <bsdf type="roughconductor">
            <float name="alpha" value="0.3"/>
            <string name="material" value="Au"/>
        </bsdf>
        <ref name="exterior" id="fog"/>
    </shape>
    <shape type="sphere" id="silver">
        <point name="center" x="0.9" y="0.35" z="0.7"/>
        <float name="radius" value="0.35"/>
        <bsdf type="conductor"><string name="material" value="Ag"/></bsdf>
        <ref name="exterior" id="fog"/>
    </shape>

    <emitter type="directional">
        <vector name="direction" value="1, -0.45, -0.35"/>
        <rgb name="irradiance" value="6, 5, 3.6"/>
    </emitter>
</scene>
