"""Continuous joints: a goal angle stands for every angle 2π k away; plan to the nearest one.

A continuous joint at θ and at θ + 2π k is the same state, so a joint goal of 6.0 rad from a
start of 0 is reached by turning -0.28 rad, not 6.0. Limits written on a continuous joint
are respected: the equivalent chosen is the one nearest the start inside them.
"""

from __future__ import annotations

import numpy as np

__all__ = ["angle_difference", "continuous_mask", "wrapped_goal"]


def continuous_mask(robot) -> np.ndarray:
    """(n,) booleans: which joints of the planning group are continuous."""
    return np.array([robot.joint(name).type == "continuous" for name in robot.joint_names], bool)


def angle_difference(a, b) -> np.ndarray:
    """a - b wrapped into [-π, π), rad (arrays broadcast)."""
    return (np.asarray(a, float) - np.asarray(b, float) + np.pi) % (2 * np.pi) - np.pi


def wrapped_goal(robot, start, goal) -> np.ndarray:
    """The goal (n,) with each continuous joint moved by a multiple of 2π to the equivalent
    nearest the start inside the joint's limits (left as given when no equivalent is inside)."""
    start, out = np.asarray(start, float), np.array(goal, dtype=float)
    for i in np.flatnonzero(continuous_mask(robot)):
        nearest = start[i] + angle_difference(out[i], start[i])
        lo, hi = robot.lower[i], robot.upper[i]
        candidates = [nearest + 2 * np.pi * k for k in range(-3, 4)]
        inside = [c for c in candidates if lo - 1e-9 <= c <= hi + 1e-9]
        if inside:
            out[i] = min(inside, key=lambda c: abs(c - start[i]))
    return out
