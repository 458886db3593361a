<?xml version="1.0" encoding="utf-8"?>
<!-- Test fixture: not well-formed XML (unclosed shape element). -->
<scene version="3.0.0">
    <shape type="rectangle" id="floor">
        <bsdf type="diffuse"/>
    <emitter type="point">
        <point name="position" x="0" y="1" z="0"/>
    </emitter>
</scene>
