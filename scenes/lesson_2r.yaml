# The lesson's planar 2R arm (two 0.7 m links) and its circular obstacle: a disc of radius
# 0.25 m at (0.5, 0), modelled as a cylinder along z that the planar arm sees as a circle.
# As in the lesson, only the end effector (the `tool` sphere at the tip) is checked.
# What makes it hard: little - it is the lesson's smoothness exercise with a 5 cm safety
# margin, and the tool's straight joint-space path already stays clear of the disc. Note
# that link1 overlaps the disc at the start and sweeps through it; this scene does not
# check links (planar2r_links.yaml checks every link).
name: lesson_2r
description: Lesson scene - planar 2R arm, end effector vs. a disc of radius 0.25 m at (0.5, 0).
robot: planar2r
collision_links: [tool]
start: [-0.5, 1.0]
goal: [1.0, -0.5]
obstacles:
  - name: disc
    type: cylinder
    radius: 0.25
    length: 0.5
    position: [0.5, 0.0, 0.0]
planner:
  waypoints: 41
  safety_margin: 0.05
