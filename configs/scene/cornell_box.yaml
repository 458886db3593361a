name: cornell_box
