"""Initial trajectories: the straight line, then detours that are not the straight line again."""

from __future__ import annotations

import itertools

import numpy as np

import scopt
from scopt.initialization import SAME_PATH_TOLERANCE, initializations, straight_line
from scopt.options import PlannerOptions
from conftest import SCENES


def test_a_start_at_the_home_posture_gets_no_second_straight_line():
    # The cage starts at the SRDF's 'ready' state, the home posture the first detours go
    # through: a path through it is the straight line again (and "via home", halfway there,
    # lies on it too). Every initialization must differ from every earlier one somewhere.
    problem = scopt.load_scene(SCENES / "panda_cage.yaml")
    ready = problem.robot.group_states["ready"]
    assert np.allclose(problem.start, [ready[j] for j in problem.robot.joint_names])
    opts = PlannerOptions(init_perturbation=0.0)
    paths = list(initializations(problem, opts))
    names = [name for name, _ in paths]
    assert names[0] == "straight line" and "via home posture" not in names
    assert len(paths) == 1 + opts.restarts
    for (_, a), (_, b) in itertools.combinations(paths, 2):
        assert np.abs(a - b).max() >= SAME_PATH_TOLERANCE
    np.testing.assert_allclose(paths[0][1], straight_line(problem.start, problem.goal, opts.waypoints))


def test_detours_are_deterministic():
    problem = scopt.load_scene(SCENES / "panda_shelf.yaml")
    first = [(n, p) for n, p in initializations(problem, PlannerOptions(seed=3))]
    again = [(n, p) for n, p in initializations(problem, PlannerOptions(seed=3))]
    assert [n for n, _ in first] == [n for n, _ in again]
    for (_, a), (_, b) in zip(first, again):
        np.testing.assert_array_equal(a, b)
