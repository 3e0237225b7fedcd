"""The timing commands: `scopt plan --retime`, `scopt retime`, `scopt check` of a timed
trajectory, `scopt show` of a timed trajectory (PNG against time, HTML)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from conftest import SCENES
from scopt.cli import SUBCOMMANDS, main

pytest.importorskip("toppra", reason="retiming needs toppra: pip install 'scopt[timing]'")
pytest.importorskip("ruckig", reason="retiming needs ruckig: pip install 'scopt[timing]'")

SHELF = str(SCENES / "panda_shelf.yaml")
TWO_R = str(SCENES / "lesson_2r.yaml")


def one_error_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("scopt: error: "), err
    return lines[0]


@pytest.fixture(scope="module")
def shelf_plan(tmp_path_factory):
    path = tmp_path_factory.mktemp("plan") / "shelf.json"
    assert main(["plan", SHELF, "--out", str(path), "--quiet"]) == 0
    return path


def test_retime_is_a_subcommand():
    assert "retime" in SUBCOMMANDS


def test_plan_retime_writes_moveit_yaml_with_duration_and_peaks(tmp_path, capsys):
    out = tmp_path / "timed.yaml"
    assert main(["plan", SHELF, "--retime", "--velocity-scaling", "0.5", "--acceleration-scaling", "0.5",
                 "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "duration" in text and "peak velocity" in text and "panda_joint7" in text
    msg = yaml.safe_load(out.read_text())
    points = msg["joint_trajectory"]["points"]
    assert len(points) > 10 and "time_from_start" in points[-1]


def test_plan_yaml_without_retime_is_bad_input(tmp_path, capsys):
    assert main(["plan", SHELF, "--out", str(tmp_path / "t.yaml")]) == 2
    assert "--retime" in one_error_line(capsys.readouterr().err)


def test_retime_formats_and_check_of_what_is_executed(shelf_plan, tmp_path, capsys):
    for suffix in (".json", ".yaml", ".csv"):
        out = tmp_path / f"timed{suffix}"
        assert main(["retime", SHELF, str(shelf_plan), "--out", str(out)]) == 0
        assert main(["check", SHELF, str(out)]) == 0
        text = capsys.readouterr().out
        assert "quintic interpolation at 1000 Hz" in text and "VALID" in text and "duration" in text
    data = json.loads((tmp_path / "timed.json").read_text())
    assert {"time_from_start", "velocities", "accelerations"} <= set(data) and data["success"] is True
    header = (tmp_path / "timed.csv").read_text().splitlines()[0].split(",")
    assert header[0] == "time" and header[1] == "panda_joint1" and "panda_joint1_vel" in header


def test_check_of_a_timed_trajectory_against_lower_limits_fails_naming_the_violation(shelf_plan, tmp_path, capsys):
    out = tmp_path / "timed.json"
    assert main(["retime", SHELF, str(shelf_plan), "--out", str(out)]) == 0
    capsys.readouterr()
    assert main(["check", SHELF, str(out), "--velocity-scaling", "0.5"]) == 1
    text = capsys.readouterr().out
    assert "INVALID" in text and "velocity of panda_joint" in text and "exceeds its limit" in text


def test_retime_jerk_and_stops(shelf_plan, tmp_path, capsys):
    out = tmp_path / "jerk.csv"
    assert main(["retime", SHELF, str(shelf_plan), "--jerk", "--out", str(out)]) == 0
    assert "stops, jerk-limited" in capsys.readouterr().out


def test_retime_bad_arguments(shelf_plan, tmp_path, capsys):
    assert main(["retime", SHELF, str(shelf_plan), "--out", str(tmp_path / "t.txt")]) == 2
    assert ".csv" in one_error_line(capsys.readouterr().err)
    assert main(["retime", SHELF, str(shelf_plan), "--velocity-scaling", "2", "--out", str(tmp_path / "t.json")]) == 2
    assert "(0, 1]" in one_error_line(capsys.readouterr().err)
    point = str(SCENES / "lesson_point.yaml")
    traj = tmp_path / "p.json"
    traj.write_text(json.dumps({"joint_names": ["x", "y"], "positions": [[-0.5, 0], [1.0, 0]]}))
    assert main(["retime", point, str(traj), "--out", str(tmp_path / "p2.json")]) == 2
    assert "acceleration_limits" in one_error_line(capsys.readouterr().err)


def test_retime_refuses_to_overwrite(shelf_plan, tmp_path, capsys):
    out = tmp_path / "t.json"
    out.write_text("{}")
    assert main(["retime", SHELF, str(shelf_plan), "--out", str(out)]) == 2
    assert "--force" in one_error_line(capsys.readouterr().err)
    assert main(["retime", SHELF, str(shelf_plan), "--out", str(shelf_plan), "--force"]) == 2
    capsys.readouterr()


def test_show_timed_png_and_html(shelf_plan, tmp_path):
    pytest.importorskip("matplotlib")
    timed = tmp_path / "timed.yaml"
    assert main(["retime", SHELF, str(shelf_plan), "--out", str(timed)]) == 0
    png = tmp_path / "timed.png"
    assert main(["show", SHELF, str(timed), "--out", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    pytest.importorskip("plotly")
    html = tmp_path / "timed.html"
    assert main(["show", SHELF, str(timed), "--out", str(html)]) == 0
    text = html.read_text()
    assert "Plotly" in text and 'id="time"' in text and "closest" in text


def test_plan_retime_planar(tmp_path):
    out = tmp_path / "two_r.json"
    assert main(["plan", TWO_R, "--retime", "--out", str(out), "--quiet"]) == 0
    data = json.loads(out.read_text())
    assert data["metrics"]["duration_s"] > 0
    assert np.all(np.abs(np.array(data["velocities"])) <= 2.0 * 1.01)
