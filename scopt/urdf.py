"""URDF and SRDF reading: robot descriptions -> `Robot`; planning groups; a cache of parsed robots.

Collision meshes become convex hulls (FCL returns penetration depths only for convex
bodies). `package://` and relative mesh paths resolve against the URDF's folder. The SRDF
is parsed once per robot: its groups travel with the robot (`Robot.planning_groups`), so
switching the planning group (`with_planning_group`) needs no second parse.
"""

from __future__ import annotations

import copy
import dataclasses
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from .errors import RobotModelError, SceneError
from .files import check_input_file
from .geometry import MAX_POSITION, SHAPE_TYPES, rpy_to_matrix
from .robot import MAX_JOINT_VALUE, Joint, Robot, make_collision_body

ROBOTS_DIR = Path(__file__).parent / "robots"


def shipped_robots() -> list:
    """Names of the robots shipped with scopt (loadable with `load_robot(name)`)."""
    if not ROBOTS_DIR.is_dir():
        return []
    return sorted(p.name for p in ROBOTS_DIR.iterdir() if (p / f"{p.name}.urdf").is_file())


def load_robot(name_or_urdf: str | Path, srdf: str | Path | None = None, group: str | None = None) -> Robot:
    """A shipped robot by name ("panda", "planar2r", "point2d") or any robot from a URDF path.

    `srdf` adds disabled collision pairs, planning groups and named states; `group` picks a
    planning group by name (default: the SRDF's first chain group, else every movable joint).
    """
    text = str(name_or_urdf)
    urdf_path, srdf = _description_files(name_or_urdf, srdf)
    if text not in shipped_robots():
        if not urdf_path.suffix and not urdf_path.exists():
            raise RobotModelError(
                f"unknown robot {text!r}; shipped robots: {', '.join(shipped_robots())}, or give a URDF path"
            )
        if not urdf_path.is_file():
            raise RobotModelError("URDF file not found", path=str(urdf_path))
    return parse_urdf(urdf_path, srdf_path=srdf, group=group)


def _description_files(name_or_urdf, srdf) -> tuple:
    """(URDF path, SRDF path or None) of a shipped robot's name or a URDF path; a shipped
    robot brings its own SRDF unless `srdf` is given."""
    text = str(name_or_urdf)
    if text in shipped_robots():
        folder = ROBOTS_DIR / text
        if srdf is None and (folder / f"{text}.srdf").is_file():
            srdf = folder / f"{text}.srdf"
        return folder / f"{text}.urdf", srdf
    return Path(text), srdf


# --------------------------------------------------------------------------- cache and groups

_ROBOT_CACHE: dict = {}
_CACHE_SIZE = 16


def _file_key(p) -> tuple | None:
    if p is None:
        return None
    p = Path(p)
    try:
        st = p.stat()
    except OSError:
        return (str(p), None)
    return (str(p.resolve()), st.st_mtime_ns, st.st_size)


def cached_robot(name_or_urdf: str | Path, srdf: str | Path | None = None, group: str | None = None) -> Robot:
    """`load_robot` through a small cache of parsed models (mesh hulls are the slow part).

    A file changed on disk is read again. Returns a fresh copy each time: callers may change
    its fixed positions. A description the reader cannot make sense of raises RobotModelError.
    """
    urdf_file, srdf = _description_files(name_or_urdf, srdf)
    key = (_file_key(urdf_file), _file_key(srdf))
    if key not in _ROBOT_CACHE:
        try:
            robot = load_robot(name_or_urdf, srdf=srdf)
        except SceneError:
            raise
        except (ValueError, TypeError, KeyError) as exc:  # a malformed description the URDF reader let through
            where = f"{urdf_file}" + (f" / {srdf}" if srdf is not None else "")
            raise RobotModelError(f"{where}: malformed robot description ({type(exc).__name__}: "
                                  f"{' '.join(str(exc).split())})") from None
        if len(_ROBOT_CACHE) >= _CACHE_SIZE:
            _ROBOT_CACHE.clear()
        _ROBOT_CACHE[key] = robot
    return with_planning_group(copy.deepcopy(_ROBOT_CACHE[key]), group)


def with_planning_group(robot: Robot, group: str | None) -> Robot:
    """`robot` planning the joints of its SRDF group `group` (None or its current group:
    `robot` itself). RobotModelError listing the groups when there is no such group."""
    groups = robot.planning_groups
    if group is None or list(robot.joint_names) == groups.get(group):
        return robot
    usable = [name for name, joints in groups.items() if joints]
    if group not in groups:
        if not groups:
            raise RobotModelError(f"unknown planning group {group!r}: robot {robot.name} has no SRDF groups"
                                  + ("" if robot.srdf_source else " (no SRDF given)"))
        raise RobotModelError(f"unknown planning group {group!r}; groups of {robot.name}: {', '.join(groups)}")
    if not groups[group]:
        raise RobotModelError(f"planning group {group!r} of {robot.srdf_source or robot.name} has no movable joints to plan "
                              "(its <joint> and <chain> entries are fixed, mimic or absent); groups with movable joints: "
                              + (", ".join(usable) or "(none)"))
    return dataclasses.replace(robot, joint_names=list(groups[group]), fixed_positions=dict(robot.fixed_positions))


def _floats(text: str | None, count: int, default, path, field, limit: float | None = None) -> np.ndarray:
    if text is None:
        return np.array(default, dtype=float)
    try:
        values = np.array([float(v) for v in text.split()], dtype=float)
    except ValueError:
        raise RobotModelError(f"expected {count} numbers, got {text!r}", path=path, field=field) from None
    if len(values) != count or not np.all(np.isfinite(values)):
        raise RobotModelError(f"expected {count} finite numbers, got {text!r}", path=path, field=field)
    if limit is not None and np.max(np.abs(values)) > limit:
        raise RobotModelError(f"{text!r} is beyond the limit of {limit:g} m", path=path, field=field)
    return values


def _origin(elem, path, field) -> np.ndarray:
    T = np.eye(4)
    o = elem.find("origin") if elem is not None else None
    if o is not None:
        T[:3, 3] = _floats(o.get("xyz"), 3, [0, 0, 0], path, f"{field}/origin/xyz", limit=MAX_POSITION)
        T[:3, :3] = rpy_to_matrix(_floats(o.get("rpy"), 3, [0, 0, 0], path, f"{field}/origin/rpy"))
    return T


def resolve_mesh_path(filename: str, urdf_dir: Path) -> Path:
    """File for a URDF mesh reference: `package://pkg/rest`, `file://...` or a relative path."""
    if filename.startswith("file://"):
        p = Path(filename[len("file://") :])
        return p if p.is_absolute() else urdf_dir / p
    if filename.startswith("package://"):
        rest = filename[len("package://") :]
        candidates = [urdf_dir / rest]
        parts = Path(rest).parts
        if len(parts) > 1:
            package, tail = parts[0], Path(*parts[1:])
            candidates.append(urdf_dir / tail)
            for parent in [urdf_dir, *urdf_dir.parents]:
                if parent.name == package:
                    candidates.append(parent / tail)
                if (parent / package).is_dir():
                    candidates.append(parent / package / tail)
        for c in candidates:
            if c.is_file():
                return c
        return candidates[0]
    p = Path(filename)
    return p if p.is_absolute() else urdf_dir / p


def _geometry(geom, urdf_dir: Path, path: str, field: str) -> tuple:
    """(shapes, mesh conversion or None) of a collision element's geometry. A mesh goes through
    `scopt.meshes.convex_pieces` (its hull, or a decomposition when the hull is too large),
    except the shipped robots' meshes, which are convex pieces already."""
    if geom is None or len(geom) == 0:
        raise RobotModelError("collision element has no geometry", path=path, field=field)
    g = geom[0]
    if g.tag == "mesh":
        return _mesh_pieces(dict(g.attrib), urdf_dir, path, f"{field}/mesh")
    shape_class = SHAPE_TYPES.get(g.tag)
    if shape_class is None:
        raise RobotModelError(f"unsupported geometry <{g.tag}>; expected {', '.join(SHAPE_TYPES)}",
                              path=path, field=field)
    try:
        return [shape_class.from_urdf(dict(g.attrib), lambda name: resolve_mesh_path(name, urdf_dir))], None
    except KeyError as exc:
        raise RobotModelError(f"<{g.tag}> needs the attribute {exc}", path=path, field=f"{field}/{g.tag}") from None
    except (TypeError, ValueError) as exc:
        raise RobotModelError(f"bad {g.tag} dimensions ({exc})", path=path, field=f"{field}/{g.tag}") from None


def _mesh_pieces(attributes: dict, urdf_dir: Path, path: str, field: str) -> tuple:
    """(ConvexMesh pieces, MeshConversion) of a URDF <mesh> element's attributes."""
    from .geometry import ConvexMesh, load_convex_mesh
    from .meshes import convex_pieces

    if not attributes.get("filename"):
        raise RobotModelError("<mesh> needs the attribute 'filename'", path=path, field=field)
    try:
        scale = [float(v) for v in attributes.get("scale", "1 1 1").split()]
    except ValueError:
        scale = []
    if len(scale) != 3 or not all(np.isfinite(scale)) or min(scale) <= 0:
        raise RobotModelError(f"bad mesh dimensions (scale must be three positive numbers, got "
                              f"{attributes.get('scale')!r})", path=path, field=field)
    mesh_file = resolve_mesh_path(attributes["filename"], urdf_dir)
    if ROBOTS_DIR.resolve() in Path(mesh_file).resolve().parents:  # shipped: prepared convex pieces
        return [load_convex_mesh(mesh_file, scale=scale)], None
    try:
        conversion = convex_pieces(check_input_file(mesh_file, "mesh"), scale)
        return [ConvexMesh.from_points(v, source=str(mesh_file)) for v in conversion.pieces], conversion
    except ValueError as exc:  # ModelError of a piece: no volume, too large
        raise RobotModelError(f"mesh {mesh_file} is not usable as a convex body: {exc}", path=path, field=field) from None


def parse_urdf(urdf_path: str | Path, srdf_path: str | Path | None = None, group: str | None = None) -> Robot:
    """Robot from a URDF file (and optionally an SRDF)."""
    urdf_path = Path(urdf_path)
    path = str(urdf_path)
    check_input_file(urdf_path, "URDF")
    try:
        root = ET.parse(urdf_path).getroot()
    except (ET.ParseError, OSError) as exc:
        raise RobotModelError(f"not a readable URDF XML file ({exc})", path=path) from None
    if root.tag != "robot":
        raise RobotModelError(f"root element is <{root.tag}>, expected <robot>", path=path)
    link_elems = {l.get("name"): l for l in root.findall("link")}
    joints = []
    for je in root.findall("joint"):
        name = je.get("name")
        jtype = je.get("type")
        field = f"joint[{name}]"
        if jtype not in ("revolute", "continuous", "prismatic", "fixed"):
            raise RobotModelError(
                f"unsupported joint type {jtype!r}; expected revolute, continuous, prismatic or fixed", path=path, field=field
            )
        parent, child = je.find("parent"), je.find("child")
        if parent is None or child is None:
            raise RobotModelError("joint needs <parent> and <child>", path=path, field=field)
        parent, child = parent.get("link"), child.get("link")
        for l in (parent, child):
            if l not in link_elems:
                raise RobotModelError(f"joint names unknown link {l!r}", path=path, field=field)
        axis_e = je.find("axis")
        axis = _floats(axis_e.get("xyz") if axis_e is not None else None, 3, [1, 0, 0], path, f"{field}/axis")
        if jtype != "fixed":
            norm = np.linalg.norm(axis)
            if norm < 1e-12:
                raise RobotModelError("joint axis is zero", path=path, field=f"{field}/axis")
            axis = axis / norm
        lower, upper, velocity = -np.inf, np.inf, np.inf
        lim = je.find("limit")
        if lim is not None:
            try:
                velocity = float(lim.get("velocity", "inf"))
                if jtype != "continuous":
                    lower = float(lim.get("lower", "0"))
                    upper = float(lim.get("upper", "0"))
            except ValueError:
                raise RobotModelError("limit values must be numbers", path=path, field=f"{field}/limit") from None
            if not velocity >= 0 or np.isnan(lower) or np.isnan(upper) or (
                    jtype != "continuous" and not (np.isfinite(lower) and np.isfinite(upper))):
                raise RobotModelError(f"limits must be finite (lower {lower:g}, upper {upper:g}) and the velocity "
                                      f"non-negative (or absent), got {velocity:g}", path=path, field=f"{field}/limit")
        elif jtype in ("revolute", "prismatic"):
            raise RobotModelError("revolute and prismatic joints need <limit>", path=path, field=field)
        if jtype in ("revolute", "prismatic") and not lower <= upper:
            raise RobotModelError(f"lower limit {lower} > upper limit {upper}", path=path, field=f"{field}/limit")
        mimic = None
        me = je.find("mimic")
        if me is not None:
            try:
                mimic = (me.get("joint"), float(me.get("multiplier", "1")), float(me.get("offset", "0")))
            except ValueError:
                raise RobotModelError("mimic multiplier and offset must be numbers", path=path, field=f"{field}/mimic") from None
            if not (np.isfinite(mimic[1]) and np.isfinite(mimic[2])):
                raise RobotModelError("mimic multiplier and offset must be finite", path=path, field=f"{field}/mimic")
        joints.append(Joint(name, jtype, parent, child, _origin(je, path, field), axis, lower, upper, velocity, mimic))

    children = {j.child for j in joints}
    roots = [name for name in link_elems if name not in children]
    if len(roots) != 1:
        raise RobotModelError(f"expected one root link, found {roots}", path=path)
    by_parent: dict = {}
    for j in joints:
        by_parent.setdefault(j.parent, []).append(j)
    order, ordered_joints, stack = [], [], [roots[0]]
    while stack:
        link = stack.pop(0)
        order.append(link)
        for j in by_parent.get(link, []):
            ordered_joints.append(j)
            stack.append(j.child)
    if len(order) != len(link_elems):
        raise RobotModelError("the links do not form one tree (a cycle or a disconnected link)", path=path)
    link_index = {n: i for i, n in enumerate(order)}

    bodies, conversions = [], {}
    for lname in order:
        for ci, ce in enumerate(link_elems[lname].findall("collision")):
            field = f"link[{lname}]/collision[{ci}]"
            shapes, conversion = _geometry(ce.find("geometry"), urdf_path.parent, path, field)
            origin = _origin(ce, path, field)
            bodies += [make_collision_body(lname, link_index[lname], shape, origin) for shape in shapes]
            if conversion is not None:
                conversions.setdefault(lname, []).append(conversion)

    movable = [j.name for j in ordered_joints if j.movable and j.mimic is None]
    disabled, groups, group_joints, states = set(), {}, None, {}
    if srdf_path is not None:
        disabled, groups, states = parse_srdf(srdf_path, ordered_joints)
        group_joints = next((joints for joints in groups.values() if joints), None)
    if group_joints is None:
        group_joints = movable
    if not group_joints:
        raise RobotModelError("the robot has no movable joints to plan for", path=path)
    robot = Robot(
        name=root.get("name", urdf_path.stem),
        root=roots[0],
        links=order,
        joints=ordered_joints,
        joint_names=group_joints,
        collision_bodies=bodies,
        disabled_collisions=disabled,
        group_states=states,
        planning_groups=groups,
        source=path,
        srdf_source="" if srdf_path is None else str(srdf_path),
        mesh_conversions=conversions,
    )
    if srdf_path is None:
        from .acm import disable_default_collisions

        disable_default_collisions(robot)
    return with_planning_group(robot, group)


def parse_srdf(srdf_path, joints) -> tuple:
    """Disabled collision pairs, planning groups (name -> joint names) and group states."""
    path = str(srdf_path)
    check_input_file(srdf_path, "SRDF")
    try:
        root = ET.parse(srdf_path).getroot()
    except (ET.ParseError, OSError) as exc:
        raise RobotModelError(f"not a readable SRDF XML file ({exc})", path=path) from None
    disabled = {frozenset((d.get("link1"), d.get("link2"))) for d in root.findall("disable_collisions")}
    by_child = {j.child: j for j in joints}
    joint_by_name = {j.name: j for j in joints}
    virtual = {v.get("name") for v in root.findall("virtual_joint")}
    groups: dict = {}
    for g in root.findall("group"):
        names = []
        for chain in g.findall("chain"):
            base, tip = chain.get("base_link"), chain.get("tip_link")
            seq, cur = [], tip
            while cur != base and cur in by_child:
                seq.append(by_child[cur])
                cur = by_child[cur].parent
            if cur != base:
                raise RobotModelError(f"chain {base} -> {tip} is not a chain of the URDF", path=path, field=f"group[{g.get('name')}]")
            names += [j.name for j in reversed(seq) if j.movable and j.mimic is None]
        for je in g.findall("joint"):
            j = joint_by_name.get(je.get("name"))
            if j is None and je.get("name") not in virtual:
                raise RobotModelError(f"joint {je.get('name')!r} is not a joint of the URDF; its joints: "
                                      f"{', '.join(joint_by_name)}", path=path,
                                      field=f"group[{g.get('name')}]/joint[{je.get('name')}]")
            if j is not None and j.movable and j.mimic is None:
                names.append(j.name)
        # A group without movable joints (an end effector's) is kept, empty: asking to plan
        # for it says so, instead of "no such group".
        groups[g.get("name")] = list(dict.fromkeys(names))
    states = {}
    for s in root.findall("group_state"):
        try:
            values = {j.get("name"): float(j.get("value")) for j in s.findall("joint")}
        except (TypeError, ValueError):
            raise RobotModelError("joint values must be numbers", path=path, field=f"group_state[{s.get('name')}]") from None
        if any(not abs(v) <= MAX_JOINT_VALUE for v in values.values()):
            raise RobotModelError(f"joint values must be finite and at most {MAX_JOINT_VALUE:g} in magnitude",
                                  path=path, field=f"group_state[{s.get('name')}]")
        # States of the planning groups come first; a later group's state never hides one.
        states.setdefault(s.get("name"), values)
    return disabled, groups, states
