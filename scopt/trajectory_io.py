"""Reading trajectories: scopt JSON (`Result.to_json`, `TimedTrajectory`), MoveIt
RobotTrajectory YAML and CSV (`TimedTrajectory.write`); the format follows the extension.

    {"joint_names": ["panda_joint1", ...], "positions": [[q0_1, q0_2, ...], [q1_1, ...], ...], ...}

Only `joint_names` and `positions` are read (other keys, such as "success" or "metrics", are
ignored). Columns are matched to the planning group by joint name: the file may list the
group's joints in another order and may carry extra joints (finger joints, say), which are
dropped; every group joint must be present. Every problem raises `SceneError` with one line
naming the file and the field.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import SceneError
from .files import parse_error_text, read_input_text
from .robot import MAX_JOINT_VALUE

__all__ = ["MAX_JSON_NESTING", "MAX_TRAJECTORY_WAYPOINTS", "TrajectoryData", "load_timed_trajectory",
           "load_trajectory", "read_trajectory", "read_trajectory_json"]

#: deepest nesting of arrays and objects read in a trajectory file (the layout needs 3)
MAX_JSON_NESTING = 32
#: most waypoints (rows of positions) read from a trajectory file
MAX_TRAJECTORY_WAYPOINTS = 100_000

_JSON_STRING = re.compile(r'"(?:[^"\\]|\\.)*"')


def json_nesting(text: str) -> int:
    """How deeply arrays and objects nest in JSON `text` (strings skipped), without parsing it
    (Python's parser recurses, and very deep input would exhaust its stack)."""
    brackets = np.frombuffer(_JSON_STRING.sub("", text).encode("utf-8", "replace"), dtype=np.uint8)
    step = np.zeros(len(brackets), dtype=np.int64)
    step[(brackets == ord("[")) | (brackets == ord("{"))] = 1
    step[(brackets == ord("]")) | (brackets == ord("}"))] = -1
    return int(np.cumsum(step).max(initial=0))


def _kind(value) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, (int, float)):
        return "a number"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, list):
        return "a list"
    if isinstance(value, dict):
        return "a mapping"
    return type(value).__name__


def read_trajectory_json(path) -> tuple:
    """(joint_names, positions (M, k)) exactly as the file lists them; SceneError on any problem."""
    data = read_trajectory(path)
    return data.joint_names, data.positions


@dataclass
class TrajectoryData:
    """A trajectory file as it lists it: joint_names (k,), positions (M, k); times (M,) s and
    velocities, accelerations (M, k) when the file has them (None otherwise)."""

    joint_names: list
    positions: np.ndarray
    times: np.ndarray | None = None
    velocities: np.ndarray | None = None
    accelerations: np.ndarray | None = None

    def columns(self, joint_names, path) -> "TrajectoryData":
        """The same trajectory with its columns in the order of `joint_names` (extra joints
        dropped); SceneError naming the missing joint."""
        index = {name: i for i, name in enumerate(self.joint_names)}
        missing = [j for j in joint_names if j not in index]
        if missing:
            raise SceneError(
                f"joint {missing[0]!r} of the planning group is missing"
                + (f" (and {len(missing) - 1} more)" if len(missing) > 1 else "")
                + f"; the file has: {', '.join(self.joint_names)}; the group needs: {', '.join(joint_names)}",
                path=str(path), field="joint_names")
        cols = [index[j] for j in joint_names]
        pick = (lambda a: None if a is None else a[:, cols])
        return TrajectoryData(list(joint_names), self.positions[:, cols], self.times, pick(self.velocities),
                              pick(self.accelerations))


def read_trajectory(path) -> TrajectoryData:
    """The trajectory in `path`: .json (scopt), .yaml/.yml (a moveit_msgs/RobotTrajectory or a
    bare JointTrajectory) or .csv (a `time` column, then one column per joint, `<joint>_vel`
    and `<joint>_acc`). SceneError naming the file and the field on any problem."""
    path = Path(path)
    if not path.exists():
        raise SceneError("trajectory file not found", path=str(path))
    if path.is_dir():
        raise SceneError("is a folder, expected a trajectory file (.json, .yaml or .csv)", path=str(path))
    suffix = path.suffix.lower()
    if suffix in (".yaml", ".yml"):
        return _read_moveit_yaml(path)
    if suffix == ".csv":
        return _read_csv(path)
    return _read_json(path)


def _read_json(path: Path) -> TrajectoryData:

    def error(field, message):
        return SceneError(message, path=str(path), field=field)

    text = read_input_text(path, "trajectory")
    depth = json_nesting(text)
    if depth > MAX_JSON_NESTING:
        raise error(None, f"arrays and objects nested {depth} levels deep; at most {MAX_JSON_NESTING} are read "
                          "(a trajectory needs 3)")
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise error(None, f"malformed JSON at line {exc.lineno}, column {exc.colno}: {exc.msg}") from None
    except (ValueError, RecursionError) as exc:  # e.g. an integer of more digits than Python converts
        raise error(None, f"malformed JSON: {parse_error_text(exc)}") from None
    if not isinstance(data, dict):
        raise error(None, f"expected a JSON object with joint_names and positions, got {_kind(data)}")
    for key in ("joint_names", "positions"):
        if key not in data:
            raise error(key, "missing; a trajectory file needs joint_names (one per column) and positions "
                             "(one list per waypoint), as `scopt plan --out` writes them")

    names = data["joint_names"]
    if not isinstance(names, list) or not names:
        raise error("joint_names", f"expected a non-empty list of joint names, got {_kind(names)}"
                    + (" (empty)" if isinstance(names, list) else ""))
    for i, name in enumerate(names):
        if not isinstance(name, str) or not name:
            raise error(f"joint_names[{i}]", f"expected a joint name, got {_kind(name)}")
    seen = {}
    for i, name in enumerate(names):
        if name in seen:
            raise error(f"joint_names[{i}]", f"joint {name!r} is listed twice (also at joint_names[{seen[name]}])")
        seen[name] = i

    rows = data["positions"]
    if not isinstance(rows, list):
        raise error("positions", f"expected a list of waypoints (lists of {len(names)} numbers), got {_kind(rows)}")
    if len(rows) < 2:
        raise error("positions", f"a trajectory needs at least 2 waypoints (start and goal), got {len(rows)}")
    if len(rows) > MAX_TRAJECTORY_WAYPOINTS:
        raise error("positions", f"{len(rows)} waypoints; at most {MAX_TRAJECTORY_WAYPOINTS} are read")
    out = np.empty((len(rows), len(names)))
    for k, row in enumerate(rows):
        if not isinstance(row, list):
            raise error(f"positions[{k}]", f"expected a list of {len(names)} numbers, got {_kind(row)}")
        if len(row) != len(names):
            raise error(f"positions[{k}]", f"expected {len(names)} values (one per joint_names entry), got {len(row)}")
        for j, value in enumerate(row):
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise error(f"positions[{k}][{j}]", f"expected a number ({names[j]}), got {_kind(value)}")
            try:
                x = float(value)
            except OverflowError:  # an integer beyond the float range
                x = math.inf
            if not math.isfinite(x):
                raise error(f"positions[{k}][{j}]", f"{names[j]} = {x}: values must be finite numbers")
            if abs(x) > MAX_JOINT_VALUE:
                raise error(f"positions[{k}][{j}]", f"{names[j]} = {x:g}: beyond the limit of {MAX_JOINT_VALUE:g} "
                                                   "(rad or m) of any joint value")
            out[k, j] = x
    extra = {}
    for key, field in (("time_from_start", "times"), ("velocities", "velocities"), ("accelerations", "accelerations")):
        if key in data and data[key] is not None:
            extra[field] = _numbers(data[key], path, key, (len(rows),) if key == "time_from_start" else out.shape)
    if ("velocities" in extra or "accelerations" in extra) and "times" not in extra:
        raise error("time_from_start", "missing; velocities and accelerations need the time of every waypoint")
    data_out = TrajectoryData(list(names), out, **extra)
    _check_times(data_out, path, "time_from_start")
    return data_out


def _numbers(value, path, field, shape) -> np.ndarray:
    """A finite float array of `shape` from nested lists; SceneError naming `field` otherwise."""
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise SceneError(f"expected numbers in the shape {shape}", path=str(path), field=field) from None
    if a.shape != tuple(shape):
        raise SceneError(f"expected shape {tuple(shape)} (one entry per waypoint and joint), got {a.shape}",
                         path=str(path), field=field)
    if not np.all(np.isfinite(a)):
        raise SceneError("values must be finite numbers", path=str(path), field=field)
    return a


def _check_times(data: TrajectoryData, path, field) -> None:
    if data.times is not None:
        if data.times[0] < 0 or np.any(np.diff(data.times) <= 0):
            k = int(np.argmax(np.diff(data.times) <= 0)) + 1 if data.times[0] >= 0 else 0
            raise SceneError(f"times must start at >= 0 s and increase; entry {k} does not", path=str(path),
                             field=field)


def _read_moveit_yaml(path: Path) -> TrajectoryData:
    import yaml

    def error(field, message):
        return SceneError(message, path=str(path), field=field)

    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        raise error(None, f"cannot read the trajectory YAML ({' '.join(str(exc).split())})") from None
    if isinstance(data, dict) and "trajectory" in data and isinstance(data["trajectory"], dict):
        data = data["trajectory"]  # a MotionPlanResponse-like wrapper
    if isinstance(data, list) and data and isinstance(data[0], dict):
        data = data[0]  # moveit_msgs/MotionPlanResponse.trajectory as a list
    base = "joint_trajectory"
    jt = data.get(base) if isinstance(data, dict) else None
    if jt is None and isinstance(data, dict) and "points" in data:
        jt, base = data, ""
    if not isinstance(jt, dict):
        raise error(None, "expected a moveit_msgs/RobotTrajectory: joint_trajectory: {joint_names, points}")
    fld = (lambda name: f"{base}.{name}" if base else name)
    names = jt.get("joint_names")
    if not isinstance(names, list) or not names or not all(isinstance(n, str) and n for n in names):
        raise error(fld("joint_names"), "expected a non-empty list of joint names")
    points = jt.get("points")
    if not isinstance(points, list) or len(points) < 2:
        raise error(fld("points"), "expected a list of at least 2 trajectory points")
    k = len(names)
    q, qd, qdd, t = [], [], [], []
    for i, pt in enumerate(points):
        pf = fld(f"points[{i}]")
        if not isinstance(pt, dict):
            raise error(pf, f"expected a mapping with positions, got {_kind(pt)}")
        q.append(_numbers(pt.get("positions"), path, f"{pf}.positions", (k,)))
        for key, out in (("velocities", qd), ("accelerations", qdd)):
            v = pt.get(key)
            if v:
                out.append(_numbers(v, path, f"{pf}.{key}", (k,)))
        tfs = pt.get("time_from_start")
        if tfs is not None:
            if isinstance(tfs, dict):
                sec, nsec = tfs.get("sec", tfs.get("secs", 0)), tfs.get("nanosec", tfs.get("nsecs", 0))
                if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in (sec, nsec)):
                    raise error(f"{pf}.time_from_start", "expected {sec: int, nanosec: int}")
                t.append(float(sec) + float(nsec) * 1e-9)
            elif isinstance(tfs, (int, float)) and not isinstance(tfs, bool):
                t.append(float(tfs))
            else:
                raise error(f"{pf}.time_from_start", "expected {sec: int, nanosec: int}")
    for key, values in (("velocities", qd), ("accelerations", qdd), ("time_from_start", t)):
        if values and len(values) != len(points):
            raise error(fld("points"), f"{key} given for some points but not all ({len(values)} of {len(points)})")
    data_out = TrajectoryData(list(names), np.array(q), np.array(t) if t else None,
                              np.array(qd) if qd else None, np.array(qdd) if qdd else None)
    _check_times(data_out, path, fld("points[].time_from_start"))
    return data_out


def _read_csv(path: Path) -> TrajectoryData:
    def error(field, message):
        return SceneError(message, path=str(path), field=field)

    try:
        lines = [line for line in path.read_text(encoding="utf-8").splitlines() if line.strip()]
    except (OSError, UnicodeDecodeError) as exc:
        raise error(None, f"cannot read the trajectory CSV ({type(exc).__name__})") from None
    if len(lines) < 3:
        raise error(None, "expected a header line and at least 2 rows")
    header = [h.strip() for h in lines[0].split(",")]
    if header[0] != "time":
        raise error("header", f"expected the first column to be 'time', got {header[0]!r}")
    vel = [h for h in header[1:] if h.endswith("_vel")]
    acc = [h for h in header[1:] if h.endswith("_acc")]
    names = [h for h in header[1:] if h not in vel and h not in acc]
    if not names:
        raise error("header", "expected one column per joint after time")
    rows = []
    for i, line in enumerate(lines[1:], start=2):
        cells = line.split(",")
        if len(cells) != len(header):
            raise error(f"line {i}", f"expected {len(header)} values, got {len(cells)}")
        try:
            rows.append([float(c) for c in cells])
        except ValueError:
            raise error(f"line {i}", "expected numbers") from None
    a = np.array(rows)
    if not np.all(np.isfinite(a)):
        raise error(None, "values must be finite numbers")
    col = {h: i for i, h in enumerate(header)}
    pick = (lambda hs: a[:, [col[h] for h in hs]])
    qd = pick([f"{n}_vel" for n in names]) if all(f"{n}_vel" in col for n in names) else None
    qdd = pick([f"{n}_acc" for n in names]) if all(f"{n}_acc" in col for n in names) else None
    data_out = TrajectoryData(names, pick(names), a[:, 0], qd, qdd)
    _check_times(data_out, path, "time")
    return data_out


def load_trajectory(path, joint_names) -> np.ndarray:
    """The trajectory in `path` as an (M, n) array whose columns follow `joint_names`.

    Columns are matched by name; extra joints in the file are ignored; a missing joint, a
    malformed file, a wrong shape or a non-finite value raises `SceneError` naming the file
    and the field (e.g. ``traj.json: positions[3][2]: ...``).
    """
    return read_trajectory(path).columns(joint_names, path).positions


def load_timed_trajectory(path, joint_names) -> TrajectoryData:
    """`read_trajectory` with the columns in the order of `joint_names` (see `load_trajectory`)."""
    return read_trajectory(path).columns(joint_names, path)
