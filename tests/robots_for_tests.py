"""Small URDFs written on the fly for tests: a 3-prismatic 'gantry' carrying one shape, and a tree."""

from __future__ import annotations

from pathlib import Path

GANTRY = """<?xml version="1.0"?>
<robot name="gantry">
  <link name="world"/>
  <link name="sx"/>
  <link name="sy"/>
  <link name="body">
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry>{geometry}</geometry></collision>
  </link>
  <joint name="x" type="prismatic"><parent link="world"/><child link="sx"/><axis xyz="1 0 0"/>
    <limit lower="-5" upper="5" velocity="1" effort="1"/></joint>
  <joint name="y" type="prismatic"><parent link="sx"/><child link="sy"/><axis xyz="0 1 0"/>
    <limit lower="-5" upper="5" velocity="1" effort="1"/></joint>
  <joint name="z" type="prismatic"><parent link="sy"/><child link="body"/><axis xyz="0 0 1"/>
    <limit lower="-5" upper="5" velocity="1" effort="1"/></joint>
</robot>
"""

TREE = """<?xml version="1.0"?>
<robot name="tree">
  <link name="base"/>
  <link name="torso"/>
  <link name="left"/>
  <link name="left_tip"/>
  <link name="right"/>
  <link name="slide"/>
  <link name="mimic_link"/>
  <joint name="waist" type="continuous"><parent link="base"/><child link="torso"/>
    <origin xyz="0 0 0.5" rpy="0 0 0"/><axis xyz="0 0 1"/></joint>
  <joint name="shoulder_l" type="revolute"><parent link="torso"/><child link="left"/>
    <origin xyz="0 0.2 0.1" rpy="0.3 0 0"/><axis xyz="0 1 0"/><limit lower="-2" upper="2" velocity="1" effort="1"/></joint>
  <joint name="tip_l" type="fixed"><parent link="left"/><child link="left_tip"/><origin xyz="0.4 0 0" rpy="0 0 0.5"/></joint>
  <joint name="shoulder_r" type="revolute"><parent link="torso"/><child link="right"/>
    <origin xyz="0 -0.2 0.1" rpy="0 0.2 0"/><axis xyz="1 0 0"/><limit lower="-2" upper="2" velocity="1" effort="1"/></joint>
  <joint name="slider" type="prismatic"><parent link="right"/><child link="slide"/>
    <origin xyz="0.1 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="0" upper="0.3" velocity="1" effort="1"/></joint>
  <joint name="follower" type="revolute"><parent link="slide"/><child link="mimic_link"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="-2" upper="2" velocity="1" effort="1"/>
    <mimic joint="shoulder_l" multiplier="2.0" offset="0.1"/></joint>
</robot>
"""


def write_gantry(folder: Path, geometry: str) -> Path:
    path = Path(folder) / "gantry.urdf"
    path.write_text(GANTRY.format(geometry=geometry))
    return path


def write_tree(folder: Path) -> Path:
    path = Path(folder) / "tree.urdf"
    path.write_text(TREE)
    return path
