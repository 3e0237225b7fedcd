"""`scopt plan` and `scopt check` end to end: exit statuses, output files, messages."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

import scopt
from conftest import REPO, SCENES, shared_data
from scopt.cli import main
from scopt.errors import SceneError
from scopt.scenes import load_scene
from scopt.trajectory_io import load_trajectory


def run(*args, cwd=REPO):
    """`python -m scopt ARGS` in a subprocess: (exit status, stdout, stderr)."""
    proc = subprocess.run([sys.executable, "-m", "scopt", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, timeout=180)
    return proc.returncode, proc.stdout, proc.stderr


def needs_panda():
    if "panda" not in scopt.shipped_robots():
        pytest.skip("the shipped Panda model is not installed in scopt/robots")


def one_error_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("scopt: error: "), err
    assert "Traceback" not in err
    return lines[0]


def write_traj(path, names, positions, **extra):
    path.write_text(json.dumps({"joint_names": names, "positions": np.asarray(positions).tolist(), **extra}))
    return path


# =========================================================================== plan


def test_plan_writes_result_json_and_check_accepts_it(tmp_path):
    needs_panda()
    out = tmp_path / "traj.json"
    code, stdout, err = run("plan", SCENES / "panda_shelf.yaml", "--out", out)
    assert code == 0, err
    data = json.loads(out.read_text())
    assert data["success"] is True and data["status"] == "converged"
    assert len(data["joint_names"]) == 7 and np.array(data["positions"]).shape[1] == 7
    summary = stdout.splitlines()[0]
    for word in ("converged", "valid", "iterations", "QP solves", " s;", "mm", "initialization"):
        assert word in summary, summary
    assert data["metrics"]["min_distance_pair"] in summary
    code, stdout, err = run("check", SCENES / "panda_shelf.yaml", out)
    assert code == 0, err
    assert "VALID" in stdout and "mm" in stdout


def test_plan_failure_exits_1_and_still_writes_the_best_attempt(tmp_path):
    out = tmp_path / "traj.json"
    # one QP solve from the straight line cannot fold the elbow round the post
    code, stdout, err = run("plan", SCENES / "planar2r_links.yaml", "--out", out,
                            "--set", "max_iterations=1", "--set", "restarts=0")
    assert code == 1, err
    data = json.loads(out.read_text())
    assert data["success"] is False and data["status"] != "converged"
    assert np.array(data["positions"]).shape == (41, 2)
    assert "INVALID" in stdout and "success\": false" in stdout


def test_plan_refuses_to_overwrite_without_force(tmp_path):
    out = tmp_path / "traj.json"
    out.write_text("precious")
    code, stdout, err = run("plan", SCENES / "lesson_2r.yaml", "--out", out)
    assert code == 2
    line = one_error_line(err)
    assert str(out) in line and "--force" in line
    assert out.read_text() == "precious"
    code, _, err = run("plan", SCENES / "lesson_2r.yaml", "--out", out, "--force")
    assert code == 0, err
    assert json.loads(out.read_text())["success"] is True


def test_plan_unknown_solver_is_bad_input_naming_the_solvers(capsys):
    assert main(["plan", str(SCENES / "lesson_2r.yaml"), "--solver", "gurobi"]) == 2
    line = one_error_line(capsys.readouterr().err)
    assert "gurobi" in line and "osqp" in line


def test_plan_solver_not_installed_names_the_pip_package(monkeypatch, capsys):
    monkeypatch.setattr(scopt.qp, "available_solvers", lambda: ["osqp", "clarabel"])
    assert main(["plan", str(SCENES / "lesson_2r.yaml"), "--solver", "highs"]) == 2
    line = one_error_line(capsys.readouterr().err)
    assert "pip install highspy" in line


@pytest.mark.parametrize("args, words", [
    (["--set", "waypoints=2"], ["waypoints", "3"]),            # PlanningError from scopt.plan
    (["--waypoints", "2"], ["--waypoints", "3"]),                # caught before planning
    (["--set", "colour=red"], ["colour", "valid options"]),
    (["--set", "max_iterations=many"], ["max_iterations", "integer"]),
    (["--time-limit", "-1"], ["--time-limit", "positive"]),
    (["--optimizer", "rrt"], ["rrt", "scp", "chomp"]),
])
def test_plan_bad_options_are_one_line_errors(args, words, capsys):
    assert main(["plan", str(SCENES / "lesson_2r.yaml"), *args]) == 2
    line = one_error_line(capsys.readouterr().err)
    for w in words:
        assert w in line, line


def test_plan_broken_scene_names_file_and_field(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("robot: point2d\nstart: [0, 0]\ngoal: [0, 0, 0]\n")
    code, stdout, err = run("plan", bad)
    assert code == 2
    line = one_error_line(err)
    assert str(bad) in line and "goal" in line
    code, _, err = run("plan", tmp_path / "missing.yaml")
    assert code == 2 and "missing.yaml" in one_error_line(err)


def test_plan_verbose_prints_the_iteration_table_and_quiet_prints_nothing(capsys):
    assert main(["plan", str(SCENES / "lesson_point.yaml"), "--verbose"]) == 0
    out = capsys.readouterr().out
    assert "merit" in out and "trust" in out and "accept" in out
    assert main(["plan", str(SCENES / "lesson_point.yaml"), "--quiet"]) == 0
    assert capsys.readouterr().out == ""


def test_plan_options_reach_the_planner(tmp_path):
    out = tmp_path / "traj.json"
    assert main(["plan", str(SCENES / "lesson_point.yaml"), "--waypoints", "15", "--safety-margin", "0.02",
                 "--seed", "3", "--time-limit", "20", "--optimizer", "chomp", "--out", str(out), "-q"]) in (0, 1)
    data = json.loads(out.read_text())
    assert len(data["positions"]) == 15
    assert data["metrics"]["optimizer"] == "chomp" and data["metrics"]["safety_margin_m"] == 0.02


def test_plan_moveit_pair(tmp_path):
    needs_panda()
    folder = shared_data("mbm-dev", "box_panda")
    out = tmp_path / "traj.json"
    code, stdout, err = run("plan", "--moveit-scene", folder / "scene0001.yaml", "--moveit-request",
                            folder / "request0001.yaml", "--waypoints", "16", "--time-limit", "10", "--out", out)
    assert code in (0, 1), err
    assert "box_panda/scene0001" in stdout
    data = json.loads(out.read_text())
    assert data["success"] is (code == 0)
    code, stdout, err = run("check", "--moveit-scene", folder / "scene0001.yaml", "--moveit-request",
                            folder / "request0001.yaml", out)
    assert code == (0 if data["success"] else 1), err


# =========================================================================== check


def test_check_straight_line_through_an_obstacle_exits_1_naming_the_pair(tmp_path):
    problem = load_scene(SCENES / "lesson_point.yaml")
    traj = write_traj(tmp_path / "line.json", problem.joint_names, np.linspace(problem.start, problem.goal, 11))
    code, stdout, err = run("check", SCENES / "lesson_point.yaml", traj)
    assert code == 1, err
    assert "INVALID" in stdout
    first = next(l for l in stdout.splitlines() if "first collision" in l)
    assert "point - disc" in first and "waypoint" in first
    assert "penetration" in stdout and "mm" in stdout


def test_check_matches_joints_by_name_reordered_and_with_extra_joints(tmp_path, capsys):
    problem = load_scene(SCENES / "planar2r_links.yaml")
    result = scopt.plan(problem)
    assert result.success
    q = result.positions
    # columns reversed, plus a joint the group does not have
    traj = write_traj(tmp_path / "t.json", ["gripper", "joint2", "joint1"],
                      np.column_stack([np.full(len(q), 0.04), q[:, 1], q[:, 0]]))
    np.testing.assert_array_equal(load_trajectory(traj, problem.joint_names), q)
    assert main(["check", str(SCENES / "planar2r_links.yaml"), str(traj)]) == 0
    assert "VALID" in capsys.readouterr().out
    # the same path with the columns swapped by position (not by name) is a different, colliding path
    swapped = write_traj(tmp_path / "s.json", ["joint1", "joint2"], q[:, ::-1])
    assert main(["check", str(SCENES / "planar2r_links.yaml"), str(swapped)]) == 1


def test_check_resolution_option(tmp_path, capsys):
    problem = load_scene(SCENES / "lesson_point.yaml")
    traj = write_traj(tmp_path / "t.json", problem.joint_names, np.linspace(problem.start, problem.goal, 3))
    main(["check", str(SCENES / "lesson_point.yaml"), str(traj), "--resolution", "0.05"])  # the coarsest allowed
    coarse = capsys.readouterr().out
    main(["check", str(SCENES / "lesson_point.yaml"), str(traj), "--resolution", "0.005"])
    fine = capsys.readouterr().out
    n = [int(text.split("dense check: ")[1].split(" states")[0]) for text in (coarse, fine)]
    assert n[1] > 5 * n[0]


@pytest.mark.parametrize("content, field", [
    ('{"joint_names": ["x", "y"], "positions": [[0, 0], [1, 0]', "line 1"),           # malformed JSON
    ('[1, 2]', "joint_names"),                                                       # not an object
    ('{"positions": [[0, 0], [1, 0]]}', "joint_names"),                              # missing key
    ('{"joint_names": ["x", "y"], "positions": [[0, 0], [1, 0, 2]]}', "positions[1]"),  # ragged
    ('{"joint_names": ["x", "y"], "positions": [[0, 0], [NaN, 0]]}', "positions[1][0]"),  # NaN
    ('{"joint_names": ["x", "y"], "positions": [[0, 0], [1, "a"]]}', "positions[1][1]"),
    ('{"joint_names": ["x", "y"], "positions": [[0, 0]]}', "positions"),              # one waypoint
    ('{"joint_names": ["x", "x"], "positions": [[0, 0], [1, 0]]}', "joint_names[1]"),  # duplicate
    ('{"joint_names": ["x", "z"], "positions": [[0, 0], [1, 0]]}', "joint_names"),    # y missing
])
def test_check_bad_trajectory_files_are_one_line_errors(tmp_path, content, field, capsys):
    path = tmp_path / "bad.json"
    path.write_text(content)
    assert main(["check", str(SCENES / "lesson_point.yaml"), str(path)]) == 2
    line = one_error_line(capsys.readouterr().err)
    assert str(path) in line and field in line, line
    with pytest.raises(SceneError):
        load_trajectory(path, ["x", "y"])


def test_check_missing_group_joint_names_it(tmp_path):
    traj = write_traj(tmp_path / "t.json", ["joint1"], [[0.0], [0.1]])
    code, _, err = run("check", SCENES / "lesson_2r.yaml", traj)
    assert code == 2
    line = one_error_line(err)
    assert "joint2" in line and str(traj) in line


def test_check_usage_errors(tmp_path, capsys):
    assert main(["check", str(SCENES / "lesson_2r.yaml")]) == 2
    assert "trajectory" in one_error_line(capsys.readouterr().err)
    assert main(["check", str(SCENES / "lesson_2r.yaml"), str(tmp_path / "none.json")]) == 2
    assert "none.json" in one_error_line(capsys.readouterr().err)


# =========================================================================== shipped Panda scenes

PANDA_SCENES = ["panda_shelf.yaml", "panda_tabletop.yaml", "panda_shelf_levels.yaml", "panda_narrow_passage.yaml",
                "panda_cage.yaml", "panda_under_table.yaml", "panda_bin.yaml"]


@pytest.mark.parametrize("name", PANDA_SCENES)
def test_shipped_panda_scene_is_a_real_planning_problem(name, capsys):
    """Start and goal inside the limits with >= 5 mm clearance; the straight joint-space line
    collides; the file says what makes it hard."""
    needs_panda()
    path = SCENES / name
    assert path.read_text().startswith("#") and "What makes it hard" in path.read_text()
    assert main(["inspect", str(path)]) == 0
    assert "start and goal are valid" in capsys.readouterr().out
    problem = load_scene(path)
    for q in (problem.start, problem.goal):
        assert problem.robot.within_limits(q)
        assert problem.world.is_collision_free(q, margin=0.005)[0]
    line = scopt.validate(problem, np.linspace(problem.start, problem.goal, 32))
    assert not line.collision_free


def test_set_texts_go_through_the_option_layer():
    from scopt.options import parse_option_assignments

    assert parse_option_assignments(["waypoints=16", "safety_margin=0.02", "swept_collision=false", "solver=clarabel",
                                     "duration=none", "qp_fallback_solver=null", "time_limit=5"]) == {
        "waypoints": 16, "safety_margin": 0.02, "swept_collision": False, "solver": "clarabel", "duration": None,
        "qp_fallback_solver": None, "time_limit": 5.0}
    for bad in (["waypoints"], ["waypoints=1.5"], ["safety_margin=nan"], ["verbose=maybe"], ["foo=1"],
                ["safety_margin=-1"], ["qp_fallback_solver=gurobi"]):
        with pytest.raises(scopt.OptionError):
            parse_option_assignments(bad)
