<?xml version="1.0" encoding="utf-8"?>
<!-- Written by make_scaled_rooms.py: the point-lit test room at scale 1000 (all lengths x 1000). -->
<scene version="3.0.0">
    <shape type="rectangle" id="floor">
        <transform name="to_world"><scale value="1010.0"/><rotate x="1" angle="-90"/><translate y="-1000.0"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.6, 0.58, 0.52"/></bsdf>
    </shape>
    <shape type="rectangle" id="ceiling">
        <transform name="to_world"><scale value="1010.0"/><rotate x="1" angle="90"/><translate y="1000.0"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.72, 0.72, 0.68"/></bsdf>
    </shape>
    <shape type="rectangle" id="back">
        <transform name="to_world"><scale value="1010.0"/><translate z="-1000.0"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.72, 0.72, 0.68"/></bsdf>
    </shape>
    <shape type="rectangle" id="left">
        <transform name="to_world"><scale value="1010.0"/><rotate y="1" angle="90"/><translate x="-1000.0"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.65, 0.2, 0.18"/></bsdf>
    </shape>
    <shape type="rectangle" id="right">
        <transform name="to_world"><scale value="1010.0"/><rotate y="1" angle="-90"/><translate x="1000.0"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.2, 0.55, 0.25"/></bsdf>
    </shape>
    <shape type="cube" id="crate">
        <transform name="to_world"><scale x="220.0" y="220.0" z="220.0"/><rotate y="1" angle="20.0"/><translate x="-300.0" y="-780.0" z="-250.0"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.7, 0.45, 0.2"/></bsdf>
    </shape>
    <shape type="sphere" id="ball">
        <point name="center" x="500.0" y="-750.0" z="-100.0"/>
        <float name="radius" value="250.0"/>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.3, 0.45, 0.7"/></bsdf>
    </shape>
    <emitter type="point" id="light">
        <point name="position" x="0.0" y="620.0" z="100.0"/>
        <rgb name="intensity" value="2500000.0, 2500000.0, 2500000.0"/>
    </emitter>
</scene>
