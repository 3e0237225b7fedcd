"""Result: the planned trajectory, its status, metrics and JSON export."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

#: statuses a Result can carry: converged (and valid when success); feasible (valid under the
#: dense check, but the optimizer stopped before converging or inside the safety margin);
#: the rest are failures of the optimizer (success is then always False)
STATUSES = ("converged", "feasible", "infeasible", "max_iterations", "time_limit", "qp_failure")


@dataclass
class Result:
    """A planned trajectory.

    positions: (N+1, n) joint positions (rad or m) in the order of `joint_names`;
    success: valid under the dense check (collision-free along the whole path, inside the
    joint limits, endpoints exact); status: how the optimizer ended (`STATUSES`);
    metrics: planning_time_s, iterations, qp_solves, costs, max_violation_m, kkt_residual,
    min_distance_m, timings and more; log: the per-iteration table of the winning run.
    """

    positions: np.ndarray
    joint_names: list
    status: str
    success: bool
    message: str = ""
    metrics: dict = field(default_factory=dict)
    log: list = field(default_factory=list)
    validation: object = None
    #: the Problem this result was planned for (set by `scopt.plan`; not pickled, not in the JSON)
    problem: object = field(default=None, repr=False, compare=False)

    def __getstate__(self):
        state = self.__dict__.copy()
        state["problem"] = None  # a Problem holds FCL objects, which do not pickle
        return state

    def retime(self, velocity_scaling: float = 1.0, acceleration_scaling: float = 1.0, jerk_limits=None,
               dt: float = 0.01, *, path: str = "auto", problem=None):
        """This trajectory with time: a `scopt.timing.TimedTrajectory` sampled every `dt` s.

        Follows the certified piecewise-linear path within the robot's velocity and
        acceleration limits times the scalings (0 < scaling <= 1); `jerk_limits` (rad/s^3 per
        joint, or "robot" for the robot's joint_limits.yaml) gives a jerk-limited trajectory.
        `problem`: needed only when this result did not come from `scopt.plan` in this process.
        See `scopt.timing.retime`.
        """
        from .errors import TimingError
        from .timing import retime

        problem = problem if problem is not None else self.problem
        if problem is None:
            raise TimingError("retime needs the problem this trajectory was planned for: "
                              "result.retime(problem=scopt.load_scene(...))")
        return retime(problem, self.positions, velocity_scaling=velocity_scaling,
                      acceleration_scaling=acceleration_scaling, jerk_limits=jerk_limits, dt=dt, path=path)

    def to_dict(self) -> dict:
        """The JSON layout: joint_names, positions, success, status, message, metrics."""
        return {
            "joint_names": list(self.joint_names),
            "positions": np.asarray(self.positions, float).tolist(),
            "success": bool(self.success),
            "status": self.status,
            "message": self.message,
            "metrics": _plain(self.metrics),
        }

    def to_json(self, path: str | Path | None = None, *, overwrite: bool = False) -> str:
        """JSON text of `to_dict()`; written to `path` when given.

        The file is written atomically (`scopt.files`). An existing file is replaced only with
        `overwrite=True`; otherwise `scopt.errors.OutputError` (a ScoptError) is raised and
        nothing is written. A folder or device is never written over.
        """
        text = json.dumps(self.to_dict(), indent=2)
        if path is not None:
            from .files import write_text

            write_text(path, text + "\n", overwrite=overwrite)
        return text

    def __repr__(self) -> str:
        m = self.metrics
        return (f"Result(success={self.success}, status={self.status!r}, waypoints={len(self.positions)}, "
                f"time={m.get('planning_time_s', float('nan')):.3f}s, min_distance={m.get('min_distance_m', float('nan')):.4f}m)")


def _plain(value):
    """Convert numpy scalars/arrays (and nan/inf) into JSON-friendly values."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return _plain(value.tolist())
    if isinstance(value, (np.floating, float)):
        v = float(value)
        return v if np.isfinite(v) else None
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value
