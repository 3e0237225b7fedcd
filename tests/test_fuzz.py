"""Property-based fuzzing of the command line (Hypothesis): hostile scenes, MoveIt pairs,
trajectory files and `--set` values, each run through `scopt.cli.main` in-process.

The contract (docs/errors.md): exit 0 or 1 with the command's normal output (and, for
`plan --out`, a JSON Result), or exit 2 with exactly one line on stderr naming the file and
the field or the option; never a traceback, never a numpy warning, never `"success": true`
that `scopt check` disputes.

Deterministic in CI (`derandomize=True`, a fixed example budget); a longer local run:
`SCOPT_FUZZ_EXAMPLES=500 python -m pytest tests/test_fuzz.py`. Planning is kept cheap: the
point and 2R robots, few waypoints, a few iterations, no restarts.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
import warnings
from pathlib import Path

import yaml
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from scopt.cli import main
from scopt.options import option_names

EXAMPLES = int(os.environ.get("SCOPT_FUZZ_EXAMPLES", "100"))
FUZZ = settings(derandomize=True, max_examples=EXAMPLES, deadline=None, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture,
                                       HealthCheck.data_too_large])
CHEAP = ["--set", "max_iterations=3", "--set", "restarts=0", "--waypoints", "5"]

# --------------------------------------------------------------------------- values

#: numbers a hostile user writes: sane ones, edges, overflow, nan, wrong types
EDGE_NUMBERS = [0, -1, 1e-300, -0.0, 1e-12, 101, 1e4, 1e10, 1e200, 1e300, 1e308, 10**400, float("nan"),
                float("inf"), float("-inf")]
JUNK = [None, True, "x", "", [], {}, [1, 2], {"a": 1}]


def mostly(valid, hostile, percent: int = 93):
    """`valid` in about `percent` % of the draws, else `hostile`: most cases get past the first
    field, so every field is reached."""
    return st.integers(0, 99).flatmap(lambda i: valid if i < percent else hostile)


def numbers(lo=-2.0, hi=2.0):
    hostile = st.one_of(st.sampled_from(EDGE_NUMBERS), st.sampled_from(JUNK), st.floats())
    return mostly(st.one_of(st.floats(lo, hi), st.integers(int(max(lo, -3)), int(min(hi, 3)))), hostile)


def sizes():
    return numbers(0.01, 1.0)


def vector(n, element):
    """Mostly n elements, sometimes one too few or too many, sometimes not a list."""
    hostile = st.one_of(st.lists(element, min_size=0, max_size=n + 1), st.sampled_from(JUNK))
    return mostly(st.lists(element, min_size=n, max_size=n), hostile)


def pick(valid: list, hostile: list):
    return mostly(st.sampled_from(valid), st.sampled_from(hostile))


# --------------------------------------------------------------------------- native scenes


@st.composite
def obstacles(draw):
    kind = draw(pick(["box", "sphere", "cylinder", "capsule"], ["mesh", "cone", 1]))
    o = {"name": draw(pick(["a", "b", "c"], ["", 7, "point", None])), "type": kind}
    if kind == "box":
        o["size"] = draw(vector(3, sizes()))
    elif kind in ("sphere", "cylinder", "capsule"):
        o["radius"] = draw(sizes())
        if kind != "sphere":
            o["length"] = draw(sizes())
    elif kind == "mesh":
        o["file"] = draw(st.sampled_from(["missing.stl", "garbage.stl", "folder", "", 3, "cube.obj"]))
    if draw(st.booleans()):
        o["position"] = draw(vector(3, numbers(-1.5, 1.5)))
    if draw(st.booleans()):
        o["orientation"] = draw(vector(4, numbers(-1, 1)))
    if draw(st.integers(0, 30)) == 0:
        o["colour"] = "red"  # an unknown key
    return o


@st.composite
def native_scenes(draw):
    robot = draw(pick(["point2d", "planar2r"], ["nobody", 3, None, {"urdf": "folder"}]))
    scene = {"robot": robot, "start": draw(vector(2, numbers())), "goal": draw(vector(2, numbers())),
             "obstacles": draw(st.lists(obstacles(), max_size=3))}
    if draw(st.booleans()):
        scene["planner"] = draw(st.dictionaries(st.sampled_from(["waypoints", "safety_margin", "seed",
                                                                 "validation_resolution", "solver", "bogus"]),
                                                numbers(0, 0.05), max_size=2))
    if draw(st.integers(0, 30)) == 0:
        scene.pop(draw(st.sampled_from(["robot", "start", "goal"])))  # a missing required field
    if draw(st.integers(0, 30)) == 0:
        scene["colour"] = "red"
    return scene


def sane_scene(draw_obstacle=None):
    return {"robot": "point2d", "start": [0.0, 0.0], "goal": [1.0, 0.0],
            "obstacles": [{"name": "disc", "type": "sphere", "radius": 0.2, "position": [0.5, 0.3, 0.0]}]}


# --------------------------------------------------------------------------- MoveIt pairs


@st.composite
def moveit_pairs(draw):
    kind = draw(pick([1, 2, 3], [4, "box", "torus", None]))
    prim = {"type": kind, "dimensions": draw(vector({1: 3, 2: 1, 3: 2}.get(kind, 3), sizes()))}
    pose = {"position": {k: draw(numbers(-1.5, 1.5)) for k in "xyz"},
            "orientation": dict(zip("xyzw", draw(st.lists(numbers(-1, 1), min_size=4, max_size=4))))}
    obj = {"id": draw(pick(["box"], ["", 5])), "header": {"frame_id": draw(pick(["world"], ["mars"]))},
           "primitives": [prim], "primitive_poses": [pose]}
    scene = {"robot_model_name": draw(pick(["point2d"], ["nobody", 3])),
             "world": {"collision_objects": draw(pick([[obj], []], ["none", [obj, obj]]))}}
    names = draw(pick([["x", "y"], ["y", "x"]], [["x"], ["x", "y", "z"], "x"]))
    request = {"start_state": {"joint_state": {"name": names, "position": draw(vector(2, numbers()))}},
               "goal_constraints": [{"joint_constraints": [{"joint_name": n, "position": draw(numbers())}
                                                           for n in ("x", "y")]}]}
    if draw(st.integers(0, 9)) == 0:
        request["group_name"] = draw(st.sampled_from(["arm", "", 3]))
    return scene, request


# --------------------------------------------------------------------------- trajectories


@st.composite
def trajectory_texts(draw):
    kind = draw(st.integers(0, 19))
    if kind == 0:
        return draw(st.sampled_from(["", "{", "[]", "null", "[" * 5000 + "]" * 5000, '{"positions": 1}',
                                     '{"joint_names": ["x", "y"], "positions": [[0, 0], [' + "9" * 5000 + ", 0]]}"]))
    names = draw(pick([["x", "y"], ["y", "x"], ["x", "y", "extra"]], [["x"], ["x", "x"], [], "xy", [1, 2]]))
    width = len(names) if isinstance(names, list) else 2
    start = [0.0, 0.0][:width] + [0.0] * max(0, width - 2)
    rows = [start] + draw(st.lists(st.lists(numbers(-1.5, 1.5), min_size=width, max_size=width), max_size=4))
    if draw(st.integers(0, 3)):
        rows.append([1.0, 0.0][:width] + [0.0] * max(0, width - 2))
    if draw(st.integers(0, 19)) == 0:
        rows = draw(st.sampled_from(JUNK))
    return json.dumps({"joint_names": names, "positions": rows}, allow_nan=True)


# --------------------------------------------------------------------------- the contract


def write_yaml(path: Path, data) -> Path:
    path.write_text(yaml.safe_dump(data, default_flow_style=True, width=1 << 20))
    return path


def run_cli(capsys, argv, inputs):
    """main(argv) under the contract; returns (exit status, stdout)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    assert "Traceback" not in err and "Traceback" not in out
    numeric = [w for w in caught if issubclass(w.category, RuntimeWarning)]
    assert not numeric, f"{argv}: {numeric[0].message}"
    if code == 2:
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("scopt: error: "), (argv, err)
        line = lines[0]
        assert any(str(p) in line for p in inputs) or "--" in line or "option" in line, (argv, line)
    else:
        assert code in (0, 1), (argv, code, err)
    event(f"{argv[0]} exit {code}")
    return code, out


def plan_and_check(capsys, folder: Path, scene_args, inputs, extra=(), resolution=None):
    """plan (cheap); when it claims success, `scopt check` at the same resolution must agree."""
    traj = folder / "traj.json"
    if traj.exists():
        traj.unlink()
    code, _ = run_cli(capsys, ["plan", *scene_args, "--out", traj, "-q", *extra, *CHEAP], inputs)
    if code == 2:
        assert not traj.exists()
        return
    result = json.loads(traj.read_text())
    assert result["success"] == (code == 0)
    if result["success"]:
        check_args = ["check", *scene_args, traj] + ([] if resolution is None else ["--resolution", resolution])
        check_code, out = run_cli(capsys, check_args, inputs + [traj])
        assert check_code == 0, out


CUBE_OBJ = "".join(f"v {x} {y} {z}\n" for x in (0, 0.1) for y in (0, 0.1) for z in (0, 0.1)) + "f 1 2 3\nf 5 6 7\n"


@contextlib.contextmanager
def fuzz_folder():
    """A fresh folder with the files scenes may name: a garbage STL, a cube OBJ, a folder."""
    with tempfile.TemporaryDirectory(prefix="scopt-fuzz-") as name:
        folder = Path(name)
        (folder / "garbage.stl").write_bytes(bytes(range(256)) * 3)
        (folder / "cube.obj").write_text(CUBE_OBJ)
        (folder / "folder").mkdir()
        yield folder


def scene_resolution(scene) -> float | None:
    planner = scene.get("planner") if isinstance(scene, dict) else None
    value = planner.get("validation_resolution") if isinstance(planner, dict) else None
    return value if isinstance(value, float) and 1e-4 <= value <= 0.05 else None


@FUZZ
@given(scene=native_scenes())
def test_native_scenes_keep_the_contract(capsys, scene):
    with fuzz_folder() as folder:
        path = write_yaml(folder / "scene.yaml", scene)
        code, _ = run_cli(capsys, ["inspect", path], [path])
        if code != 2:
            plan_and_check(capsys, folder, [path], [path], resolution=scene_resolution(scene))


@FUZZ
@given(pair=moveit_pairs())
def test_moveit_pairs_keep_the_contract(capsys, pair):
    with fuzz_folder() as folder:
        s, r = write_yaml(folder / "scene.yaml", pair[0]), write_yaml(folder / "request.yaml", pair[1])
        args = ["--moveit-scene", s, "--moveit-request", r]
        code, _ = run_cli(capsys, ["inspect", *args], [s, r])
        if code != 2:
            plan_and_check(capsys, folder, args, [s, r])


@FUZZ
@given(text=trajectory_texts())
def test_trajectory_files_keep_the_contract(capsys, text):
    with fuzz_folder() as folder:
        scene = write_yaml(folder / "scene.yaml", sane_scene())
        traj = folder / "t.json"
        traj.write_text(text)
        run_cli(capsys, ["check", scene, traj], [scene, traj])


OPTION_TEXTS = ["0", "1", "-1", "3", "0.5", "1e-5", "1e300", "nan", "inf", "-inf", "true", "none", "", "osqp",
                "nonsense", "1" + "0" * 5000, "0x10", "1_000"]


@st.composite
def option_texts(draw, key):
    """A value for `--set key=...`: mostly one in the option's range, else a hostile text."""
    from scopt.options import option_spec

    try:
        spec = option_spec(key)
    except Exception:
        return draw(st.sampled_from(OPTION_TEXTS))
    if spec.choices is not None:
        valid = st.sampled_from(spec.choices)
    elif spec.kind is bool:
        valid = st.sampled_from(["true", "false"])
    else:
        lo = spec.low if spec.low is not None else -10.0
        hi = min(spec.high if spec.high is not None else 10.0, lo + 10.0)
        valid = (st.integers(int(lo), int(hi)) if spec.kind is int else st.floats(lo, hi)).map(str)
    return draw(mostly(valid, st.sampled_from(OPTION_TEXTS) | st.text(max_size=8), percent=70))


@FUZZ
@given(key=pick(option_names(), ["bogus", ""]), data=st.data(), equals=mostly(st.just(True), st.just(False)))
def test_set_values_keep_the_contract(capsys, key, data, equals):
    value = data.draw(option_texts(key))
    with fuzz_folder() as folder:
        scene = write_yaml(folder / "scene.yaml", sane_scene())
        assignment = f"{key}={value}" if equals else key
        resolution = None
        if key == "validation_resolution":
            try:
                resolution = float(value) if 1e-4 <= float(value) <= 0.05 else None
            except ValueError:
                pass
        # the cheap settings come after, so they win unless the fuzzed key is one of them
        plan_and_check(capsys, folder, [scene], [scene], extra=["--set", assignment], resolution=resolution)
