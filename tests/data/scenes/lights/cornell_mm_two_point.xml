<?xml version="1.0" encoding="utf-8"?>
<!-- The Cornell box as its measured data gives it: millimetres, OBJ meshes, its luminaire replaced by
     two point lights (written by make_light_scenes.py). No sensor: the camera comes from cornell_mm.boxes.json. -->
<scene version="3.0.0">
    <bsdf type="diffuse" id="white"><rgb name="reflectance" value="0.725, 0.71, 0.68"/></bsdf>
    <bsdf type="diffuse" id="red"><rgb name="reflectance" value="0.63, 0.065, 0.05"/></bsdf>
    <bsdf type="diffuse" id="green"><rgb name="reflectance" value="0.14, 0.45, 0.091"/></bsdf>
    <shape type="obj" id="floor"><string name="filename" value="cornell_mm_meshes/floor.obj"/><ref id="white"/></shape>
    <shape type="obj" id="ceiling"><string name="filename" value="cornell_mm_meshes/ceiling.obj"/><ref id="white"/></shape>
    <shape type="obj" id="back"><string name="filename" value="cornell_mm_meshes/back.obj"/><ref id="white"/></shape>
    <shape type="obj" id="green_wall"><string name="filename" value="cornell_mm_meshes/green_wall.obj"/><ref id="green"/></shape>
    <shape type="obj" id="red_wall"><string name="filename" value="cornell_mm_meshes/red_wall.obj"/><ref id="red"/></shape>
    <shape type="obj" id="short_block"><string name="filename" value="cornell_mm_meshes/short_block.obj"/><ref id="white"/></shape>
    <shape type="obj" id="tall_block"><string name="filename" value="cornell_mm_meshes/tall_block.obj"/><ref id="white"/></shape>
    <emitter type="point" id="warm"><point name="position" x="230" y="450" z="250"/><rgb name="intensity" value="80000, 55000, 18000"/></emitter>
    <emitter type="point" id="cool"><point name="position" x="330" y="440" z="320"/><rgb name="intensity" value="25000, 35000, 60000"/></emitter>
</scene>
