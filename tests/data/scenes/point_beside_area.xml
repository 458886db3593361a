<?xml version="1.0" encoding="utf-8"?>
<!-- An area light beside the point light: with a light box the point light moves, the area light stays. -->
<scene version="3.0.0">
    <shape type="rectangle" id="floor">
        <transform name="to_world"><rotate x="1" angle="-90"/><scale value="2"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.6, 0.6, 0.55"/></bsdf>
    </shape>
    <shape type="rectangle" id="panel-light">
        <transform name="to_world"><rotate x="1" angle="90"/><scale value="0.2"/><translate y="1.8"/></transform>
        <emitter type="area"><rgb name="radiance" value="5, 5, 5"/></emitter>
    </shape>
    <emitter type="point" id="light">
        <point name="position" x="0.3" y="1.5" z="0.8"/>
        <rgb name="intensity" value="3, 3, 3"/>
    </emitter>
</scene>
