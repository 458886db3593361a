<?xml version="1.0" encoding="utf-8"?>
<!-- A held-out room for bench_rrf's user-like split (not used to tune any default): a glossy
     rough-plastic floor, diffuse walls and ceiling, two crates placed by instances of one
     shapegroup, a diffuse sphere, one point light. The room is [-1, 1]^3, open towards +z where the
     cameras stand; walls are grown 1 % in their own plane so no pixel-centre ray slips through a seam.
     Boxes (light, camera, target): glossy_room.boxes.json beside this file. -->
<scene version="3.0.0">
    <bsdf type="diffuse" id="white"><rgb name="reflectance" value="0.72, 0.72, 0.68"/></bsdf>
    <shape type="rectangle" id="floor">
        <transform name="to_world"><scale value="1.01"/><rotate x="1" angle="-90"/><translate y="-1"/></transform>
        <bsdf type="roughplastic">
            <float name="alpha" value="0.1"/>
            <rgb name="diffuse_reflectance" value="0.45, 0.42, 0.38"/>
        </bsdf>
    </shape>
    <shape type="rectangle" id="ceiling">
        <transform name="to_world"><scale value="1.01"/><rotate x="1" angle="90"/><translate y="1"/></transform>
        <ref id="white"/>
    </shape>
    <shape type="rectangle" id="back">
        <transform name="to_world"><scale value="1.01"/><translate z="-1"/></transform>
        <ref id="white"/>
    </shape>
    <shape type="rectangle" id="left">
        <transform name="to_world"><scale value="1.01"/><rotate y="1" angle="90"/><translate x="-1"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.2, 0.35, 0.65"/></bsdf>
    </shape>
    <shape type="rectangle" id="right">
        <transform name="to_world"><scale value="1.01"/><rotate y="1" angle="-90"/><translate x="1"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.7, 0.55, 0.2"/></bsdf>
    </shape>
    <shape type="shapegroup" id="crate">
        <shape type="cube" id="crate-box">
            <transform name="to_world"><scale value="0.22"/></transform>
            <bsdf type="diffuse"><rgb name="reflectance" value="0.65, 0.3, 0.25"/></bsdf>
        </shape>
    </shape>
    <shape type="instance" id="crate-a">
        <ref id="crate"/>
        <transform name="to_world"><rotate y="1" angle="25"/><translate x="-0.45" y="-0.78" z="-0.3"/></transform>
    </shape>
    <shape type="instance" id="crate-b">
        <ref id="crate"/>
        <transform name="to_world"><scale x="1" y="1.8" z="1"/><rotate y="1" angle="-15"/><translate x="0.5" y="-0.6" z="-0.5"/></transform>
    </shape>
    <shape type="sphere" id="ball">
        <point name="center" x="0.15" y="-0.75" z="0.25"/>
        <float name="radius" value="0.25"/>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.3, 0.6, 0.35"/></bsdf>
    </shape>
    <emitter type="point" id="light">
        <point name="position" x="0" y="0.6" z="0"/>
        <rgb name="intensity" value="2.5, 2.5, 2.5"/>
    </emitter>
</scene>
