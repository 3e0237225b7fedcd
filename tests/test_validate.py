"""Validation of single configurations and of a trajectory's endpoints (the dense check is
tested through the planner, the scenes and `scopt check`)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import SCENES

import scopt
from scopt.errors import ModelError
from scopt.scenes import load_scene
from scopt.validate import endpoint_errors, endpoint_problem, endpoint_report, state_report, validate


@pytest.fixture(scope="module")
def point():
    return load_scene(SCENES / "lesson_point.yaml")  # a 1 cm point, a disc of radius 0.25 m at (0.5, 0)


def test_state_report_limits_collision_and_closest_pairs(point):
    free = state_report(point, [-0.5, 0.0], "start")
    assert free.valid and free.message() is None
    assert free.closest[0][0] == "point - disc" and free.closest[0][1] == pytest.approx(0.75 - 0.01, abs=1e-6)
    inside = state_report(point, [0.5, 0.1], "probe")
    assert inside.within_limits and not inside.collision_free
    assert inside.message() == "probe is in collision: point - disc (penetration 160.0 mm)"
    outside = state_report(point, [2.5, 0.0], "goal")
    assert not outside.within_limits and outside.collision_free
    assert outside.message() == "goal is outside the joint limits: x = 2.5000 not in [-2.0000, 2.0000]"
    with pytest.raises(ModelError, match="2 joint values"):
        state_report(point, [0.0, 0.0, 0.0])


def test_endpoint_problem_names_the_first_invalid_endpoint(point):
    assert endpoint_problem(point) is None
    start, goal = endpoint_report(point)
    assert (start.label, goal.label) == ("start", "goal") and start.valid and goal.valid
    blocked = dataclasses.replace(point, goal=np.array([0.4, 0.0]))
    assert endpoint_problem(blocked).startswith("goal is in collision: point - disc")
    # only the colliding pairs are computed for the planner's check
    assert endpoint_report(blocked, pairs=5, query_distance=0.0)[0].closest == []


def test_endpoint_errors_and_the_dense_check_agree(point):
    line = np.linspace(point.start, point.goal, 5)
    assert endpoint_errors(point, line) == []
    off = line.copy()
    off[0, 1] += 0.02
    off[-1, 0] -= 0.5
    assert endpoint_errors(point, off) == [
        {"endpoint": "start", "waypoint": "first", "joint": "y", "error": pytest.approx(0.02)},
        {"endpoint": "goal", "waypoint": "last", "joint": "x", "error": pytest.approx(0.5)}]
    assert not validate(point, off).endpoints_match and validate(point, line).endpoints_match


@pytest.mark.parametrize("scene", ["panda_shelf.yaml", "cloud_tabletop.yaml"])
def test_the_dense_check_reports_the_same_with_and_without_motion_bounds(scene, monkeypatch):
    """At fine resolutions the dense check skips pairs their last two answers prove beyond its
    query (less how far the bodies can have moved since, `scopt.collision._MOTION_BOUNDS`);
    the report is the same, clearance state by state, for a primitive scene and a sensed one,
    on the straight line (through the obstacles) and a plan. At the default 0.01 rad the
    check does not use them (they do not pay there)."""
    from scopt import collision
    from scopt.validate import MOTION_BOUNDS_RESOLUTION

    problem = load_scene(SCENES / scene)
    line = np.linspace(problem.start, problem.goal, 24)
    planned = scopt.plan(problem).positions
    for positions in (line, planned):
        for resolution in (0.01, MOTION_BOUNDS_RESOLUTION, 0.002):
            reports = {}
            for on in (False, True):
                monkeypatch.setattr(collision, "_MOTION_BOUNDS", on)
                problem.world.forget()  # the calls of each check from the same start
                calls = problem.world.exact_calls
                reports[on] = (validate(problem, positions, resolution, 0.02), problem.world.exact_calls - calls)
            (a, calls_off), (b, calls_on) = reports[False], reports[True]
            np.testing.assert_array_equal(a.clearance, b.clearance)
            assert (a.valid, a.min_distance, a.min_distance_pair, a.first_collision) == \
                   (b.valid, b.min_distance, b.min_distance_pair, b.first_collision)
            if resolution > MOTION_BOUNDS_RESOLUTION:
                assert calls_on == calls_off
            else:
                assert calls_on < calls_off
