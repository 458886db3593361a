<?xml version="1.0" encoding="utf-8"?>
<!-- A spot light: refused with a light box (no point light to move), rendered exactly without one. -->
<scene version="3.0.0">
    <shape type="rectangle" id="floor">
        <transform name="to_world"><rotate x="1" angle="-90"/><scale value="2"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.6, 0.6, 0.55"/></bsdf>
    </shape>
    <emitter type="spot" id="light">
        <transform name="to_world"><lookat origin="0, 1.5, 0.5" target="0, 0, 0"/></transform>
        <rgb name="intensity" value="3, 3, 3"/>
    </emitter>
</scene>
