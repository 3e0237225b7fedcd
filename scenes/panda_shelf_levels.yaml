# A Franka Emika Panda moves an item between the levels of a bookcase that stands to its
# left: four 2 cm boards (levels 26 cm high), two sides and a back, all boxes; the open
# front faces the robot 0.50 m from the base along +y. The arm starts with the hand deep in
# the bottom level (z = 0.19 m, pointing into the shelf, fingers horizontal) and must end in
# the top level (z = 0.75 m), skipping the middle one.
# What makes it hard: the hand has to come out of one level, climb past two board edges and
# go into another. The straight joint-space line cuts through the boards instead (first
# contact link6 - board_1 at waypoint 1.8; the hand ends up to 113 mm inside board_2), and
# at the start link6 is only 20 mm under board_1.
name: panda_shelf_levels
description: Panda moving its hand from the bottom to the top level of a bookcase on its left.
robot: panda
start: [0.195, 1.2, 1.199, -2.072, 2.696, 2.4, 0.785]
goal: [0.32, 0.018, 1.236, -1.562, 1.349, 3.126, 0.785]
obstacles:
  # boards: 0.90 m wide (x), 0.32 m deep (y), 2 cm thick, at z = 0.05, 0.33, 0.61, 0.89
  - {name: board_0, type: box, size: [0.90, 0.32, 0.02], position: [0.10, 0.66, 0.05]}
  - {name: board_1, type: box, size: [0.90, 0.32, 0.02], position: [0.10, 0.66, 0.33]}
  - {name: board_2, type: box, size: [0.90, 0.32, 0.02], position: [0.10, 0.66, 0.61]}
  - {name: board_3, type: box, size: [0.90, 0.32, 0.02], position: [0.10, 0.66, 0.89]}
  - {name: side_a, type: box, size: [0.02, 0.32, 0.90], position: [-0.36, 0.66, 0.45]}
  - {name: side_b, type: box, size: [0.02, 0.32, 0.90], position: [0.56, 0.66, 0.45]}
  - {name: back, type: box, size: [0.94, 0.02, 0.90], position: [0.10, 0.83, 0.45]}
