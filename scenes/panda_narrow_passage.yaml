# A Franka Emika Panda reaches between two tall boxes (0.12 x 0.50 x 1.00 m, standing on the
# floor 0.46 m in front of the base) to a point behind them. The gap between the boxes is
# 26 cm wide; the Panda's hand is 20 cm across its fingers and its forearm about 13 cm. The
# arm starts with the hand pointing down low in front of the right-hand box and must end
# with the hand through the gap, tilted 27 degrees down, 0.74 m out.
# What makes it hard: the passage is narrow and the start is not in front of it. The
# straight joint-space line runs the hand into the right-hand box (first contact at
# waypoint 3.8, up to 128 mm deep), so the arm has to slide the hand sideways along the
# box's face first and then thread hand, wrist and forearm into the gap, where link5
# keeps only 15 mm from the left-hand box at the goal.
name: panda_narrow_passage
description: Panda threading its hand through a 26 cm gap between two tall boxes.
robot: panda
start: [-0.366, -0.088, -0.521, -2.229, -0.052, 2.152, 0.785]
goal: [0.061, 0.295, -0.098, -2.006, -0.157, 3.411, 0.785]
obstacles:
  - {name: box_left, type: box, size: [0.12, 0.50, 1.00], position: [0.52, 0.38, 0.50]}
  - {name: box_right, type: box, size: [0.12, 0.50, 1.00], position: [0.52, -0.38, 0.50]}
