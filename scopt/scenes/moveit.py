"""MoveIt import: a `moveit_msgs/PlanningScene` YAML and a `MotionPlanRequest` YAML -> `Problem`.

Joint goals (`joint_constraints`) or pose goals (`position_constraints` with an optional
`orientation_constraints`, as `scopt.PoseGoal`); the robot base must sit at the world origin. Obstacles are the scene's
collision objects (box, sphere and cylinder primitives, meshes as their convex hulls).
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from ..collision import Obstacle
from ..errors import RobotModelWarning, SceneError, ScoptError
from ..geometry import MAX_EXTENT, Box, ConvexMesh, Cylinder, Sphere, pose_matrix
from ..goals import OrientationConstraint, PoseGoal
from ..problem import Problem
from ..urdf import shipped_robots
from .fields import (JOINT_LIMIT, LIMIT_TOLERANCE, Fields, check_limits, check_obstacle_names, make_world, merge_choice,
                     read_yaml, robot_for_group)

__all__ = ["load_moveit_scene"]


def load_moveit_scene(scene, request, urdf=None, srdf=None, choice=None) -> Problem:
    """The problem of a MoveIt PlanningScene file and its MotionPlanRequest file; `urdf`/`srdf`
    replace the shipped robot the scene names (`robot_model_name`); choice: package_path and
    the group choices of `scopt.load_robot` (a group chosen here replaces `group_name`).

    Joints of the request that the robot does not have (a trimmed URDF: a mobile base's wheels)
    are ignored with a `RobotModelWarning` listing them; the planning group's joints must all
    be in the start state and the joint goal."""
    return _MoveItScene(Path(scene), Path(request), urdf, srdf, choice).problem()


_PRIMITIVE_TYPES = {1: "box", 2: "sphere", 3: "cylinder", 4: "cone"}
_WORLD_FRAMES = ("", "world", "/world", "map")
# SolidPrimitive kind -> (number of dimensions, the shape of those dimensions)
_PRIMITIVE_SHAPES = {
    "box": (3, lambda d: Box(tuple(d))),
    "sphere": (1, lambda d: Sphere(d[0])),
    "cylinder": (2, lambda d: Cylinder(d[1], d[0])),  # dimensions [height, radius]
}


class _MoveItScene:
    def __init__(self, scene_path: Path, request_path: Path, urdf, srdf, choice=None):
        self.choice = dict(choice or {})
        self.scene_path = scene_path
        self.request_path = request_path
        self.fs = Fields(scene_path)
        self.fr = Fields(request_path)
        self.urdf = urdf
        self.srdf = srdf

    def problem(self) -> Problem:
        scene = read_yaml(self.scene_path, "PlanningScene")
        request = read_yaml(self.request_path, "MotionPlanRequest")
        robot = self.robot(scene, request)
        frames = self.fixed_frames(scene, robot)
        self.check_virtual_joint(self.fs, scene.get("robot_state"), "robot_state")
        self.check_virtual_joint(self.fr, request.get("start_state"), "start_state")
        start, held = self.start(robot, request)
        robot.set_fixed_positions(held)
        goal = self.goal(robot, request, held, frames)
        obstacles, groups = self.obstacles(robot, scene, frames)
        allowed = self.allowed(robot, scene, groups)
        world = make_world(self.fs, robot, obstacles, None, True, allowed, "world.collision_objects")
        name = f"{self.scene_path.resolve().parent.name}/{self.scene_path.stem}"
        path = self.path_constraints(robot, request, frames)
        return Problem(robot, world, start, goal, options={}, name=name,
                       source=f"{self.scene_path} + {self.request_path}", path_constraints=path)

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
        custom = self.urdf is not None or self.srdf is not None  # errors of the caller's files name those files
        selection = merge_choice({} if group is None else {"group": group}, self.choice)
        from_request = selection.get("group") == group and group is not None
        group = selection.pop("group", None)
        return robot_for_group(fr if from_request else fs, urdf, self.srdf, group,
                               "group_name" if from_request else "robot_model_name",
                               None if custom else "robot_model_name", selection)

    def _transform(self, f: Fields, value, field: str) -> np.ndarray:
        """geometry_msgs/Transform {translation, rotation} as (4, 4)."""
        f.mapping(value, field)
        t = f.position(value["translation"], f"{field}.translation") if "translation" in value else np.zeros(3)
        r = f.quaternion(value["rotation"], f"{field}.rotation") if "rotation" in value else np.array([0, 0, 0, 1.0])
        return pose_matrix(t, r)

    def _pose(self, f: Fields, value, field: str) -> np.ndarray:
        """geometry_msgs/Pose {position, orientation} as (4, 4)."""
        f.mapping(value, field)
        p = f.position(value["position"], f"{field}.position") if "position" in value else np.zeros(3)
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

    def check_virtual_joint(self, f: Fields, state, field: str) -> None:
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

    def _warn_unknown(self, robot, names: list, field: str) -> None:
        """A RobotModelWarning listing the request's joints that the robot lacks (ignored)."""
        if names:
            warnings.warn(f"{self.request_path}: {field}: ignored {len(names)} joint(s) that {robot.name} does not "
                          f"have: {', '.join(names)}", RobotModelWarning, stacklevel=5)

    def start(self, robot, request):
        fr = self.fr
        state = fr.mapping(fr.require(request, "start_state", ""), "start_state")
        js = fr.mapping(fr.require(state, "joint_state", "start_state"), "start_state.joint_state")
        field = "start_state.joint_state"
        names = fr.list(fr.require(js, "name", field), f"{field}.name")
        positions = fr.list(fr.require(js, "position", field), f"{field}.position")
        if len(names) != len(positions):
            raise fr.error(f"{field}.position", f"expected {len(names)} positions (one per name), got {len(positions)}")
        values, held, unknown = {}, {}, []
        for i, (name, v) in enumerate(zip(names, positions)):
            fr.string(name, f"{field}.name[{i}]")
            x = fr.number(v, f"{field}.position[{i}]", limit=JOINT_LIMIT)
            kind = self._joint_kind(robot, name)
            if kind == "unknown":
                unknown.append(name)
                continue
            if name in values or name in held:
                raise fr.error(f"{field}.name[{i}]", f"joint {name} is listed twice")
            if kind == "group":
                values[name] = x
            elif kind == "other":
                j = robot.joint(name)
                if x < j.lower - LIMIT_TOLERANCE or x > j.upper + LIMIT_TOLERANCE:
                    raise fr.error(f"{field}.position[{i}]", f"joint {name} = {x:g} is outside its limits [{j.lower:g}, {j.upper:g}]")
                held[name] = x
            # fixed joints (e.g. the Panda fingers, whose opening is built into the URDF) and mimic joints: ignored
        self._warn_unknown(robot, unknown, f"{field}.name")
        missing = [j for j in robot.joint_names if j not in values]
        if missing:
            raise fr.error(f"{field}.name", f"missing planning-group joints {', '.join(missing)}")
        q = np.array([values[j] for j in robot.joint_names])
        index = {n: i for i, n in enumerate(names)}
        check_limits(fr, robot, q, lambda i: f"{field}.position[{index[robot.joint_names[i]]}]")
        return q, held

    def goal(self, robot, request, held, frames=()):
        fr = self.fr
        goals = fr.list(fr.require(request, "goal_constraints", ""), "goal_constraints")
        if not goals:
            raise fr.error("goal_constraints", "expected at least one set of goal constraints, got an empty list")
        field = "goal_constraints[0]"
        c = fr.mapping(goals[0], field)
        if c.get("visibility_constraints"):
            raise fr.error(f"{field}.visibility_constraints", "visibility constraints are not supported")
        pose_keys = [k for k in ("position_constraints", "orientation_constraints") if c.get(k)]
        if pose_keys:
            if c.get("joint_constraints"):
                raise fr.error(f"{field}.joint_constraints", "expected either joint_constraints (a joint goal) or "
                                                             "position/orientation constraints (a pose goal), not both")
            return self.pose_goal(robot, c, field, frames)
        items = fr.list(fr.require(c, "joint_constraints", field), f"{field}.joint_constraints")
        values, where, unknown = {}, {}, []
        for i, jc in enumerate(items):
            jf = f"{field}.joint_constraints[{i}]"
            fr.mapping(jc, jf)
            name = fr.string(fr.require(jc, "joint_name", jf), f"{jf}.joint_name")
            x = fr.number(fr.require(jc, "position", jf), f"{jf}.position", limit=JOINT_LIMIT)
            for key in ("tolerance_above", "tolerance_below", "weight"):
                if key in jc:
                    fr.number(jc[key], f"{jf}.{key}")
            kind = self._joint_kind(robot, name)
            if kind == "unknown":
                unknown.append(name)
                continue
            if name in values:
                raise fr.error(f"{jf}.joint_name", f"joint {name} is constrained twice")
            if kind == "group":
                values[name] = x
                where[name] = jf
            elif kind == "other" and abs(x - held.get(name, robot.fixed_positions.get(name, 0.0))) > 1e-6:
                at = held.get(name, robot.fixed_positions.get(name, 0.0))
                raise fr.error(f"{jf}.position", f"joint {name} is outside the planning group and held at "
                                                 f"{at:g} from the start; the goal cannot move it")
        self._warn_unknown(robot, unknown, f"{field}.joint_constraints")
        missing = [j for j in robot.joint_names if j not in values]
        if missing:
            raise fr.error(f"{field}.joint_constraints", f"missing planning-group joints {', '.join(missing)}")
        q = np.array([values[j] for j in robot.joint_names])
        check_limits(fr, robot, q, lambda i: f"{where[robot.joint_names[i]]}.position")
        return q

    def _frame(self, value: dict, field: str, frames) -> None:
        """header.frame_id, if given, must be the world (the robot base)."""
        fr = self.fr
        header = value.get("header")
        if header is None:
            return
        fr.mapping(header, f"{field}.header")
        frame = header.get("frame_id", "")
        fr.string(frame, f"{field}.header.frame_id")
        if frames and frame not in frames:
            raise fr.error(f"{field}.header.frame_id", f"frame {frame!r} is not the planning frame; expected one of "
                                                       f"{', '.join(repr(f) for f in sorted(frames))}")

    def _orientation(self, oc: dict, of: str, frames):
        """(link, quaternion x, y, z, w, tolerance rad, free axis or None) of an OrientationConstraint."""
        fr = self.fr
        fr.mapping(oc, of)
        self._frame(oc, of, frames)
        link = fr.string(fr.require(oc, "link_name", of), f"{of}.link_name")
        quaternion = fr.quaternion(fr.require(oc, "orientation", of), f"{of}.orientation")
        tols = {}
        for axis in "xyz":
            key = f"absolute_{axis}_axis_tolerance"
            tols[axis] = fr.number(oc[key], f"{of}.{key}", positive=True) if key in oc else 1e-2
        free = [a for a in "xyz" if tols[a] >= np.pi]
        if len(free) > 1:
            raise fr.error(of, "at most one free axis (tolerance >= pi) is supported; drop the orientation "
                               "constraint for a free orientation")
        free_axis = free[0] if free else None
        return link, quaternion, min(tols[a] for a in "xyz" if a not in free), free_axis

    def path_constraints(self, robot, request, frames) -> list:
        """path_constraints.orientation_constraints -> OrientationConstraints (other kinds: an error)."""
        fr = self.fr
        pc = request.get("path_constraints")
        if not pc:
            return []
        fr.mapping(pc, "path_constraints")
        for key in ("position_constraints", "joint_constraints", "visibility_constraints"):
            if pc.get(key):
                raise fr.error(f"path_constraints.{key}", "only orientation path constraints are supported")
        out = []
        for i, oc in enumerate(fr.list(pc.get("orientation_constraints") or [], "path_constraints.orientation_constraints")):
            of = f"path_constraints.orientation_constraints[{i}]"
            link, q, tol, axis = self._orientation(oc, of, frames)
            if link not in robot.link_names:
                raise fr.error(f"{of}.link_name", f"unknown link {link!r}; links of {robot.name}: {', '.join(robot.link_names)}")
            out.append(OrientationConstraint(link, q, tol, axis))
        return out

    def pose_goal(self, robot, c: dict, field: str, frames) -> PoseGoal:
        """position_constraints[0] (link_name, target_point_offset, constraint_region: one box or
        sphere primitive with its pose; the region's centre is the target and its inscribed
        ball the position tolerance) and orientation_constraints[0] (link_name, orientation
        x, y, z, w; the smallest absolute_x/y/z_axis_tolerance is the orientation tolerance,
        an axis whose tolerance is >= pi is free) -> PoseGoal."""
        fr = self.fr
        pcs = fr.list(c.get("position_constraints") or [], f"{field}.position_constraints")
        ocs = fr.list(c.get("orientation_constraints") or [], f"{field}.orientation_constraints")
        if not pcs:
            raise fr.error(f"{field}.position_constraints", "an orientation constraint alone is not supported; "
                                                            "give a position constraint for the same link")
        if len(pcs) > 1:
            raise fr.error(f"{field}.position_constraints", f"expected one position constraint, got {len(pcs)}")
        if len(ocs) > 1:
            raise fr.error(f"{field}.orientation_constraints", f"expected at most one orientation constraint, got {len(ocs)}")
        pf = f"{field}.position_constraints[0]"
        pc = fr.mapping(pcs[0], pf)
        self._frame(pc, pf, frames)
        link = fr.string(fr.require(pc, "link_name", pf), f"{pf}.link_name")
        if link not in robot.link_names:
            raise fr.error(f"{pf}.link_name", f"unknown link {link!r}; links of {robot.name}: {', '.join(robot.link_names)}")
        offset = fr.xyz(pc["target_point_offset"], f"{pf}.target_point_offset") if "target_point_offset" in pc else np.zeros(3)
        rf = f"{pf}.constraint_region"
        region = fr.mapping(fr.require(pc, "constraint_region", pf), rf)
        if region.get("meshes"):
            raise fr.error(f"{rf}.meshes", "mesh regions are not supported; expected one box or sphere primitive")
        prims = fr.list(region.get("primitives") or [], f"{rf}.primitives")
        poses = fr.list(region.get("primitive_poses") or [], f"{rf}.primitive_poses")
        if len(prims) != 1:
            raise fr.error(f"{rf}.primitives", f"expected one box or sphere primitive, got {len(prims)}")
        if len(poses) != 1:
            raise fr.error(f"{rf}.primitive_poses", f"expected one pose (the region's centre), got {len(poses)}")
        prim = fr.mapping(prims[0], f"{rf}.primitives[0]")
        t = fr.require(prim, "type", f"{rf}.primitives[0]")
        kind = _PRIMITIVE_TYPES.get(t) if isinstance(t, int) and not isinstance(t, bool) else (
            t.lower() if isinstance(t, str) else None)
        if kind not in ("box", "sphere"):
            raise fr.error(f"{rf}.primitives[0].type", f"expected a box or sphere region, got {t!r}")
        dims = fr.vector(fr.require(prim, "dimensions", f"{rf}.primitives[0]"), f"{rf}.primitives[0].dimensions",
                         3 if kind == "box" else 1, positive=True)
        tolerance = float(dims[0]) if kind == "sphere" else 0.5 * float(dims.min())
        target = self._pose(fr, poses[0], f"{rf}.primitive_poses[0]")[:3, 3]
        quaternion, orientation_tolerance, free_axis = None, 1e-2, None
        if ocs:
            of = f"{field}.orientation_constraints[0]"
            olink, quaternion, orientation_tolerance, free_axis = self._orientation(ocs[0], of, frames)
            if olink != link:
                raise fr.error(f"{of}.link_name", f"expected the position constraint's link {link!r}, got {olink!r}")
        try:
            goal = PoseGoal(link, target, quaternion, tolerance, orientation_tolerance, offset, free_axis)
            goal.check(robot)
        except ScoptError as exc:
            raise fr.error(pf, str(exc)) from None
        return goal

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
            _check_frame(fs, obj.get("header"), field, frames)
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
        check_obstacle_names(fs, robot, [o.name for o in out], lambda i: "world.collision_objects")
        if world.get("octomap"):
            tree = self.octomap(world["octomap"], frames)
            if tree.boxes().size:
                out.append(tree)
                groups[tree.name] = [tree.name]
        return out, groups

    def octomap(self, value, frames):
        """world.octomap (an octomap_msgs/OctomapWithPose: origin and a binary OcTree) as an
        obstacle named "<octomap>", the name MoveIt's allowed collision matrix uses."""
        from ..octomap import OctreeObstacle

        fs, field = self.fs, "world.octomap"
        fs.mapping(value, field)
        _check_frame(fs, value.get("header"), field, frames)
        origin = self._pose(fs, value["origin"], f"{field}.origin") if value.get("origin") is not None else np.eye(4)
        msg = fs.mapping(fs.require(value, "octomap", field), f"{field}.octomap")
        if msg.get("binary") is not True:
            raise fs.error(f"{field}.octomap.binary", "only binary octomaps (binary: true, as MoveIt writes them) "
                                                      f"are read, got {msg.get('binary')!r}")
        kind = msg.get("id", "OcTree")
        if kind != "OcTree":
            raise fs.error(f"{field}.octomap.id", f"expected OcTree, got {kind!r} (ColorOcTree and others are not read)")
        resolution = fs.number(fs.require(msg, "resolution", f"{field}.octomap"), f"{field}.octomap.resolution",
                               positive=True, limit=(1.0, "m"))
        data = fs.list(msg.get("data") or [], f"{field}.octomap.data")
        if not all(isinstance(b, int) and not isinstance(b, bool) and -128 <= b <= 255 for b in data):
            raise fs.error(f"{field}.octomap.data", "expected bytes: integers in -128..255 (int8 or uint8)")
        try:
            tree = OctreeObstacle("<octomap>", bytes(b & 0xFF for b in data), resolution, origin)
            tree.boxes()
        except ScoptError as exc:
            raise fs.error(f"{field}.octomap", str(exc)) from None
        return tree

    def _poses(self, obj, key, count, field):
        fs = self.fs
        poses = obj.get(key) or []
        fs.list(poses, f"{field}.{key}")
        if len(poses) != count:
            raise fs.error(f"{field}.{key}", f"expected {count} pose(s), one per shape, got {len(poses)}")
        return [self._pose(fs, p, f"{field}.{key}[{k}]") for k, p in enumerate(poses)]

    def _shape_list(self, obj, key: str, poses_key: str, field: str, parse) -> list:
        """(shape, pose) of every entry of obj[key] (poses from obj[poses_key]);
        parse(entry, entry_field) -> shape."""
        fs = self.fs
        items = obj.get(key) or []
        fs.list(items, f"{field}.{key}")
        poses = self._poses(obj, poses_key, len(items), field)
        out = []
        for k, item in enumerate(items):
            item_field = f"{field}.{key}[{k}]"
            fs.mapping(item, item_field)
            out.append((parse(item, item_field), poses[k]))
        return out

    def primitives(self, obj, field):
        return self._shape_list(obj, "primitives", "primitive_poses", field, self._primitive)

    def meshes(self, obj, field):
        return self._shape_list(obj, "meshes", "mesh_poses", field, self._mesh)

    def _primitive(self, prim, pf):
        fs = self.fs
        t = fs.require(prim, "type", pf)
        kind = _PRIMITIVE_TYPES.get(t) if isinstance(t, int) and not isinstance(t, bool) else (
            t.lower() if isinstance(t, str) else None)
        if kind not in ("box", "sphere", "cylinder", "cone"):
            raise fs.error(f"{pf}.type", f"unknown primitive type {t!r}; expected box, sphere or cylinder")
        if kind == "cone":
            raise fs.error(f"{pf}.type", "cone primitives are not supported; expected box, sphere or cylinder")
        count, make = _PRIMITIVE_SHAPES[kind]
        return make(fs.vector(fs.require(prim, "dimensions", pf), f"{pf}.dimensions", count, positive=True,
                              limit=(MAX_EXTENT, "m")))

    def _mesh(self, mesh, mf):
        fs = self.fs
        verts = fs.list(fs.require(mesh, "vertices", mf), f"{mf}.vertices")
        pts = np.array([fs.position(v, f"{mf}.vertices[{j}]") for j, v in enumerate(verts)]).reshape(-1, 3)
        tris = fs.list(mesh.get("triangles") or [], f"{mf}.triangles")
        for j, tri in enumerate(tris):
            tf = f"{mf}.triangles[{j}]"
            idx = tri.get("vertex_indices") if isinstance(tri, dict) else tri
            idx = fs.list(idx, f"{tf}.vertex_indices" if isinstance(tri, dict) else tf, 3)
            for v in idx:
                if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v < len(pts):
                    raise fs.error(tf, f"expected three vertex indices in 0..{len(pts) - 1}, got {idx}")
        try:
            return ConvexMesh.from_points(pts, source=f"{self.scene_path}:{mf}")
        except ValueError as exc:
            raise fs.error(f"{mf}.vertices", f"mesh is not usable as a convex body: {exc}") from None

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


def _check_frame(fs: Fields, header, field: str, frames) -> None:
    """SceneError at `field`.header.frame_id unless the header (if any) names one of `frames`."""
    if isinstance(header, dict) and "frame_id" in header:
        frame = fs.string(header["frame_id"], f"{field}.header.frame_id")
        if frame not in frames:
            raise fs.error(f"{field}.header.frame_id", f"frame {frame!r} is not supported; expected one of "
                                                       f"{', '.join(repr(x) for x in sorted(frames))}")
