# The shelf of panda_shelf.yaml with a pose goal instead of joint values: the hand must be
# 0.72 m out in the middle level, level and pointing into the shelf (the pose of panda_hand
# at panda_shelf.yaml's joint goal). Positions in m (world = the Panda's base frame),
# orientation a quaternion (x, y, z, w), ROS order; tolerances in m and rad.
# The optimizer picks the arm configuration: IK solutions of the pose seed the
# initializations and the last waypoint stays free in the SQP (see scenes/README.md).
name: panda_pose_shelf
description: Panda reaching from "ready" to a hand pose in the middle level of a three-level shelf.
robot: panda
start: ready
goal:
  pose:
    link: panda_hand
    position: [0.7159, 0.0999, 0.5726]
    orientation: [0.71228, 0.00812, 0.70183, 0.00567]
  tolerance: {position: 0.001, orientation: 0.01}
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
