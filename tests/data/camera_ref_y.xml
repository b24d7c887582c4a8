<?xml version="1.0" encoding="utf-8"?>
<!-- Camera alignment reference, fov_axis y, 40x56 (portrait); see make_camera_reference.py. -->
<scene version="3.0.0">
    <include filename="camera_ref_geometry.xml"/>
    <sensor type="perspective">
        <float name="fov" value="38"/>
        <string name="fov_axis" value="y"/>
        <float name="near_clip" value="0.05"/>
        <transform name="to_world">
            <rotate y="1" angle="170"/>
            <rotate z="1" angle="-8"/>
            <rotate x="1" angle="4"/>
            <translate x="-0.1" y="0.05" z="0.6"/>
        </transform>
        <sampler type="stratified">
            <integer name="sample_count" value="1"/>
            <boolean name="jitter" value="false"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="40"/>
            <integer name="height" value="56"/>
            <rfilter type="box"/>
        </film>
    </sensor>
</scene>
