# A Franka Emika Panda reaches into a cage of bars: a 0.44 x 0.60 x 0.80 m frame of
# capsules 12 mm in radius (four posts, rings of bars at z = 0.25, 0.60 and 0.80 m, two
# bars across the top) on a base plate, its front face 0.40 m from the base. The way in
# for the hand is a window in a face, 0.33 m tall between the rings at 0.25 and 0.60 m
# (the openings in the top are about 12 cm wide, too narrow for the 20 cm hand). The arm
# starts at the SRDF's "ready" state, hand pointing down just outside the front face at
# z = 0.49 m, and must end with the hand inside, pointing down at 45 degrees, 0.62 m out
# and 0.30 m up.
# What makes it hard: thin obstacles. The straight joint-space line lifts link7 through
# the front bar at z = 0.60 m (first contact at waypoint 3.2), and a bar 24 mm thick gives
# a signed-distance gradient that flips as soon as a link crosses it, so an optimizer
# started on the wrong side of a bar stays stuck there: the straight line and several
# detours end in local minima before one passes under the bar (with the defaults it takes
# ten times as long as the other Panda scenes).
name: panda_cage
description: Panda reaching through the front window of a cage of thin bars.
robot: panda
start: ready
goal: [0.0, 0.081, 0.0, -2.403, 0.0, 3.27, 0.785]
obstacles:
  - {name: post_0, type: capsule, radius: 0.012, length: 0.8, position: [0.4, -0.3, 0.4]}
  - {name: post_1, type: capsule, radius: 0.012, length: 0.8, position: [0.4, 0.3, 0.4]}
  - {name: post_2, type: capsule, radius: 0.012, length: 0.8, position: [0.84, -0.3, 0.4]}
  - {name: post_3, type: capsule, radius: 0.012, length: 0.8, position: [0.84, 0.3, 0.4]}
  - {name: front_25, type: capsule, radius: 0.012, length: 0.6, position: [0.4, 0.0, 0.25], orientation: [-0.7071068, 0, 0, 0.7071068]}
  - {name: back_25, type: capsule, radius: 0.012, length: 0.6, position: [0.84, 0.0, 0.25], orientation: [-0.7071068, 0, 0, 0.7071068]}
  - {name: left_25, type: capsule, radius: 0.012, length: 0.44, position: [0.62, 0.3, 0.25], orientation: [0, 0.7071068, 0, 0.7071068]}
  - {name: right_25, type: capsule, radius: 0.012, length: 0.44, position: [0.62, -0.3, 0.25], orientation: [0, 0.7071068, 0, 0.7071068]}
  - {name: front_60, type: capsule, radius: 0.012, length: 0.6, position: [0.4, 0.0, 0.6], orientation: [-0.7071068, 0, 0, 0.7071068]}
  - {name: back_60, type: capsule, radius: 0.012, length: 0.6, position: [0.84, 0.0, 0.6], orientation: [-0.7071068, 0, 0, 0.7071068]}
  - {name: left_60, type: capsule, radius: 0.012, length: 0.44, position: [0.62, 0.3, 0.6], orientation: [0, 0.7071068, 0, 0.7071068]}
  - {name: right_60, type: capsule, radius: 0.012, length: 0.44, position: [0.62, -0.3, 0.6], orientation: [0, 0.7071068, 0, 0.7071068]}
  - {name: front_80, type: capsule, radius: 0.012, length: 0.6, position: [0.4, 0.0, 0.8], orientation: [-0.7071068, 0, 0, 0.7071068]}
  - {name: back_80, type: capsule, radius: 0.012, length: 0.6, position: [0.84, 0.0, 0.8], orientation: [-0.7071068, 0, 0, 0.7071068]}
  - {name: left_80, type: capsule, radius: 0.012, length: 0.44, position: [0.62, 0.3, 0.8], orientation: [0, 0.7071068, 0, 0.7071068]}
  - {name: right_80, type: capsule, radius: 0.012, length: 0.44, position: [0.62, -0.3, 0.8], orientation: [0, 0.7071068, 0, 0.7071068]}
  - {name: top_55, type: capsule, radius: 0.012, length: 0.6, position: [0.55, 0.0, 0.8], orientation: [-0.7071068, 0, 0, 0.7071068]}
  - {name: top_69, type: capsule, radius: 0.012, length: 0.6, position: [0.69, 0.0, 0.8], orientation: [-0.7071068, 0, 0, 0.7071068]}
  - {name: base_plate, type: box, size: [0.48, 0.64, 0.02], position: [0.62, 0.0, 0.01]}
