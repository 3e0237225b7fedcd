"""URDF and SRDF reading: robot descriptions -> `Robot`; planning groups; a cache of parsed robots.

Collision meshes become convex hulls (FCL returns penetration depths only for convex
bodies). `package://` and `file://` mesh URIs resolve through a package search path
(`scopt.packages`: the caller's `package_path`, `ROS_PACKAGE_PATH`, then the folders above
the URDF). The SRDF is parsed once per robot: its groups travel with the robot
(`Robot.planning_groups`), so switching the planning group (`with_planning_group`) needs no
second parse. Groups and held joints: `scopt.groups`.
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
from .groups import held_positions, planning_joints, srdf_groups
from .packages import PackageResolver, package_search_path
from .robot import MAX_JOINT_VALUE, Joint, Robot, make_collision_body

ROBOTS_DIR = Path(__file__).parent / "robots"


def shipped_robots() -> list:
    """Names of the robots shipped with scopt (loadable with `load_robot(name)`)."""
    if not ROBOTS_DIR.is_dir():
        return []
    return sorted(p.name for p in ROBOTS_DIR.iterdir() if (p / f"{p.name}.urdf").is_file())


def load_robot(name_or_urdf: str | Path, srdf: str | Path | None = None, group: str | None = None, *,
               package_path=None, base_link: str | None = None, tip_link: str | None = None, joints=None,
               fixed_positions: dict | None = None, default_state: str | None = None) -> Robot:
    """A shipped robot by name ("panda", "planar2r", "point2d") or any robot from a URDF path.

    srdf: adds disabled collision pairs, planning groups and named states.
    package_path: folders (a list, or one string separated by os.pathsep) searched for the
    packages of `package://` URIs before `ROS_PACKAGE_PATH` and the folders above the URDF.
    The planning group, chosen at most one way: `group` (an SRDF group by name), `base_link`
    and `tip_link` (the chain between two links), or `joints` (a list of joint names). Without
    any: the SRDF's first group with movable joints, else every movable joint.
    fixed_positions: {joint: rad or m} for joints outside the group; the others are held at the
    SRDF's default state (`default_state`, else its "default"/"home"/"ready"/... state, see
    `scopt.groups`), else 0. A held value outside its joint's limits raises RobotModelError.
    """
    urdf_path, srdf = _description_files(name_or_urdf, srdf)
    return select_group(_parse(urdf_path, srdf, package_path), group, base_link=base_link, tip_link=tip_link,
                        joints=joints, fixed_positions=fixed_positions, default_state=default_state)


def _description_files(name_or_urdf, srdf) -> tuple:
    """(URDF path, SRDF path or None) of a shipped robot's name or a URDF path; a shipped
    robot brings its own SRDF unless `srdf` is given."""
    text = str(name_or_urdf)
    if text in shipped_robots():
        folder = ROBOTS_DIR / text
        if srdf is None and (folder / f"{text}.srdf").is_file():
            srdf = folder / f"{text}.srdf"
        return folder / f"{text}.urdf", srdf
    urdf_path = Path(text)
    if not urdf_path.suffix and not urdf_path.exists():
        raise RobotModelError(f"unknown robot {text!r}; shipped robots: {', '.join(shipped_robots())}, or give a URDF path")
    if not urdf_path.is_file():
        raise RobotModelError("URDF file not found", path=str(urdf_path))
    return urdf_path, srdf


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


def cached_robot(name_or_urdf: str | Path, srdf: str | Path | None = None, group: str | None = None, *,
                 package_path=None, **selection) -> Robot:
    """`load_robot` through a small cache of parsed models (mesh hulls are the slow part).

    A file changed on disk is read again. Returns a fresh copy each time: callers may change
    its fixed positions. A description the reader cannot make sense of raises RobotModelError.
    selection: base_link, tip_link, joints, fixed_positions, default_state of `load_robot`.
    """
    return select_group(cached_description(name_or_urdf, srdf, package_path), group, **selection)


def cached_description(name_or_urdf: str | Path, srdf: str | Path | None = None, package_path=None) -> Robot:
    """A fresh copy of the robot as its files describe it (its default group, nothing held:
    give it to `select_group`), parsed once and cached as `cached_robot` says."""
    urdf_file, srdf = _description_files(name_or_urdf, srdf)
    key = (_file_key(urdf_file), _file_key(srdf), tuple(str(p) for p in package_search_path(package_path)))
    if key not in _ROBOT_CACHE:
        try:
            robot = _parse(urdf_file, srdf, package_path)
        except SceneError:
            raise
        except (ValueError, TypeError, KeyError) as exc:  # a malformed description the URDF reader let through
            where = f"{urdf_file}" + (f" / {srdf}" if srdf is not None else "")
            raise RobotModelError(f"{where}: malformed robot description ({type(exc).__name__}: "
                                  f"{' '.join(str(exc).split())})") from None
        if len(_ROBOT_CACHE) >= _CACHE_SIZE:
            _ROBOT_CACHE.clear()
        _ROBOT_CACHE[key] = robot
    return copy.deepcopy(_ROBOT_CACHE[key])


def with_planning_group(robot: Robot, group: str | None = None, *, base_link: str | None = None,
                        tip_link: str | None = None, joints=None, fixed_positions: dict | None = None,
                        default_state: str | None = None) -> Robot:
    """`robot` planning another group: an SRDF `group`, the chain `base_link` -> `tip_link` or
    the `joints` named, with the other joints held (`scopt.groups.held_positions`). Nothing
    asked (or its current group and holds): `robot` itself. RobotModelError listing the choices
    when there is no such group, or when a held joint would be outside its limits."""
    names = planning_joints(robot, group, base_link=base_link, tip_link=tip_link, joints=joints)
    if names == list(robot.joint_names) and fixed_positions is None and default_state is None:
        return robot
    return select_group(robot, group, base_link=base_link, tip_link=tip_link, joints=joints,
                        fixed_positions=fixed_positions, default_state=default_state)


def select_group(robot: Robot, group: str | None = None, *, base_link: str | None = None,
                 tip_link: str | None = None, joints=None, fixed_positions: dict | None = None,
                 default_state: str | None = None) -> Robot:
    """A copy of `robot` (as parsed) planning the group chosen by the arguments (see
    `load_robot`), every other movable joint held (`scopt.groups.held_positions`)."""
    names = planning_joints(robot, group, base_link=base_link, tip_link=tip_link, joints=joints)
    held = held_positions(robot, names, fixed_positions, default_state)
    return dataclasses.replace(robot, joint_names=names, fixed_positions=held)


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


def resolve_mesh_path(filename: str, urdf_dir: Path, package_path=None) -> Path:
    """File for a URDF mesh reference (`package://pkg/rest`, `file://...` or a relative path):
    the first candidate of `scopt.packages.PackageResolver` that exists, else the first one."""
    resolver = PackageResolver(urdf_dir, package_path)
    candidates = resolver.candidates(filename)
    return next((c for c in candidates if c.is_file()), candidates[0])


def _geometry(geom, resolve, path: str, field: str) -> tuple:
    """(shapes, mesh conversion or None) of a collision element's geometry. A mesh goes through
    `scopt.meshes.convex_pieces` (its hull, simplified; or a decomposition when enabled and the
    hull is too large), except the shipped robots' meshes, which are convex pieces already."""
    if geom is None or len(geom) == 0:
        raise RobotModelError("collision element has no geometry", path=path, field=field)
    g = geom[0]
    if g.tag == "mesh":
        return _mesh_pieces(dict(g.attrib), resolve, path, f"{field}/mesh")
    shape_class = SHAPE_TYPES.get(g.tag)
    if shape_class is None:
        raise RobotModelError(f"unsupported geometry <{g.tag}>; expected {', '.join(SHAPE_TYPES)}",
                              path=path, field=field)
    try:
        return [shape_class.from_urdf(dict(g.attrib), lambda name: resolve(name, f"{field}/{g.tag}[@filename]"))], None
    except KeyError as exc:
        raise RobotModelError(f"<{g.tag}> needs the attribute {exc}", path=path, field=f"{field}/{g.tag}") from None
    except (TypeError, ValueError) as exc:
        raise RobotModelError(f"bad {g.tag} dimensions ({exc})", path=path, field=f"{field}/{g.tag}") from None


def _mesh_pieces(attributes: dict, resolve, path: str, field: str) -> tuple:
    """(ConvexMesh pieces, MeshConversion) of a URDF <mesh> element's attributes."""
    from .geometry import ConvexMesh, load_shipped_convex_mesh

    if not attributes.get("filename"):
        raise RobotModelError("<mesh> needs the attribute 'filename'", path=path, field=field)
    try:
        scale = [float(v) for v in attributes.get("scale", "1 1 1").split()]
    except ValueError:
        scale = []
    if len(scale) != 3 or not all(np.isfinite(scale)) or min(scale) <= 0:
        raise RobotModelError(f"bad mesh dimensions (scale must be three positive numbers, got "
                              f"{attributes.get('scale')!r})", path=path, field=field)
    mesh_file = resolve(attributes["filename"], f"{field}[@filename]")
    if ROBOTS_DIR.resolve() in Path(mesh_file).resolve().parents:  # shipped: prepared convex pieces
        return [load_shipped_convex_mesh(mesh_file, scale=scale)], None
    from .meshes import convex_pieces  # trimesh: only for meshes scopt did not prepare

    try:
        conversion = convex_pieces(check_input_file(mesh_file, "mesh"), scale)
        return [ConvexMesh.from_points(v, source=str(mesh_file)) for v in conversion.pieces], conversion
    except ValueError as exc:  # ModelError of a piece: no volume, too large
        raise RobotModelError(f"mesh {mesh_file} is not usable as a convex body: {exc}", path=path, field=field) from None


def _prepare_meshes(link_elems: dict, order: list, resolve, path: str) -> None:
    """Convert the robot's meshes that are not in the cache over the CPUs (`scopt.meshes.prepare`)
    before the sequential pass reads them; references that do not resolve are left to that pass,
    which reports them with their field."""
    items = []
    for lname in order:
        for ci, ce in enumerate(link_elems[lname].findall("collision")):
            g = ce.find("geometry")
            m = g.find("mesh") if g is not None else None
            if m is None or not m.get("filename"):
                continue
            try:
                mesh_file = Path(resolve(m.get("filename"), f"link[{lname}]/collision[{ci}]/mesh[@filename]"))
                scale = [float(v) for v in m.get("scale", "1 1 1").split()]
            except (RobotModelError, SceneError, ValueError):
                continue
            if len(scale) == 3 and ROBOTS_DIR.resolve() not in mesh_file.resolve().parents:
                items.append((mesh_file, scale))
    if items:  # (scopt.meshes imports trimesh: not for a robot of shipped meshes only)
        from .meshes import prepare

        prepare(items)


def parse_urdf(urdf_path: str | Path, srdf_path: str | Path | None = None, group: str | None = None,
               package_path=None) -> Robot:
    """Robot from a URDF file (and optionally an SRDF); group, package_path: see `load_robot`."""
    return select_group(_parse(urdf_path, srdf_path, package_path), group)


def _parse(urdf_path: str | Path, srdf_path: str | Path | None, package_path) -> Robot:
    """The robot as its files describe it: its default group, nothing held yet (all at 0)."""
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
                elif lim.get("lower") is not None or lim.get("upper") is not None:
                    # limits written on a continuous joint are kept (it still wraps within them)
                    lower = float(lim.get("lower", "-inf"))
                    upper = float(lim.get("upper", "inf"))
            except ValueError:
                raise RobotModelError("limit values must be numbers", path=path, field=f"{field}/limit") from None
            if not velocity >= 0 or np.isnan(lower) or np.isnan(upper) or (
                    jtype != "continuous" and not (np.isfinite(lower) and np.isfinite(upper))):
                raise RobotModelError(f"limits must be finite (lower {lower:g}, upper {upper:g}) and the velocity "
                                      f"non-negative (or absent), got {velocity:g}", path=path, field=f"{field}/limit")
        elif jtype in ("revolute", "prismatic"):
            raise RobotModelError("revolute and prismatic joints need <limit>", path=path, field=field)
        if not lower <= upper:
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
    resolve = PackageResolver(urdf_path.parent, package_path, source=path)
    _prepare_meshes(link_elems, order, resolve, path)
    for lname in order:
        for ci, ce in enumerate(link_elems[lname].findall("collision")):
            field = f"link[{lname}]/collision[{ci}]"
            shapes, conversion = _geometry(ce.find("geometry"), resolve, path, field)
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
    return robot


def parse_srdf(srdf_path, joints) -> tuple:
    """Disabled collision pairs, planning groups (name -> joint names) and group states."""
    path = str(srdf_path)
    check_input_file(srdf_path, "SRDF")
    try:
        root = ET.parse(srdf_path).getroot()
    except (ET.ParseError, OSError) as exc:
        raise RobotModelError(f"not a readable SRDF XML file ({exc})", path=path) from None
    disabled = {frozenset((d.get("link1"), d.get("link2"))) for d in root.findall("disable_collisions")}
    virtual = {v.get("name") for v in root.findall("virtual_joint")}
    # A group without movable joints (an end effector's) is kept, empty: asking to plan
    # for it says so, instead of "no such group".
    groups = srdf_groups(root, joints, path, virtual)
    states: dict = {}
    for s in root.findall("group_state"):
        try:
            values = {j.get("name"): float(j.get("value")) for j in s.findall("joint")}
        except (TypeError, ValueError):
            raise RobotModelError("joint values must be numbers", path=path, field=f"group_state[{s.get('name')}]") from None
        if any(not abs(v) <= MAX_JOINT_VALUE for v in values.values()):
            raise RobotModelError(f"joint values must be finite and at most {MAX_JOINT_VALUE:g} in magnitude",
                                  path=path, field=f"group_state[{s.get('name')}]")
        # States of the same name (an arm's "home" and a gripper's) merge; the first value of a
        # joint wins, so a later group's state never hides one.
        merged = states.setdefault(s.get("name"), {})
        for name, value in values.items():
            merged.setdefault(name, value)
    return disabled, groups, states
