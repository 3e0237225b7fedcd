"""Scene files -> `Problem`: scopt's own YAML format and MoveIt PlanningScene + MotionPlanRequest pairs.

    load_scene("scenes/panda_shelf.yaml")                        # native format
    load_scene("scene0001.yaml", "request0001.yaml")             # MoveIt pair, shipped robot
    load_scene("scene.yaml", "request.yaml", urdf=..., srdf=...) # MoveIt pair, your robot

Units are SI (m, rad); quaternions are (x, y, z, w), ROS order. Every bad input raises
`SceneError` with one line: "<file>: <field>: <what was expected>". The format is documented
in scenes/README.md.

Modules: `fields` (YAML reading, the typed field checker `Fields`, shared checks), `native`
(the native format), `moveit` (the MoveIt import). `load_scene` is the one entry point.
"""

from __future__ import annotations

from ..problem import Problem
from .fields import Fields, read_yaml
from .moveit import load_moveit_scene
from .native import NATIVE_KEYS, load_native_scene, obstacle_types

__all__ = [
    "NATIVE_KEYS",
    "Fields",
    "load_moveit_scene",
    "load_native_scene",
    "load_scene",
    "obstacle_types",
    "read_yaml",
]


def load_scene(path, request=None, *, urdf=None, srdf=None) -> Problem:
    """The planning problem described by a scene file.

    path: a native scopt scene (YAML), or with `request` a MoveIt `moveit_msgs/PlanningScene`
    YAML whose `MotionPlanRequest` YAML is `request`.
    urdf, srdf: use this robot description instead of the one the scene names (for a MoveIt
    pair, instead of the shipped robot called `robot_model_name`; `srdf` alone pairs a
    shipped URDF with another SRDF).
    Raises SceneError (one line naming the file and the field) for any bad input.
    """
    if request is None:
        return load_native_scene(path, urdf, srdf)
    return load_moveit_scene(path, request, urdf, srdf)
