# The lesson's point robot: a point (a 1 cm sphere) moving in the plane by two prismatic
# joints x and y, from (-0.5, 0) to (1.0, 0), around a disc of radius 0.25 m at (0.5, 0)
# (a cylinder along z).
# What makes it hard: the straight line runs through the disc's centre. There the signed
# distance gradient pushes straight back along the path, with no sideways component, so a
# planner has to break the symmetry to go round above or below.
name: lesson_point
description: Lesson scene - point robot in the plane, straight line through a disc of radius 0.25 m.
robot: point2d
collision_links: [point]
start: [-0.5, 0.0]
goal: [1.0, 0.0]
obstacles:
  - name: disc
    type: cylinder
    radius: 0.25
    length: 0.5
    position: [0.5, 0.0, 0.0]
planner:
  waypoints: 41
  safety_margin: 0.05
