# A Franka Emika Panda picks from a cluttered bin: a 0.44 x 0.56 m bin with 28 cm walls
# (1.5 cm boxes) on the floor, its front wall 0.36 m from the base, holding a carton (turned
# 30 degrees), a bottle lying down, a ball, a can, a block and a tube. Beside the bin, on
# its left, is a low tray. The arm starts with the hand pointing down over the tray, 20 cm
# above the floor, below the top of the bin's left wall, and must end pointing straight down
# into the bin at 0.12 m above the floor, between the ball, the block and the can.
# What makes it hard: the straight joint-space line drags the hand through the bin's left
# wall (first contact at waypoint 5.5, up to 95 mm deep); the hand has to rise over the
# 0.30 m wall top and drop down into a pocket in the clutter, where the fingers pass
# within a centimetre or two of the block.
name: panda_bin
description: Panda moving its hand from a tray into a cluttered bin.
robot: panda
start: [0.393, 0.327, 0.351, -1.998, -0.149, 2.301, 0.785]
goal: [-0.176, 0.449, -0.095, -2.026, 0.066, 2.472, 0.785]
obstacles:
  - {name: bin_floor, type: box, size: [0.44, 0.56, 0.02], position: [0.58, -0.05, 0.01]}
  - {name: wall_front, type: box, size: [0.015, 0.56, 0.28], position: [0.3675, -0.05, 0.16]}
  - {name: wall_back, type: box, size: [0.015, 0.56, 0.28], position: [0.7925, -0.05, 0.16]}
  - {name: wall_left, type: box, size: [0.44, 0.015, 0.28], position: [0.58, 0.2225, 0.16]}
  - {name: wall_right, type: box, size: [0.44, 0.015, 0.28], position: [0.58, -0.3225, 0.16]}
  - {name: carton, type: box, size: [0.14, 0.10, 0.12], position: [0.48, 0.12, 0.08], orientation: [0, 0, 0.2588190, 0.9659258]}
  - {name: bottle_lying, type: cylinder, radius: 0.035, length: 0.22, position: [0.66, 0.10, 0.055], orientation: [0.7071068, 0, 0, 0.7071068]}
  - {name: ball, type: sphere, radius: 0.06, position: [0.46, -0.14, 0.08]}
  - {name: can, type: cylinder, radius: 0.033, length: 0.12, position: [0.72, -0.24, 0.08]}
  - {name: block, type: box, size: [0.10, 0.08, 0.16], position: [0.70, -0.07, 0.10]}
  - {name: tube, type: capsule, radius: 0.02, length: 0.20, position: [0.50, -0.27, 0.05], orientation: [0, 0.7071068, 0, 0.7071068]}
  - {name: tray, type: box, size: [0.30, 0.26, 0.08], position: [0.45, 0.42, 0.04]}
