"""The native scene format (YAML): robot, start, goal, obstacles, planner options -> `Problem`.

The format is documented in scenes/README.md. Obstacle types are the shape classes of
`scopt.geometry.SHAPE_TYPES`: each parses its own dimensions (`Shape.from_fields`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..collision import Obstacle
from ..errors import OptionError, ScoptError
from ..geometry import SHAPE_TYPES, pose_matrix
from ..goals import AXES, OrientationConstraint, PoseGoal, PositionConstraint
from ..options import check_option, option_names, option_spec
from ..problem import Problem
from ..urdf import shipped_robots
from .fields import (JOINT_LIMIT, LIMIT_TOLERANCE, Fields, check_limits, check_obstacle_names, kind_of, make_world,
                     merge_choice, read_yaml, robot_for_group)

__all__ = ["NATIVE_KEYS", "load_native_scene", "obstacle_types"]

#: Top-level keys of the native format, in documentation order.
NATIVE_KEYS = (
    "name", "description", "robot", "fixed_joints", "collision_links", "self_collision",
    "allowed_collisions", "start", "goal", "path_constraints", "obstacles", "acceleration_limits", "planner",
)
_REQUIRED_KEYS = ("robot", "start", "goal")



def obstacle_types() -> dict:
    """Obstacle type -> its dimension keys (required, optional): every shape class of
    `scopt.geometry.SHAPE_TYPES`, including ones defined after import."""
    return {name: cls.scene_keys for name, cls in SHAPE_TYPES.items()}

_OBSTACLE_COMMON = ("name", "type", "position", "orientation")
_POINT_CLOUD_KEYS = ("file", "resolution", "fit", "self_filter_padding")


def load_native_scene(path, urdf=None, srdf=None, choice=None) -> Problem:
    """The problem of a native scene file; `urdf`/`srdf` replace the robot it names; choice:
    package_path and the group choices of `scopt.load_robot`, replacing the scene's."""
    return _NativeScene(Path(path), urdf, srdf, choice).problem()


def _unknown_robot_message(name: str) -> str:
    return (f"unknown robot {name!r}; shipped robots: {', '.join(shipped_robots()) or '(none)'}"
            " (or give {urdf: path, srdf: path})")


class _NativeScene:
    def __init__(self, path: Path, urdf, srdf, choice=None):
        self.path = path
        self.choice = dict(choice or {})
        self.f = Fields(path)
        self.urdf_override = urdf
        self.srdf_override = srdf

    def problem(self) -> Problem:
        f = self.f
        data = read_yaml(self.path, "scene")
        if "world" in data or "robot_model_name" in data:
            raise f.error(None, "this looks like a MoveIt PlanningScene; load it together with its "
                                "MotionPlanRequest (load_scene(scene, request), scopt --moveit-scene/--moveit-request)")
        f.check_keys(data, "", NATIVE_KEYS, required=_REQUIRED_KEYS)
        name = f.string(data["name"], "name") if "name" in data else self.path.stem
        if "description" in data:
            f.string(data["description"], "description")
        robot = self.robot(data["robot"])
        if "fixed_joints" in data:
            robot.set_fixed_positions(self.fixed_joints(robot, data["fixed_joints"]))
        links = self.collision_links(robot, data["collision_links"]) if "collision_links" in data else None
        self_collision = f.boolean(data["self_collision"], "self_collision") if "self_collision" in data else True
        obstacles = self.obstacles(robot, data.get("obstacles", []))
        allowed = self.allowed(robot, obstacles, data["allowed_collisions"]) if "allowed_collisions" in data else []
        start = self.configuration(robot, data["start"], "start")
        if isinstance(data["goal"], dict) and "pose" in data["goal"]:
            goal = self.pose_goal(robot, data["goal"], "goal")
        else:
            goal = self.configuration(robot, data["goal"], "goal")
        options = self.planner(data["planner"]) if "planner" in data else {}
        accel = self.acceleration_limits(robot, data["acceleration_limits"]) if "acceleration_limits" in data else None
        path = self.path_constraints(robot, data["path_constraints"]) if "path_constraints" in data else []
        # The robot seen by its own camera: a point cloud loses its points on the robot at the start.
        obstacles = [o.without_robot(robot, start) if hasattr(o, "without_robot") else o for o in obstacles]
        world = make_world(f, robot, obstacles, links, self_collision, allowed, "collision_links")
        return Problem(robot, world, start, goal, options=options, name=name, source=str(self.path),
                       acceleration_limits=accel, path_constraints=path)

    # ----------------------------------------------------------------- robot

    def robot(self, value):
        f = self.f
        group = urdf = srdf = None
        selection = {}
        if isinstance(value, str):
            if value not in shipped_robots() and self.urdf_override is None:
                raise f.error("robot", _unknown_robot_message(value))
            urdf = value
        elif isinstance(value, dict):
            f.mapping(value, "robot")
            f.check_keys(value, "robot", ("name", "urdf", "srdf", "group", "base_link", "tip_link", "joints",
                                          "default_state", "package_path"))
            if ("name" in value) == ("urdf" in value):
                raise f.error("robot", "expected either name (a shipped robot) or urdf (a URDF path), not "
                                       + ("both" if "name" in value else "neither"))
            if "name" in value:
                urdf = f.string(value["name"], "robot.name")
                if urdf not in shipped_robots() and self.urdf_override is None:
                    raise f.error("robot.name", _unknown_robot_message(urdf))
            else:
                urdf = f.file(value["urdf"], "robot.urdf")
                if not urdf.is_file() and self.urdf_override is None:
                    raise f.error("robot.urdf", f"URDF file not found: {urdf}")
            if "srdf" in value:
                srdf = f.file(value["srdf"], "robot.srdf")
                if not srdf.is_file() and self.srdf_override is None and self.urdf_override is None:
                    raise f.error("robot.srdf", f"SRDF file not found: {srdf}")
            if "group" in value:
                group = f.string(value["group"], "robot.group")
            selection = self.group_selection(value)
            if group is not None:
                selection["group"] = group
        else:
            raise f.error("robot", f"expected a shipped robot name or a mapping {{urdf, srdf, group}}, got {kind_of(value)}")
        if self.urdf_override is not None:  # the caller's robot replaces the scene's
            urdf, srdf = self.urdf_override, None
        if self.srdf_override is not None:
            srdf = self.srdf_override
        if self.urdf_override is not None or self.srdf_override is not None:
            source = None  # the caller's description: its errors name its own file
        else:
            source = "robot.urdf" if isinstance(value, dict) and "urdf" in value else "robot"
        selection = merge_choice(selection, self.choice)
        group = selection.pop("group", None)
        chosen = next((f"robot.{k}" for k in ("group", "base_link", "tip_link", "joints", "default_state")
                       if isinstance(value, dict) and k in value), "robot")
        return robot_for_group(f, urdf, srdf, group, chosen, source, selection)

    def group_selection(self, value: dict) -> dict:
        """package_path, base_link, tip_link, joints, default_state of the robot mapping (see
        `scopt.load_robot`); package_path folders are relative to the scene file."""
        f = self.f
        out = {}
        for key in ("base_link", "tip_link", "default_state"):
            if key in value:
                out[key] = f.string(value[key], f"robot.{key}")
        if "joints" in value:
            items = f.list(value["joints"], "robot.joints")
            if not items:
                raise f.error("robot.joints", "expected a non-empty list of joint names")
            out["joints"] = [f.string(v, f"robot.joints[{i}]") for i, v in enumerate(items)]
        if "package_path" in value:
            items = value["package_path"] if isinstance(value["package_path"], list) else [value["package_path"]]
            out["package_path"] = [str(f.file(v, f"robot.package_path[{i}]")) for i, v in enumerate(items)]
        return out

    def fixed_joints(self, robot, value) -> dict:
        f = self.f
        f.mapping(value, "fixed_joints")
        out = {}
        for name, v in value.items():
            field = f"fixed_joints.{name}"
            if name not in robot.all_joint_names:
                raise f.error(field, f"unknown joint {name!r}; joints of {robot.name}: {', '.join(robot.all_joint_names)}")
            joint = robot.joint(name)
            if name in robot.joint_names:
                raise f.error(field, f"joint {name} is in the planning group; give it in start and goal")
            if not joint.movable:
                raise f.error(field, f"joint {name} is a fixed joint in the URDF; it cannot be moved")
            if joint.mimic is not None:
                raise f.error(field, f"joint {name} mimics {joint.mimic[0]}; set {joint.mimic[0]} instead")
            x = f.number(v, field, limit=JOINT_LIMIT)
            if x < joint.lower - LIMIT_TOLERANCE or x > joint.upper + LIMIT_TOLERANCE:
                raise f.error(field, f"joint {name} = {x:g} is outside its limits [{joint.lower:g}, {joint.upper:g}]")
            out[name] = x
        return out

    def collision_links(self, robot, value) -> list:
        f = self.f
        items = f.list(value, "collision_links")
        if not items:
            raise f.error("collision_links", "expected a non-empty list of link names (omit the field to check every link)")
        links = []
        for i, v in enumerate(items):
            name = f.string(v, f"collision_links[{i}]")
            if name not in robot.collision_links:
                what = "link without collision geometry" if name in robot.link_names else "unknown link"
                raise f.error(f"collision_links[{i}]", f"{what} {name!r}; links with geometry: {', '.join(robot.collision_links)}")
            if name not in links:
                links.append(name)
        return links

    def allowed(self, robot, obstacles, value) -> list:
        f = self.f
        items = f.list(value, "allowed_collisions")
        names = list(robot.link_names) + [o.name for o in obstacles]
        pairs = []
        for i, pair in enumerate(items):
            field = f"allowed_collisions[{i}]"
            if not isinstance(pair, list) or len(pair) != 2:
                raise f.error(field, f"expected a pair [name, name] of links or obstacles, got {kind_of(pair)}")
            for j, n in enumerate(pair):
                f.string(n, f"{field}[{j}]")
                if n not in names:
                    raise f.error(f"{field}[{j}]", f"unknown link or obstacle {n!r}; links: {', '.join(robot.link_names)}; "
                                                   f"obstacles: {', '.join(o.name for o in obstacles) or '(none)'}")
            pairs.append((pair[0], pair[1]))
        return pairs

    # ----------------------------------------------------------------- configurations

    def configuration(self, robot, value, field: str) -> np.ndarray:
        f = self.f
        n = robot.dof
        joints = robot.joint_names
        if isinstance(value, list):
            if len(value) != n:
                raise f.error(field, f"expected {n} joint values ({', '.join(joints)}), got {len(value)}")
            q = np.array([f.number(v, f"{field}[{i}]", limit=JOINT_LIMIT) for i, v in enumerate(value)])
            check_limits(f, robot, q, lambda i: f"{field}[{i}]")
        elif isinstance(value, dict):
            f.mapping(value, field)
            if "pose" in value:
                raise f.error(f"{field}.pose", "a pose is only allowed for the goal; give joint values")
            for key in value:
                if key not in joints:
                    raise f.error(f"{field}.{key}", f"not a joint of the planning group; joints: {', '.join(joints)}")
            missing = [j for j in joints if j not in value]
            if missing:
                raise f.error(field, f"missing joint values for {', '.join(missing)} (every planning-group joint is needed)")
            q = np.array([f.number(value[j], f"{field}.{j}", limit=JOINT_LIMIT) for j in joints])
            check_limits(f, robot, q, lambda i: f"{field}.{joints[i]}")
        elif isinstance(value, str):
            states = robot.group_states
            if value not in states:
                raise f.error(field, f"unknown group state {value!r}; states of {robot.name}: {', '.join(states) or '(none)'}"
                                     f" (or give {n} joint values)")
            state = states[value]
            missing = [j for j in joints if j not in state]
            if missing:
                raise f.error(field, f"group state {value!r} does not set {', '.join(missing)}")
            q = np.array([float(state[j]) for j in joints])
            if not np.all(np.isfinite(q)):
                raise f.error(field, f"group state {value!r} has non-finite values")
            check_limits(f, robot, q, lambda i: field)
        else:
            raise f.error(field, f"expected a list of {n} joint values, a mapping joint -> value or a group state name, "
                                 f"got {kind_of(value)}")
        return q

    def acceleration_limits(self, robot, value) -> np.ndarray:
        """(n,) positive joint accelerations, rad/s^2: a list in group order or a mapping joint -> value."""
        f = self.f
        joints = robot.joint_names
        field = "acceleration_limits"
        if isinstance(value, list):
            if len(value) != len(joints):
                raise f.error(field, f"expected {len(joints)} accelerations, rad/s^2 ({', '.join(joints)}), got {len(value)}")
            return np.array([f.number(v, f"{field}[{i}]", positive=True) for i, v in enumerate(value)])
        if isinstance(value, dict):
            for key in value:
                if key not in joints:
                    raise f.error(f"{field}.{key}", f"not a joint of the planning group; joints: {', '.join(joints)}")
            missing = [j for j in joints if j not in value]
            if missing:
                raise f.error(field, f"missing accelerations for {', '.join(missing)} (every planning-group joint is needed)")
            return np.array([f.number(value[j], f"{field}.{j}", positive=True) for j in joints])
        raise f.error(field, f"expected a list of {len(joints)} accelerations (rad/s^2) or a mapping joint -> rad/s^2, "
                             f"got {kind_of(value)}")

    def pose_goal(self, robot, value, field: str) -> PoseGoal:
        """goal: {pose: {link, position, orientation (x, y, z, w), offset, free_axis},
        tolerance: {position (m), orientation (rad)}}."""
        f = self.f
        f.check_keys(value, field, ("pose", "tolerance"), required=("pose",))
        pf = f"{field}.pose"
        pose = f.mapping(value["pose"], pf)
        f.check_keys(pose, pf, ("link", "position", "orientation", "offset", "free_axis"),
                     required=("link", "position"))
        link = f.string(pose["link"], f"{pf}.link")
        if link not in robot.link_names:
            raise f.error(f"{pf}.link", f"unknown link {link!r}; links of {robot.name}: {', '.join(robot.link_names)}")
        position = f.vector(pose["position"], f"{pf}.position", 3)
        quaternion = f.quaternion(pose["orientation"], f"{pf}.orientation") if "orientation" in pose else None
        offset = f.vector(pose["offset"], f"{pf}.offset", 3) if "offset" in pose else np.zeros(3)
        free_axis = None
        if "free_axis" in pose:
            free_axis = f.string(pose["free_axis"], f"{pf}.free_axis")
            if free_axis not in AXES:
                raise f.error(f"{pf}.free_axis", f"expected one of x, y, z (an axis of the link frame), got {free_axis!r}")
            if quaternion is None:
                raise f.error(f"{pf}.free_axis", "needs an orientation (without one the orientation is free)")
        tolerances = {"position": 1e-3, "orientation": 1e-2}
        if "tolerance" in value:
            tf = f"{field}.tolerance"
            tol = f.mapping(value["tolerance"], tf)
            f.check_keys(tol, tf, ("position", "orientation"))
            for key in tol:
                tolerances[key] = f.number(tol[key], f"{tf}.{key}", positive=True)
        try:
            goal = PoseGoal(link, position, quaternion, tolerances["position"], tolerances["orientation"], offset,
                            free_axis)
            goal.check(robot)
        except ScoptError as exc:
            raise f.error(pf, str(exc)) from None
        return goal

    #: path constraint type -> (required keys, optional keys) besides type and link
    _PATH_KEYS = {"orientation": (("orientation",), ("tolerance", "axis")),
                  "box": (("position", "size"), ("orientation", "offset")),
                  "line": (("position", "direction"), ("tolerance", "offset")),
                  "plane": (("position", "normal"), ("tolerance", "offset"))}

    def path_constraints(self, robot, value) -> list:
        """path_constraints: [{type: orientation, link, orientation (x, y, z, w), tolerance (rad), axis}
        or {type: box, link, position, size, orientation, offset} or {type: line | plane, link,
        position, direction | normal, tolerance (m), offset}]."""
        f = self.f
        out = []
        for i, item in enumerate(f.list(value, "path_constraints")):
            field = f"path_constraints[{i}]"
            f.mapping(item, field)
            kind = f.string(f.require(item, "type", field), f"{field}.type")
            if kind not in self._PATH_KEYS:
                raise f.error(f"{field}.type", f"unknown path constraint type {kind!r}; expected one of "
                                               f"{', '.join(self._PATH_KEYS)}")
            required, optional = self._PATH_KEYS[kind]
            f.check_keys(item, field, ("type", "link") + required + optional, required=("link",) + required,
                         context=f" for a {kind} path constraint")
            link = f.string(item["link"], f"{field}.link")
            if link not in robot.link_names:
                raise f.error(f"{field}.link", f"unknown link {link!r}; links of {robot.name}: {', '.join(robot.link_names)}")
            if kind != "orientation":
                out.append(self._position_constraint(item, field, kind, link))
                continue
            q = f.quaternion(item["orientation"], f"{field}.orientation")
            tol = f.number(item["tolerance"], f"{field}.tolerance", positive=True) if "tolerance" in item else 0.1
            axis = None
            if "axis" in item:
                axis = f.string(item["axis"], f"{field}.axis")
                if axis not in AXES:
                    raise f.error(f"{field}.axis", f"expected one of x, y, z (an axis of the link frame), got {axis!r}")
            out.append(OrientationConstraint(link, q, tol, axis))
        return out

    def _position_constraint(self, item, field, kind, link) -> PositionConstraint:
        f = self.f
        position = f.vector(item["position"], f"{field}.position", 3)
        offset = f.vector(item["offset"], f"{field}.offset", 3) if "offset" in item else np.zeros(3)
        if kind == "box":
            size = f.vector(item["size"], f"{field}.size", 3, positive=True)
            q = f.quaternion(item["orientation"], f"{field}.orientation") if "orientation" in item else np.array([0, 0, 0, 1.0])
            return PositionConstraint.box(link, position, size, q, offset)
        key = "direction" if kind == "line" else "normal"
        d = f.vector(item[key], f"{field}.{key}", 3)
        if np.linalg.norm(d) < 1e-9:
            raise f.error(f"{field}.{key}", "expected a non-zero vector")
        tol = f.number(item["tolerance"], f"{field}.tolerance", positive=True) if "tolerance" in item else 1e-3
        make = PositionConstraint.line if kind == "line" else PositionConstraint.plane
        return make(link, position, d, tol, offset)

    # ----------------------------------------------------------------- obstacles

    def obstacles(self, robot, value) -> list:
        f = self.f
        if value is None:
            return []
        items = f.list(value, "obstacles")
        out = [self.obstacle(v, f"obstacles[{i}]") for i, v in enumerate(items)]
        check_obstacle_names(f, robot, [o.name for o in out], lambda i: f"obstacles[{i}].name")
        return out

    def obstacle(self, value, field: str) -> Obstacle:
        f = self.f
        f.mapping(value, field)
        name = f.string(f.require(value, "name", field), f"{field}.name")
        if not name:
            raise f.error(f"{field}.name", "expected a non-empty name")
        kind = f.string(f.require(value, "type", field), f"{field}.type")
        if kind == "point_cloud":
            return self.point_cloud(name, value, field)
        types = obstacle_types()
        if kind not in types:
            raise f.error(f"{field}.type", f"unknown obstacle type {kind!r}; expected one of "
                                           f"{', '.join(list(types) + ['point_cloud'])}")
        required, optional = types[kind]
        f.check_keys(value, field, _OBSTACLE_COMMON + required + optional, context=f" for a {kind} obstacle")
        for key in required:
            f.require(value, key, field)
        shape = SHAPE_TYPES[kind].from_fields(f, value, field)
        position = f.position(value["position"], f"{field}.position") if "position" in value else np.zeros(3)
        q = f.quaternion(value["orientation"], f"{field}.orientation") if "orientation" in value else np.array([0, 0, 0, 1.0])
        return Obstacle(name, shape, pose_matrix(position, q))

    def point_cloud(self, name: str, value, field: str):
        """A `type: point_cloud` entry: file, resolution, fit, self_filter_padding; position and
        orientation place the sensor frame the points are given in."""
        from ..errors import SceneError
        from ..point_cloud import FITS, RESOLUTION_RANGE, PointCloud
        from ..point_files import read_point_file

        f = self.f
        f.check_keys(value, field, _OBSTACLE_COMMON + _POINT_CLOUD_KEYS, context=" for a point_cloud obstacle")
        path = f.file(f.require(value, "file", field), f"{field}.file")
        try:
            points = read_point_file(path)
        except SceneError as exc:
            raise f.error(f"{field}.file", str(exc)) from None
        resolution = (f.number(value["resolution"], f"{field}.resolution", positive=True, limit=(RESOLUTION_RANGE[1], "m"))
                      if "resolution" in value else 0.01)
        if resolution < RESOLUTION_RANGE[0]:
            raise f.error(f"{field}.resolution", f"expected at least {RESOLUTION_RANGE[0]:g} m, got {resolution:g}")
        fit = f.string(value["fit"], f"{field}.fit") if "fit" in value else "cells"
        if fit not in FITS:
            raise f.error(f"{field}.fit", f"expected one of {', '.join(FITS)}, got {fit!r}")
        padding = (f.number(value["self_filter_padding"], f"{field}.self_filter_padding", nonnegative=True,
                            limit=(1.0, "m")) if "self_filter_padding" in value else 0.02)
        position = f.position(value["position"], f"{field}.position") if "position" in value else np.zeros(3)
        q = f.quaternion(value["orientation"], f"{field}.orientation") if "orientation" in value else np.array([0, 0, 0, 1.0])
        try:
            return PointCloud(points, resolution, name, sensor_pose=pose_matrix(position, q), fit=fit, padding=padding)
        except ScoptError as exc:
            raise f.error(f"{field}.file", str(exc)) from None

    # ----------------------------------------------------------------- planner options

    def planner(self, value) -> dict:
        f = self.f
        f.mapping(value, "planner")
        out = {}
        for key, v in value.items():
            try:
                out[key] = check_option(key, v)
            except OverflowError:  # an integer beyond the float range, which scopt.options cannot compare
                raise f.error(f"planner.{key}", f"expected {option_spec(key).describe()}, got {kind_of(v)}") from None
            except OptionError as exc:
                if exc.unknown:
                    raise f.error(f"planner.{key}", f"unknown planner option; valid options: {', '.join(option_names())}") from None
                raise f.error(f"planner.{key}", f"expected {exc.allowed}, got {kind_of(v)}") from None
        return out
