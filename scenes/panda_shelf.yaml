# A Franka Emika Panda in front of a shelf with three levels (four 2 cm boards, two sides
# and a back, all boxes; the front edge is 0.55 m from the base). The arm starts at the
# SRDF's "ready" state, hand pointing down above the floor, and must reach into the middle
# level: the goal puts the hand 0.72 m out, level and pointing into the shelf, with link6
# 22 mm above the board below it.
# What makes it hard: the straight joint-space line lifts the wrist through the board
# above the middle level (link5-link7 go up to 44 mm into board_2), so the path has to
# dip under that board's front edge and then slide in, with only 26 cm between boards
# and about 2 cm of clearance at the goal. Every link of the arm is checked, against the
# shelf and against itself.
name: panda_shelf
description: Panda reaching from "ready" into the middle level of a three-level shelf.
robot: panda
start: ready
goal: [0.076, 0.582, 0.281, -1.312, 0.764, 3.595, -0.101]
obstacles:
  # boards: 0.40 m deep (x), 0.90 m wide (y), 2 cm thick, levels 26 cm high
  - {name: board_0, type: box, size: [0.40, 0.90, 0.02], position: [0.75, 0.0, 0.15]}
  - {name: board_1, type: box, size: [0.40, 0.90, 0.02], position: [0.75, 0.0, 0.43]}
  - {name: board_2, type: box, size: [0.40, 0.90, 0.02], position: [0.75, 0.0, 0.71]}
  - {name: board_3, type: box, size: [0.40, 0.90, 0.02], position: [0.75, 0.0, 0.99]}
  - {name: side_left, type: box, size: [0.40, 0.02, 1.00], position: [0.75, 0.46, 0.50]}
  - {name: side_right, type: box, size: [0.40, 0.02, 1.00], position: [0.75, -0.46, 0.50]}
  - {name: back, type: box, size: [0.02, 0.94, 1.00], position: [0.96, 0.0, 0.50]}
planner:
  waypoints: 32
  safety_margin: 0.01
