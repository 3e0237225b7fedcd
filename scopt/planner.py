"""`scopt.plan`: problem -> terms -> optimizer (with restarts) -> dense validation -> Result."""

from __future__ import annotations

import time

import numpy as np

from .continuous import wrapped_goal
from .initialization import goal_configurations, initializations, straight_line, through_via  # noqa: F401
from .optimizers import get_optimizer
from .options import PlannerOptions, check_option_names
from .options import resolve_options as _resolve
from .qp import check_solver
from .result import Result
from .terms import TermSet, TrajectoryLayout, default_terms, smoothness_value
from .validate import endpoint_problem, validate

def resolve_options(problem, overrides: dict) -> PlannerOptions:
    """Defaults, then the scene's `planner:` options, then keyword overrides (None: not given)."""
    check_option_names(overrides)
    return _resolve(problem.options, {k: v for k, v in overrides.items() if v is not None})


def plan(problem, solver: str | None = None, optimizer: str = "scp", terms=(), **options) -> Result:
    """Plan a smooth collision-free trajectory for `problem`.

    solver: a sparse QP solver name for the SCP optimizer (osqp default, clarabel, proxqp,
    piqp, highs, scs); optimizer: a registered optimizer ("scp", TrajOpt-style, or "chomp",
    covariant gradient); terms: extra `scopt.terms` objects (costs or constraints) optimized
    beside the defaults; options: any `PlannerOptions` field (waypoints, safety_margin, ...).
    Raises OptionError for a bad option, SolverNotFound for a solver that is not installed.

    A pose goal (`problem.goal` a `scopt.PoseGoal`): IK solutions of the pose (`scopt.ik`)
    seed the initializations; an optimizer with `free_goal` (SCP) keeps the last waypoint
    free and reaches the pose itself (`scopt.terms.PoseGoalTerm`), any other (CHOMP) plans
    to the first IK solution with the last waypoint fixed there (metrics["pose_goal_mode"]).
    """
    optimizer_class = get_optimizer(optimizer)
    if solver is not None:
        options["solver"] = solver
    opts = resolve_options(problem, options)
    if optimizer_class.uses_qp_solver:
        check_solver(opts.solver)
        if opts.qp_fallback_solver and opts.qp_fallback_solver != opts.solver:
            check_solver(opts.qp_fallback_solver)
    t0 = time.perf_counter()
    deadline = t0 + opts.time_limit
    calls_before = problem.world.exact_calls

    given_goal = None
    if problem.pose_goal is None and opts.wrap_continuous_goal:
        goal = wrapped_goal(problem.robot, problem.start, problem.goal)
        if not np.array_equal(goal, problem.goal):
            given_goal, problem = problem.goal, problem.with_goal(goal)
    pose = problem.pose_goal
    blocked = endpoint_problem(problem)
    targets = None
    if blocked is None and pose is not None:
        t_ik = time.perf_counter()
        targets = goal_configurations(problem, opts, allow_colliding=optimizer_class.free_goal)
        ik_time = time.perf_counter() - t_ik
        if not targets:
            kind = "" if optimizer_class.free_goal else "collision-free "
            blocked = f"no {kind}IK solution inside the joint limits found for the goal ({pose.describe()})"
        elif not optimizer_class.free_goal:
            return _plan_fixed_at_ik(problem, targets[0], solver, optimizer, terms, options, t0, ik_time)
    if blocked is not None:
        end = problem.goal if pose is None else problem.start
        positions = straight_line(problem.start, end, opts.waypoints)
        report = validate(problem, positions, opts.validation_resolution, _validation_query(opts))
        return _result(problem, positions, "infeasible", False, blocked, opts, optimizer, t0, None, report,
                       "straight line", 0, None)

    # Only collision-free IK solutions are references of the endpoint rule: a pair that
    # penetrates at the reference would be allowed to end at zero clearance.
    references = None if targets is None else [q for q in targets if problem.world.is_collision_free(q)[0]]
    term_set = TermSet.of([*default_terms(problem, opts, references or None), *terms])
    term_set.setup(TrajectoryLayout(opts.waypoints, problem.robot.dof, problem.start,
                                    problem.goal if pose is None else None, free_goal=pose is not None))
    runner = optimizer_class(problem, term_set, opts)

    # The work budget (deterministic) ends the restarts; the deadline is only a safety limit.
    budget = int(round(opts.work_budget * getattr(opts, optimizer_class.work_option)))
    used = 0
    best = None
    attempts = 0
    totals: dict = {}
    out_of_time = False
    for name, init in initializations(problem, opts, targets):
        if attempts > 0 and used >= budget:
            break
        if attempts > 0 and time.perf_counter() > deadline:
            out_of_time = True
            break
        attempts += 1
        outcome = runner.run(init, deadline, max_work=budget - used)
        used += outcome.work_done
        t_val = time.perf_counter()
        if not np.all(np.isfinite(outcome.positions)):  # a broken attempt, not the user's input
            outcome.positions = np.array(init, dtype=float)
            outcome.status, outcome.message = "qp_failure", "the optimizer returned non-finite positions"
        report = validate(problem, outcome.positions, opts.validation_resolution, _validation_query(opts))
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
    status, message = _status(outcome, report, out_of_time, opts)
    result = _result(problem, outcome.positions, status, report.valid, message, opts,
                     optimizer, t0, outcome, report, name, attempts, term_set)
    if given_goal is not None:  # the plan ends at the equivalent of the goal nearest the start
        result.metrics["goal_given"] = [float(v) for v in given_goal]
        result.metrics["goal_wrapped"] = [float(v) for v in problem.goal]
    result.metrics["work"] = used
    result.metrics["work_budget"] = budget
    result.metrics["exact_distance_calls"] = problem.world.exact_calls - calls_before
    totals.pop("total_s", None)
    fallbacks = int(totals.pop("qp_fallbacks", 0))
    result.metrics["qp_solves_all_attempts"] = int(totals.pop("qp_solves_all", 0))
    parts = sum(v for k, v in totals.items() if k not in _COLLISION_PARTS)  # those are within collision_s
    totals["other_s"] = max(0.0, result.metrics["planning_time_s"] - parts)
    result.metrics["timings"] = totals
    result.metrics["qp_fallbacks"] = fallbacks
    if pose is not None:
        result.metrics["pose_goal_mode"] = "free last waypoint"
        result.metrics["ik_solutions"] = len(targets)
        result.metrics["ik_time_s"] = ik_time
    return result


def _plan_fixed_at_ik(problem, q_goal, solver, optimizer, terms, options, t0, ik_time) -> Result:
    """A pose goal for an optimizer without `free_goal`: plan to the IK solution q_goal (n,)
    as a joint goal, then validate against the pose."""
    inner = plan(problem.with_goal(q_goal), solver=solver, optimizer=optimizer, terms=terms, **options)
    opts = resolve_options(problem, options)
    report = validate(problem, inner.positions, opts.validation_resolution, _validation_query(opts))
    result = Result(inner.positions, inner.joint_names, inner.status, bool(report.valid), inner.message,
                    dict(inner.metrics), inner.log, report)
    if inner.success and not report.valid:
        result.status = "infeasible"
        result.message = f"the path to the IK solution is valid but the pose goal is not reached: {report.summary()}"
    result.metrics.update(_goal_metrics(problem, inner.positions))
    result.metrics["pose_goal_mode"] = "last waypoint fixed at IK solution 1"
    result.metrics["ik_solutions"] = 1
    result.metrics["ik_time_s"] = ik_time
    result.metrics["planning_time_s"] = time.perf_counter() - t0
    return result


def _goal_metrics(problem, positions) -> dict:
    """goal_position_error_m, goal_orientation_error_rad of the last waypoint (pose goals; {} otherwise)."""
    pose = problem.pose_goal
    if pose is None:
        return {}
    pos, rot = pose.errors(problem.robot, np.asarray(positions)[-1])
    return {"goal_position_error_m": float(pos[0]), "goal_orientation_error_rad": float(rot[0])}


_MARGIN_NOTE = 1e-5  # m: a valid path this little inside the safety margin gets no warning


def _report_notes(report, safety_margin: float) -> dict:
    """Metrics that warn about a path: how far (m) a valid path comes inside the safety margin
    (`margin_shortfall_m`), the static pairs near contact (`static_contacts`), and one line per
    such finding in `warnings`."""
    notes, warnings = {}, []
    if report.valid and report.min_distance < safety_margin - _MARGIN_NOTE:
        short = safety_margin - report.min_distance
        notes["margin_shortfall_m"] = short
        warnings.append(f"the path comes {short * 1000:.2f} mm inside the safety margin of {safety_margin * 1000:.1f} mm "
                        f"(clearance {report.min_distance * 1000:.2f} mm, {report.min_distance_pair})")
    if report.static_contacts:
        notes["static_contacts"] = [{"pair": name, "distance_m": d} for name, d in report.static_contacts]
        warnings.append("static pairs (no planning joint moves them; not optimized, not checked): " + ", ".join(
            f"{name} {d * 1000:.1f} mm" for name, d in report.static_contacts))
    if warnings:
        notes["warnings"] = warnings
    return notes


#: timings that split collision_s (the collision term's discrete and swept queries)
_COLLISION_PARTS = ("discrete_s", "swept_s")


def _validation_query(opts) -> float:
    """How far (m) the dense check computes exact distances: twice the margin, at least 2 cm.

    Validity needs only the sign; the clearance metrics are exact below this and a lower
    bound above it. A query of 10 cm costs 2.6x the exact calls of 2 cm (measured on
    box_panda/0001: 3336 against 1021 calls per check, 190 against 72 ms)."""
    return max(0.02, 2.0 * opts.safety_margin)


def _status(outcome, report, out_of_time: bool, opts) -> tuple:
    """The Result's (status, message): the optimizer's, except that a trajectory the dense check
    passed is never called a failure ('feasible' when the optimizer had not converged), and a
    plan whose restarts were cut by the wall-time safety limit says so."""
    status, message = outcome.status, outcome.message
    if report.valid and status != "converged":
        return "feasible", (f"valid under the dense check (clearance {report.min_distance * 1000:.1f} mm) but the "
                            f"optimizer had not converged ({status}: {message})")
    if out_of_time and not report.valid and status != "time_limit":
        return "time_limit", (f"the wall-time safety limit ({opts.time_limit:g} s) stopped the restarts: this answer "
                              f"depends on the machine's load; best attempt: {status}: {message}")
    return status, message


def _result(problem, positions, status, success, message, opts, optimizer, t0, outcome, report, init_name,
            attempts, term_set):
    planning_time = time.perf_counter() - t0
    weights = {1: opts.velocity_weight, 2: opts.acceleration_weight, 3: opts.jerk_weight}
    positions = np.asarray(positions)
    metrics = {
        "planning_time_s": planning_time,
        "optimizer": optimizer,
        "solver": opts.solver if get_optimizer(optimizer).uses_qp_solver else None,
        "initialization": init_name,
        "attempts": attempts,
        "waypoints": len(positions),
        "safety_margin_m": opts.safety_margin,
        "smoothness_cost": smoothness_value(positions, weights),
        "min_distance_m": report.min_distance if report is not None else None,
        "min_distance_pair": report.min_distance_pair if report is not None else None,
        "states_checked": report.states_checked if report is not None else 0,
        **_goal_metrics(problem, positions),
    }
    if report is not None and report.path_violation is not None:
        metrics["path_constraint_violation"] = report.path_violation  # rad or m, by constraint kind
    if report is not None:
        metrics.update(_report_notes(report, opts.safety_margin))
    log = []
    if outcome is not None:
        metrics.update({
            "iterations": outcome.iterations,
            "qp_solves": outcome.qp_solves,
            "final_penalty": outcome.penalty,
            "cost": outcome.cost,
            "costs": term_set.values(positions) if term_set is not None else {},
            "max_violation_m": outcome.violation_max,
            "kkt_residual": outcome.stationarity,
            "timings": dict(outcome.timings),
        })
        log = outcome.log
    if report is not None and not report.valid and success is False and status == "converged":
        message = f"{message}; but the dense check failed: {report.summary()}"
    return Result(positions, problem.joint_names, status, bool(success), message, metrics, log, report, problem)
