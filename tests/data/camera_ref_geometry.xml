<?xml version="1.0" encoding="utf-8"?>
<!-- Geometry shared by camera_ref_x.xml and camera_ref_y.xml (see make_camera_reference.py):
     asymmetric, so a flipped, rolled or shifted camera changes the image. -->
<scene version="3.0.0">
    <!-- tilted background plane: a depth gradient in every pixel -->
    <shape type="rectangle">
        <transform name="to_world">
            <scale value="1.9"/>
            <rotate x="1" angle="25"/>
            <rotate y="1" angle="-15"/>
            <translate x="0.1" y="-0.2" z="-4.5"/>
        </transform>
    </shape>
    <!-- small rotated card, upper left -->
    <shape type="rectangle">
        <transform name="to_world">
            <scale x="0.35" y="0.2"/>
            <rotate z="1" angle="30"/>
            <rotate x="1" angle="15"/>
            <translate x="-0.9" y="0.55" z="-2.5"/>
        </transform>
    </shape>
    <!-- big sphere, lower right -->
    <shape type="sphere">
        <point name="center" x="0.7" y="-0.35" z="-2.2"/>
        <float name="radius" value="0.35"/>
    </shape>
    <!-- small sphere, lower left, near -->
    <shape type="sphere">
        <transform name="to_world">
            <scale value="0.15"/>
            <translate x="-0.45" y="-0.4" z="-1.5"/>
        </transform>
    </shape>
    <!-- rotated cube, upper right -->
    <shape type="cube">
        <transform name="to_world">
            <scale value="0.22"/>
            <rotate x="0.6" y="0.8" z="0" angle="40"/>
            <translate x="0.5" y="0.55" z="-3.0"/>
        </transform>
    </shape>
</scene>
