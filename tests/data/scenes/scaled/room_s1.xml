<?xml version="1.0" encoding="utf-8"?>
<!-- Written by make_scaled_rooms.py: the point-lit test room at scale 1 (all lengths x 1). -->
<scene version="3.0.0">
    <shape type="rectangle" id="floor">
        <transform name="to_world"><scale value="1.01"/><rotate x="1" angle="-90"/><translate y="-1.0"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.6, 0.58, 0.52"/></bsdf>
    </shape>
    <shape type="rectangle" id="ceiling">
        <transform name="to_world"><scale value="1.01"/><rotate x="1" angle="90"/><translate y="1.0"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.72, 0.72, 0.68"/></bsdf>
    </shape>
    <shape type="rectangle" id="back">
        <transform name="to_world"><scale value="1.01"/><translate z="-1.0"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.72, 0.72, 0.68"/></bsdf>
    </shape>
    <shape type="rectangle" id="left">
        <transform name="to_world"><scale value="1.01"/><rotate y="1" angle="90"/><translate x="-1.0"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.65, 0.2, 0.18"/></bsdf>
    </shape>
    <shape type="rectangle" id="right">
        <transform name="to_world"><scale value="1.01"/><rotate y="1" angle="-90"/><translate x="1.0"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.2, 0.55, 0.25"/></bsdf>
    </shape>
    <shape type="cube" id="crate">
        <transform name="to_world"><scale x="0.22" y="0.22" z="0.22"/><rotate y="1" angle="20.0"/><translate x="-0.3" y="-0.78" z="-0.25"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.7, 0.45, 0.2"/></bsdf>
    </shape>
    <shape type="sphere" id="ball">
        <point name="center" x="0.5" y="-0.75" z="-0.1"/>
        <float name="radius" value="0.25"/>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.3, 0.45, 0.7"/></bsdf>
    </shape>
    <emitter type="point" id="light">
        <point name="position" x="0.0" y="0.62" z="0.1"/>
        <rgb name="intensity" value="2.5, 2.5, 2.5"/>
    </emitter>
</scene>
