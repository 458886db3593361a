# Any Mitsuba 3 XML scene whose light is its one point emitter:
#   scene=xml scene.path=FILE.xml scene.light_box=[[..],[..]] scene.camera_box=[[..],[..]] scene.target_box=[[..],[..]]
name: xml
path: ???
