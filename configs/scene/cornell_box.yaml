name: cornell_box
# Horizontal fov range (degrees) of the training views and the user-like split; null: the scene's
# camera fov -+ 20 % (31.4-47.2 deg here). E.g. scene.fov_range=[30,50].
fov_range: null
