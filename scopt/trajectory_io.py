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
from pathlib import Path

import numpy as np

from .errors import SceneError

__all__ = ["load_trajectory", "read_trajectory_json"]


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

    if not path.exists():
        raise error(None, "trajectory file not found")
    if path.is_dir():
        raise error(None, "is a folder, expected a trajectory JSON file")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise error(None, f"cannot read the trajectory file ({type(exc).__name__}: {exc})") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise error(None, f"malformed JSON at line {exc.lineno}, column {exc.colno}: {exc.msg}") from None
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
    out = np.empty((len(rows), len(names)))
    for k, row in enumerate(rows):
        if not isinstance(row, list):
            raise error(f"positions[{k}]", f"expected a list of {len(names)} numbers, got {_kind(row)}")
        if len(row) != len(names):
            raise error(f"positions[{k}]", f"expected {len(names)} values (one per joint_names entry), got {len(row)}")
        for j, value in enumerate(row):
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise error(f"positions[{k}][{j}]", f"expected a number ({names[j]}), got {_kind(value)}")
            if not math.isfinite(value):
                raise error(f"positions[{k}][{j}]", f"{names[j]} = {value}: values must be finite numbers")
            out[k, j] = float(value)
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
