# Any Mitsuba 3 XML scene (docs/scenes.md). Its own lights, fixed: scene=xml scene.path=FILE.xml
#   scene.camera_box=[[..],[..]] scene.target_box=[[..],[..]] (or FILE.boxes.json beside it);
# with scene.light_box=[[..],[..]] too, its one point light moves inside that box; a file with several
# point lights keeps them as placed, scene.movable_lights=[ID,..] naming those a frame moves.
name: xml
path: ???
# fov range (degrees) of the training views and bench_rrf's user-like split; null: 40 -+ 20 % (32-48 deg)
fov_range: null
