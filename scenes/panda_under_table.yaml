# A Franka Emika Panda reaches under a table: a 0.60 x 1.00 m top at z = 0.55 m (its
# underside at 0.53 m) on four legs, its front edge 0.45 m from the base, and a crate on the
# floor beneath it. The arm starts at the SRDF's "ready" state, hand pointing down 14 cm in
# front of the table's edge and level with its top, and must end with the hand under the
# table, pointing down and forward at 45 degrees, 0.16 m above the floor and 0.64 m out.
# What makes it hard: the straight joint-space line swings the wrist forward before it
# drops, so link7 and link6 hit the table top from the front (first contact at waypoint
# 6.3, up to 75 mm deep); the path has to drop the hand below the table's edge first and
# then push it in, with the forearm passing under the 2 cm-thick top.
name: panda_under_table
description: Panda reaching from "ready" under a table to 0.16 m above the floor.
robot: panda
start: ready
goal: [-0.393, 0.494, 0.152, -2.27, -0.341, 3.54, 0.785]
obstacles:
  - {name: table_top, type: box, size: [0.60, 1.00, 0.04], position: [0.75, 0.0, 0.55]}
  - {name: leg_front_left, type: box, size: [0.04, 0.04, 0.53], position: [0.47, 0.48, 0.265]}
  - {name: leg_front_right, type: box, size: [0.04, 0.04, 0.53], position: [0.47, -0.48, 0.265]}
  - {name: leg_back_left, type: box, size: [0.04, 0.04, 0.53], position: [1.03, 0.48, 0.265]}
  - {name: leg_back_right, type: box, size: [0.04, 0.04, 0.53], position: [1.03, -0.48, 0.265]}
  - {name: crate, type: box, size: [0.16, 0.24, 0.14], position: [0.88, 0.12, 0.07]}
