"""Time parameterization (scopt.timing): limits, retiming within them as executed, the
formats and their round trips."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

import scopt
from conftest import SCENES
from scopt import timing
from scopt.errors import SceneError, TimingError
from scopt.trajectory_io import load_timed_trajectory, read_trajectory

pytest.importorskip("toppra", reason="retiming needs toppra: pip install 'scopt[timing]'")
pytest.importorskip("ruckig", reason="retiming needs ruckig: pip install 'scopt[timing]'")

PANDA_SCENES = sorted(SCENES.glob("panda_*.yaml"))
DATASHEET_ACCELERATION = [15, 7.5, 10, 12.5, 15, 20, 20]
DATASHEET_JERK = [7500, 3750, 5000, 6250, 7500, 10000, 10000]


@pytest.fixture(scope="module")
def plans():
    """scene name -> (problem, Result) of every shipped Panda scene, planned once."""
    out = {}
    for path in PANDA_SCENES:
        problem = scopt.load_scene(path)
        out[path.stem] = (problem, scopt.plan(problem))
    return out


@pytest.fixture(scope="module")
def shelf():
    problem = scopt.load_scene(SCENES / "panda_shelf.yaml")
    return problem, scopt.plan(problem)


def independent_check(timed, limits, rate=1000.0):
    """Velocity and acceleration ratios (n,) to `limits`: the samples interpolated by scipy's
    BPoly (quintic, position/velocity/acceleration matched), evaluated at `rate` and
    differentiated by second differences - none of scopt.timing's own code."""
    from scipy.interpolate import BPoly

    t = timed.times
    grid = np.arange(0.0, t[-1], 1.0 / rate)
    q = np.column_stack([BPoly.from_derivatives(t, np.column_stack([timed.positions[:, j], timed.velocities[:, j],
                                                                     timed.accelerations[:, j]]))(grid)
                         for j in range(timed.positions.shape[1])])
    h = 1.0 / rate
    qd = np.diff(q, axis=0) / h
    qdd = np.diff(q, 2, axis=0) / h ** 2
    return np.abs(qd).max(axis=0) / limits.velocity, np.abs(qdd).max(axis=0) / limits.acceleration


# =========================================================================== limits


def test_panda_limits_are_the_datasheet_values():
    problem = scopt.load_scene(SCENES / "panda_shelf.yaml")
    limits = timing.dynamic_limits(problem, "robot")
    assert np.allclose(limits.acceleration, DATASHEET_ACCELERATION)
    assert np.allclose(limits.jerk, DATASHEET_JERK)
    # joint_limits.yaml lowers the URDF's velocities (2.3925, 2.871) to the datasheet's
    assert np.allclose(limits.velocity, [2.175] * 4 + [2.61] * 3)
    assert np.all(limits.velocity <= problem.robot.velocity_limits)


def test_robot_without_acceleration_limits_is_a_clear_error(tmp_path):
    problem = scopt.load_scene(SCENES / "lesson_point.yaml")
    with pytest.raises(TimingError, match="acceleration_limits") as exc:
        timing.retime(problem, np.vstack([problem.start, problem.goal]))
    assert "joint_limits.yaml" in str(exc.value) and "\n" not in str(exc.value)


def test_scene_acceleration_limits(tmp_path):
    text = (SCENES / "lesson_point.yaml").read_text()
    scene = tmp_path / "point.yaml"
    scene.write_text(text + "\nacceleration_limits: [2.0, 3.0]\n")
    problem = scopt.load_scene(scene)
    assert np.allclose(problem.acceleration_limits, [2.0, 3.0])
    result = scopt.plan(problem)
    timed = result.retime()
    assert timed.success, timed.message
    assert np.all(np.abs(timed.accelerations) <= np.array([2.0, 3.0]) * 1.01)
    bad = tmp_path / "bad.yaml"
    bad.write_text(text + "\nacceleration_limits: [2.0, -1]\n")
    with pytest.raises(SceneError, match=r"acceleration_limits\[1\]"):
        scopt.load_scene(bad)


# =========================================================================== retime


@pytest.mark.parametrize("scene", [p.stem for p in PANDA_SCENES])
def test_shipped_panda_scenes_retime_within_limits_at_1khz(plans, scene):
    problem, result = plans[scene]
    assert result.success
    timed = result.retime()
    assert timed.success, timed.message
    assert timed.report.dense.valid
    limits = timing.dynamic_limits(problem)
    v, a = independent_check(timed, limits)
    assert v.max() <= 1.01 and a.max() <= 1.01, (v, a)
    # the retimed path ends where the plan ends (the goal configuration, or a pose goal's IK)
    assert np.allclose(timed.positions[0], problem.start) and np.allclose(timed.positions[-1], result.positions[-1])
    assert np.allclose(timed.velocities[[0, -1]], 0)
    assert np.allclose(np.diff(timed.times)[:-1], 0.01)
    assert timed.metrics["duration_s"] == pytest.approx(timed.times[-1])


def test_scalings_slow_the_trajectory_and_are_respected(shelf):
    problem, result = shelf
    fast = result.retime()
    slow = result.retime(velocity_scaling=0.5, acceleration_scaling=0.25)
    assert slow.success and slow.duration > fast.duration
    limits = timing.dynamic_limits(problem).scaled(0.5, 0.25)
    v, a = independent_check(slow, limits)
    assert v.max() <= 1.01 and a.max() <= 1.01


def test_stops_follow_the_linear_segments_exactly(shelf):
    problem, result = shelf
    timed = result.retime(path="stops")
    assert timed.success and timed.metrics["path"] == "stops"
    q = result.positions
    # every sample lies on a segment of the certified polyline
    for x in timed.positions[::7]:
        d = q[1:] - q[:-1]
        s = np.clip(np.einsum("kj,kj->k", x - q[:-1], d) / np.maximum(np.einsum("kj,kj->k", d, d), 1e-300), 0, 1)
        assert np.min(np.linalg.norm(q[:-1] + s[:, None] * d - x, axis=1)) < 1e-9
    # it stops at every waypoint: slower than the spline
    assert timed.duration > result.retime(path="spline").duration


def test_spline_stays_near_the_certified_path(shelf):
    _, result = shelf
    timed = result.retime(path="spline")
    assert timed.success
    assert timed.metrics["path_deviation_rad"] < 1e-3


def test_jerk_limits_use_ruckig_on_the_segments(shelf):
    problem, result = shelf
    timed = result.retime(jerk_limits="robot")
    assert timed.success and timed.metrics["path"] == "stops" and timed.metrics["jerk_limited"]
    slower = result.retime(jerk_limits=np.array(DATASHEET_JERK) / 50)
    assert slower.success and slower.duration > timed.duration
    with pytest.raises(TimingError, match="path='stops'"):
        result.retime(jerk_limits="robot", path="spline")


def test_failing_spline_gets_the_stops_remedy(shelf, monkeypatch):
    problem, result = shelf

    full = timing.dynamic_limits(problem)

    def too_fast(positions, limits, dt, step=0.05):  # ignores the limits it is given: fails however aimed
        t, q, qd, qdd = timing.time_stops(positions, full, dt)
        return t / 3, q, qd * 3, qdd * 9, 0.0

    monkeypatch.setattr(timing, "time_spline", too_fast)
    timed = timing.retime(problem, result.positions)
    assert timed.success and timed.metrics["remedy"] == "stops" and timed.metrics["path"] == "stops"
    assert "exceeds its limit" in timed.metrics["spline_failure"]
    assert "stops" in timed.message
    only = timing.retime(problem, result.positions, path="spline")
    assert not only.success and only.status == "timing_invalid"
    assert "exceeds its limit" in only.message and "path='stops'" in only.message


def test_invalid_path_fails_naming_the_collision_and_the_remedy():
    problem = scopt.load_scene(SCENES / "panda_shelf.yaml")
    straight = np.linspace(problem.start, problem.goal, 8)  # through board_2
    timed = timing.retime(problem, straight)
    assert not timed.success and timed.status == "timing_invalid"
    assert "collision" in timed.message and "plan again" in timed.message and " s;" in timed.message


def test_retime_arguments_are_checked(shelf):
    problem, result = shelf
    for kwargs, words in ((dict(velocity_scaling=0), "velocity_scaling"), (dict(acceleration_scaling=1.5), "(0, 1]"),
                          (dict(dt=0), "dt"), (dict(path="fast"), "path"), (dict(jerk_limits=[1, 2]), "jerk_limits")):
        with pytest.raises(TimingError, match=words.replace("(", r"\(").replace(")", r"\)").replace("[", r"\[")):
            result.retime(**kwargs)


def test_result_retime_needs_its_problem_after_pickling(shelf):
    problem, result = shelf
    copy = pickle.loads(pickle.dumps(result))
    assert copy.problem is None
    with pytest.raises(TimingError, match="problem"):
        copy.retime()
    assert copy.retime(problem=problem).success


# =========================================================================== formats


@pytest.mark.parametrize("suffix", [".json", ".yaml", ".csv"])
def test_round_trips(shelf, tmp_path, suffix):
    problem, result = shelf
    timed = result.retime(velocity_scaling=0.5)
    path = timed.write(tmp_path / f"timed{suffix}")
    data = load_timed_trajectory(path, problem.joint_names)
    assert np.allclose(data.times, timed.times, atol=1e-9)
    for got, want in ((data.positions, timed.positions), (data.velocities, timed.velocities),
                      (data.accelerations, timed.accelerations)):
        assert np.allclose(got, want, rtol=1e-7, atol=1e-8)
    with pytest.raises(Exception, match="exists"):
        timed.write(path)


def test_moveit_yaml_layout(shelf, tmp_path):
    import yaml

    _, result = shelf
    timed = result.retime()
    msg = yaml.safe_load(timed.to_moveit_yaml())
    jt = msg["joint_trajectory"]
    assert jt["joint_names"] == result.joint_names
    last = jt["points"][-1]
    assert set(last) >= {"positions", "velocities", "accelerations", "time_from_start"}
    assert isinstance(last["time_from_start"]["sec"], int) and 0 <= last["time_from_start"]["nanosec"] < 10 ** 9
    assert last["time_from_start"]["sec"] + last["time_from_start"]["nanosec"] * 1e-9 == pytest.approx(timed.duration)


def test_json_has_time_velocities_accelerations(shelf):
    import json

    _, result = shelf
    d = json.loads(result.retime().to_json())
    assert {"time_from_start", "positions", "velocities", "accelerations", "success", "metrics"} <= set(d)
    assert len(d["time_from_start"]) == len(d["positions"]) == len(d["velocities"])
    assert d["metrics"]["duration_s"] > 0 and len(d["metrics"]["peak_velocity"]) == 7


def test_unknown_format_and_bad_times(shelf, tmp_path):
    _, result = shelf
    with pytest.raises(TimingError, match="unknown trajectory format"):
        result.retime().write(tmp_path / "t.txt")
    bad = tmp_path / "bad.csv"
    bad.write_text("time,a,b\n0,0,0\n0,1,1\n")
    with pytest.raises(SceneError, match="increase"):
        read_trajectory(bad)
