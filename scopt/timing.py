"""Time parameterization: from a certified joint path to a trajectory a controller can run.

    timed = result.retime(velocity_scaling=0.5)          # or scopt.timing.retime(problem, positions)
    timed.success, timed.metrics["duration_s"]
    timed.write("traj.yaml")                             # .json (scopt), .yaml (MoveIt), .csv

The path that is executed is the path the dense check certified: the piecewise-linear
interpolation of the waypoints (`scopt.validate.interpolate`). Two ways of timing it:

- ``"spline"``: the linear path is resampled densely (no joint moves more than
  `spline_step`, 0.05 rad, between knots; halved where the spline would leave the linear
  path by more than 1 mrad), a natural cubic spline goes through the samples, and toppra
  (time-optimal path parameterization, reachability analysis) times it under the velocity
  and acceleration limits. The knots lie on the linear path, so the spline leaves it only
  near the corners, by at most 1 mrad (`metrics["path_deviation_rad"]`; 0.1 to 0.9 mrad on
  the shipped scenes and mbm-dev); the robot does not stop at waypoints. A spline through
  the waypoints alone would be 15-30 % faster on these smooth plans but leaves the path by
  up to 3 mrad (panda_bin), unbounded in general.
- ``"stops"``: every linear segment is timed on its own, from rest to rest, lasting a whole
  number of samples: the minimum-jerk quintic (whose samples' quintic interpolation is
  exact; a time-optimal trapezoid's acceleration steps made that interpolation overshoot
  the acceleration limit by up to 58 % at dt = 0.01 s), or ruckig's time-optimal
  jerk-limited profile when jerk limits are given: exactly the certified path, slower
  (panda_shelf: 5.9 s, 5.2 s with ruckig and the datasheet jerks, against 1.2 s for the spline).

The spline's timing is toppra's: time-optimal under velocity and acceleration limits, so the
acceleration steps at the start and end (from rest straight to the limit) and changes
quickly where a corner of the path passes at speed; it has no jerk limit. Use jerk limits
(``"stops"``, ruckig) when the controller needs a bounded jerk. (Zeroing the first and last
samples' accelerations, so that the interpolation ramps them, cost 12 % in duration on
panda_shelf, because the ramp's overshoot tightens the whole timing.)

``"auto"`` (the default) times the spline and checks it; when the check fails it times the
stops instead and says so (`metrics["remedy"]`). Jerk limits always use ``"stops"``: ruckig
(the open-source version) plans state to state, not along a given path, so it is used on the
path parameter of each straight segment, where joint jerk is exactly the segment's direction
times the parameter's jerk.

Whatever is produced is checked as it will be executed (`check_timed`): the samples
(every `dt` s) interpolated between samples by quintic Hermite polynomials (positions,
velocities and accelerations at both ends, as a ros_control joint trajectory controller
does), evaluated at 1 kHz, differentiated again by finite differences (independently of the
velocities and accelerations the samples carry), and compared with the limits (1 %
tolerance); the 1 kHz positions go through the dense collision and joint-limit check.
`TimedTrajectory.success` is that check.

Limits: velocities from the URDF, lowered by a `joint_limits.yaml` next to it (MoveIt's
format; the shipped Panda's has Franka's datasheet values); accelerations from the scene's
`acceleration_limits:` or that file. Units SI: s, rad, rad/s, rad/s^2, rad/s^3 (m for prismatic).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import TimingError

__all__ = ["Limits", "TimedTrajectory", "TimingReport", "check_timed", "dynamic_limits", "execute",
           "load_joint_limits_yaml", "retime"]

PATH_MODES = ("auto", "spline", "stops")
#: relative tolerance of the velocity and acceleration checks
LIMIT_TOLERANCE = 0.01
#: rate at which a timed trajectory is checked, Hz
CHECK_RATE = 1000.0


TIMING_HINT = "pip install 'scopt[timing]'"


def _require(module: str):
    """Import toppra or ruckig; TimingError naming the extra when it is missing."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError:
        raise TimingError(f"retiming needs {module}: {TIMING_HINT}") from None


# =========================================================================== limits


@dataclass(frozen=True)
class Limits:
    """Joint limits for timing, in `joint_names` order: velocity (n,) rad/s, acceleration (n,)
    rad/s^2, jerk (n,) rad/s^3 or None; source: where each came from, in words."""

    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray | None
    source: str

    def scaled(self, velocity_scaling: float, acceleration_scaling: float) -> "Limits":
        """The limits with velocities times `velocity_scaling` and accelerations (and jerks)
        times `acceleration_scaling`."""
        jerk = None if self.jerk is None else self.jerk * acceleration_scaling
        return Limits(self.velocity * velocity_scaling, self.acceleration * acceleration_scaling, jerk,
                      f"{self.source}, scaled {velocity_scaling:g} (velocity) and {acceleration_scaling:g} (acceleration)")


def load_joint_limits_yaml(path) -> dict:
    """joint -> {"velocity", "acceleration", "jerk"} (each only when its has_*_limits is true)
    from a MoveIt joint_limits.yaml; TimingError naming the file and field when malformed."""
    import yaml

    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError) as exc:
        raise TimingError(f"{path}: cannot read joint limits ({' '.join(str(exc).split())})") from None
    table = data.get("joint_limits") if isinstance(data, dict) else None
    if not isinstance(table, dict):
        raise TimingError(f"{path}: joint_limits: expected a mapping joint -> {{max_acceleration: ..., ...}}")
    out = {}
    for joint, entry in table.items():
        if not isinstance(entry, dict):
            raise TimingError(f"{path}: joint_limits.{joint}: expected a mapping of limits")
        limits = {}
        for key, name in (("velocity", "velocity"), ("acceleration", "acceleration"), ("jerk", "jerk")):
            if entry.get(f"has_{key}_limits", False):
                value = entry.get(f"max_{key}")
                if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
                    raise TimingError(f"{path}: joint_limits.{joint}.max_{key}: expected a positive number, got {value!r}")
                limits[name] = float(value)
        out[str(joint)] = limits
    return out


def joint_limits_file(robot) -> Path | None:
    """The joint_limits.yaml next to the robot's URDF, or None."""
    if not robot.source:
        return None
    p = Path(robot.source).parent / "joint_limits.yaml"
    return p if p.is_file() else None


def dynamic_limits(problem, jerk_limits=None) -> Limits:
    """The velocity, acceleration (and jerk) limits of `problem`'s planning group.

    Velocity: the URDF's, lowered where the robot's joint_limits.yaml is tighter.
    Acceleration: the scene's `acceleration_limits:`, else joint_limits.yaml; TimingError
    naming both ways when neither gives one for every joint. jerk_limits: None (no jerk
    limit), "robot" (joint_limits.yaml), or (n,) values rad/s^3.
    """
    robot = problem.robot
    names = list(robot.joint_names)
    n = len(names)
    file = joint_limits_file(robot)
    table = load_joint_limits_yaml(file) if file is not None else {}
    velocity = np.array(robot.velocity_limits, float)
    for j, name in enumerate(names):
        if "velocity" in table.get(name, {}):
            velocity[j] = min(velocity[j], table[name]["velocity"])
    if not np.all(np.isfinite(velocity) & (velocity > 0)):
        j = int(np.argmax(~(np.isfinite(velocity) & (velocity > 0))))
        raise TimingError(f"joint {names[j]} of {robot.name} has no velocity limit: give <limit velocity=...> in the "
                          f"URDF or max_velocity in {file or 'a joint_limits.yaml next to the URDF'}")
    sources = ["velocity: URDF" + (f" and {file.name}" if file else "")]
    if problem.acceleration_limits is not None:
        acceleration = np.array(problem.acceleration_limits, float)
        sources.append("acceleration: the scene's acceleration_limits")
    else:
        missing = [name for name in names if "acceleration" not in table.get(name, {})]
        if missing:
            raise TimingError(
                f"no acceleration limit for joint {missing[0]} of {robot.name}"
                + (f" (and {len(missing) - 1} more)" if len(missing) > 1 else "")
                + ": give acceleration_limits: {joint: rad/s^2, ...} in the scene, or max_acceleration in a MoveIt "
                  f"joint_limits.yaml next to the URDF ({Path(robot.source).parent / 'joint_limits.yaml'})")
        acceleration = np.array([table[name]["acceleration"] for name in names])
        sources.append(f"acceleration: {file.name}")
    jerk = None
    if isinstance(jerk_limits, str):
        if jerk_limits != "robot":
            raise TimingError(f"jerk_limits = {jerk_limits!r}: expected None, 'robot' or {n} positive numbers (rad/s^3)")
        missing = [name for name in names if "jerk" not in table.get(name, {})]
        if missing:
            raise TimingError(f"no jerk limit for joint {missing[0]} of {robot.name}: give max_jerk in a MoveIt "
                              "joint_limits.yaml next to the URDF, or jerk_limits as numbers")
        jerk = np.array([table[name]["jerk"] for name in names])
        sources.append(f"jerk: {file.name}")
    elif jerk_limits is not None:
        jerk = np.asarray(jerk_limits, float).reshape(-1)
        if jerk.shape != (n,) or not np.all(np.isfinite(jerk) & (jerk > 0)):
            raise TimingError(f"jerk_limits: expected {n} positive numbers, rad/s^3 ({', '.join(names)}), "
                              f"got {np.asarray(jerk_limits).tolist()}")
        sources.append("jerk: given")
    return Limits(velocity, acceleration, jerk, "; ".join(sources))


# =========================================================================== the timed trajectory


@dataclass
class TimingReport:
    """What the check of an executed trajectory found.

    valid: collision-free and inside the joint limits (`dense`, a `ValidationReport` of the
    1 kHz states), and velocities and accelerations within the limits times (1 + tolerance);
    velocity_ratio, acceleration_ratio (n,): peak |qd| / limit and peak |qdd| / limit per
    joint, from finite differences at `rate`; first_violation: {"kind", "joint", "time",
    "value", "limit"} of the earliest dynamic violation, or None.
    """

    valid: bool
    dense: object
    velocity_ratio: np.ndarray
    acceleration_ratio: np.ndarray
    first_violation: dict | None
    rate: float
    tolerance: float
    state_seconds: np.ndarray = field(default=None, repr=False)

    def seconds(self, waypoint_time: float) -> float:
        """The time, s, of a position along the checked states (the `time` of the dense
        check's entries, in units of the states it was given)."""
        k = np.arange(len(self.state_seconds))
        return float(np.interp(waypoint_time, k, self.state_seconds))

    @property
    def within_dynamics(self) -> bool:
        return self.first_violation is None

    def summary(self) -> str:
        """One line: valid or the first reason why not."""
        peaks = (f"peak velocity {self.velocity_ratio.max() * 100:.1f} %, peak acceleration "
                 f"{self.acceleration_ratio.max() * 100:.1f} % of the limits at {self.rate:g} Hz")
        if self.valid:
            return f"valid: {peaks}; {self.dense.summary()[len('valid: '):]}"
        if self.first_violation is not None:
            v = self.first_violation
            return (f"invalid: {v['kind']} of {v['joint']} {abs(v['value']):.4g} exceeds its limit {v['limit']:.4g} "
                    f"by {(abs(v['value']) / v['limit'] - 1) * 100:.1f} % at t = {v['time']:.3f} s")
        d = self.dense
        why = []
        if not d.endpoints_match:
            why.append("endpoints differ from start/goal")
        if not d.within_limits:
            v = d.limit_violations[0]
            why.append(f"joint {v['joint']} outside its limits at t = {self.seconds(v['time']):.3f} s ({v['value']:.4f})")
        if d.first_collision is not None:
            c = d.first_collision
            why.append(f"collision {c['pair']} first at t = {self.seconds(c['time']):.3f} s; deepest penetration "
                       f"{-d.min_distance * 1000:.1f} mm ({d.min_distance_pair})")
        return "invalid: " + "; ".join(why)


@dataclass
class TimedTrajectory:
    """A trajectory against time, sampled every `dt` s (the last interval may be shorter).

    times (K,) s from the start; positions, velocities, accelerations (K, n) in rad, rad/s,
    rad/s^2 (m for prismatic joints) in the order of `joint_names`; success: the executed
    trajectory passed `check_timed`; status: "timed" or "timing_invalid"; message: why not
    and the remedy; metrics: duration_s, peak_velocity (per joint), path mode, limits used.
    """

    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray
    joint_names: list
    success: bool = False
    status: str = "timed"
    message: str = ""
    metrics: dict = field(default_factory=dict)
    report: TimingReport | None = field(default=None, repr=False)

    @property
    def duration(self) -> float:
        """Time of the last sample, s."""
        return float(self.times[-1])

    def peak_velocities(self) -> np.ndarray:
        """(n,) largest |velocity| of each joint over the samples, rad/s."""
        return np.abs(self.velocities).max(axis=0)

    def summary(self) -> str:
        """One line: duration and peak velocity per joint."""
        peaks = ", ".join(f"{n} {v:.2f}" for n, v in zip(self.joint_names, self.peak_velocities()))
        return f"duration {self.duration:.3f} s; peak velocity rad/s: {peaks}"

    # ------------------------------------------------------------------ formats

    def to_dict(self) -> dict:
        """scopt's JSON layout: the Result keys (joint_names, positions, success, status,
        message, metrics) plus time_from_start (K,) s, velocities and accelerations (K, n)."""
        from .result import _plain

        return {
            "joint_names": list(self.joint_names),
            "time_from_start": np.asarray(self.times, float).tolist(),
            "positions": np.asarray(self.positions, float).tolist(),
            "velocities": np.asarray(self.velocities, float).tolist(),
            "accelerations": np.asarray(self.accelerations, float).tolist(),
            "success": bool(self.success),
            "status": self.status,
            "message": self.message,
            "metrics": _plain(self.metrics),
        }

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=1)

    def to_moveit_yaml(self) -> str:
        """A moveit_msgs/RobotTrajectory as YAML: joint_trajectory.{joint_names, points[]} with
        positions, velocities, accelerations and time_from_start {sec, nanosec} (ROS 2)."""
        import yaml

        points = []
        for t, q, qd, qdd in zip(self.times, self.positions, self.velocities, self.accelerations):
            sec, nanosec = _ros_time(t)
            points.append({"positions": [float(v) for v in q], "velocities": [float(v) for v in qd],
                           "accelerations": [float(v) for v in qdd], "effort": [],
                           "time_from_start": {"sec": sec, "nanosec": nanosec}})
        msg = {"joint_trajectory": {"header": {"frame_id": ""}, "joint_names": list(self.joint_names),
                                    "points": points},
               "multi_dof_joint_trajectory": {"header": {"frame_id": ""}, "joint_names": [], "points": []}}
        return yaml.safe_dump(msg, sort_keys=False, default_flow_style=None, width=1000)

    def to_csv(self) -> str:
        """CSV: a header `time,<joint>,...,<joint>_vel,...,<joint>_acc,...` and one row per sample."""
        header = (["time"] + list(self.joint_names) + [f"{n}_vel" for n in self.joint_names]
                  + [f"{n}_acc" for n in self.joint_names])
        rows = np.column_stack([self.times, self.positions, self.velocities, self.accelerations])
        lines = [",".join(header)] + [",".join(f"{v:.9g}" for v in row) for row in rows]
        return "\n".join(lines) + "\n"

    def text(self, fmt: str) -> str:
        """The file text in format "json", "yaml" or "csv"."""
        if fmt == "json":
            return self.to_json() + "\n"
        if fmt == "yaml":
            return self.to_moveit_yaml()
        if fmt == "csv":
            return self.to_csv()
        raise TimingError(f"unknown trajectory format {fmt!r}; expected json, yaml or csv")

    def write(self, path, *, overwrite: bool = False, inputs=()) -> Path:
        """Write atomically (`scopt.files`) in the format of the file name: .json, .yaml/.yml or .csv."""
        from .files import write_text

        return write_text(path, self.text(format_of(path)), overwrite=overwrite, inputs=inputs)


def format_of(path) -> str:
    """"json", "yaml" or "csv" from a file name; TimingError for any other extension."""
    suffix = Path(path).suffix.lower()
    formats = {".json": "json", ".yaml": "yaml", ".yml": "yaml", ".csv": "csv"}
    if suffix not in formats:
        raise TimingError(f"{path}: unknown trajectory format {suffix or '(no extension)'}; "
                          "expected .json (scopt), .yaml (MoveIt RobotTrajectory) or .csv")
    return formats[suffix]


def _ros_time(t: float) -> tuple:
    """(sec, nanosec) of a non-negative time in s, rounded to the nanosecond."""
    total = int(round(float(t) * 1e9))
    return total // 1_000_000_000, total % 1_000_000_000


# =========================================================================== path timing


#: peaks of the minimum-jerk profile s = 10 u^3 - 15 u^4 + 6 u^5 (u = t / T) over a unit
#: distance, as multiples of 1/T, 1/T^2 and 1/T^3
_MIN_JERK_PEAKS = (1.875, 10 / np.sqrt(3), 60.0)


def _min_jerk_duration(vmax: float, amax: float, jmax: float | None, dt: float) -> float:
    """Shortest duration, a whole multiple of `dt`, of the minimum-jerk rest-to-rest profile over
    a unit distance within the speed, acceleration (and jerk) limits of the path parameter."""
    pv, pa, pj = _MIN_JERK_PEAKS
    duration = max(pv / vmax, np.sqrt(pa / amax), 0.0 if jmax is None else np.cbrt(pj / jmax))
    return max(1, int(np.ceil(duration / dt - 1e-9))) * dt


def _min_jerk(t: np.ndarray, duration: float) -> tuple:
    """Path parameter s (0..1), ds/dt and d2s/dt2 of the minimum-jerk profile at times t.

    A quintic with zero speed and acceleration at both ends: sampled on a grid that contains
    its ends, the samples' quintic interpolation (`execute`) reproduces it exactly.
    """
    u = np.clip(t / duration, 0.0, 1.0)
    s = u ** 3 * (10 - 15 * u + 6 * u * u)
    sd = 30 * u * u * (1 - u) ** 2 / duration
    sdd = 60 * u * (1 - u) * (1 - 2 * u) / duration ** 2
    return s, sd, sdd


def _segment_scalar_limits(delta: np.ndarray, limits: Limits) -> tuple:
    """Limits on the path parameter s of a straight segment q0 + s * delta: (v, a, j) with
    |delta_j| * v <= v_j for every joint, and so on (j is None without jerk limits)."""
    moving = np.abs(delta) > 1e-12
    d = np.abs(delta[moving])
    v = float(np.min(limits.velocity[moving] / d))
    a = float(np.min(limits.acceleration[moving] / d))
    j = None if limits.jerk is None else float(np.min(limits.jerk[moving] / d))
    return v, a, j


def _ruckig_profile(vmax: float, amax: float, jmax: float, dt: float):
    """A ruckig jerk-limited rest-to-rest trajectory of the path parameter from 0 to 1, lasting
    a whole number of samples: (duration s, function t -> (s, sd, sdd))."""
    _require("ruckig")
    from ruckig import InputParameter, Result, Ruckig, Trajectory

    otg = Ruckig(1)
    inp = InputParameter(1)
    inp.current_position, inp.current_velocity, inp.current_acceleration = [0.0], [0.0], [0.0]
    inp.target_position, inp.target_velocity, inp.target_acceleration = [1.0], [0.0], [0.0]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [vmax], [amax], [jmax]
    traj = Trajectory(1)
    if otg.calculate(inp, traj) not in (Result.Working, Result.Finished):
        raise TimingError("ruckig could not time a segment (limits too small?)")
    inp.minimum_duration = max(1, int(np.ceil(traj.duration / dt - 1e-9))) * dt
    traj = Trajectory(1)
    if otg.calculate(inp, traj) not in (Result.Working, Result.Finished):
        raise TimingError("ruckig could not time a segment (limits too small?)")

    def at(t):
        s, sd, sdd = (np.empty(len(t)) for _ in range(3))
        for i, ti in enumerate(t):
            p, v, a = traj.at_time(float(min(max(ti, 0.0), traj.duration)))
            s[i], sd[i], sdd[i] = p[0], v[0], a[0]
        return s, sd, sdd

    return traj.duration, at


def time_stops(positions, limits: Limits, dt: float, use_ruckig: bool = True) -> tuple:
    """Time each straight segment from rest to rest: (times, q, qd, qdd) sampled every dt.

    The minimum-jerk quintic without jerk limits (its samples' interpolation is exact),
    ruckig's time-optimal jerk-limited profile with them (`use_ruckig`; else the minimum-jerk
    quintic within the jerk limits); each segment lasts a whole number of samples. The
    trajectory is exactly the piecewise-linear path through `positions` (M, n).
    """
    q = np.asarray(positions, float)
    segments = []  # (start time, duration, q0, delta, profile function)
    t0 = 0.0
    for k in range(len(q) - 1):
        delta = q[k + 1] - q[k]
        if np.abs(delta).max() <= 1e-12:
            continue
        v, a, j = _segment_scalar_limits(delta, limits)
        if j is None or not use_ruckig:
            duration = _min_jerk_duration(v, a, j, dt)
            profile = (lambda t, d=duration: _min_jerk(t, d))
        else:
            duration, profile = _ruckig_profile(v, a, j, dt)
        segments.append((t0, duration, q[k], delta, profile))
        t0 += duration
    if not segments:
        return np.zeros(1), q[:1].copy(), np.zeros((1, q.shape[1])), np.zeros((1, q.shape[1]))
    times = _sample_times(t0, dt)
    out = [np.zeros((len(times), q.shape[1])) for _ in range(3)]
    starts = np.array([s[0] for s in segments])
    which = np.clip(np.searchsorted(starts, times, side="right") - 1, 0, len(segments) - 1)
    for i, (start, duration, q0, delta, profile) in enumerate(segments):
        mask = which == i
        if not mask.any():
            continue
        s, sd, sdd = profile(times[mask] - start)
        out[0][mask] = q0 + s[:, None] * delta
        out[1][mask] = sd[:, None] * delta
        out[2][mask] = sdd[:, None] * delta
    out[0][-1], out[1][-1], out[2][-1] = q[-1], 0.0, 0.0
    return times, out[0], out[1], out[2]


def _sample_times(duration: float, dt: float) -> np.ndarray:
    """0, dt, 2 dt, ... and `duration` itself (the last interval shorter, never under dt / 2)."""
    count = int(np.floor(duration / dt + 1e-9))
    times = np.arange(count + 1) * dt
    if duration - times[-1] < 0.5 * dt and len(times) > 1:
        times = times[:-1]
    return np.append(times, duration) if duration > times[-1] + 1e-12 else times


def spline_knots(positions, step: float) -> tuple:
    """Points on the piecewise-linear path (M, n), no joint moving more than `step` rad between
    two, and their path parameter (cumulative joint-space distance, rad)."""
    from .validate import interpolate

    pts, _ = interpolate(positions, step)
    keep = np.concatenate([[True], np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-12])
    pts = pts[keep]
    ss = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    return ss, pts


def path_deviation(path, ss: np.ndarray, pts: np.ndarray, samples_per_knot: int = 8) -> float:
    """Largest joint-space distance (rad) between the spline `path` and the linear path through
    its knots `pts` at parameters `ss`, sampled between knots."""
    u = np.linspace(0, 1, samples_per_knot + 1)[1:-1]
    s = (ss[:-1, None] + u[None, :] * np.diff(ss)[:, None]).ravel()
    k = np.repeat(np.arange(len(ss) - 1), len(u))
    linear = pts[k] + (u[np.tile(np.arange(len(u)), len(ss) - 1)])[:, None] * (pts[k + 1] - pts[k])
    return float(np.abs(path(s) - linear).max())


def spline_path(positions, step: float, max_deviation: float, bc_type: str = "natural") -> tuple:
    """A cubic spline (toppra's SplineInterpolator) through the linear path resampled every
    `step` rad, the step halved (down to step / 8) until the spline stays within
    `max_deviation` rad of the linear path: (path, knot parameters, knots, deviation rad)."""
    toppra = _require("toppra")
    for _ in range(4):
        ss, pts = spline_knots(positions, step)
        path = toppra.SplineInterpolator(ss, pts, bc_type=bc_type)
        deviation = path_deviation(path, ss, pts)
        if deviation <= max_deviation:
            break
        step /= 2
    return path, ss, pts, deviation


def time_spline(positions, limits: Limits, dt: float, step: float = 0.05, grid_factor: int = 4,
                parametrizer: str = "ParametrizeSpline", bc_type: str = "natural",
                max_deviation: float = 1e-3) -> tuple:
    """toppra over a cubic spline through the linear path resampled every `step` rad (finer
    where needed to stay within `max_deviation` rad of it, `spline_path`):
    (times, q, qd, qdd, path deviation rad)."""
    toppra = _require("toppra")
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    toppra.setup_logging("WARNING")
    ss, _ = spline_knots(positions, step)
    if len(ss) < 2:
        q = np.asarray(positions, float)
        return np.zeros(1), q[:1].copy(), np.zeros((1, q.shape[1])), np.zeros((1, q.shape[1])), 0.0
    path, ss, pts, deviation = spline_path(positions, step, max_deviation, bc_type)
    constraints = [constraint.JointVelocityConstraint(np.column_stack([-limits.velocity, limits.velocity])),
                   constraint.JointAccelerationConstraint(np.column_stack([-limits.acceleration, limits.acceleration]))]
    grid = np.linspace(0, ss[-1], max(100, grid_factor * len(ss)))
    instance = algo.TOPPRA(constraints, path, gridpoints=grid, parametrizer=parametrizer)
    traj = instance.compute_trajectory(0.0, 0.0)
    if traj is None:
        raise TimingError("toppra found no time parameterization (the path may stop on a limit); "
                          "use path='stops'")
    times = _sample_times(float(traj.duration), dt)
    q, qd, qdd = traj(times), traj(times, 1), traj(times, 2)
    q[0], q[-1] = pts[0], pts[-1]
    qd[0] = qd[-1] = 0.0
    return times, q, qd, qdd, deviation


# =========================================================================== execution and its check


def execute(times, positions, velocities=None, accelerations=None, rate: float = CHECK_RATE) -> tuple:
    """The trajectory as a controller runs it, at `rate` Hz: (t, q) with the samples
    interpolated by quintic Hermite polynomials (position, velocity and acceleration at both
    ends of each interval), cubic Hermite without accelerations, a cubic spline with
    positions only."""
    from scipy.interpolate import CubicHermiteSpline, CubicSpline

    t = np.asarray(times, float)
    q = np.asarray(positions, float)
    grid = np.arange(0.0, t[-1], 1.0 / rate)
    grid = np.append(grid, t[-1]) if t[-1] - grid[-1] > 1e-9 else grid
    if len(t) < 2:
        return grid, np.repeat(q[:1], len(grid), axis=0)
    if velocities is None:
        return grid, CubicSpline(t, q, axis=0)(grid)
    qd = np.asarray(velocities, float)
    if accelerations is None:
        return grid, CubicHermiteSpline(t, q, qd, axis=0)(grid)
    return grid, quintic_hermite(t, q, qd, np.asarray(accelerations, float), grid)


def quintic_hermite(t, q, qd, qdd, at) -> np.ndarray:
    """Positions (len(at), n) of the piecewise quintic through samples at times t (K,) with
    positions q, velocities qd and accelerations qdd (K, n) matched at every sample."""
    k = np.clip(np.searchsorted(t, at, side="right") - 1, 0, len(t) - 2)
    h = (t[k + 1] - t[k])[:, None]
    u = ((at - t[k])[:, None]) / h
    u2, u3 = u * u, u * u * u
    u4, u5 = u3 * u, u3 * u2
    return ((1 - 10 * u3 + 15 * u4 - 6 * u5) * q[k] + (u - 6 * u3 + 8 * u4 - 3 * u5) * h * qd[k]
            + 0.5 * (u2 - 3 * u3 + 3 * u4 - u5) * h * h * qdd[k]
            + (10 * u3 - 15 * u4 + 6 * u5) * q[k + 1] + (-4 * u3 + 7 * u4 - 3 * u5) * h * qd[k + 1]
            + 0.5 * (u3 - 2 * u4 + u5) * h * h * qdd[k + 1])


def _finite_differences(t: np.ndarray, q: np.ndarray) -> tuple:
    """Velocity and acceleration (K, n) of samples q (K, n) at times t: velocities by central
    differences, accelerations by second differences of neighbouring samples (not the
    difference of differences two samples apart, which would smooth a spike away)."""
    qd = np.gradient(q, t, axis=0)
    qdd = np.zeros_like(q)
    if len(t) >= 3:
        h0, h1 = np.diff(t)[:-1, None], np.diff(t)[1:, None]
        qdd[1:-1] = 2 * ((q[2:] - q[1:-1]) / h1 - (q[1:-1] - q[:-2]) / h0) / (h0 + h1)
        qdd[0], qdd[-1] = qdd[1], qdd[-2]
    return qd, qdd


def first_dynamic_violation(t, qd, qdd, limits: Limits, joint_names, tolerance: float) -> dict | None:
    """The earliest sample whose |velocity| or |acceleration| exceeds its limit by more than
    `tolerance` (relative): {"kind", "joint", "time", "value", "limit"}, or None."""
    first = None
    for kind, values, lim in (("velocity", qd, limits.velocity), ("acceleration", qdd, limits.acceleration)):
        bad = np.abs(values) > lim * (1 + tolerance)
        if bad.any():
            k, j = np.argwhere(bad)[0]
            if first is None or t[k] < first["time"]:
                first = {"kind": kind, "joint": joint_names[j], "time": float(t[k]), "value": float(values[k, j]),
                         "limit": float(lim[j])}
    return first


def _thin(q: np.ndarray, step: float) -> np.ndarray:
    """Indices of states of a finely sampled path (K, n), first and last included, such that no
    joint moves more than `step` between two kept states (greedy)."""
    keep = [0]
    for k in range(1, len(q)):
        if np.abs(q[k] - q[keep[-1]]).max() > step:
            keep.append(k - 1 if k - 1 > keep[-1] else k)
            if keep[-1] == k - 1 and np.abs(q[k] - q[k - 1]).max() > step:
                keep.append(k)
    if keep[-1] != len(q) - 1:
        keep.append(len(q) - 1)
    return np.array(keep)


def check_timed(problem, times, positions, velocities=None, accelerations=None, limits: Limits | None = None,
                rate: float = CHECK_RATE, tolerance: float = LIMIT_TOLERANCE, resolution: float = 0.01) -> TimingReport:
    """Check a timed trajectory as it will be executed (see `execute`): at `rate` Hz, velocities
    and accelerations by finite differences of the positions against `limits` (default: the
    problem's, unscaled) within `tolerance`, and the dense collision / joint-limit / endpoint
    check (`scopt.validate`, `resolution` rad) of the executed states."""
    from .validate import validate

    if limits is None:
        limits = dynamic_limits(problem)
    t, q = execute(times, positions, velocities, accelerations, rate)
    qd, qdd = _finite_differences(t, q)
    # the ends of the executed trajectory: at rest (one-sided differences would halve a ramp)
    violation = first_dynamic_violation(t, qd, qdd, limits, problem.joint_names, tolerance)
    kept = _thin(q, resolution / 2)
    dense = validate(problem, q[kept], resolution=resolution)
    return TimingReport(
        valid=bool(dense.valid and violation is None), dense=dense,
        velocity_ratio=np.abs(qd).max(axis=0) / limits.velocity,
        acceleration_ratio=np.abs(qdd).max(axis=0) / limits.acceleration,
        first_violation=violation, rate=rate, tolerance=tolerance, state_seconds=t[kept])


# =========================================================================== retime


def _check_scaling(name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (0 < value <= 1):
        raise TimingError(f"{name} = {value!r}: expected a number in (0, 1]")
    return float(value)


def retime(problem, positions, velocity_scaling: float = 1.0, acceleration_scaling: float = 1.0, jerk_limits=None,
           dt: float = 0.01, *, path: str = "auto", spline_step: float = 0.05, margin: float = 0.01,
           tightenings: int = 3) -> TimedTrajectory:
    """Time the piecewise-linear path through `positions` (M, n) of `problem`.

    velocity_scaling, acceleration_scaling in (0, 1]: fractions of the limits
    (`dynamic_limits`) to use; jerk_limits: None, "robot" or (n,) rad/s^3 (then path "stops");
    dt: sample period, s; path: "auto", "spline" or "stops" (module docstring);
    spline_step: largest joint step between spline knots, rad; margin: the timing aims at
    the limits times (1 - margin); when the check at 1 kHz still finds a velocity or
    acceleration over its limit (toppra enforces the limits at its grid points, and the
    samples' interpolation adds a little), it aims lower by the excess, at most
    `tightenings` times.
    Returns a `TimedTrajectory` checked by `check_timed`: success means the executed
    trajectory is collision-free, inside the joint limits and within the scaled velocity and
    acceleration limits (1 %).
    """
    import time

    if path not in PATH_MODES:
        raise TimingError(f"path = {path!r}: expected one of {', '.join(PATH_MODES)}")
    if isinstance(dt, bool) or not isinstance(dt, (int, float)) or not (1e-4 <= dt <= 1.0):
        raise TimingError(f"dt = {dt!r}: expected a sample period in [0.0001, 1] s")
    vs = _check_scaling("velocity_scaling", velocity_scaling)
    acs = _check_scaling("acceleration_scaling", acceleration_scaling)
    q = np.asarray(positions, float)
    if q.ndim != 2 or q.shape[1] != problem.robot.dof or len(q) < 2:
        raise TimingError(f"positions: expected (M >= 2, {problem.robot.dof}) joint values, got shape {q.shape}")
    limits = dynamic_limits(problem, jerk_limits).scaled(vs, acs)
    mode = "stops" if (path == "auto" and limits.jerk is not None) else path
    if mode == "spline" and limits.jerk is not None:
        raise TimingError("jerk limits need path='stops' (ruckig times each straight segment); or drop jerk_limits")
    t0 = time.perf_counter()
    failures = []
    timed = None
    for m in (["spline", "stops"] if mode == "auto" else [mode]):
        timed, _ = _time_and_check(problem, q, limits, dt, m, spline_step, margin, tightenings)
        if timed.success:
            break
        failures.append((m, timed.report.summary()))
    timed.metrics["retime_time_s"] = time.perf_counter() - t0
    if timed.success and failures:
        timed.metrics["remedy"] = timed.metrics["path"]
        timed.metrics["spline_failure"] = failures[0][1]
        timed.message = (f"the spline's check failed ({failures[0][1]}); timed the straight segments with stops "
                         "at the waypoints instead")
    if not timed.success:
        if not _path_valid(problem, q):
            remedy = "the waypoints themselves fail the dense check: plan again"
        elif timed.metrics["path"] == "spline":
            remedy = "retime with path='stops' (exactly the certified segments)"
        else:
            remedy = "lower the scalings or sample faster (smaller dt)"
        timed.message = f"the executed trajectory fails its check: {timed.report.summary()}; {remedy}"
    return timed


def _time_and_check(problem, q, limits: Limits, dt: float, mode: str, spline_step: float, margin: float,
                    tightenings: int) -> tuple:
    """Time `q` in `mode` aiming at `limits` times (1 - margin), check, and while only the
    velocity or acceleration check fails, aim lower by the excess (at most `tightenings`
    times): (TimedTrajectory, attempts)."""
    factor = 1.0 - margin
    for attempt in range(tightenings + 1):
        target = Limits(limits.velocity * factor, limits.acceleration * factor,
                        None if limits.jerk is None else limits.jerk * factor, limits.source)
        if mode == "spline":
            times, pq, pqd, pqdd, deviation = time_spline(q, target, dt, spline_step)
        else:
            times, pq, pqd, pqdd = time_stops(q, target, dt)
            deviation = 0.0
        report = check_timed(problem, times, pq, pqd, pqdd, limits)
        if report.valid or not report.dense.valid or attempt == tightenings:
            break
        excess = max(report.velocity_ratio.max(), report.acceleration_ratio.max())
        factor *= 0.995 / max(excess, 1.0 + 1e-3)
    metrics = {"duration_s": float(times[-1]), "path": mode, "dt_s": float(dt), "samples": len(times),
               "path_deviation_rad": deviation, "aimed_at_fraction_of_limits": factor,
               "jerk_limited": limits.jerk is not None, "limits": limits.source,
               "velocity_limits": limits.velocity, "acceleration_limits": limits.acceleration,
               "peak_velocity": np.abs(pqd).max(axis=0), "peak_velocity_ratio": report.velocity_ratio,
               "peak_acceleration_ratio": report.acceleration_ratio,
               "min_distance_m": report.dense.min_distance, "min_distance_pair": report.dense.min_distance_pair,
               "check_rate_hz": report.rate}
    timed = TimedTrajectory(times, pq, pqd, pqdd, list(problem.joint_names), report.valid,
                            "timed" if report.valid else "timing_invalid", "", metrics, report)
    return timed, attempt + 1


def _path_valid(problem, q) -> bool:
    from .validate import validate

    return validate(problem, q).valid
