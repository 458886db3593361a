<?xml version="1.0" encoding="utf-8"?>
<!-- Test fixture: a valid scene with two point emitters (the RRF needs exactly one). -->
<scene version="3.0.0">
    <shape type="rectangle" id="floor">
        <transform name="to_world">
            <rotate x="1" angle="-90"/>
        </transform>
        <bsdf type="diffuse"/>
    </shape>
    <emitter type="point" id="light-a">
        <point name="position" x="0" y="1" z="0"/>
        <rgb name="intensity" value="1, 1, 1"/>
    </emitter>
    <emitter type="point" id="light-b">
        <point name="position" x="1" y="1" z="0"/>
        <rgb name="intensity" value="1, 1, 1"/>
    </emitter>
</scene>
