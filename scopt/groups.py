"""Planning groups: which joints scopt plans for, and where the other joints are held.

A group comes from an SRDF `<group>` (read as MoveIt reads it: `<joint>`, `<link>` (its
parent joint), `<chain base_link tip_link>` (the joints between them) and `<group>`
(subgroups, recursively)), or from arguments: a chain `base_link` -> `tip_link`, or a list of
`joints`. Only movable joints that mimic no other joint are planned; the order is the order
the group names them (a chain from base to tip).

Joints outside the group are held: at the value the caller gives (`fixed_positions`), else
at the SRDF's default state, else at 0 (the middle of the limits when 0 is outside them, as
MoveIt's default values). The default state is the group state named
`default_state`, or else the first of `DEFAULT_STATE_NAMES` that the SRDF defines and that
gives the joint a value. A held value outside the joint's limits is an error naming the
joint, the value and the limits: scopt never plans with a joint silently outside its limits.

Names in an SRDF group that the URDF lacks are a `RobotModelWarning` naming them; the group
keeps the rest, and asking for a group that ends up empty is an error listing the groups.
"""

from __future__ import annotations

import math
import warnings

from .errors import RobotModelError, RobotModelWarning

__all__ = ["DEFAULT_STATE_NAMES", "LIMIT_TOLERANCE", "chain_joints", "held_positions", "planning_joints",
           "srdf_groups"]

#: group states taken as the default state, in this order of preference (MoveIt setups name
#: theirs "home" or "ready"; example-robot-data's "default" or "neutral")
DEFAULT_STATE_NAMES = ("default", "home", "ready", "neutral", "zero")
#: how far (rad or m) a held value may lie outside a joint's limits (rounding in files)
LIMIT_TOLERANCE = 1e-6


def _plannable(joint) -> bool:
    return joint.movable and joint.mimic is None


def chain_joints(joints: list, base: str, tip: str) -> list | None:
    """The joints from link `base` to link `tip` (base first), None when `base` is not above `tip`."""
    by_child = {j.child: j for j in joints}
    seq, cur = [], tip
    while cur != base and cur in by_child:
        seq.append(by_child[cur])
        cur = by_child[cur].parent
    return list(reversed(seq)) if cur == base else None


def srdf_groups(root, joints: list, path: str, virtual_joints=()) -> dict:
    """Planning groups of a parsed SRDF (`root`, an ElementTree element): name -> joint names.

    joints: the URDF's `Joint`s. Unknown joints, links, chain ends and subgroups, and chains
    that are no chain of the URDF, are a `RobotModelWarning` per group naming them."""
    elements = {}
    for g in root.findall("group"):
        elements.setdefault(g.get("name"), g)
    links = {j.child for j in joints} | {j.parent for j in joints}
    by_name = {j.name: j for j in joints}
    by_child = {j.child: j for j in joints}
    virtual = set(virtual_joints)
    resolved: dict = {}
    problems: dict = {}

    def resolve(name: str, stack: tuple) -> list:
        if name in resolved:
            return resolved[name]
        names, missing = [], []
        for item in elements[name]:
            if item.tag == "joint":
                j = by_name.get(item.get("name"))
                if j is None:
                    if item.get("name") not in virtual:
                        missing.append(f"joint {item.get('name')!r}")
                elif _plannable(j):
                    names.append(j.name)
            elif item.tag == "link":
                link = item.get("name")
                if link not in links:
                    missing.append(f"link {link!r}")
                elif link in by_child and _plannable(by_child[link]):
                    names.append(by_child[link].name)
            elif item.tag == "chain":
                base, tip = item.get("base_link"), item.get("tip_link")
                unknown = [f"link {n!r}" for n in (base, tip) if n not in links]
                if unknown:
                    missing.append(f"chain {base} -> {tip} ({', '.join(unknown)})")
                    continue
                seq = chain_joints(joints, base, tip)
                if seq is None:
                    missing.append(f"chain {base} -> {tip} (not a chain of the URDF: {base} is not above {tip})")
                else:
                    names += [j.name for j in seq if _plannable(j)]
            elif item.tag == "group":
                sub = item.get("name")
                if sub not in elements:
                    missing.append(f"subgroup {sub!r}")
                elif sub in stack:
                    missing.append(f"subgroup {sub!r} (a cycle: {' -> '.join((*stack, sub))})")
                else:
                    names += resolve(sub, (*stack, sub))
        if missing:
            problems[name] = missing
        resolved[name] = list(dict.fromkeys(names))
        return resolved[name]

    groups = {name: resolve(name, (name,)) for name in elements}
    for name, missing in problems.items():
        warnings.warn(f"{path}: group[{name}]: ignored what the URDF lacks: {', '.join(missing)}",
                      RobotModelWarning, stacklevel=4)
    return groups


def planning_joints(robot, group: str | None = None, *, base_link: str | None = None, tip_link: str | None = None,
                    joints=None) -> list:
    """The joint names of the group chosen by one of: `group` (SRDF), `base_link`/`tip_link`
    (a chain; base_link alone is an error, tip_link alone starts at the root), `joints`;
    None of them: the robot's current group. RobotModelError listing the choices otherwise."""
    given = [label for label, v in (("group", group), ("base_link/tip_link", base_link or tip_link),
                                    ("joints", joints)) if v is not None]
    if len(given) > 1:
        raise RobotModelError(f"choose the planning group one way: got {' and '.join(given)}")
    if group is not None:
        return _srdf_group(robot, group)
    if base_link is not None or tip_link is not None:
        return _chain_group(robot, base_link, tip_link)
    if joints is not None:
        return _joint_list_group(robot, joints)
    return list(robot.joint_names)


def _srdf_group(robot, group: str) -> list:
    groups = robot.planning_groups
    usable = [name for name, names in groups.items() if names]
    if group not in groups:
        if not groups:
            raise RobotModelError(f"unknown planning group {group!r}: robot {robot.name} has no SRDF groups"
                                  + ("" if robot.srdf_source else " (no SRDF given; choose the joints with "
                                     "base_link/tip_link or joints)"))
        raise RobotModelError(f"unknown planning group {group!r}; groups of {robot.name}: {', '.join(groups)}")
    if not groups[group]:
        raise RobotModelError(f"planning group {group!r} of {robot.srdf_source or robot.name} has no movable joints to plan "
                              "(its entries are fixed, mimic or absent from the URDF); groups with movable joints: "
                              + (", ".join(usable) or "(none)"))
    return list(groups[group])


def _chain_group(robot, base: str | None, tip: str | None) -> list:
    if tip is None:
        raise RobotModelError(f"base_link {base!r} needs a tip_link (the last link of the chain)")
    base = robot.root if base is None else base
    for label, link in (("base_link", base), ("tip_link", tip)):
        if link not in robot.link_names:
            raise RobotModelError(f"{label} {link!r} is not a link of {robot.name}; links: {', '.join(robot.link_names)}")
    seq = chain_joints(robot.joints, base, tip)
    if seq is None:
        raise RobotModelError(f"{base} -> {tip} is not a chain of {robot.name}: {base} is not above {tip} in the tree")
    names = [j.name for j in seq if _plannable(j)]
    if not names:
        raise RobotModelError(f"the chain {base} -> {tip} of {robot.name} has no movable joints")
    return names


def _joint_list_group(robot, joints) -> list:
    if isinstance(joints, str) or not list(joints):
        raise RobotModelError(f"joints: expected a non-empty list of joint names, got {joints!r}")
    movable = [j.name for j in robot.joints if _plannable(j)]
    for name in joints:
        if name not in robot.all_joint_names:
            raise RobotModelError(f"joints: unknown joint {name!r}; movable joints of {robot.name}: {', '.join(movable)}")
        j = robot.joint(name)
        if not j.movable:
            raise RobotModelError(f"joints: {name} is a fixed joint; movable joints of {robot.name}: {', '.join(movable)}")
        if j.mimic is not None:
            raise RobotModelError(f"joints: {name} mimics {j.mimic[0]}; plan {j.mimic[0]} instead")
    return list(dict.fromkeys(joints))


def _default_value(joint) -> float:
    """MoveIt's default position of a joint: 0 inside its limits, else their middle (rad or m)."""
    lo, hi = float(joint.lower), float(joint.upper)
    if lo - LIMIT_TOLERANCE <= 0.0 <= hi + LIMIT_TOLERANCE or not (math.isfinite(lo) and math.isfinite(hi)):
        return 0.0
    return 0.5 * (lo + hi)


def held_positions(robot, joint_names: list, fixed_positions: dict | None = None,
                   default_state: str | None = None) -> dict:
    """Where each movable joint outside `joint_names` is held (name -> rad or m): the caller's
    `fixed_positions`, else the SRDF's default state, else 0; RobotModelError for a value
    outside the joint's limits, for an unknown joint and for a joint of the group."""
    fixed = dict(fixed_positions or {})
    for name, value in fixed.items():
        if name not in robot.all_joint_names:
            raise RobotModelError(f"fixed_positions: unknown joint {name!r}; joints of {robot.name}: "
                                  f"{', '.join(robot.all_joint_names)}")
        j = robot.joint(name)
        if name in joint_names:
            raise RobotModelError(f"fixed_positions: joint {name} is in the planning group; give it in start and goal")
        if not j.movable or j.mimic is not None:
            what = "a fixed joint" if not j.movable else f"mimics {j.mimic[0]}"
            raise RobotModelError(f"fixed_positions: joint {name} is {what}; it cannot be held at a value")
        if not (isinstance(value, (int, float)) and math.isfinite(value)):
            raise RobotModelError(f"fixed_positions: joint {name}: expected a finite number, got {value!r}")
    states = robot.group_states
    if default_state is not None and default_state not in states:
        raise RobotModelError(f"unknown default_state {default_state!r}; group states of "
                              f"{robot.srdf_source or robot.name}: {', '.join(states) or '(none)'}")
    order = [default_state] if default_state is not None else [n for n in DEFAULT_STATE_NAMES if n in states]
    held = {}
    for j in robot.joints:
        if not _plannable(j) or j.name in joint_names:
            continue
        if j.name in fixed:
            value, origin = float(fixed[j.name]), "from fixed_positions"
        else:
            state = next((s for s in order if j.name in states[s]), None)
            value = float(states[state][j.name]) if state else _default_value(j)
            origin = (f"from the SRDF state {state!r}" if state else
                      "by default (no fixed_positions value or SRDF default state names it)")
        if not j.lower - LIMIT_TOLERANCE <= value <= j.upper + LIMIT_TOLERANCE:
            raise RobotModelError(
                f"joint {j.name}, outside the planning group, is held at {value:g} {origin}, outside its limits "
                f"[{j.lower:g}, {j.upper:g}]; give its value with fixed_positions (--fixed {j.name}=VALUE) or plan it")
        held[j.name] = value
    return held
