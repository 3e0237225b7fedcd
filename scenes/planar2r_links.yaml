# Planar 2R arm with every link checked (not only the tool, as the lesson does).
# A post (cylinder of radius 0.1 m along z) stands at (1.05, 0), inside the arm's reach.
# Start and goal are clear of it, but on the straight joint-space line the arm swings
# through q = (0, 0), fully stretched along x, and link2 runs through the post - while the
# tool stays at 1.38-1.4 m from the base and never touches it, so a tool-only check would
# call the straight line valid.
# What makes it hard: the fix is a large joint-space detour. To pass the post the elbow
# must fold by about 1.8 rad and unfold again, far from the straight line.
name: planar2r_links
description: Planar 2R arm, all links checked; the straight line drives link2 through a post.
robot: planar2r
start: [-0.8, 0.3]
goal: [0.8, -0.3]
obstacles:
  - name: post
    type: cylinder
    radius: 0.1
    length: 0.5
    position: [1.05, 0.0, 0.0]
planner:
  waypoints: 41
  safety_margin: 0.02
