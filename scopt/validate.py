"""Validation: the dense check of a finished trajectory (interpolate finely, check every
state), and the checks of single configurations and of a trajectory's endpoints."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .collision import ContactSet
from .continuous import angle_difference, continuous_mask
from .errors import ModelError
from .options import option_spec

_LIMIT_TOLERANCE = 1e-9  # rad or m: values this close outside a limit count as inside
#: most states one dense check looks at (about 10 minutes for a 7-joint arm)
MAX_DENSE_STATES = 1_000_000
#: rad: at this resolution and finer, the dense check skips states that a pair's last two
#: answers less the motion since prove beyond its query (`CollisionWorld.distances(...,
#: along_path=True)`; the same report). It pays only where states are dense: on 28 plans
#: (`benchmarks/dense_check.py`) 0.95x at 0.01 rad, 1.02x at 0.005, 1.07x at 0.003, 1.15x at 0.002.
MOTION_BOUNDS_RESOLUTION = 0.004


def check_resolution(resolution) -> float:
    """`resolution` (rad) as a float when the dense check can certify with it: the range of the
    option validation_resolution, [1e-4, 0.05]; ModelError otherwise (also for nan)."""
    spec = option_spec("validation_resolution")
    try:
        r = float(resolution)
    except (TypeError, ValueError):
        r = float("nan")
    if not spec.low <= r <= spec.high:
        raise ModelError(f"resolution = {resolution!r}: expected a number in [{spec.low:g}, {spec.high:g}] rad "
                         "(a coarser check is no certificate, a finer one no more than needed)")
    return r


def dense_state_count(positions: np.ndarray, resolution: float) -> int:
    """How many states `interpolate(positions, resolution)` gives, computed without making them."""
    q = np.asarray(positions, dtype=float)
    if len(q) < 2:
        return len(q)
    with np.errstate(over="ignore", invalid="ignore"):
        steps = np.maximum(1.0, np.ceil(np.abs(np.diff(q, axis=0)).max(axis=1) / resolution))
    total = float(np.sum(steps)) + 1
    return int(total) if np.isfinite(total) and total < 2**62 else 2**62


@dataclass
class ValidationReport:
    """What the dense check found along a trajectory.

    valid: collision-free (distance > 0 for every checked pair at every checked state), inside
    the joint limits, every path constraint holding at every checked state, and starting and ending at the problem's start and goal (for a pose
    goal: the start exact and the final pose within the goal's tolerances).
    min_distance: smallest signed distance along the path, m (exact when below
    `query_distance`; otherwise a lower bound from the bounding volumes, never an overestimate).
    clearance: (S,) smallest distance at each checked state (capped at `query_distance`);
    state_time: (S,) position of each checked state along the trajectory, in waypoint units.
    """

    valid: bool
    collision_free: bool
    within_limits: bool
    endpoints_match: bool
    min_distance: float
    min_distance_pair: str
    first_collision: dict | None
    limit_violations: list
    states_checked: int
    clearance: np.ndarray = field(repr=False)
    state_time: np.ndarray = field(repr=False)
    #: pose goals: (position error m, orientation error rad) of the last waypoint; None otherwise
    goal_error: tuple | None = None
    #: path constraints: the largest violation (error beyond the tolerance, rad for an
    #: orientation, m for a position constraint, 0 when all hold) over the checked states, and where (state time, constraint index); None without any
    path_violation: float | None = None
    path_violation_at: tuple | None = None
    #: (pair name, distance m) of static pairs (links no planning joint moves, against the world
    #: or each other) closer than the query distance: the same in every plan, so not checked
    static_contacts: list = field(default_factory=list)

    def summary(self) -> str:
        """One line: valid or why not, and the clearance."""
        if self.valid:
            return f"valid: {self.states_checked} states checked, min clearance {self.min_distance * 1000:.1f} mm ({self.min_distance_pair})"
        why = []
        if not self.endpoints_match:
            why.append("endpoints differ from start/goal" if self.goal_error is None else
                       f"endpoints differ from start/goal pose (final pose off by {self.goal_error[0] * 1000:.2f} mm, "
                       f"{self.goal_error[1]:.4f} rad)")
        if not self.within_limits:
            v = self.limit_violations[0]
            why.append(f"joint {v['joint']} outside its limits at waypoint {v['time']:.2f} ({v['value']:.4f})")
        if self.path_violation:
            t, i = self.path_violation_at
            why.append(f"path constraint {i} violated by {self.path_violation:.4f} (rad or m) at waypoint {t:.2f}")
        if self.first_collision is not None:
            c = self.first_collision
            why.append(f"collision {c['pair']} first at waypoint {c['time']:.2f}; deepest penetration "
                       f"{-self.min_distance * 1000:.1f} mm ({self.min_distance_pair})")
        return "invalid: " + "; ".join(why)


def interpolate(positions: np.ndarray, resolution: float) -> tuple:
    """Densify a trajectory (M, n) so no joint moves more than `resolution` between states.

    Returns the states (S, n) and their positions along the trajectory in waypoint units (S,).
    """
    q = np.asarray(positions, dtype=float)
    if len(q) == 1:
        return q.copy(), np.zeros(1)
    steps = np.maximum(1, np.ceil(np.abs(np.diff(q, axis=0)).max(axis=1) / resolution).astype(int))
    states, times = [], []
    for k, m in enumerate(steps):
        t = np.arange(m) / m
        states.append(q[k] + t[:, None] * (q[k + 1] - q[k]))
        times.append(k + t)
    states.append(q[-1:])
    times.append(np.array([len(q) - 1.0]))
    return np.vstack(states), np.concatenate(times)


def validate(problem, positions, resolution: float = 0.01, query_distance: float = 0.1,
             endpoint_tolerance: float = 1e-6, chunk: int = 256) -> ValidationReport:
    """Check a trajectory (M, n) against `problem` with states no more than `resolution` apart (rad).

    Every state is checked against the world and itself; joint limits and endpoints are
    checked too. See `ValidationReport`.
    """
    robot, world = problem.robot, problem.world
    q = _trajectory(problem, positions)
    resolution = check_resolution(resolution)
    count = dense_state_count(q, resolution)
    if count > MAX_DENSE_STATES:
        raise ModelError(f"the dense check of this trajectory at {resolution:g} rad would look at {count:.3g} states; "
                         f"at most {MAX_DENSE_STATES} (the joints move too far between waypoints)")
    endpoints = not endpoint_errors(problem, q, endpoint_tolerance)
    states, times = interpolate(q, resolution)
    violations = []
    bad = (states < robot.lower - _LIMIT_TOLERANCE) | (states > robot.upper + _LIMIT_TOLERANCE)
    for s, j in zip(*np.nonzero(bad)):
        violations.append({"state": int(s), "time": float(times[s]), "joint": robot.joint_names[j], "value": float(states[s, j])})
    clearance = np.full(len(states), query_distance)
    best_pair, first = "", None
    min_d = np.inf
    lower_bound = query_distance
    along_path = resolution <= MOTION_BOUNDS_RESOLUTION
    for start in range(0, len(states), chunk):
        block = states[start:start + chunk]
        contacts: ContactSet = world.distances(block, query_distance=query_distance, along_path=along_path,
                                               confirm_below=query_distance, state_minimum=True)
        if len(contacts):
            np.minimum.at(clearance, start + contacts.config, contacts.distance)
            i = int(np.argmin(contacts.distance))
            if contacts.distance[i] < min_d:
                min_d = float(contacts.distance[i])
                best_pair = world.describe_pair(contacts, i)
            if first is None and np.any(contacts.distance <= 0):
                hit = np.nonzero(contacts.distance <= 0)[0]
                k = hit[np.argmin(contacts.config[hit] * 1e6 + contacts.distance[hit])]
                s = start + int(contacts.config[k])
                first = {"state": s, "time": float(times[s]), "pair": world.describe_pair(contacts, k),
                         "distance": float(contacts.distance[k])}
    if not np.isfinite(min_d):
        min_d = lower_bound
        best_pair = f"nothing within {query_distance * 1000:.0f} mm"
    within = not violations
    free = first is None
    path_violation, path_at = _path_check(problem, states, times)
    return ValidationReport(
        valid=bool(endpoints and within and free and not path_violation), collision_free=free, within_limits=within,
        endpoints_match=endpoints, min_distance=min_d, min_distance_pair=best_pair,
        first_collision=first, limit_violations=violations, states_checked=len(states),
        clearance=clearance, state_time=times, goal_error=goal_pose_error(problem, q[-1]),
        path_violation=path_violation, path_violation_at=path_at,
        static_contacts=world.static_contacts(query_distance) if hasattr(world, "static_contacts") else [],
    )


def _path_check(problem, states, times) -> tuple:
    """(largest violation rad, (state time, constraint index)) of the problem's path
    constraints over the states (S, n); (None, None) without constraints."""
    constraints = getattr(problem, "path_constraints", None) or []
    if not constraints:
        return None, None
    worst, where = 0.0, None
    for i, c in enumerate(constraints):
        if hasattr(c, "excess"):  # a PositionConstraint, m
            excess = c.excess(problem.robot, states)
        else:  # an OrientationConstraint, rad
            excess = c.errors(problem.robot, states) - c.tolerance
        s = int(np.argmax(excess))
        if excess[s] > worst:
            worst, where = float(excess[s]), (float(times[s]), i)
    return worst, where


def _trajectory(problem, positions) -> np.ndarray:
    q = np.asarray(positions, dtype=float)
    if q.ndim != 2 or q.shape[1] != problem.robot.dof or len(q) == 0:
        raise ModelError(f"positions must be (M, {problem.robot.dof}) joint values "
                         f"({', '.join(problem.robot.joint_names)}), got shape {q.shape}")
    if not np.all(np.isfinite(q)):
        raise ModelError("positions must be finite joint values")
    return q


def goal_pose_error(problem, q) -> tuple | None:
    """(position error m, orientation error rad) of configuration q (n,) against the problem's
    pose goal, None for a joint goal."""
    pose = getattr(problem, "pose_goal", None)
    if pose is None:
        return None
    pos, rot = pose.errors(problem.robot, q)
    return float(pos[0]), float(rot[0])


def endpoint_errors(problem, positions, tolerance: float = 1e-6) -> list:
    """How a trajectory's first and last waypoints miss the problem's start and goal.

    positions: (M, n) joint positions. One dict per endpoint off by more than `tolerance`
    (rad or m) in some joint: {"endpoint": "start" or "goal", "waypoint": "first" or "last",
    "joint": the joint that is off most, "error": by how much}; empty when both match.
    For a pose goal the last waypoint is checked against the pose instead: a dict
    {"endpoint": "goal", "waypoint": "last", "joint": None, "error": position error (m),
    "orientation_error": rad} when either is beyond the goal's tolerance.
    """
    q = _trajectory(problem, positions)
    out = []
    ends = [("start", "first", q[0], problem.start)]
    pose = getattr(problem, "pose_goal", None)
    if pose is None:
        ends.append(("goal", "last", q[-1], problem.goal))
    else:
        pos, rot = goal_pose_error(problem, q[-1])
        if pos > pose.position_tolerance or rot > pose.orientation_tolerance:
            out_goal = {"endpoint": "goal", "waypoint": "last", "joint": None, "error": pos,
                        "orientation_error": rot}
        else:
            out_goal = None
    turns = continuous_mask(problem.robot)
    for endpoint, waypoint, row, want in ends:
        # a continuous joint 2 pi k away is at the same state (`scopt.continuous`)
        err = np.where(turns, np.abs(angle_difference(row, want)), np.abs(row - want))
        if err.max() > tolerance:
            j = int(np.argmax(err))
            out.append({"endpoint": endpoint, "waypoint": waypoint, "joint": problem.joint_names[j],
                        "error": float(err[j])})
    if pose is not None and out_goal is not None:
        out.append(out_goal)
    return out


@dataclass
class StateReport:
    """What one configuration is: inside the limits, collision-free, what it is closest to.

    label: its name ("start", "goal"); positions: (n,) joint positions;
    limit_violations: (joint, value, lower, upper) of every joint outside its limits;
    closest: (pair name, signed distance m) of the nearest pairs, nearest first, each pair once;
    collision: (pair name, distance m) of the deepest penetration, None when collision-free.
    """

    label: str
    positions: np.ndarray
    limit_violations: list
    closest: list
    collision: tuple | None

    @property
    def within_limits(self) -> bool:
        return not self.limit_violations

    @property
    def collision_free(self) -> bool:
        return self.collision is None

    @property
    def valid(self) -> bool:
        return self.within_limits and self.collision_free

    def message(self) -> str | None:
        """Why the configuration is invalid, in one line (the first reason), or None when valid."""
        if self.limit_violations:
            name, v, lo, hi = self.limit_violations[0]
            return f"{self.label} is outside the joint limits: {name} = {v:.4f} not in [{lo:.4f}, {hi:.4f}]"
        if self.collision is not None:
            pair, d = self.collision
            return f"{self.label} is in collision: {pair} (penetration {-d * 1000:.1f} mm)"
        return None


def state_report(problem, positions, label: str = "state", pairs: int = 3,
                 query_distance: float = np.inf) -> StateReport:
    """Check one configuration (n,) of `problem`: joint limits, collisions, closest pairs.

    pairs: how many of the nearest pairs to keep; query_distance (m): pairs farther apart are
    not computed (0 gives only the colliding ones, the fastest check).
    """
    robot, world = problem.robot, problem.world
    q = np.asarray(positions, dtype=float).reshape(-1)
    if q.shape != (robot.dof,):
        raise ModelError(f"a configuration of {robot.name} has {robot.dof} joint values, got {q.shape[0]}")
    violations = [(n, float(v), float(lo), float(hi))
                  for n, v, lo, hi in zip(robot.joint_names, q, robot.lower, robot.upper)
                  if v < lo - _LIMIT_TOLERANCE or v > hi + _LIMIT_TOLERANCE]
    contacts = world.distances(q, query_distance=query_distance)
    closest, seen = [], set()
    for i in np.argsort(contacts.distance, kind="stable"):
        name = world.describe_pair(contacts, int(i))
        if name not in seen:
            seen.add(name)
            closest.append((name, float(contacts.distance[i])))
        if len(closest) >= pairs:
            break
    collision = None
    if len(contacts) and contacts.distance.min() <= 0:
        i = int(np.argmin(contacts.distance))
        collision = (world.describe_pair(contacts, i), float(contacts.distance[i]))
    return StateReport(label, q, violations, closest, collision)


def endpoint_report(problem, pairs: int = 3, query_distance: float = np.inf) -> tuple:
    """(start, goal) `StateReport`s of `problem`; see `state_report`. For a pose goal only
    (start,): the final configuration is the optimizer's choice."""
    ends = [("start", problem.start)]
    if getattr(problem, "pose_goal", None) is None:
        ends.append(("goal", problem.goal))
    return tuple(state_report(problem, q, label, pairs, query_distance) for label, q in ends)


def endpoint_problem(problem) -> str | None:
    """Why the problem cannot be planned as posed (start or goal outside the joint limits or
    in collision), in one line, or None when both endpoints are valid."""
    for report in endpoint_report(problem, pairs=1, query_distance=0.0):
        if not report.valid:
            return report.message()
    return None
