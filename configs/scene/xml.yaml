# Any Mitsuba 3 XML scene whose light is its one point emitter:
#   scene=xml scene.path=FILE.xml scene.light_box=[[..],[..]] scene.camera_box=[[..],[..]] scene.target_box=[[..],[..]]
name: xml
path: ???
# fov range (degrees) of the training views and bench_rrf's user-like split; null: 40 -+ 20 % (32-48 deg)
fov_range: null
