name: textured_room
# Horizontal fov range (degrees) of the training views and the user-like split; null: the scene's
# camera fov -+ 20 % (33.6-50.4 deg here). E.g. scene.fov_range=[30,50].
fov_range: null
