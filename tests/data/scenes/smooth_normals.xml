<?xml version="1.0" encoding="utf-8"?>
<!-- Pixels facing away from a one-sided BSDF: a PLY wedge without normals in the file, so Mitsuba
     interpolates smoothed vertex normals across its sharp edges, which lean away from the camera
     near its top edge; there its one-sided rough conductor reflects nothing. The second wedge is
     the same mesh under a twosided BSDF (a back side: not masked). -->
<scene version="3.0.0">
    <shape type="rectangle" id="floor">
        <transform name="to_world"><rotate x="1" angle="-90"/><scale value="3"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.6, 0.6, 0.55"/></bsdf>
    </shape>
    <shape type="ply" id="wedge">
        <string name="filename" value="meshes/wedge.ply"/>
        <transform name="to_world"><scale x="0.9" y="1.1" z="0.7"/><rotate y="1" angle="-20"/><translate x="-0.6"/></transform>
        <bsdf type="roughconductor"><string name="material" value="Al"/><float name="alpha" value="0.25"/></bsdf>
    </shape>
    <shape type="ply" id="wedge-2s">
        <string name="filename" value="meshes/wedge.ply"/>
        <transform name="to_world"><scale x="0.9" y="1.1" z="0.7"/><rotate y="1" angle="-20"/><translate x="0.6"/></transform>
        <bsdf type="twosided"><bsdf type="diffuse"><rgb name="reflectance" value="0.5, 0.4, 0.3"/></bsdf></bsdf>
    </shape>
    <emitter type="point" id="light">
        <point name="position" x="0" y="2.0" z="1.0"/>
        <rgb name="intensity" value="6, 6, 6"/>
    </emitter>
</scene>
