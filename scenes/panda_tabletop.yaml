# A Franka Emika Panda picks a can from a cluttered table. The table top (0.70 x 1.20 m) is at
# z = 0.20 m, its front edge 0.27 m from the base; on it stand a cereal box (30 cm tall), a
# bottle, a can, a mug, a stack of books, a jar and the target can. The arm starts with the
# hand pointing down at the left of the table (it has just put something down next to the
# cereal box) and must end in a top-down pre-grasp over the target can, fingers straddling
# it, between the cereal box, the bottle and the books.
# What makes it hard: the cereal box stands between start and goal. The straight joint-space
# line drives the hand and forearm through it (first contact 2.5 waypoints in, up to 51 mm
# deep), so the path has to lift the hand over the 0.50 m top of the box and come down
# again into a pocket where link5 is 14 mm from the box at the goal.
name: panda_tabletop
description: Panda picking a can (top-down pre-grasp) from a cluttered table.
robot: panda
start: [0.465, 0.58, 0.174, -1.262, -0.098, 1.834, 0.785]
goal: [-0.692, 0.743, 0.928, -1.34, -0.584, 1.801, 0.785]
obstacles:
  - {name: table, type: box, size: [0.70, 1.20, 0.04], position: [0.62, 0.0, 0.18]}
  - {name: cereal_box, type: box, size: [0.07, 0.20, 0.30], position: [0.62, 0.18, 0.35]}
  - {name: bottle, type: cylinder, radius: 0.035, length: 0.26, position: [0.64, -0.23, 0.33]}
  - {name: can, type: cylinder, radius: 0.033, length: 0.12, position: [0.48, -0.30, 0.26]}
  - {name: mug, type: cylinder, radius: 0.045, length: 0.10, position: [0.80, 0.30, 0.25]}
  - {name: books, type: box, size: [0.16, 0.22, 0.08], position: [0.42, -0.04, 0.24]}
  - {name: jar, type: sphere, radius: 0.05, position: [0.86, -0.06, 0.25]}
  - {name: target_can, type: cylinder, radius: 0.033, length: 0.12, position: [0.71, -0.04, 0.26]}
