name: textured_room
