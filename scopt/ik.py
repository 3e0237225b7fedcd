"""Inverse kinematics for pose goals: damped least squares, batched over seeds.

Only a seed for the optimizer: the SCP optimizer keeps the last waypoint free and reaches
the pose itself (`scopt.terms.PoseGoalTerm`); IK gives the initializations somewhere
collision-free to end. Units SI (m, rad); quaternions (x, y, z, w), ROS order.

The step (Wampler 1986; Buss 2004) is dq = J^T (J J^T + lambda^2 I)^{-1} e with the task
error e = (p_goal - p, m; omega, rad) in the world frame, omega the rotation vector taking
the link's orientation onto the goal's (only its part that tilts the free axis with
`free_axis`, whose rows of J are projected the same way; no rows without a quaternion).
Each step is shortened so no joint moves more than `max_step` and clipped into the limits.
"""

from __future__ import annotations

import numpy as np

from .goals import AXES, PoseGoal, rotation_log

#: IK counts as converged at this fraction of the goal's tolerances
IK_TOLERANCE_FRACTION = 0.02


def task_errors(robot, goal: PoseGoal, kin, with_jacobian: bool = True):
    """World-frame task errors (S, 3 + k) of configurations in `kin` and, optionally, their
    task Jacobians (S, 3 + k, n), k = 0 (free orientation) or 3."""
    li = robot.link_index(goal.link)
    S = kin.frames.shape[0]
    T = kin.frames[:, li]
    R = T[:, :3, :3]
    p = R @ goal.offset + T[:, :3, 3]
    rows = [goal.position - p]
    jac = [kin.point_jacobians(np.arange(S), np.full(S, li), p)] if with_jacobian else None
    Rg = goal.rotation
    if Rg is not None:
        Jw = kin.angular_jacobians(np.arange(S), np.full(S, li)) if with_jacobian else None
        if goal.free_axis is None:
            omega = rotation_log(Rg[None] @ np.transpose(R, (0, 2, 1)))  # Exp(omega) R = R_g
        else:
            k = AXES[goal.free_axis]
            a, b = R[:, :, k], np.broadcast_to(Rg[:, k], (S, 3))
            c = np.cross(a, b)
            s = np.linalg.norm(c, axis=1)
            theta = np.arctan2(s, np.einsum("si,si->s", a, b))
            omega = np.where(s[:, None] > 1e-12, c * (theta / np.maximum(s, 1e-12))[:, None], 0.0)
            if with_jacobian:  # rotation about a is free: keep only the rows that tilt it
                P = np.eye(3)[None] - a[:, :, None] * a[:, None, :]
                Jw = P @ Jw
        rows.append(omega)
        if with_jacobian:
            jac.append(Jw)
    e = np.concatenate(rows, axis=1)
    return (e, np.concatenate(jac, axis=1)) if with_jacobian else e


def dls_ik(robot, goal: PoseGoal, seeds, iterations: int = 60, damping: float = 0.02,
           max_step: float = 0.3, stop_after: int | None = None) -> tuple:
    """Damped least-squares IK from every seed (S, n) at once.

    Returns (configurations (S, n), converged (S,) bool): converged when the pose errors
    (`PoseGoal.errors`) are within IK_TOLERANCE_FRACTION of the tolerances. Joint limits by
    clipping; finite limits only (continuous joints are left unbounded). A seed still more
    than 0.02 (m and rad combined) off after 25 iterations is given up; with `stop_after`
    the iterations end once that many seeds have converged.
    """
    Q = np.atleast_2d(np.array(seeds, dtype=float))
    Q = np.clip(Q, robot.lower, robot.upper)
    lam2 = damping ** 2
    done = np.zeros(len(Q), bool)
    dropped = np.zeros(len(Q), bool)
    pos_tol = IK_TOLERANCE_FRACTION * goal.position_tolerance
    rot_tol = IK_TOLERANCE_FRACTION * goal.orientation_tolerance
    for _ in range(iterations + 1):
        idx = np.nonzero(~done & ~dropped)[0]
        if not len(idx):
            break
        kin = robot.kinematics(Q[idx])
        e, J = task_errors(robot, goal, kin)
        close = np.linalg.norm(e[:, :3], axis=1) <= pos_tol
        if e.shape[1] > 3:  # |omega| is the angle (the tilt angle with a free axis)
            close &= np.linalg.norm(e[:, 3:], axis=1) <= rot_tol
        done[idx[close]] = True
        keep = ~close
        if _ >= 25:  # a seed still far off by now is stuck (at a limit, a singularity): drop it
            keep &= np.linalg.norm(e, axis=1) < 0.02
            dropped[idx[~close & ~keep]] = True
        if _ == iterations or not np.any(keep) or (stop_after is not None and done.sum() >= stop_after):
            break
        idx, e, J = idx[keep], e[keep], J[keep]
        JJt = J @ np.transpose(J, (0, 2, 1)) + lam2 * np.eye(J.shape[1])[None]
        dq = np.einsum("smn,sm->sn", J, np.linalg.solve(JJt, e[:, :, None])[:, :, 0])
        big = np.abs(dq).max(axis=1, keepdims=True)
        dq = dq * np.minimum(1.0, max_step / np.maximum(big, 1e-12))
        Q[idx] = np.clip(Q[idx] + dq, robot.lower, robot.upper)
    return Q, done


def ik_seeds(robot, start, count: int = 12, seed: int = 0) -> np.ndarray:
    """Deterministic IK seeds (S, n): the start, the SRDF 'ready' state (when it sets every
    joint), the middle of the joint ranges, then seeded uniform random configurations."""
    lower = np.where(np.isfinite(robot.lower), robot.lower, -np.pi)
    upper = np.where(np.isfinite(robot.upper), robot.upper, np.pi)
    seeds = [np.asarray(start, float)]
    ready = robot.group_states.get("ready")
    if ready is not None and all(j in ready for j in robot.joint_names):
        seeds.append(np.array([ready[j] for j in robot.joint_names], float))
    seeds.append(0.5 * (lower + upper))
    rng = np.random.default_rng(seed)
    while len(seeds) < count:
        seeds.append(rng.uniform(lower, upper))
    return np.array(seeds[:count])


def solve_ik(robot, goal: PoseGoal, seeds, world=None, margin: float = 0.0, distinct: float = 0.1,
             max_solutions: int | None = None, stop_after: int | None = None) -> list:
    """IK solutions of `goal` from `seeds` (S, n): converged, inside the joint limits and, with
    a `world` (a CollisionWorld of the robot), at least `margin` (m) from every obstacle and
    from itself. Solutions closer than `distinct` (rad, max norm) to an earlier one are
    dropped; the rest are returned in the order of their seeds, at most `max_solutions`
    (`stop_after`: see `dls_ik`)."""
    goal.check(robot)
    Q, ok = dls_ik(robot, goal, seeds, stop_after=stop_after)
    ok &= robot.within_limits(Q)
    if world is not None and np.any(ok):
        idx = np.nonzero(ok)[0]
        ok[idx] = world.is_collision_free(Q[idx], margin=margin)
    out: list = []
    for q in Q[ok]:
        if all(np.abs(q - other).max() > distinct for other in out):
            out.append(q)
            if max_solutions is not None and len(out) >= max_solutions:
                break
    return out
