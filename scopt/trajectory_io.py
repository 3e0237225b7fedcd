"""Reading trajectories: a JSON file in the layout of `Result.to_json`.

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
from pathlib import Path

import numpy as np

from .errors import SceneError
from .files import parse_error_text, read_input_text
from .robot import MAX_JOINT_VALUE

__all__ = ["MAX_JSON_NESTING", "MAX_TRAJECTORY_WAYPOINTS", "load_trajectory", "read_trajectory_json"]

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
    path = Path(path)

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
    return list(names), out


def load_trajectory(path, joint_names) -> np.ndarray:
    """The trajectory in `path` as an (M, n) array whose columns follow `joint_names`.

    Columns are matched by name; extra joints in the file are ignored; a missing joint, a
    malformed file, a wrong shape or a non-finite value raises `SceneError` naming the file
    and the field (e.g. ``traj.json: positions[3][2]: ...``).
    """
    names, positions = read_trajectory_json(path)
    index = {name: i for i, name in enumerate(names)}
    missing = [j for j in joint_names if j not in index]
    if missing:
        raise SceneError(
            f"joint {missing[0]!r} of the planning group is missing"
            + (f" (and {len(missing) - 1} more)" if len(missing) > 1 else "")
            + f"; the file has: {', '.join(names)}; the group needs: {', '.join(joint_names)}",
            path=str(path), field="joint_names")
    return positions[:, [index[j] for j in joint_names]]
