name: cornell_glossy
