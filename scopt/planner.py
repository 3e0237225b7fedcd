"""`scopt.plan`: problem -> optimizer (with restarts) -> dense validation -> Result."""

from __future__ import annotations

import time

import numpy as np

from .errors import PlanningError
from .options import PlannerOptions
from .qp import check_solver
from .result import Result
from .sqp import run_sqp
from .terms import CollisionPenalty, SmoothnessCost, VelocityLimits
from .validate import validate

OPTIMIZERS = ("scp", "chomp")


def resolve_options(problem, overrides: dict) -> PlannerOptions:
    """Defaults, then the scene's `planner:` options, then keyword overrides."""
    opts = PlannerOptions().updated(**problem.options)
    return opts.updated(**{k: v for k, v in overrides.items() if v is not None})


def plan(problem, solver: str | None = None, optimizer: str = "scp", **options) -> Result:
    """Plan a smooth collision-free trajectory for `problem`.

    solver: a sparse QP solver name for the SCP optimizer (osqp default, clarabel, proxqp,
    piqp, highs, scs); optimizer: "scp" (TrajOpt-style) or "chomp" (covariant gradient);
    options: any `PlannerOptions` field (waypoints, safety_margin, time_limit, ...).
    """
    if optimizer not in OPTIMIZERS:
        raise PlanningError(f"unknown optimizer {optimizer!r}; choose one of {', '.join(OPTIMIZERS)}")
    if solver is not None:
        options["solver"] = solver
    opts = resolve_options(problem, options)
    if optimizer == "scp":
        check_solver(opts.solver)
    t0 = time.perf_counter()
    deadline = t0 + opts.time_limit

    blocked = _endpoint_problem(problem)
    if blocked is not None:
        positions = straight_line(problem.start, problem.goal, opts.waypoints)
        report = validate(problem, positions, opts.validation_resolution)
        return _result(problem, positions, "infeasible", False, blocked, opts, optimizer, t0, None, report, "straight line", 0)

    if optimizer == "chomp":
        from .chomp import run_chomp

        runner = lambda init, dl: run_chomp(problem, init, opts, dl)  # noqa: E731
    else:
        costs = [SmoothnessCost(opts.waypoints, problem.robot.dof, problem.start, problem.goal,
                                opts.velocity_weight, opts.acceleration_weight, opts.jerk_weight)]
        penalties = [CollisionPenalty(problem.world, problem.start, problem.goal, opts.waypoints,
                                      opts.safety_margin, opts.collision_buffer, opts.swept_collision,
                                      opts.self_collision)]
        linear = []
        if opts.velocity_limits and opts.duration:
            dt = opts.duration / (opts.waypoints - 1)
            linear.append(VelocityLimits(opts.waypoints, problem.robot.dof, problem.start, problem.goal,
                                         problem.robot.velocity_limits * dt))
        runner = lambda init, dl: run_sqp(init, costs, penalties, linear, problem.robot.lower,  # noqa: E731
                                          problem.robot.upper, opts, dl)

    best = None
    attempts = 0
    totals: dict = {}
    for name, init in initializations(problem, opts):
        if attempts > 0 and time.perf_counter() > deadline:
            break
        attempts += 1
        outcome = runner(init, deadline)
        t_val = time.perf_counter()
        report = validate(problem, outcome.positions, opts.validation_resolution)
        for key, value in outcome.timings.items():
            totals[key] = totals.get(key, 0.0) + value
        totals["qp_solves_all"] = totals.get("qp_solves_all", 0) + outcome.qp_solves
        totals["validation_s"] = totals.get("validation_s", 0.0) + time.perf_counter() - t_val
        if opts.verbose:
            print(f"[{name}] {outcome.status}: {report.summary()}")
        score = (report.valid, outcome.status == "converged", -outcome.violation_sum, -outcome.cost)
        if best is None or score > best[0]:
            best = (score, name, outcome, report)
        if report.valid:
            break
    _, name, outcome, report = best
    result = _result(problem, outcome.positions, outcome.status, report.valid, outcome.message, opts,
                     optimizer, t0, outcome, report, name, attempts)
    totals.pop("total_s", None)
    fallbacks = int(totals.pop("qp_fallbacks", 0))
    result.metrics["qp_solves_all_attempts"] = int(totals.pop("qp_solves_all", 0))
    totals["other_s"] = max(0.0, result.metrics["planning_time_s"] - sum(totals.values()))
    result.metrics["timings"] = totals
    result.metrics["qp_fallbacks"] = fallbacks
    return result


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


def initializations(problem, opts: PlannerOptions):
    """Deterministic sequence of (name, initial trajectory): the straight line, then detours.

    Detours pass through joint-space via points: towards the robot's home posture (the SRDF
    'ready' state or the middle of the joint ranges), then the midpoint of start and goal
    with one joint moved by 35 % of its range either way (a base swing, an elbow fold),
    then seeded random offsets from that midpoint. Via points in collision are skipped.
    """
    for name, trajectory in _initial_paths(problem, opts):
        yield name, _with_tie_break(trajectory, opts)


def _with_tie_break(trajectory: np.ndarray, opts: PlannerOptions) -> np.ndarray:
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


def _initial_paths(problem, opts: PlannerOptions):
    robot, world = problem.robot, problem.world
    start, goal, M = problem.start, problem.goal, opts.waypoints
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
    produced = 0
    tries = 0
    for name, via in candidates:
        via = np.clip(via, lower, upper)
        if world.is_collision_free(via, margin=opts.safety_margin)[0]:
            produced += 1
            yield name, through_via(start, goal, via, M)
            if produced >= opts.restarts:
                return
    while produced < opts.restarts and tries < 50 * opts.restarts:
        tries += 1
        scale = 0.15 + 0.1 * min(produced, 4)
        via = np.clip(mid + rng.normal(0.0, scale, robot.dof) * span, lower, upper)
        if not world.is_collision_free(via, margin=opts.safety_margin)[0]:
            continue
        produced += 1
        yield f"random via point {produced}", through_via(start, goal, via, M)


def _endpoint_problem(problem) -> str | None:
    """A message when start or goal is outside the limits or in collision, else None."""
    robot, world = problem.robot, problem.world
    for label, q in (("start", problem.start), ("goal", problem.goal)):
        out = np.nonzero((q < robot.lower - 1e-9) | (q > robot.upper + 1e-9))[0]
        if len(out):
            j = out[0]
            return (f"{label} is outside the joint limits: {robot.joint_names[j]} = {q[j]:.4f} not in "
                    f"[{robot.lower[j]:.4f}, {robot.upper[j]:.4f}]")
        contacts = world.distances(q, query_distance=0.0)
        if len(contacts):
            i = int(np.argmin(contacts.distance))
            return (f"{label} is in collision: {world.describe_pair(contacts, i)} "
                    f"(penetration {-contacts.distance[i] * 1000:.1f} mm)")
    return None


def _result(problem, positions, status, success, message, opts, optimizer, t0, outcome, report, init_name, attempts):
    planning_time = time.perf_counter() - t0
    from .terms import smoothness_value

    weights = {1: opts.velocity_weight, 2: opts.acceleration_weight, 3: opts.jerk_weight}
    metrics = {
        "planning_time_s": planning_time,
        "optimizer": optimizer,
        "solver": opts.solver if optimizer == "scp" else None,
        "initialization": init_name,
        "attempts": attempts,
        "waypoints": len(positions),
        "safety_margin_m": opts.safety_margin,
        "smoothness_cost": smoothness_value(np.asarray(positions), weights),
        "min_distance_m": report.min_distance if report is not None else None,
        "min_distance_pair": report.min_distance_pair if report is not None else None,
        "states_checked": report.states_checked if report is not None else 0,
    }
    log = []
    if outcome is not None:
        metrics.update({
            "iterations": outcome.iterations,
            "qp_solves": outcome.qp_solves,
            "final_penalty": outcome.penalty,
            "cost": outcome.cost,
            "costs": {"smoothness": outcome.cost, "collision_hinge_m": outcome.violation_sum},
            "max_violation_m": outcome.violation_max,
            "kkt_residual": outcome.kkt_residual,
            "timings": dict(outcome.timings),
        })
        log = outcome.log
    if report is not None and not report.valid and success is False and status == "converged":
        message = f"{message}; but the dense check failed: {report.summary()}"
    return Result(np.asarray(positions), problem.joint_names, status, bool(success), message, metrics, log, report)
