"""Initial trajectories: the straight line, then deterministic detours through via points.

`scopt.plan` tries them in order until one ends valid. Every initialization gets the seeded
tie-breaking bump (`with_tie_break`), once, whatever the optimizer.

For a pose goal (`scopt.PoseGoal`) the trajectories end at IK solutions of the pose
(`goal_configurations`, damped least squares from deterministic seeds, `scopt.ik`): the
straight line to the first, then straight lines to the others, then the detours to the first.
"""

from __future__ import annotations

import numpy as np

from .options import PlannerOptions


def straight_line(start, goal, waypoints: int) -> np.ndarray:
    """Waypoints (waypoints, n) evenly spaced on the joint-space line from start to goal."""
    t = np.linspace(0.0, 1.0, waypoints)[:, None]
    return (1 - t) * np.asarray(start, float) + t * np.asarray(goal, float)


def through_via(start, goal, via, waypoints: int) -> np.ndarray:
    """Piecewise-linear path start -> via -> goal, waypoints spread by joint-space length."""
    pts = np.stack([start, via, goal])
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] < 1e-12:
        return straight_line(start, goal, waypoints)
    targets = np.linspace(0.0, s[-1], waypoints)
    out = np.stack([np.interp(targets, s, pts[:, j]) for j in range(pts.shape[1])], axis=1)
    out[0], out[-1] = start, goal
    return out


#: IK seeds tried for a pose goal (the start, 'ready', the middle of the ranges, then random;
#: batched, so 48 cost about what 12 do)
IK_SEEDS = 48
#: at most this many distinct IK solutions end the initializations of a pose goal
IK_SOLUTIONS = 4


def goal_configurations(problem, opts: PlannerOptions, allow_colliding: bool = False) -> list:
    """Collision-free, in-limit IK solutions (n,) of the problem's pose goal, nearest to the
    start (joint-space distance) first; at most IK_SOLUTIONS, from IK_SEEDS deterministic
    seeds (`scopt.ik.ik_seeds` with `opts.seed`). Empty when none is found.

    allow_colliding: when no solution is collision-free, return in-limit solutions that are
    in collision instead, the shallowest penetration first: the SCP optimizer keeps the last
    waypoint free, so its collision rows can move the arm off the obstacle along the pose's
    self-motion (a grasp whose every IK solution from the seeds has the forearm in a shelf)."""
    from .ik import ik_seeds, solve_ik

    pose = problem.pose_goal
    seeds = ik_seeds(problem.robot, problem.start, IK_SEEDS, opts.seed)
    found = solve_ik(problem.robot, pose, seeds, world=problem.world, margin=0.0)
    found.sort(key=lambda q: float(np.linalg.norm(q - problem.start)))
    if found or not allow_colliding:
        return found[:IK_SOLUTIONS]
    found = solve_ik(problem.robot, pose, seeds)
    depth = []
    for q in found:
        c = problem.world.distances(q, query_distance=0.0)
        depth.append(float(-c.distance.min()) if len(c) else 0.0)
    order = np.argsort(depth, kind="stable")
    return [found[i] for i in order[:IK_SOLUTIONS]]


def initializations(problem, opts: PlannerOptions, goal_configurations=None):
    """Deterministic sequence of (name, initial trajectory): the straight line, then detours.

    Detours pass through joint-space via points: towards the robot's home posture (the SRDF
    'ready' state or the middle of the joint ranges), then the midpoint of start and goal
    with one joint moved by 35 % of its range either way (a base swing, an elbow fold),
    then seeded random offsets from that midpoint. Via points in collision are skipped, and
    so are paths within SAME_PATH_TOLERANCE of one already produced (a via point on the line).
    A pose goal needs `goal_configurations` (K, n), K >= 1: see the module doc; at most
    `restarts` trajectories follow the first either way.
    """
    if problem.pose_goal is None:
        paths = _initial_paths(problem, opts, problem.goal)
    else:
        paths = _pose_goal_paths(problem, opts, list(goal_configurations))
    for name, trajectory in paths:
        yield name, with_tie_break(trajectory, opts)


def _pose_goal_paths(problem, opts, targets):
    M = opts.waypoints
    yield "straight line to IK solution 1", straight_line(problem.start, targets[0], M)
    produced = 0
    for k, q in enumerate(targets[1:], 2):
        if produced >= opts.restarts:
            return
        produced += 1
        yield f"straight line to IK solution {k}", straight_line(problem.start, q, M)
    if produced >= opts.restarts:
        return
    detours = _initial_paths(problem, opts.updated(restarts=opts.restarts - produced), targets[0])
    next(detours)  # the straight line: already tried
    for name, trajectory in detours:
        yield f"{name} to IK solution 1", trajectory


def with_tie_break(trajectory: np.ndarray, opts: PlannerOptions) -> np.ndarray:
    """Add a seeded bump of `init_perturbation` (rad) along a random joint-space direction.

    A straight line through the middle of a symmetric obstacle is a saddle: every normal is
    along the line and no gradient points sideways. The bump (a half sine over the internal
    waypoints, endpoints untouched) breaks the tie deterministically; `seed` picks the side.
    """
    if opts.init_perturbation <= 0:
        return trajectory
    rng = np.random.default_rng(opts.seed)
    direction = rng.normal(size=trajectory.shape[1])
    direction /= np.linalg.norm(direction)
    profile = np.sin(np.linspace(0.0, np.pi, len(trajectory)))
    out = trajectory + opts.init_perturbation * profile[:, None] * direction
    out[0], out[-1] = trajectory[0], trajectory[-1]
    return out


def _initial_paths(problem, opts: PlannerOptions, goal):
    robot, world = problem.robot, problem.world
    start, M = problem.start, opts.waypoints
    yield "straight line", straight_line(start, goal, M)
    if opts.restarts <= 0:
        return
    lower = np.where(np.isfinite(robot.lower), robot.lower, -np.pi)
    upper = np.where(np.isfinite(robot.upper), robot.upper, np.pi)
    mid = 0.5 * (start + goal)
    home_state = robot.group_states.get("ready")
    if home_state is not None and all(j in home_state for j in robot.joint_names):
        home = np.array([home_state[j] for j in robot.joint_names])
    else:
        home = 0.5 * (lower + upper)
    span = upper - lower
    candidates = [("via home", 0.5 * (mid + home)), ("via home posture", home)]
    for j in range(robot.dof):  # one joint at a time, both ways: a base swing, an elbow fold, ...
        for sign in (1.0, -1.0):
            via = mid.copy()
            via[j] += sign * 0.35 * span[j]
            candidates.append((f"via {robot.joint_names[j]} {'+' if sign > 0 else '-'}", via))
    rng = np.random.default_rng(opts.seed)
    tried = [straight_line(start, goal, M)]
    produced = 0
    tries = 0
    for name, via in candidates:
        via = np.clip(via, lower, upper)
        path = through_via(start, goal, via, M)
        if _already_tried(path, tried) or not world.is_collision_free(via, margin=opts.safety_margin)[0]:
            continue
        produced += 1
        tried.append(path)
        yield name, path
        if produced >= opts.restarts:
            return
    while produced < opts.restarts and tries < 50 * opts.restarts:
        tries += 1
        scale = 0.15 + 0.1 * min(produced, 4)
        via = np.clip(mid + rng.normal(0.0, scale, robot.dof) * span, lower, upper)
        path = through_via(start, goal, via, M)
        if _already_tried(path, tried) or not world.is_collision_free(via, margin=opts.safety_margin)[0]:
            continue
        produced += 1
        tried.append(path)
        yield f"random via point {produced}", path


#: Two initial paths closer than this at every waypoint (rad) are the same attempt: a via point
#: on the straight line (the home posture when the start is at it, as MoveIt scenes often are)
#: would spend a restart's whole budget repeating the straight line.
SAME_PATH_TOLERANCE = 0.05


def _already_tried(path: np.ndarray, tried: list) -> bool:
    """Whether `path` (M, n) is within SAME_PATH_TOLERANCE of one of the `tried` paths at every waypoint."""
    return any(np.abs(path - other).max() < SAME_PATH_TOLERANCE for other in tried)
