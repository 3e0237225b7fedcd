# A Panda carrying a cup across a table, under a bar, without spilling it: the hand points
# straight down at the start and the goal (panda_hand 0.30 m above the floor, at y = +0.35
# and y = -0.35 m) and its z axis must stay within 0.1 rad of the vertical at every state
# (an orientation path constraint; rotation about the hand's z axis is free). The cup itself
# is not modelled (the constraint is on the hand that holds it).
# What makes it hard: the straight joint-space line drives link5 84 mm into a bar 0.52 m
# above the floor that runs along x over the middle of the table, and an unconstrained plan
# ducks under it by tilting the hand by 0.7 rad; upright, the arm must pass the bar with the
# wrist held vertical. Positions in m, quaternions (x, y, z, w), tolerances in rad.
name: panda_upright_cup
description: Panda moving an upright cup across a table, under a bar (orientation path constraint).
robot: panda
start: [0.301, 0.355, 0.328, -1.968, -0.151, 2.300, 1.496]
goal: [-0.325, 0.353, -0.302, -1.968, 0.139, 2.301, 0.083]
path_constraints:
  - {type: orientation, link: panda_hand, orientation: [1, 0, 0, 0], tolerance: 0.1, axis: z}
obstacles:
  - {name: table, type: box, size: [0.70, 1.20, 0.04], position: [0.55, 0.0, 0.10]}
  # a bar along x (a cylinder's axis is its z: turned 90 degrees about y)
  - {name: bar, type: cylinder, radius: 0.02, length: 0.5, position: [0.60, 0.0, 0.52],
     orientation: [0, 0.7071068, 0, 0.7071068]}
