"""The allowed collision matrix: link pairs that need no self-collision check.

Found as MoveIt's setup assistant finds them, each pair with the first reason that applies:
"Adjacent" (a joint connects the links, through links without geometry), "Default" (in
collision at the default state: every joint at 0, or at the middle of its limits when 0 is
outside them), "Always" (in collision in at least `ALWAYS_FRACTION` of random states) and
"Never" (in collision in none of the random states). Collisions are FCL's, on the robot's
collision bodies, with every movable joint free. Random states are seeded: the same seed
gives the same pairs.
"""

from __future__ import annotations

import dataclasses
import logging
import xml.etree.ElementTree as ET
from pathlib import Path

import fcl
import numpy as np

from .errors import RobotModelError

#: the reasons, in the order they are tried (MoveIt's names)
REASONS = ("Adjacent", "Default", "Always", "Never")
#: a pair in collision in at least this fraction of the random states is "Always" (MoveIt's 95 %)
ALWAYS_FRACTION = 0.95
#: random states of `scopt acm` unless told otherwise
DEFAULT_SAMPLES = 2000
_RANGE_UNBOUNDED = np.pi  # continuous joints (and unbounded limits) are sampled in [-pi, pi] rad, or +-1 m

log = logging.getLogger("scopt")


def free_robot(robot):
    """`robot` with every movable, non-mimic joint in its planning group (nothing held)."""
    movable = [j.name for j in robot.joints if j.movable and j.mimic is None]
    if list(robot.joint_names) == movable and not robot.fixed_positions:
        return robot
    return dataclasses.replace(robot, joint_names=movable, fixed_positions={}, collision_bodies=list(robot.collision_bodies))


def default_state(robot) -> np.ndarray:
    """MoveIt's default state (n,) of `robot`'s group: 0 inside the limits, else their middle (rad or m)."""
    lower, upper = robot.lower, robot.upper
    inside = (lower <= 0) & (upper >= 0)
    return np.where(inside, 0.0, 0.5 * (lower + upper))


def random_states(robot, count: int, seed: int) -> np.ndarray:
    """`count` states (count, n) uniform inside the limits of `robot`'s group; seeded."""
    lower, upper = robot.lower.copy(), robot.upper.copy()
    lower[~np.isfinite(lower)] = -_RANGE_UNBOUNDED
    upper[~np.isfinite(upper)] = _RANGE_UNBOUNDED
    rng = np.random.default_rng(seed)
    return lower + rng.random((count, robot.dof)) * (upper - lower)


class LinkCollisions:
    """Which link pairs of a robot collide, for batches of states (FCL collision of their bodies).

    `pairs`: the link pairs checked (each link with collision geometry against every later one).
    """

    def __init__(self, robot, pairs=None):
        self.robot = robot
        bodies = robot.collision_bodies
        links = robot.collision_links
        self.pairs = [tuple(p) for p in pairs] if pairs is not None else \
            [(a, b) for i, a in enumerate(links) for b in links[i + 1:]]
        self._objects = [fcl.CollisionObject(b.shape.to_fcl(), fcl.Transform()) for b in bodies]
        self._link = np.array([b.link_index for b in bodies], dtype=int)
        self._origin = np.array([b.origin for b in bodies]).reshape(-1, 4, 4)
        self._centre = np.array([b.sphere_center for b in bodies]).reshape(-1, 3)
        self._radius = np.array([b.sphere_radius for b in bodies])
        by_link: dict = {}
        for i, b in enumerate(bodies):
            by_link.setdefault(b.link, []).append(i)
        rows = [(k, i, j) for k, (a, b) in enumerate(self.pairs) for i in by_link.get(a, []) for j in by_link.get(b, [])]
        self._body_pairs = np.array(rows, dtype=int).reshape(-1, 3)  # (link pair, body a, body b)

    def colliding(self, positions) -> np.ndarray:
        """(M, P) booleans: link pair p in collision at state m of positions (M, n)."""
        q = np.atleast_2d(np.asarray(positions, float))
        frames = self.robot.forward_kinematics(q).reshape(len(q), -1, 4, 4)
        poses = frames[:, self._link] @ self._origin  # (M, B, 4, 4)
        centres = (poses[..., :3, :3] @ self._centre[:, :, None])[..., 0] + poses[..., :3, 3]
        out = np.zeros((len(q), len(self.pairs)), dtype=bool)
        if not len(self._body_pairs):
            return out
        k, a, b = self._body_pairs.T
        gap = np.linalg.norm(centres[:, a] - centres[:, b], axis=-1) - self._radius[a] - self._radius[b]
        request, result = fcl.CollisionRequest(), fcl.CollisionResult()
        for m, r in zip(*np.nonzero(gap <= 0)):
            if out[m, k[r]]:
                continue
            oa, ob = self._objects[a[r]], self._objects[b[r]]
            Ta, Tb = poses[m, a[r]], poses[m, b[r]]
            oa.setTransform(fcl.Transform(Ta[:3, :3], Ta[:3, 3]))
            ob.setTransform(fcl.Transform(Tb[:3, :3], Tb[:3, 3]))
            result.is_collision = False
            if fcl.collide(oa, ob, request, result):
                out[m, k[r]] = True
        return out


def _pair(a: str, b: str) -> frozenset:
    return frozenset((a, b))


def default_collisions(robot) -> list:
    """Link pairs (a, b), not adjacent, in collision at `robot`'s default state (every joint free)."""
    free = free_robot(robot)
    links = free.collision_links
    pairs = [(a, b) for i, a in enumerate(links) for b in links[i + 1:] if not free.adjacent(a, b)]
    if not pairs:
        return []
    hit = LinkCollisions(free, pairs).colliding(default_state(free))[0]
    return [p for p, h in zip(pairs, hit) if h]


def disable_default_collisions(robot) -> dict:
    """Disable (in place) the link pairs of `robot` in collision at its default state; for a
    robot without an SRDF. Returns {pair: "Default"} and says which pairs in a log warning."""
    found = {_pair(a, b): "Default" for a, b in default_collisions(robot)}
    robot.disabled_collisions = set(robot.disabled_collisions) | set(found)
    robot.auto_disabled = dict(found)
    if found:
        log.warning("%s: no SRDF given; %d link pair(s) in collision at the default state are not checked for "
                    "self-collision: %s (adjacent links are not checked either; `scopt acm` writes an SRDF)",
                    robot.name, len(found), ", ".join(" - ".join(sorted(p)) for p in found))
    return found


def compute_allowed_collisions(robot, samples: int = DEFAULT_SAMPLES, seed: int = 0) -> dict:
    """{frozenset({a, b}): reason} for every link pair that needs no self-collision check (see the
    module docstring); each pair gets the first of `REASONS` that applies."""
    if samples < 1:
        raise RobotModelError(f"samples = {samples}: expected at least 1 random state")
    free = free_robot(robot)
    links = free.collision_links
    reasons: dict = {}
    open_pairs = []
    for i, a in enumerate(links):
        for b in links[i + 1:]:
            if free.adjacent(a, b):
                reasons[_pair(a, b)] = "Adjacent"
            else:
                open_pairs.append((a, b))
    if open_pairs:
        checker = LinkCollisions(free, open_pairs)
        at_default = checker.colliding(default_state(free))[0]
        hits = np.zeros(len(open_pairs), dtype=int)
        states = random_states(free, samples, seed)
        for s in range(0, samples, 256):
            hits += checker.colliding(states[s:s + 256]).sum(axis=0)
        for (a, b), default, count in zip(open_pairs, at_default, hits):
            if default:
                reasons[_pair(a, b)] = "Default"
            elif count >= ALWAYS_FRACTION * samples:
                reasons[_pair(a, b)] = "Always"
            elif count == 0:
                reasons[_pair(a, b)] = "Never"
    return reasons


def srdf_text(robot, reasons: dict, base_srdf: str | Path | None = None) -> str:
    """An SRDF with `reasons`' pairs as <disable_collisions link1 link2 reason> elements.

    With `base_srdf`, everything in it is kept (groups, states, its own disabled pairs with
    their reasons) and only the pairs it does not disable yet are added.
    """
    if base_srdf is not None:
        try:
            root = ET.parse(base_srdf).getroot()
        except (ET.ParseError, OSError) as exc:
            raise RobotModelError(f"not a readable SRDF XML file ({exc})", path=str(base_srdf)) from None
        if root.tag != "robot":
            raise RobotModelError(f"root element is <{root.tag}>, expected <robot>", path=str(base_srdf))
    else:
        root = ET.Element("robot", name=robot.name)
    have = {_pair(d.get("link1"), d.get("link2")) for d in root.findall("disable_collisions")}
    order = {name: i for i, name in enumerate(robot.link_names)}
    new = sorted((p for p in reasons if p not in have),
                 key=lambda p: (REASONS.index(reasons[p]), sorted(order[x] for x in p)))
    for p in new:
        a, b = sorted(p, key=order.get)
        ET.SubElement(root, "disable_collisions", link1=a, link2=b, reason=reasons[p])
    ET.indent(root, space="  ")
    return '<?xml version="1.0"?>\n' + ET.tostring(root, encoding="unicode") + "\n"
