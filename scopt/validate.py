"""Dense validation of a finished trajectory: interpolate finely and check every state."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .collision import ContactSet


@dataclass
class ValidationReport:
    """What the dense check found along a trajectory.

    valid: collision-free (distance > 0 for every checked pair at every checked state), inside
    the joint limits, and starting and ending at the problem's start and goal.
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

    def summary(self) -> str:
        """One line: valid or why not, and the clearance."""
        if self.valid:
            return f"valid: {self.states_checked} states checked, min clearance {self.min_distance * 1000:.1f} mm ({self.min_distance_pair})"
        why = []
        if not self.endpoints_match:
            why.append("endpoints differ from start/goal")
        if not self.within_limits:
            v = self.limit_violations[0]
            why.append(f"joint {v['joint']} outside its limits at waypoint {v['time']:.2f} ({v['value']:.4f})")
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
    q = np.asarray(positions, dtype=float)
    if q.ndim != 2 or q.shape[1] != robot.dof:
        raise ValueError(f"positions must be (M, {robot.dof}), got {q.shape}")
    endpoints = bool(np.all(np.abs(q[0] - problem.start) <= endpoint_tolerance)
                     and np.all(np.abs(q[-1] - problem.goal) <= endpoint_tolerance))
    states, times = interpolate(q, resolution)
    violations = []
    bad = (states < robot.lower - 1e-9) | (states > robot.upper + 1e-9)
    for s, j in zip(*np.nonzero(bad)):
        violations.append({"state": int(s), "time": float(times[s]), "joint": robot.joint_names[j], "value": float(states[s, j])})
    clearance = np.full(len(states), query_distance)
    best_pair, first = "", None
    min_d = np.inf
    lower_bound = query_distance
    for start in range(0, len(states), chunk):
        block = states[start:start + chunk]
        contacts: ContactSet = world.distances(block, query_distance=query_distance)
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
    return ValidationReport(
        valid=bool(endpoints and within and free), collision_free=free, within_limits=within,
        endpoints_match=endpoints, min_distance=min_d, min_distance_pair=best_pair,
        first_collision=first, limit_violations=violations, states_checked=len(states),
        clearance=clearance, state_time=times,
    )
