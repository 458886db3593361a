<?xml version="1.0" encoding="utf-8"?>
<!-- Test fixture: a floor, two cubes (diffuse and rough plastic), one point light. No sensor. -->
<scene version="3.0.0">
    <bsdf type="diffuse" id="floor-bsdf">
        <rgb name="reflectance" value="0.6, 0.6, 0.55"/>
    </bsdf>

    <shape type="rectangle" id="floor">
        <transform name="to_world">
            <rotate x="1" angle="-90"/>
            <scale value="3"/>
        </transform>
        <ref id="floor-bsdf"/>
    </shape>

    <shape type="cube" id="diffuse-cube">
        <transform name="to_world">
            <scale value="0.4"/>
            <translate x="-0.6" y="0.4" z="0"/>
        </transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.7, 0.2, 0.2"/>
        </bsdf>
    </shape>

    <shape type="cube" id="plastic-cube">
        <transform name="to_world">
            <scale value="0.3"/>
            <rotate y="1" angle="30"/>
            <translate x="0.6" y="0.3" z="0.2"/>
        </transform>
        <bsdf type="roughplastic">
            <float name="alpha" value="0.2"/>
            <rgb name="diffuse_reflectance" value="0.2, 0.3, 0.7"/>
        </bsdf>
    </shape>

    <emitter type="point" id="light">
        <point name="position" x="0" y="2" z="1"/>
        <rgb name="intensity" value="4, 4, 4"/>
    </emitter>
</scene>
