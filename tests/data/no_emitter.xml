<?xml version="1.0" encoding="utf-8"?>
<!-- Test fixture: a valid scene without any emitter. -->
<scene version="3.0.0">
    <shape type="rectangle" id="floor">
        <transform name="to_world">
            <rotate x="1" angle="-90"/>
        </transform>
        <bsdf type="diffuse"/>
    </shape>
</scene>
