<?xml version="1.0" encoding="utf-8"?>
<!-- Camera alignment reference, fov_axis x, 64x48 (landscape); see make_camera_reference.py. -->
<scene version="3.0.0">
    <include filename="camera_ref_geometry.xml"/>
    <sensor type="perspective">
        <float name="fov" value="45"/>
        <string name="fov_axis" value="x"/>
        <float name="near_clip" value="0.1"/>
        <transform name="to_world">
            <lookat origin="0.05, 0.1, 0.3" target="0, 0, -3" up="0.15, 1, 0"/>
        </transform>
        <sampler type="stratified">
            <integer name="sample_count" value="1"/>
            <boolean name="jitter" value="false"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="64"/>
            <integer name="height" value="48"/>
            <rfilter type="box"/>
        </film>
    </sensor>
</scene>
