<?xml version="1.0" encoding="utf-8"?>
<!-- A closed room (metres, x -2..2, y 0..2.6, z -2.5..2.5) lit by one spot light near the ceiling,
     aimed down across the room at its back wall's left half (written by make_light_scenes.py). -->
<scene version="3.0.0">
    <bsdf type="diffuse" id="plaster"><rgb name="reflectance" value="0.7, 0.68, 0.65"/></bsdf>
    <shape type="rectangle" id="floor"><transform name="to_world"><scale x="2" y="2.5"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.45, 0.35, 0.25"/></bsdf></shape>
    <shape type="rectangle" id="ceiling"><transform name="to_world"><scale x="2" y="2.5"/><rotate x="1" angle="90"/><translate y="2.6"/></transform><ref id="plaster"/></shape>
    <shape type="rectangle" id="back"><transform name="to_world"><scale x="2" y="1.3"/><translate y="1.3" z="-2.5"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.3, 0.5, 0.45"/></bsdf></shape>
    <shape type="rectangle" id="front"><transform name="to_world"><scale x="2" y="1.3"/><rotate y="1" angle="180"/><translate y="1.3" z="2.5"/></transform><ref id="plaster"/></shape>
    <shape type="rectangle" id="left"><transform name="to_world"><scale x="2.5" y="1.3"/><rotate y="1" angle="90"/><translate x="-2" y="1.3"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.6, 0.2, 0.2"/></bsdf></shape>
    <shape type="rectangle" id="right"><transform name="to_world"><scale x="2.5" y="1.3"/><rotate y="1" angle="-90"/><translate x="2" y="1.3"/></transform><ref id="plaster"/></shape>
    <shape type="cube" id="crate"><transform name="to_world"><scale value="0.4"/><rotate y="1" angle="25"/><translate x="-0.4" y="0.4" z="-1"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.5, 0.5, 0.2"/></bsdf></shape>
    <emitter type="spot" id="spot"><transform name="to_world"><lookat origin="0.6, 2.3, 0.8" target="-0.8, 0.6, -2.5" up="0, 1, 0"/></transform>
        <rgb name="intensity" value="40, 34, 26"/><float name="cutoff_angle" value="28"/><float name="beam_width" value="20"/></emitter>
</scene>
