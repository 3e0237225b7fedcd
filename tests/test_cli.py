"""The command line: `scopt inspect` through main() and through `python -m scopt`."""

from __future__ import annotations

import subprocess
import sys

import pytest

from conftest import REPO, SCENES, shared_data
from scopt.cli import SUBCOMMANDS, main


def run(*args):
    """`python -m scopt ARGS` in a subprocess: (exit status, stdout, stderr)."""
    proc = subprocess.run([sys.executable, "-m", "scopt", *map(str, args)], capture_output=True, text=True,
                          cwd=REPO, timeout=120)
    return proc.returncode, proc.stdout, proc.stderr


def broken_scene(tmp_path):
    path = tmp_path / "broken.yaml"
    path.write_text("robot: point2d\nstart: [0, 0]\ngoal: [0, 0]\ncolour: red\n")
    return path


def test_inspect_shipped_scene_subprocess():
    code, out, err = run("inspect", SCENES / "lesson_2r.yaml")
    assert code == 0, err
    assert "joint1" in out and "joint2" in out
    assert "planar2r" in out and "disc" in out
    assert "start" in out and "goal" in out and "valid" in out
    assert "Traceback" not in err


def test_inspect_main_prints_joints_limits_obstacles_and_clearance(capsys):
    assert main(["inspect", str(SCENES / "panda_shelf.yaml")]) == 0
    out = capsys.readouterr().out
    for i in range(1, 8):
        assert f"panda_joint{i}" in out
    assert "-2.9671" in out and "2.3925" in out  # joint limits and velocity limits
    assert "board_1" in out and "box" in out
    assert "closest pairs" in out and " mm " in out
    assert "start and goal are valid" in out


def test_inspect_broken_scene_subprocess(tmp_path):
    path = broken_scene(tmp_path)
    code, out, err = run("inspect", path)
    assert code == 2
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("scopt: error: ") and str(path) in lines[0] and "colour" in lines[0]


def test_inspect_broken_scene_main(tmp_path, capsys):
    path = broken_scene(tmp_path)
    assert main(["inspect", str(path)]) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("scopt: error: ") and str(path) in lines[0]
    assert "Traceback" not in captured.err


@pytest.mark.parametrize("text", ["robot: point2d\nstart: [0, 0\n", "robot: point2d\nstart: [0, 0]\ngoal: [.nan, 0]\n",
                                  "robot: nobody\nstart: [0]\ngoal: [0]\n"])
def test_inspect_bad_input_is_one_line(tmp_path, capsys, text):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    assert main(["inspect", str(path)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and str(path) in err


def test_inspect_invalid_start_exits_1(tmp_path, capsys):
    path = tmp_path / "hit.yaml"
    path.write_text("robot: point2d\nstart: [0.5, 0]\ngoal: [1.0, 0]\n"
                    "obstacles: [{name: disc, type: cylinder, radius: 0.25, length: 0.5, position: [0.5, 0, 0]}]\n")
    assert main(["inspect", str(path)]) == 1
    out = capsys.readouterr().out
    assert "INVALID" in out and "point - disc" in out


@pytest.mark.parametrize("argv", [["inspect"], ["inspect", "a.yaml", "--moveit-scene", "s.yaml"],
                                  ["inspect", "--moveit-scene", "s.yaml"], ["inspect", "--bogus", "a.yaml"],
                                  ["frobnicate"]])
def test_usage_errors_are_one_line(argv, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and err.startswith("scopt: error: ")


def test_no_subcommand_and_help(capsys):
    assert main([]) == 2
    assert main(["--help"]) == 0
    assert "inspect" in capsys.readouterr().out
    assert "inspect" in SUBCOMMANDS


def test_inspect_moveit_pair(capsys):
    folder = shared_data("mbm-dev", "bookshelf_small_panda")
    argv = ["inspect", "--moveit-scene", str(folder / "scene0001.yaml"),
            "--moveit-request", str(folder / "request0001.yaml")]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "bookshelf_small_panda/scene0001" in out and "shelf_bottom" in out and "panda_joint7" in out
    panda = shared_data("panda")
    assert main(argv + ["--urdf", str(panda / "panda.urdf"), "--srdf", str(panda / "panda.srdf")]) == 0
    assert str(panda / "panda.urdf") in capsys.readouterr().out
