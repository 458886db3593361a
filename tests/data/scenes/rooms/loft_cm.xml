<?xml version="1.0" encoding="utf-8"?>
<!-- A second held-out room (not used to tune any default): a closed room in centimetres, far from
     the origin (x 200-700, y 0-280, z -300-300), with the cameras inside it. A textured rough-plastic
     floor (tiled checker bitmap), diffuse walls and ceiling, three chairs placed by instances of one
     two-shape shapegroup, a PLY wedge of rough aluminium, a principled sphere, one point light
     (intensity in cm^2 units). Walls are grown 1 % in their own plane (their overhangs lie outside
     the room, where no camera is). Boxes (light, camera, target): loft_cm.boxes.json beside this file. -->
<scene version="3.0.0">
    <bsdf type="diffuse" id="plaster"><rgb name="reflectance" value="0.75, 0.73, 0.7"/></bsdf>
    <shape type="rectangle" id="floor">
        <transform name="to_world"><scale x="252.5" y="303"/><rotate x="1" angle="-90"/><translate x="450"/></transform>
        <bsdf type="roughplastic">
            <float name="alpha" value="0.15"/>
            <texture type="bitmap" name="diffuse_reflectance">
                <string name="filename" value="../textures/checker.png"/>
                <transform name="to_uv"><scale x="3" y="3"/></transform>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="ceiling">
        <transform name="to_world"><scale x="252.5" y="303"/><rotate x="1" angle="90"/><translate x="450" y="280"/></transform>
        <ref id="plaster"/>
    </shape>
    <shape type="rectangle" id="back">
        <transform name="to_world"><scale x="252.5" y="141.4"/><translate x="450" y="140" z="-300"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.25, 0.45, 0.4"/></bsdf>
    </shape>
    <shape type="rectangle" id="front">
        <transform name="to_world"><scale x="252.5" y="141.4"/><rotate y="1" angle="180"/><translate x="450" y="140" z="300"/></transform>
        <ref id="plaster"/>
    </shape>
    <shape type="rectangle" id="left">
        <transform name="to_world"><scale x="303" y="141.4"/><rotate y="1" angle="90"/><translate x="200" y="140"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.7, 0.35, 0.25"/></bsdf>
    </shape>
    <shape type="rectangle" id="right">
        <transform name="to_world"><scale x="303" y="141.4"/><rotate y="1" angle="-90"/><translate x="700" y="140"/></transform>
        <ref id="plaster"/>
    </shape>
    <shape type="shapegroup" id="chair">
        <shape type="cube" id="seat">
            <transform name="to_world"><scale x="24" y="4" z="24"/><translate y="46"/></transform>
            <bsdf type="diffuse"><rgb name="reflectance" value="0.55, 0.4, 0.2"/></bsdf>
        </shape>
        <shape type="cylinder" id="leg">
            <float name="radius" value="4"/>
            <point name="p0" x="0" y="0" z="0"/>
            <point name="p1" x="0" y="42" z="0"/>
            <bsdf type="roughconductor"><string name="material" value="Cr"/><float name="alpha" value="0.3"/></bsdf>
        </shape>
    </shape>
    <shape type="instance" id="chair-a">
        <ref id="chair"/>
        <transform name="to_world"><rotate y="1" angle="20"/><translate x="390" z="-90"/></transform>
    </shape>
    <shape type="instance" id="chair-b">
        <ref id="chair"/>
        <transform name="to_world"><rotate y="1" angle="-35"/><translate x="530" z="-50"/></transform>
    </shape>
    <shape type="instance" id="chair-c">
        <ref id="chair"/>
        <transform name="to_world"><scale value="1.2"/><rotate y="1" angle="75"/><translate x="470" z="-200"/></transform>
    </shape>
    <shape type="ply" id="wedge">
        <string name="filename" value="../meshes/wedge.ply"/>
        <transform name="to_world"><scale x="90" y="110" z="70"/><rotate y="1" angle="-20"/><translate x="620" z="-220"/></transform>
        <bsdf type="roughconductor"><string name="material" value="Al"/><float name="alpha" value="0.25"/></bsdf>
    </shape>
    <shape type="sphere" id="globe">
        <point name="center" x="300" y="35" z="-180"/>
        <float name="radius" value="35"/>
        <bsdf type="principled">
            <rgb name="base_color" value="0.3, 0.5, 0.75"/>
            <float name="roughness" value="0.35"/>
        </bsdf>
    </shape>
    <emitter type="point" id="lamp">
        <point name="position" x="450" y="240" z="-20"/>
        <rgb name="intensity" value="60000, 58000, 52000"/>
    </emitter>
</scene>
