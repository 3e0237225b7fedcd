"""`scopt show` and scopt.viz: pictures of planar and 3D trajectories, and plotting without matplotlib."""

from __future__ import annotations

import sys

import numpy as np
import pytest

import scopt
from conftest import SCENES
from scopt.cli import main
from scopt.scenes import load_scene
from scopt.viz import end_effector_link, is_planar, plot_trajectory
from test_cli_plan import needs_panda, one_error_line, run

pytest.importorskip("matplotlib")


def planned(scene, tmp_path, **options):
    problem = load_scene(SCENES / scene)
    result = scopt.plan(problem, **options)
    path = tmp_path / f"{problem.name}.json"
    result.to_json(path)
    return problem, result, path


def assert_picture(path, min_kb=20, min_width=800):
    import matplotlib.image as mpimg

    assert path.is_file()
    assert path.stat().st_size > min_kb * 1024, path.stat().st_size
    img = mpimg.imread(str(path))
    height, width = img.shape[:2]
    assert width >= min_width and height >= 400, img.shape
    # a picture, not a blank canvas: many distinct colours
    assert len(np.unique(img[::4, ::4, :3].reshape(-1, 3), axis=0)) > 200


def test_show_planar_scene_writes_a_png(tmp_path):
    _, _, traj = planned("planar2r_links.yaml", tmp_path)
    out = tmp_path / "pic.png"
    code, stdout, err = run("show", SCENES / "planar2r_links.yaml", traj, "--out", out)
    assert code == 0, err
    assert_picture(out)
    assert str(out) in stdout


def test_show_panda_scene_writes_a_png(tmp_path):
    needs_panda()
    _, _, traj = planned("panda_shelf.yaml", tmp_path)
    out = tmp_path / "panda.png"
    code, stdout, err = run("show", SCENES / "panda_shelf.yaml", traj, "--out", out, "--view", "30,-70")
    assert code == 0, err
    assert_picture(out, min_kb=60)


def test_show_default_output_is_next_to_the_trajectory_and_never_overwritten(tmp_path, capsys):
    _, _, traj = planned("lesson_2r.yaml", tmp_path)
    expected = traj.with_suffix(".png")
    assert main(["show", str(SCENES / "lesson_2r.yaml"), str(traj)]) == 0
    assert expected.is_file()
    stamp = expected.stat().st_mtime_ns
    assert main(["show", str(SCENES / "lesson_2r.yaml"), str(traj)]) == 2
    line = one_error_line(capsys.readouterr().err)
    assert str(expected) in line and "--force" in line
    assert expected.stat().st_mtime_ns == stamp
    assert main(["show", str(SCENES / "lesson_2r.yaml"), str(traj), "--force"]) == 0


def test_plan_plot_draws_the_same_picture(tmp_path):
    png = tmp_path / "plan.png"
    assert main(["plan", str(SCENES / "lesson_point.yaml"), "--plot", str(png), "-q"]) == 0
    assert_picture(png)


def test_without_matplotlib_plotting_is_a_one_line_error(tmp_path, monkeypatch, capsys):
    _, _, traj = planned("lesson_2r.yaml", tmp_path)
    for name in [m for m in sys.modules if m == "matplotlib" or m.startswith("matplotlib.")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import matplotlib -> ImportError
    assert main(["show", str(SCENES / "lesson_2r.yaml"), str(traj), "--out", str(tmp_path / "x.png")]) == 2
    line = one_error_line(capsys.readouterr().err)
    assert line == "scopt: error: plotting needs matplotlib: pip install 'scopt[plot]'"
    assert not (tmp_path / "x.png").exists()
    out = tmp_path / "t.json"
    assert main(["plan", str(SCENES / "lesson_2r.yaml"), "--plot", str(tmp_path / "y.png"), "--out", str(out)]) == 2
    assert "pip install 'scopt[plot]'" in one_error_line(capsys.readouterr().err)
    assert not out.exists()  # refused before planning: nothing half-done


def test_show_bad_trajectory_is_bad_input(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text('{"joint_names": ["joint1", "joint2"], "positions": [[0, 0], [0, Infinity]]}')
    assert main(["show", str(SCENES / "lesson_2r.yaml"), str(bad), "--out", str(tmp_path / "b.png")]) == 2
    assert "positions[1][1]" in one_error_line(capsys.readouterr().err)


def test_planar_detection():
    assert is_planar(scopt.load_robot("planar2r"))
    assert is_planar(scopt.load_robot("point2d"))
    needs_panda()
    assert not is_planar(scopt.load_robot("panda"))


def test_end_effector_link():
    assert end_effector_link(scopt.load_robot("planar2r")) == "tool"
    needs_panda()
    assert end_effector_link(scopt.load_robot("panda")) == "panda_grasptarget"


def test_plot_trajectory_draws_every_obstacle_type(tmp_path):
    """Boxes, spheres, cylinders, capsules and meshes, in 3D (Panda) and cut by the plane (2R)."""
    needs_panda()
    shapes = [scopt.Box((0.1, 0.2, 0.3)), scopt.Sphere(0.05), scopt.Cylinder(0.03, 0.2), scopt.Capsule(0.02, 0.1),
              scopt.ConvexMesh.from_points(np.random.default_rng(0).normal(size=(20, 3)) * 0.05)]
    positions = [(0.6, 0.4, 0.3), (0.6, -0.4, 0.3), (-0.4, 0.4, 0.3), (-0.4, -0.4, 0.3), (0.0, 0.6, 0.8)]
    obstacles = [scopt.Obstacle.at(f"o{i}", s, p) for i, (s, p) in enumerate(zip(shapes, positions))]
    panda = scopt.load_robot("panda")
    start = np.array([panda.group_states["ready"][j] for j in panda.joint_names])
    problem = scopt.Problem(panda, scopt.CollisionWorld(panda, obstacles), start, start + 0.1)
    fig = plot_trajectory(problem, np.linspace(problem.start, problem.goal, 5), tmp_path / "p.png", snapshots=3)
    assert len(fig.axes) == 4
    assert_picture(tmp_path / "p.png")
    arm = scopt.load_robot("planar2r")
    flat = [scopt.Obstacle.at(f"o{i}", s, (p[0] + 0.8, p[1], 0.0)) for i, (s, p) in enumerate(zip(shapes, positions))]
    flat.append(scopt.Obstacle.at("above", scopt.Box((0.1, 0.1, 0.1)), (0.5, 0.5, 1.0)))  # off the plane: outline
    problem = scopt.Problem(arm, scopt.CollisionWorld(arm, flat), np.zeros(2), np.array([1.0, 0.5]))
    fig = plot_trajectory(problem, np.linspace(problem.start, problem.goal, 6), tmp_path / "q.png")
    assert len(fig.axes[0].patches) >= len(flat)
    assert_picture(tmp_path / "q.png")
