"""The allowed collision matrix: link pairs that need no self-collision check.

Found as MoveIt's setup assistant finds them, each pair with the first reason that applies:
"Adjacent" (a joint connects the links, through links without geometry), "Default" (in
collision at the default state: every joint at 0, or at the middle of its limits when 0 is
outside them), "Always" (in collision in at least `ALWAYS_FRACTION` of random states) and
"Never" (in collision in none of the random states). Collisions are FCL's, on the robot's
collision bodies, with every movable joint free. Random states are seeded: the same seed
gives the same pairs.

Without an SRDF, `load_robot` disables the adjacent pairs, the "Default" ones and the pairs
`proven_apart` proves never closer than `APART_CLEARANCE` in any state ("Never", proven by a
branch and bound over the joints between the two links instead of sampled).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import os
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
    found.update({p: "Never" for p in proven_apart_pairs(robot, skip=set(found))})
    robot.disabled_collisions = set(robot.disabled_collisions) | set(found)
    robot.auto_disabled = dict(found)
    default = [p for p, reason in found.items() if reason == "Default"]
    if default:
        log.warning("%s: no SRDF given; %d link pair(s) in collision at the default state are not checked for "
                    "self-collision: %s (adjacent links are not checked either; `scopt acm` writes an SRDF)",
                    robot.name, len(default), ", ".join(" - ".join(sorted(p)) for p in default))
    never = [p for p, reason in found.items() if reason == "Never"]
    if never:
        log.info("%s: %d link pair(s) proven never closer than %g mm are not checked: %s", robot.name,
                 len(never), APART_CLEARANCE * 1e3, ", ".join(" - ".join(sorted(p)) for p in never))
    return found


def proven_apart_pairs(robot, skip=()) -> list:
    """Link pairs (frozensets) of `robot`, not adjacent and not in `skip`, that `proven_apart` proves
    never closer than APART_CLEARANCE in any state inside the joint limits (whatever joints are
    held, and at what value): such a pair can never collide, so leaving it out changes no
    validity; the optimizer no longer keeps the safety margin between those two links, where it
    could not have in every state anyway when the pair is closer than the margin somewhere.
    The proofs are cached on disk
    (`scopt.meshes.cache_dir()`), keyed by the kinematics and collision bodies they used."""
    free = free_robot(robot)
    links = free.collision_links
    candidates = [(a, b) for i, a in enumerate(links) for b in links[i + 1:]
                  if _pair(a, b) not in skip and not free.adjacent(a, b) and not free.moves_rigidly_with(a, b)]
    entry = _apart_cache_entry(free, candidates)
    try:
        return [_pair(a, b) for a, b in json.loads(entry.read_text())]
    except (OSError, ValueError, TypeError):
        pass
    found = [(a, b) for a, b in candidates if proven_apart(free, a, b)]
    try:
        entry.parent.mkdir(parents=True, exist_ok=True)
        tmp = entry.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(json.dumps(found))
        os.replace(tmp, entry)
    except OSError as exc:  # a read-only cache costs time, not correctness
        log.debug("cannot cache the proven-apart pairs in %s: %s", entry, exc)
    return [_pair(a, b) for a, b in found]


def _apart_cache_entry(robot, candidates) -> Path:
    """The cache file of `proven_apart_pairs` for `robot` (every joint free) and its candidate pairs."""
    from .meshes import cache_dir

    digest = hashlib.sha256(repr((APART_CLEARANCE, APART_MAX_JOINTS, APART_BUDGET, candidates)).encode())
    for j in robot.joints:
        digest.update(repr((j.name, j.type, j.parent, j.child, j.lower, j.upper, j.mimic)).encode())
        digest.update(np.ascontiguousarray(j.origin, float).tobytes() + np.ascontiguousarray(j.axis, float).tobytes())
    for b in robot.collision_bodies:
        digest.update(b.link.encode() + np.ascontiguousarray(b.origin, float).tobytes()
                      + np.ascontiguousarray(b.hull_points, float).tobytes())
    return cache_dir() / "acm" / f"apart-{digest.hexdigest()[:32]}.json"


#: m: without an SRDF, a pair proven never closer than this is not checked (MoveIt's "Never", proven
#: instead of sampled; the 1 mm also covers GJK's tolerance)
APART_CLEARANCE = 1e-3
#: most joints between two links for the proof (its cells grow as (range / width) ** joints)
APART_MAX_JOINTS = 2
#: most FCL distance calls spent on one pair's proof; past it the pair stays checked
APART_BUDGET = 40000


def _path_joints(robot, a: str, b: str) -> tuple:
    """(tree joint indices, which of them move b) on the kinematic path between links a and b:
    the only joints that change their relative pose."""
    ia, ib = robot._ancestor[robot.link_index(a)], robot._ancestor[robot.link_index(b)]
    path = np.nonzero(ia != ib)[0]
    return path, ib[path] > 0


def _reach_from_joint(robot, k: int, link: str) -> float | None:
    """m: a bound, over every joint value, of the distance of `link`'s collision bodies from tree
    joint k's axis; None when a prismatic joint between them is unbounded.

    The axis passes through the origin of joint k's child frame. For that child link itself the
    bound is exact: the largest distance of its bodies' hull points from the axis. Further down,
    the first joint's offset counts by its part across the axis, every later offset (and a
    prismatic joint's travel) by its length, the link's hull points by their distance from its
    frame origin."""
    joint = robot._tree_joints[k]
    axis = np.asarray(joint.axis, float) / np.linalg.norm(joint.axis)
    points = np.vstack([b.hull_points @ b.origin[:3, :3].T + b.origin[:3, 3]
                        for b in robot.collision_bodies if b.link == link])
    if link == joint.child:
        return float(np.linalg.norm(points - np.outer(points @ axis, axis), axis=1).max())
    chain, cur = [], robot.link_index(link)
    while robot.link_names[cur] != joint.child:
        chain.append(robot._link_joint[cur])
        cur = robot._parent[cur]
    total = float(np.linalg.norm(points, axis=1).max())
    for i, j in enumerate(reversed(chain)):  # from the joint after k down to the link
        t = j.origin[:3, 3]
        total += float(np.linalg.norm(t - (t @ axis) * axis)) if i == 0 else float(np.linalg.norm(t))
        if j.type == "prismatic":
            extent = max(abs(j.lower), abs(j.upper))
            if not np.isfinite(extent):
                return None
            total += extent
    return total


def _proof_box(joints) -> tuple | None:
    """(lower, upper) of the joints' values the proof covers: the limits, or one turn around their
    middle for a revolute joint with a wider range (its pose repeats every 2π); None if unbounded."""
    lo, hi = [], []
    for j in joints:
        l, u = j.lower, j.upper
        if j.type != "prismatic" and not (u - l <= 2 * np.pi):
            centre = 0.5 * (l + u) if np.isfinite(l + u) else 0.0
            l, u = centre - np.pi, centre + np.pi
        if not (np.isfinite(l) and np.isfinite(u)):
            return None
        lo.append(l), hi.append(u)
    return np.array([lo], float), np.array([hi], float)


def proven_apart(robot, a: str, b: str, clearance: float = APART_CLEARANCE, max_joints: int = APART_MAX_JOINTS,
                 budget: int = APART_BUDGET) -> bool:
    """True when links a and b are provably at least `clearance` (m) apart in every state inside
    the joint limits (continuous joints and ranges wider than 2π: every angle).

    Branch and bound over the joints between them (at most `max_joints`, none a mimic): at a
    cell's centre the exact FCL distance d of their bodies; a revolute joint turned by δ moves
    the bodies it carries by at most δ times their reach from its axis (`_reach_from_joint`; a
    prismatic one by δ), so the distance over the cell is at least d minus the sum of reach
    times half-width. A cell whose bound reaches `clearance` is proven, a centre closer than it
    disproves, other cells are halved along their largest term. False when unproven within
    `budget` distance calls."""
    free = free_robot(robot)
    path, moves_b = _path_joints(free, a, b)
    if not len(path) or len(path) > max_joints:
        return False
    joints = [free._tree_joints[k] for k in path]
    if any(j.mimic is not None or j.name not in free.joint_names for j in joints):
        return False
    reach = [_reach_from_joint(free, k, b if mb else a) if j.type != "prismatic" else 1.0
             for k, j, mb in zip(path, joints, moves_b)]
    box = _proof_box(joints)
    if box is None or any(r is None for r in reach):
        return False
    reach, (cells_lo, cells_hi) = np.array(reach), box
    columns = [free.joint_names.index(j.name) for j in joints]
    body_a = [i for i, body in enumerate(free.collision_bodies) if body.link == a]
    body_b = [i for i, body in enumerate(free.collision_bodies) if body.link == b]
    objects = {i: fcl.CollisionObject(free.collision_bodies[i].shape.to_fcl(), fcl.Transform()) for i in body_a + body_b}
    base = default_state(free)
    request, result = fcl.DistanceRequest(), fcl.DistanceResult()
    calls = 0
    while len(cells_lo):
        centres = 0.5 * (cells_lo + cells_hi)
        states = np.repeat(base[None], len(centres), axis=0)
        states[:, columns] = centres
        frames = free.forward_kinematics(states).reshape(len(states), -1, 4, 4)
        distance = np.full(len(centres), np.inf)
        for c in range(len(centres)):
            for i, obj in objects.items():
                body = free.collision_bodies[i]
                T = frames[c, body.link_index] @ body.origin
                obj.setTransform(fcl.Transform(T[:3, :3], T[:3, 3]))
            for i in body_a:
                for k in body_b:
                    result.min_distance = np.inf
                    distance[c] = min(distance[c], fcl.distance(objects[i], objects[k], request, result))
            calls += len(body_a) * len(body_b)
        if np.any(distance < clearance):
            return False
        spread = reach * 0.5 * (cells_hi - cells_lo)  # (C, joints): the bound's terms
        open_ = distance - spread.sum(axis=1) < clearance
        if not np.any(open_):
            return True
        if calls + 2 * int(open_.sum()) * len(body_a) * len(body_b) > budget:
            return False
        cells_lo, cells_hi, spread = cells_lo[open_], cells_hi[open_], spread[open_]
        axis = spread.argmax(axis=1)
        rows = np.arange(len(cells_lo))
        mid = 0.5 * (cells_lo[rows, axis] + cells_hi[rows, axis])
        lower_hi, upper_lo = cells_hi.copy(), cells_lo.copy()
        lower_hi[rows, axis], upper_lo[rows, axis] = mid, mid
        cells_lo, cells_hi = np.vstack([cells_lo, upper_lo]), np.vstack([lower_hi, cells_hi])
    return True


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
