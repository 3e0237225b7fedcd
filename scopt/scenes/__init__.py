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


def load_scene(path, request=None, *, urdf=None, srdf=None, package_path=None, group=None, base_link=None,
               tip_link=None, joints=None, fixed_positions=None, default_state=None) -> Problem:
    """The planning problem described by a scene file.

    path: a native scopt scene (YAML), or with `request` a MoveIt `moveit_msgs/PlanningScene`
    YAML whose `MotionPlanRequest` YAML is `request`.
    urdf, srdf: use this robot description instead of the one the scene names (for a MoveIt
    pair, instead of the shipped robot called `robot_model_name`; `srdf` alone pairs a
    shipped URDF with another SRDF).
    package_path, group, base_link, tip_link, joints, fixed_positions, default_state: as in
    `scopt.load_robot`; a group chosen here replaces the scene's (`robot.group`, the request's
    `group_name`), and fixed_positions hold joints before the scene's own values apply.
    Raises SceneError (one line naming the file and the field) for any bad input.
    """
    choice = {k: v for k, v in dict(group=group, base_link=base_link, tip_link=tip_link, joints=joints,
                                    fixed_positions=fixed_positions, default_state=default_state).items()
              if v is not None}
    if package_path is not None:
        choice["package_path"] = package_path
    if request is None:
        return load_native_scene(path, urdf, srdf, choice)
    return load_moveit_scene(path, request, urdf, srdf, choice)
