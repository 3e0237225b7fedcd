# The cluttered table of panda_tabletop.yaml as a depth sensor saw it: no primitives, only
# cloud_tabletop.ply, the points three simulated depth cameras (400 x 300 pixels, 1.6 m in
# front of the table and 0.8 m above it) returned of the table, its objects and the robot at
# its start (tools/make_cloud_scene.py writes it). At load the points within 3 cm of the
# robot at the start are removed (the self filter); the rest are voxelized at 1 cm and
# merged into boxes, each tight around its points. Start and goal are panda_tabletop's.
# What makes it hard: the cereal box still stands between start and goal, and the camera
# saw only its front and top, so the plan must lift the hand over what was seen; the
# result can be checked against the true primitives with panda_tabletop.yaml.
name: cloud_tabletop
description: Panda picking a can from a cluttered table seen by three depth cameras.
robot: panda
start: [0.465, 0.58, 0.174, -1.262, -0.098, 1.834, 0.785]
goal: [-0.692, 0.743, 0.928, -1.34, -0.584, 1.801, 0.785]
obstacles:
  - {name: sensed, type: point_cloud, file: cloud_tabletop.ply, resolution: 0.01, self_filter_padding: 0.03}
