<?xml version="1.0" encoding="utf-8"?>
<!-- A closed room (metres, x -2..2, y 0..2.6, z -2.5..2.5) with a 1.2 x 1 m window in its left wall,
     lit only by an environment map seen through it (written by make_light_scenes.py). -->
<scene version="3.0.0">
    <bsdf type="diffuse" id="plaster"><rgb name="reflectance" value="0.7, 0.68, 0.65"/></bsdf>
    <emitter type="envmap"><string name="filename" value="sky.exr"/><float name="scale" value="1"/></emitter>
    <shape type="rectangle" id="floor"><transform name="to_world"><scale x="2" y="2.5"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.45, 0.35, 0.25"/></bsdf></shape>
    <shape type="rectangle" id="ceiling"><transform name="to_world"><scale x="2" y="2.5"/><rotate x="1" angle="90"/><translate y="2.6"/></transform><ref id="plaster"/></shape>
    <shape type="rectangle" id="back"><transform name="to_world"><scale x="2" y="1.3"/><translate y="1.3" z="-2.5"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.3, 0.5, 0.45"/></bsdf></shape>
    <shape type="rectangle" id="front"><transform name="to_world"><scale x="2" y="1.3"/><rotate y="1" angle="180"/><translate y="1.3" z="2.5"/></transform><ref id="plaster"/></shape>
    <shape type="rectangle" id="right"><transform name="to_world"><scale x="2.5" y="1.3"/><rotate y="1" angle="-90"/><translate x="2" y="1.3"/></transform><ref id="plaster"/></shape>
    <!-- the left wall (x = -2) around the window (z -0.6..0.6, y 1..2): four panels -->
    <shape type="rectangle" id="left_below"><transform name="to_world"><scale x="2.5" y="0.5"/><rotate y="1" angle="90"/><translate x="-2" y="0.5"/></transform><ref id="plaster"/></shape>
    <shape type="rectangle" id="left_above"><transform name="to_world"><scale x="2.5" y="0.3"/><rotate y="1" angle="90"/><translate x="-2" y="2.3"/></transform><ref id="plaster"/></shape>
    <shape type="rectangle" id="left_back"><transform name="to_world"><scale x="0.95" y="0.5"/><rotate y="1" angle="90"/><translate x="-2" y="1.5" z="-1.55"/></transform><ref id="plaster"/></shape>
    <shape type="rectangle" id="left_front"><transform name="to_world"><scale x="0.95" y="0.5"/><rotate y="1" angle="90"/><translate x="-2" y="1.5" z="1.55"/></transform><ref id="plaster"/></shape>
    <shape type="cube" id="table"><transform name="to_world"><scale x="0.6" y="0.35" z="0.4"/><translate x="0.3" y="0.35" z="-0.8"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.6, 0.25, 0.2"/></bsdf></shape>
</scene>
