"""Scene files -> `Problem`: scopt's own YAML format and MoveIt PlanningScene + MotionPlanRequest pairs.

    load_scene("scenes/panda_shelf.yaml")                        # native format
    load_scene("scene0001.yaml", "request0001.yaml")             # MoveIt pair, shipped robot
    load_scene("scene.yaml", "request.yaml", urdf=..., srdf=...) # MoveIt pair, your robot

Units are SI (m, rad); quaternions are (x, y, z, w), ROS order. Every bad input raises
`SceneError` with one line: "<file>: <field>: <what was expected>". The format is documented
in scenes/README.md.
"""

from __future__ import annotations

import copy
import math
import os
import re
from dataclasses import fields
from pathlib import Path

import numpy as np
import yaml

from .collision import CollisionWorld, Obstacle
from .errors import RobotModelError, SceneError
from .geometry import Box, Capsule, ConvexMesh, Cylinder, Sphere, load_convex_mesh, pose_matrix
from .errors import OptionError
from .options import check_option, option_names
from .problem import Problem
from . import urdf as _urdf
from .urdf import load_robot, parse_srdf, shipped_robots

__all__ = ["load_scene", "NATIVE_KEYS", "OBSTACLE_TYPES"]

#: Top-level keys of the native format, in documentation order.
NATIVE_KEYS = (
    "name", "description", "robot", "fixed_joints", "collision_links", "self_collision",
    "allowed_collisions", "start", "goal", "obstacles", "planner",
)
_REQUIRED_KEYS = ("robot", "start", "goal")

#: Obstacle type -> its dimension keys (required, optional).
OBSTACLE_TYPES = {
    "box": (("size",), ()),
    "sphere": (("radius",), ()),
    "cylinder": (("radius", "length"), ()),
    "capsule": (("radius", "length"), ()),
    "mesh": (("file",), ("scale",)),
}
_OBSTACLE_COMMON = ("name", "type", "position", "orientation")

_LIMIT_TOLERANCE = 1e-9  # rad or m: values this close outside a limit count as inside


# =========================================================================== entry point


def load_scene(path, request=None, *, urdf=None, srdf=None) -> Problem:
    """The planning problem described by a scene file.

    path: a native scopt scene (YAML), or with `request` a MoveIt `moveit_msgs/PlanningScene`
    YAML whose `MotionPlanRequest` YAML is `request`.
    urdf, srdf: use this robot description instead of the one the scene names (for a MoveIt
    pair, instead of the shipped robot called `robot_model_name`; `srdf` alone pairs a
    shipped URDF with another SRDF).
    Raises SceneError (one line naming the file and the field) for any bad input.
    """
    path = Path(path)
    if request is None:
        return _NativeScene(path, urdf, srdf).problem()
    return _MoveItScene(path, Path(request), urdf, srdf).problem()


# =========================================================================== YAML reading


class _Loader(yaml.SafeLoader):
    """SafeLoader that reads 1e-3 as a float (YAML 1.2) and rejects duplicate keys."""


# YAML 1.1 (PyYAML) reads "1e-3" as a string; accept exponents without a dot, as YAML 1.2 does.
_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)


def _construct_mapping(loader, node, deep=False):
    loader.flatten_mapping(node)
    seen = {}
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=deep)
        try:
            hash(key)
        except TypeError:
            raise yaml.constructor.ConstructorError(
                None, None, "found an unhashable key (a list or mapping used as a key)", key_node.start_mark
            ) from None
        if key in seen:
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicate key {key!r}", key_node.start_mark
            )
        seen[key] = True
    return yaml.SafeLoader.construct_mapping(loader, node, deep=deep)


_Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


def _read_yaml(path: Path, what: str) -> dict:
    """The top-level mapping of a YAML file; SceneError for unreadable or malformed files."""
    if not path.is_file():
        raise SceneError(f"{what} file not found" if not path.exists() else f"{what} path is not a file", path=str(path))
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise SceneError(f"cannot read the {what} file ({type(exc).__name__}: {exc})", path=str(path)) from None
    try:
        data = yaml.load(text, Loader=_Loader)  # noqa: S506 - a SafeLoader subclass
    except yaml.YAMLError as exc:
        raise SceneError(f"malformed YAML: {_yaml_error_text(exc)}", path=str(path)) from None
    if data is None:
        raise SceneError(f"the {what} file is empty; expected a mapping of fields", path=str(path))
    if not isinstance(data, dict):
        raise SceneError(f"expected a mapping of fields at the top level, got {_kind(data)}", path=str(path))
    return data


def _yaml_error_text(exc: yaml.YAMLError) -> str:
    problem = getattr(exc, "problem", None)
    mark = getattr(exc, "problem_mark", None)
    if problem is None:
        return " ".join(str(exc).split())
    context = getattr(exc, "context", None)
    text = f"{context}, {problem}" if context else problem
    if mark is not None:
        text += f" (line {mark.line + 1}, column {mark.column + 1})"
    return " ".join(text.split())


# =========================================================================== field checking


def _kind(value) -> str:
    """Short description of a YAML value for error messages."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return f"boolean {value}".lower()
    if isinstance(value, (int, float)):
        return f"number {value!r}"
    if isinstance(value, str):
        text = value if len(value) <= 40 else value[:37] + "..."
        return f"string {text!r}"
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, list):
        return f"a list of {len(value)}"
    return type(value).__name__


def _join(field: str, key) -> str:
    if isinstance(key, int):
        return f"{field}[{key}]"
    return f"{field}.{key}" if field else str(key)


class _Fields:
    """Typed access to YAML values with errors naming the file and the field path."""

    def __init__(self, path: Path):
        self.path = path

    def error(self, field: str | None, message: str) -> SceneError:
        return SceneError(message, path=str(self.path), field=field or None)

    def mapping(self, value, field: str) -> dict:
        if not isinstance(value, dict):
            raise self.error(field, f"expected a mapping, got {_kind(value)}")
        for key in value:
            if not isinstance(key, str):
                raise self.error(field, f"expected field names (strings) as keys, got {_kind(key)}")
        return value

    def check_keys(self, value: dict, field: str, allowed, required=(), what="field", context="") -> None:
        for key in value:
            if key not in allowed:
                raise self.error(_join(field, key), f"unknown {what} {key!r}{context}; valid {what}s: {', '.join(allowed)}")
        for key in required:
            if key not in value:
                raise self.error(_join(field, key), f"missing required {what} (needed: {', '.join(required)})")

    def require(self, value: dict, key: str, field: str):
        if key not in value:
            raise self.error(_join(field, key), "missing required field")
        return value[key]

    def list(self, value, field: str, length: int | None = None) -> list:
        if not isinstance(value, list):
            raise self.error(field, f"expected a list, got {_kind(value)}")
        if length is not None and len(value) != length:
            raise self.error(field, f"expected a list of {length} values, got {len(value)}")
        return value

    def string(self, value, field: str) -> str:
        if not isinstance(value, str):
            raise self.error(field, f"expected a string, got {_kind(value)}")
        return value

    def boolean(self, value, field: str) -> bool:
        if not isinstance(value, bool):
            raise self.error(field, f"expected true or false, got {_kind(value)}")
        return value

    def number(self, value, field: str, positive: bool = False, nonnegative: bool = False) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.error(field, f"expected a number, got {_kind(value)}")
        x = float(value)
        if not math.isfinite(x):
            raise self.error(field, f"expected a finite number, got {value!r}")
        if positive and not x > 0:
            raise self.error(field, f"expected a positive number, got {value!r}")
        if nonnegative and not x >= 0:
            raise self.error(field, f"expected a non-negative number, got {value!r}")
        return x

    def vector(self, value, field: str, length: int, positive: bool = False) -> np.ndarray:
        items = self.list(value, field, length)
        return np.array([self.number(v, _join(field, i), positive=positive) for i, v in enumerate(items)])

    def xyz(self, value, field: str, keys=("x", "y", "z")) -> np.ndarray:
        """A vector given as a list or as a mapping {x, y, z(, w)} (ROS message style)."""
        if isinstance(value, dict):
            self.check_keys(value, field, keys, required=keys, what="component")
            return np.array([self.number(value[k], _join(field, k)) for k in keys])
        return self.vector(value, field, len(keys))

    def quaternion(self, value, field: str) -> np.ndarray:
        q = self.xyz(value, field, keys=("x", "y", "z", "w"))
        norm = float(np.linalg.norm(q))
        if norm < 1e-9:
            raise self.error(field, f"quaternion (x, y, z, w) must be non-zero, got {q.tolist()}")
        return q / norm

    def file(self, value, field: str) -> Path:
        """A path relative to this file's folder (absolute paths are kept)."""
        text = self.string(value, field)
        if not text:
            raise self.error(field, "expected a file path, got an empty string")
        p = Path(os.path.expanduser(text))
        return p if p.is_absolute() else self.path.parent / p


# =========================================================================== robots

_ROBOT_CACHE: dict = {}


def _file_key(p) -> tuple | None:
    if p is None:
        return None
    p = Path(p)
    try:
        st = p.stat()
    except OSError:
        return (str(p), None)
    return (str(p.resolve()), st.st_mtime_ns, st.st_size)


def _load_robot(urdf, srdf, group):
    """load_robot with a small cache of parsed models (mesh hulls are the slow part).

    Returns a fresh copy each time: callers may change its fixed positions.
    """
    if str(urdf) in shipped_robots():
        folder = _urdf.ROBOTS_DIR / str(urdf)
        urdf_file = folder / f"{urdf}.urdf"
        if srdf is None and (folder / f"{urdf}.srdf").is_file():
            srdf = folder / f"{urdf}.srdf"
    else:
        urdf_file = Path(urdf)
    key = (_file_key(urdf_file), _file_key(srdf), group)
    if key not in _ROBOT_CACHE:
        try:
            robot = load_robot(urdf, srdf=srdf, group=group)
            groups = parse_srdf(srdf, robot.joints)[1] if srdf is not None else {}
        except RobotModelError:
            raise
        except (ValueError, TypeError, KeyError) as exc:  # a malformed description the URDF reader let through
            where = f"{urdf_file}" + (f" / {srdf}" if srdf is not None else "")
            raise RobotModelError(f"{where}: malformed robot description ({type(exc).__name__}: "
                                  f"{' '.join(str(exc).split())})") from None
        if len(_ROBOT_CACHE) > 16:
            _ROBOT_CACHE.clear()
        _ROBOT_CACHE[key] = (robot, groups, srdf)
    robot, groups, srdf = _ROBOT_CACHE[key]
    return copy.deepcopy(robot), dict(groups), srdf


def _robot_for_group(fields_: _Fields, urdf, srdf, group, field: str):
    """The robot with planning group `group` (None: the default group), or SceneError listing groups."""
    try:
        robot, groups, srdf = _load_robot(urdf, srdf, None)
    except RobotModelError as exc:
        raise fields_.error(field, f"cannot load the robot: {exc}") from None
    if group is None or list(robot.joint_names) == groups.get(group):
        return robot
    if group not in groups:
        if not groups:
            raise fields_.error(field, f"unknown planning group {group!r}: robot {robot.name} has no SRDF groups"
                                       + ("" if srdf is not None else " (no SRDF given)"))
        raise fields_.error(field, f"unknown planning group {group!r}; groups of {robot.name}: {', '.join(groups)}")
    try:
        robot, _, _ = _load_robot(urdf, srdf, group)
    except RobotModelError as exc:
        raise fields_.error(field, f"cannot load the robot: {exc}") from None
    return robot


def _unknown_robot_message(name: str) -> str:
    return (f"unknown robot {name!r}; shipped robots: {', '.join(shipped_robots()) or '(none)'}"
            " (or give {urdf: path, srdf: path})")


# =========================================================================== shared checks


def _check_limits(f: _Fields, robot, q: np.ndarray, field_of) -> None:
    """SceneError for the first joint of q outside its limits; field_of(i) names the field."""
    for i, name in enumerate(robot.joint_names):
        lo, hi, v = robot.lower[i], robot.upper[i], q[i]
        if v < lo - _LIMIT_TOLERANCE or v > hi + _LIMIT_TOLERANCE:
            raise f.error(field_of(i), f"joint {name} = {v:g} is outside its limits [{lo:g}, {hi:g}]")


def _check_obstacle_names(f: _Fields, robot, names: list, field_of) -> None:
    links = set(robot.link_names)
    seen = set()
    for i, name in enumerate(names):
        if name in seen:
            raise f.error(field_of(i), f"obstacle name {name!r} is used twice; names must be unique")
        if name in links:
            raise f.error(field_of(i), f"obstacle name {name!r} is also a link of {robot.name}; choose another name")
        seen.add(name)


def _make_world(f: _Fields, robot, obstacles, links, self_collision, allowed, field: str) -> CollisionWorld:
    try:
        return CollisionWorld(robot, obstacles, links=links, self_collision=self_collision, allowed_pairs=allowed)
    except (KeyError, ValueError) as exc:  # pre-checked; kept so that nothing escapes unexplained
        raise f.error(field, str(exc).strip("'\"")) from None


# =========================================================================== native format


class _NativeScene:
    def __init__(self, path: Path, urdf, srdf):
        self.path = path
        self.f = _Fields(path)
        self.urdf_override = urdf
        self.srdf_override = srdf

    def problem(self) -> Problem:
        f = self.f
        data = _read_yaml(self.path, "scene")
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
        goal = self.configuration(robot, data["goal"], "goal")
        options = self.planner(data["planner"]) if "planner" in data else {}
        world = _make_world(f, robot, obstacles, links, self_collision, allowed, "collision_links")
        return Problem(robot, world, start, goal, options=options, name=name, source=str(self.path))

    # ----------------------------------------------------------------- robot

    def robot(self, value):
        f = self.f
        group = urdf = srdf = None
        if isinstance(value, str):
            if value not in shipped_robots() and self.urdf_override is None:
                raise f.error("robot", _unknown_robot_message(value))
            urdf = value
        elif isinstance(value, dict):
            f.mapping(value, "robot")
            f.check_keys(value, "robot", ("name", "urdf", "srdf", "group"))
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
        else:
            raise f.error("robot", f"expected a shipped robot name or a mapping {{urdf, srdf, group}}, got {_kind(value)}")
        if self.urdf_override is not None:  # the caller's robot replaces the scene's
            urdf, srdf = self.urdf_override, None
        if self.srdf_override is not None:
            srdf = self.srdf_override
        return _robot_for_group(f, urdf, srdf, group, "robot.group" if group is not None else "robot")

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
            x = f.number(v, field)
            if x < joint.lower - _LIMIT_TOLERANCE or x > joint.upper + _LIMIT_TOLERANCE:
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
                raise f.error(field, f"expected a pair [name, name] of links or obstacles, got {_kind(pair)}")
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
            q = np.array([f.number(v, f"{field}[{i}]") for i, v in enumerate(value)])
            _check_limits(f, robot, q, lambda i: f"{field}[{i}]")
        elif isinstance(value, dict):
            f.mapping(value, field)
            if "pose" in value:
                raise f.error(f"{field}.pose", "pose goals are not supported yet; give joint values")
            for key in value:
                if key not in joints:
                    raise f.error(f"{field}.{key}", f"not a joint of the planning group; joints: {', '.join(joints)}")
            missing = [j for j in joints if j not in value]
            if missing:
                raise f.error(field, f"missing joint values for {', '.join(missing)} (every planning-group joint is needed)")
            q = np.array([f.number(value[j], f"{field}.{j}") for j in joints])
            _check_limits(f, robot, q, lambda i: f"{field}.{joints[i]}")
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
            _check_limits(f, robot, q, lambda i: field)
        else:
            raise f.error(field, f"expected a list of {n} joint values, a mapping joint -> value or a group state name, "
                                 f"got {_kind(value)}")
        return q

    # ----------------------------------------------------------------- obstacles

    def obstacles(self, robot, value) -> list:
        f = self.f
        if value is None:
            return []
        items = f.list(value, "obstacles")
        out = [self.obstacle(v, f"obstacles[{i}]") for i, v in enumerate(items)]
        _check_obstacle_names(f, robot, [o.name for o in out], lambda i: f"obstacles[{i}].name")
        return out

    def obstacle(self, value, field: str) -> Obstacle:
        f = self.f
        f.mapping(value, field)
        name = f.string(f.require(value, "name", field), f"{field}.name")
        if not name:
            raise f.error(f"{field}.name", "expected a non-empty name")
        kind = f.string(f.require(value, "type", field), f"{field}.type")
        if kind not in OBSTACLE_TYPES:
            raise f.error(f"{field}.type", f"unknown obstacle type {kind!r}; expected one of {', '.join(OBSTACLE_TYPES)}")
        required, optional = OBSTACLE_TYPES[kind]
        f.check_keys(value, field, _OBSTACLE_COMMON + required + optional, context=f" for a {kind} obstacle")
        for key in required:
            f.require(value, key, field)
        if kind == "box":
            shape = Box(tuple(f.vector(value["size"], f"{field}.size", 3, positive=True)))
        elif kind == "sphere":
            shape = Sphere(f.number(value["radius"], f"{field}.radius", positive=True))
        elif kind in ("cylinder", "capsule"):
            r = f.number(value["radius"], f"{field}.radius", positive=True)
            h = f.number(value["length"], f"{field}.length", positive=kind == "cylinder", nonnegative=True)
            shape = Cylinder(r, h) if kind == "cylinder" else Capsule(r, h)
        else:
            mesh_path = f.file(value["file"], f"{field}.file")
            scale = f.vector(value["scale"], f"{field}.scale", 3, positive=True) if "scale" in value else np.ones(3)
            try:
                shape = load_convex_mesh(mesh_path, scale=scale)
            except SceneError as exc:
                raise f.error(f"{field}.file", str(exc)) from None
        position = f.vector(value["position"], f"{field}.position", 3) if "position" in value else np.zeros(3)
        q = f.quaternion(value["orientation"], f"{field}.orientation") if "orientation" in value else np.array([0, 0, 0, 1.0])
        return Obstacle(name, shape, pose_matrix(position, q))

    # ----------------------------------------------------------------- planner options

    def planner(self, value) -> dict:
        f = self.f
        f.mapping(value, "planner")
        out = {}
        for key, v in value.items():
            try:
                out[key] = check_option(key, v)
            except OptionError as exc:
                if exc.unknown:
                    raise f.error(f"planner.{key}", f"unknown planner option; valid options: {', '.join(option_names())}") from None
                raise f.error(f"planner.{key}", f"expected {exc.allowed}, got {_kind(v)}") from None
        return out


# =========================================================================== MoveIt import

# shape_msgs/SolidPrimitive type constants
_PRIMITIVE_TYPES = {1: "box", 2: "sphere", 3: "cylinder", 4: "cone"}
_WORLD_FRAMES = ("", "world", "/world", "map")


class _MoveItScene:
    def __init__(self, scene_path: Path, request_path: Path, urdf, srdf):
        self.scene_path = scene_path
        self.request_path = request_path
        self.fs = _Fields(scene_path)
        self.fr = _Fields(request_path)
        self.urdf = urdf
        self.srdf = srdf

    def problem(self) -> Problem:
        scene = _read_yaml(self.scene_path, "PlanningScene")
        request = _read_yaml(self.request_path, "MotionPlanRequest")
        robot = self.robot(scene, request)
        frames = self.fixed_frames(scene, robot)
        self.check_virtual_joint(self.fs, scene.get("robot_state"), "robot_state")
        self.check_virtual_joint(self.fr, request.get("start_state"), "start_state")
        start, held = self.start(robot, request)
        robot.set_fixed_positions(held)
        goal = self.goal(robot, request, held)
        obstacles, groups = self.obstacles(robot, scene, frames)
        allowed = self.allowed(robot, scene, groups)
        world = _make_world(self.fs, robot, obstacles, None, True, allowed, "world.collision_objects")
        name = f"{self.scene_path.resolve().parent.name}/{self.scene_path.stem}"
        return Problem(robot, world, start, goal, options={}, name=name,
                       source=f"{self.scene_path} + {self.request_path}")

    # ----------------------------------------------------------------- robot

    def robot(self, scene, request):
        fs, fr = self.fs, self.fr
        group = None
        if "group_name" in request:
            group = fr.string(request["group_name"], "group_name") or None
        if self.urdf is not None:
            urdf = self.urdf
            if not Path(urdf).is_file():
                raise SceneError("URDF file not found", path=str(urdf))
        else:
            model = fs.string(fs.require(scene, "robot_model_name", ""), "robot_model_name")
            if model not in shipped_robots():
                raise fs.error("robot_model_name", f"unknown robot {model!r}; shipped robots: "
                                                   f"{', '.join(shipped_robots()) or '(none)'} (or pass urdf=/srdf=, --urdf/--srdf)")
            urdf = model
        if self.srdf is not None and not Path(self.srdf).is_file():
            raise SceneError("SRDF file not found", path=str(self.srdf))
        return _robot_for_group(fr if group is not None else fs, urdf, self.srdf, group,
                                "group_name" if group is not None else "robot_model_name")

    def _transform(self, f: _Fields, value, field: str) -> np.ndarray:
        """geometry_msgs/Transform {translation, rotation} as (4, 4)."""
        f.mapping(value, field)
        t = f.xyz(value["translation"], f"{field}.translation") if "translation" in value else np.zeros(3)
        r = f.quaternion(value["rotation"], f"{field}.rotation") if "rotation" in value else np.array([0, 0, 0, 1.0])
        return pose_matrix(t, r)

    def _pose(self, f: _Fields, value, field: str) -> np.ndarray:
        """geometry_msgs/Pose {position, orientation} as (4, 4)."""
        f.mapping(value, field)
        p = f.xyz(value["position"], f"{field}.position") if "position" in value else np.zeros(3)
        q = f.quaternion(value["orientation"], f"{field}.orientation") if "orientation" in value else np.array([0, 0, 0, 1.0])
        return pose_matrix(p, q)

    @staticmethod
    def _is_identity(T, tol=1e-9) -> bool:
        return bool(np.allclose(T, np.eye(4), atol=tol))

    def fixed_frames(self, scene, robot) -> set:
        """Frames that coincide with the robot's base: SceneError for a non-identity transform (not supported)."""
        fs = self.fs
        frames = set(_WORLD_FRAMES) | {robot.root}
        if "fixed_frame_transforms" not in scene or scene["fixed_frame_transforms"] is None:
            return frames
        for i, item in enumerate(fs.list(scene["fixed_frame_transforms"], "fixed_frame_transforms")):
            field = f"fixed_frame_transforms[{i}]"
            fs.mapping(item, field)
            T = self._transform(fs, item.get("transform", {}), f"{field}.transform")
            child = item.get("child_frame_id", "")
            fs.string(child, f"{field}.child_frame_id")
            if not self._is_identity(T):
                raise fs.error(f"{field}.transform", f"non-identity transform to frame {child!r} is not supported; "
                                                     "scopt plans with the robot base at the world origin")
            frames.add(child)
        return frames

    def check_virtual_joint(self, f: _Fields, state, field: str) -> None:
        """The robot base must sit at the world origin (MoveIt's virtual joint at identity)."""
        if not isinstance(state, dict) or not isinstance(state.get("multi_dof_joint_state"), dict):
            return
        md = state["multi_dof_joint_state"]
        field = f"{field}.multi_dof_joint_state.transforms"
        transforms = md.get("transforms") or []
        for i, t in enumerate(f.list(transforms, field)):
            T = self._transform(f, t, f"{field}[{i}]")
            if not self._is_identity(T):
                raise f.error(f"{field}[{i}]", "the robot base is moved away from the world origin (virtual joint); "
                                               "this is not supported, expected translation 0 and rotation [0, 0, 0, 1]")

    # ----------------------------------------------------------------- start and goal

    def _joint_kind(self, robot, name) -> str:
        if name in robot.joint_names:
            return "group"
        if name not in robot.all_joint_names:
            return "unknown"
        j = robot.joint(name)
        if not j.movable:
            return "fixed"
        if j.mimic is not None:
            return "mimic"
        return "other"

    def start(self, robot, request):
        fr = self.fr
        state = fr.mapping(fr.require(request, "start_state", ""), "start_state")
        js = fr.mapping(fr.require(state, "joint_state", "start_state"), "start_state.joint_state")
        field = "start_state.joint_state"
        names = fr.list(fr.require(js, "name", field), f"{field}.name")
        positions = fr.list(fr.require(js, "position", field), f"{field}.position")
        if len(names) != len(positions):
            raise fr.error(f"{field}.position", f"expected {len(names)} positions (one per name), got {len(positions)}")
        values, held = {}, {}
        for i, (name, v) in enumerate(zip(names, positions)):
            fr.string(name, f"{field}.name[{i}]")
            x = fr.number(v, f"{field}.position[{i}]")
            kind = self._joint_kind(robot, name)
            if kind == "unknown":
                raise fr.error(f"{field}.name[{i}]", f"unknown joint {name!r}; joints of {robot.name}: {', '.join(robot.all_joint_names)}")
            if name in values or name in held:
                raise fr.error(f"{field}.name[{i}]", f"joint {name} is listed twice")
            if kind == "group":
                values[name] = x
            elif kind == "other":
                j = robot.joint(name)
                if x < j.lower - _LIMIT_TOLERANCE or x > j.upper + _LIMIT_TOLERANCE:
                    raise fr.error(f"{field}.position[{i}]", f"joint {name} = {x:g} is outside its limits [{j.lower:g}, {j.upper:g}]")
                held[name] = x
            # fixed joints (e.g. the Panda fingers, whose opening is built into the URDF) and mimic joints: ignored
        missing = [j for j in robot.joint_names if j not in values]
        if missing:
            raise fr.error(f"{field}.name", f"missing planning-group joints {', '.join(missing)}")
        q = np.array([values[j] for j in robot.joint_names])
        index = {n: i for i, n in enumerate(names)}
        _check_limits(fr, robot, q, lambda i: f"{field}.position[{index[robot.joint_names[i]]}]")
        return q, held

    def goal(self, robot, request, held) -> np.ndarray:
        fr = self.fr
        goals = fr.list(fr.require(request, "goal_constraints", ""), "goal_constraints")
        if not goals:
            raise fr.error("goal_constraints", "expected at least one set of goal constraints, got an empty list")
        field = "goal_constraints[0]"
        c = fr.mapping(goals[0], field)
        for key in ("position_constraints", "orientation_constraints", "visibility_constraints"):
            if c.get(key):
                raise fr.error(f"{field}.{key}", "pose goals are not supported yet; give joint values (joint_constraints)")
        items = fr.list(fr.require(c, "joint_constraints", field), f"{field}.joint_constraints")
        values = {}
        where = {}
        for i, jc in enumerate(items):
            jf = f"{field}.joint_constraints[{i}]"
            fr.mapping(jc, jf)
            name = fr.string(fr.require(jc, "joint_name", jf), f"{jf}.joint_name")
            x = fr.number(fr.require(jc, "position", jf), f"{jf}.position")
            for key in ("tolerance_above", "tolerance_below", "weight"):
                if key in jc:
                    fr.number(jc[key], f"{jf}.{key}")
            kind = self._joint_kind(robot, name)
            if kind == "unknown":
                raise fr.error(f"{jf}.joint_name", f"unknown joint {name!r}; joints of {robot.name}: {', '.join(robot.all_joint_names)}")
            if name in values:
                raise fr.error(f"{jf}.joint_name", f"joint {name} is constrained twice")
            if kind == "group":
                values[name] = x
                where[name] = jf
            elif kind == "other" and abs(x - held.get(name, 0.0)) > 1e-6:
                raise fr.error(f"{jf}.position", f"joint {name} is outside the planning group and held at "
                                                 f"{held.get(name, 0.0):g} from the start; the goal cannot move it")
        missing = [j for j in robot.joint_names if j not in values]
        if missing:
            raise fr.error(f"{field}.joint_constraints", f"missing planning-group joints {', '.join(missing)}")
        q = np.array([values[j] for j in robot.joint_names])
        _check_limits(fr, robot, q, lambda i: f"{where[robot.joint_names[i]]}.position")
        return q

    # ----------------------------------------------------------------- obstacles

    def obstacles(self, robot, scene, frames):
        """Obstacles of world.collision_objects and, per object id, the names of its shapes."""
        fs = self.fs
        world = scene.get("world")
        if world is None:
            return [], {}
        fs.mapping(world, "world")
        objects = world.get("collision_objects") or []
        fs.list(objects, "world.collision_objects")
        out, groups = [], {}
        for i, obj in enumerate(objects):
            field = f"world.collision_objects[{i}]"
            fs.mapping(obj, field)
            oid = fs.string(fs.require(obj, "id", field), f"{field}.id")
            if not oid:
                raise fs.error(f"{field}.id", "expected a non-empty object id")
            if oid in groups:
                raise fs.error(f"{field}.id", f"object id {oid!r} is used twice")
            op = obj.get("operation", 0)
            if op not in (0, "ADD", "add", "\x00", b"\x00", None):
                raise fs.error(f"{field}.operation", f"only ADD (0) objects are supported, got {op!r}")
            header = obj.get("header")
            if isinstance(header, dict) and "frame_id" in header:
                frame = fs.string(header["frame_id"], f"{field}.header.frame_id")
                if frame not in frames:
                    raise fs.error(f"{field}.header.frame_id", f"frame {frame!r} is not supported; expected one of "
                                                               f"{', '.join(repr(x) for x in sorted(frames))}")
            T_obj = self._pose(fs, obj["pose"], f"{field}.pose") if obj.get("pose") is not None else np.eye(4)
            if obj.get("planes"):
                raise fs.error(f"{field}.planes", "plane obstacles are not supported")
            shapes = []
            shapes += self.primitives(obj, field)
            shapes += self.meshes(obj, field)
            names = []
            for k, (shape, T) in enumerate(shapes):
                name = oid if k == 0 else f"{oid}/{k}"
                names.append(name)
                out.append(Obstacle(name, shape, T_obj @ T))
            groups[oid] = names
        _check_obstacle_names(fs, robot, [o.name for o in out], lambda i: "world.collision_objects")
        return out, groups

    def _poses(self, obj, key, count, field):
        fs = self.fs
        poses = obj.get(key) or []
        fs.list(poses, f"{field}.{key}")
        if len(poses) != count:
            raise fs.error(f"{field}.{key}", f"expected {count} pose(s), one per shape, got {len(poses)}")
        return [self._pose(fs, p, f"{field}.{key}[{k}]") for k, p in enumerate(poses)]

    def primitives(self, obj, field):
        fs = self.fs
        prims = obj.get("primitives") or []
        fs.list(prims, f"{field}.primitives")
        poses = self._poses(obj, "primitive_poses", len(prims), field)
        out = []
        for k, prim in enumerate(prims):
            pf = f"{field}.primitives[{k}]"
            fs.mapping(prim, pf)
            t = fs.require(prim, "type", pf)
            kind = _PRIMITIVE_TYPES.get(t) if isinstance(t, int) and not isinstance(t, bool) else (
                t.lower() if isinstance(t, str) else None)
            if kind not in ("box", "sphere", "cylinder", "cone"):
                raise fs.error(f"{pf}.type", f"unknown primitive type {t!r}; expected box, sphere or cylinder")
            if kind == "cone":
                raise fs.error(f"{pf}.type", "cone primitives are not supported; expected box, sphere or cylinder")
            df = f"{pf}.dimensions"
            dims = fs.require(prim, "dimensions", pf)
            if kind == "box":
                shape = Box(tuple(fs.vector(dims, df, 3, positive=True)))
            elif kind == "sphere":
                (r,) = fs.vector(dims, df, 1, positive=True)
                shape = Sphere(r)
            else:
                h, r = fs.vector(dims, df, 2, positive=True)  # [height, radius]
                shape = Cylinder(r, h)
            out.append((shape, poses[k]))
        return out

    def meshes(self, obj, field):
        fs = self.fs
        meshes = obj.get("meshes") or []
        fs.list(meshes, f"{field}.meshes")
        poses = self._poses(obj, "mesh_poses", len(meshes), field)
        out = []
        for k, mesh in enumerate(meshes):
            mf = f"{field}.meshes[{k}]"
            fs.mapping(mesh, mf)
            verts = fs.list(fs.require(mesh, "vertices", mf), f"{mf}.vertices")
            pts = np.array([fs.xyz(v, f"{mf}.vertices[{j}]") for j, v in enumerate(verts)]).reshape(-1, 3)
            tris = fs.list(mesh.get("triangles") or [], f"{mf}.triangles")
            for j, tri in enumerate(tris):
                tf = f"{mf}.triangles[{j}]"
                idx = tri.get("vertex_indices") if isinstance(tri, dict) else tri
                idx = fs.list(idx, f"{tf}.vertex_indices" if isinstance(tri, dict) else tf, 3)
                for v in idx:
                    if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v < len(pts):
                        raise fs.error(tf, f"expected three vertex indices in 0..{len(pts) - 1}, got {idx}")
            try:
                shape = ConvexMesh.from_points(pts, source=f"{self.scene_path}:{mf}")
            except ValueError as exc:
                raise fs.error(f"{mf}.vertices", f"mesh is not usable as a convex body: {exc}") from None
            out.append((shape, poses[k]))
        return out

    # ----------------------------------------------------------------- allowed collision matrix

    def allowed(self, robot, scene, groups) -> list:
        """Pairs the ACM marks true, as link / obstacle names (an object id stands for all its shapes)."""
        fs = self.fs
        acm = scene.get("allowed_collision_matrix")
        if acm is None:
            return []
        field = "allowed_collision_matrix"
        fs.mapping(acm, field)
        links = set(robot.link_names)

        def expand(name):
            if name in groups:
                return groups[name]
            return [name] if name in links else []  # names of neither (attached objects, ...) change nothing

        names = fs.list(acm.get("entry_names") or [], f"{field}.entry_names")
        for i, n in enumerate(names):
            fs.string(n, f"{field}.entry_names[{i}]")
        rows = fs.list(acm.get("entry_values") or [], f"{field}.entry_values", len(names))
        pairs = set()
        for i, row in enumerate(rows):
            rf = f"{field}.entry_values[{i}]"
            if isinstance(row, dict):
                row = row.get("enabled")
                rf += ".enabled"
            fs.list(row, rf, len(names))
            for j, v in enumerate(row):
                if fs.boolean(v, f"{rf}[{j}]") and i != j:
                    for a in expand(names[i]):
                        for b in expand(names[j]):
                            pairs.add(frozenset((a, b)))
        default_names = fs.list(acm.get("default_entry_names") or [], f"{field}.default_entry_names")
        default_values = fs.list(acm.get("default_entry_values") or [], f"{field}.default_entry_values", len(default_names))
        everything = list(links) + [n for ns in groups.values() for n in ns]
        for i, (n, v) in enumerate(zip(default_names, default_values)):
            fs.string(n, f"{field}.default_entry_names[{i}]")
            if fs.boolean(v, f"{field}.default_entry_values[{i}]"):
                for a in expand(n):
                    for b in everything:
                        if a != b:
                            pairs.add(frozenset((a, b)))
        return [tuple(sorted(p)) for p in pairs if len(p) == 2]
