"""Every script in examples/ runs (in a subprocess, from a scratch folder) and writes what it says."""

from __future__ import annotations

import csv
import json
import subprocess
import sys

import numpy as np
import pytest

from conftest import REPO
from test_cli_plan import needs_panda

EXAMPLES = REPO / "examples"


def run_example(name, *args, cwd):
    proc = subprocess.run([sys.executable, str(EXAMPLES / name), *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr
    return proc.stdout


def test_plan_2r_saves_a_plot(tmp_path):
    pytest.importorskip("matplotlib")
    import matplotlib.image as mpimg

    out = tmp_path / "arm.png"
    stdout = run_example("plan_2r.py", out, cwd=tmp_path)
    assert "valid" in stdout and str(out) in stdout
    assert mpimg.imread(str(out)).shape[1] >= 800
    # the default output goes into the current folder
    run_example("plan_2r.py", cwd=tmp_path)
    assert (tmp_path / "plan_2r.png").is_file()


def test_panda_shelf_saves_a_valid_trajectory(tmp_path):
    needs_panda()
    out = tmp_path / "shelf.json"
    stdout = run_example("panda_shelf.py", out, cwd=tmp_path)
    data = json.loads(out.read_text())
    assert data["success"] is True and np.array(data["positions"]).shape[1] == 7
    assert "min clearance" in stdout
    assert sorted(p.name for p in tmp_path.iterdir()) == ["shelf.json"]


def test_compare_solvers_prints_one_row_per_installed_solver(tmp_path):
    from scopt.qp import available_solvers

    out = tmp_path / "solvers.csv"
    stdout = run_example("compare_solvers.py", REPO / "scenes" / "lesson_point.yaml", out, cwd=tmp_path)
    rows = list(csv.DictReader(out.open()))
    assert [r["solver"] for r in rows] == available_solvers()
    for solver in available_solvers():
        assert any(line.split()[:2] == ["scp", solver] for line in stdout.splitlines())


def test_scene_in_code_plans_without_any_file(tmp_path):
    needs_panda()
    stdout = run_example("scene_in_code.py", cwd=tmp_path)
    assert "straight line: invalid" in stdout and "planned: valid" in stdout
    assert list(tmp_path.iterdir()) == []  # nothing written without an output path
    out = tmp_path / "code.json"
    run_example("scene_in_code.py", out, cwd=tmp_path)
    assert json.loads(out.read_text())["success"] is True


def test_pose_goal_reaches_the_pose_built_in_code(tmp_path):
    needs_panda()
    stdout = run_example("pose_goal.py", cwd=tmp_path)
    assert "planned: valid" in stdout and "final pose error" in stdout
    assert list(tmp_path.iterdir()) == []
    out = tmp_path / "pose.json"
    run_example("pose_goal.py", out, cwd=tmp_path)
    data = json.loads(out.read_text())
    assert data["success"] is True
    assert data["metrics"]["goal_position_error_m"] <= 1e-3 and data["metrics"]["goal_orientation_error_rad"] <= 0.01


def test_your_robot_plans_for_the_example_robot_data_ur5(tmp_path):
    try:
        from importlib.metadata import distribution

        distribution("example-robot-data")
    except ImportError:
        pytest.skip("example-robot-data is not installed (pip install example-robot-data, or the test extra)")
    out = tmp_path / "ur5.json"
    stdout = run_example("your_robot.py", out, cwd=tmp_path)
    assert "UR5 without its SRDF" in stdout and "UR5 with its SRDF" in stdout
    assert stdout.count("straight line INVALID; planned: valid") == 2, stdout
    data = json.loads(out.read_text())
    assert data["success"] and data["joint_names"][0] == "shoulder_pan_joint"


def test_point_cloud_plans_around_what_the_cameras_saw_and_the_truth_agrees(tmp_path):
    needs_panda()
    stdout = run_example("point_cloud.py", cwd=tmp_path)
    assert "unknown cells counted as occupied" in stdout
    assert "plan against the cloud: valid" in stdout
    assert "the same path against the true primitives: valid" in stdout
    assert list(tmp_path.iterdir()) == []
