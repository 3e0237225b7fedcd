"""Problem: what to plan — a robot among obstacles, a start, a goal and planner options."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .collision import CollisionWorld
from .errors import PlanningError
from .goals import OrientationConstraint, PoseGoal, PositionConstraint
from .robot import MAX_JOINT_VALUE, Robot


@dataclass
class Problem:
    """A planning problem in joint space.

    start, goal: (n,) joint positions (rad or m) in the order of `robot.joint_names`; goal
    may instead be a `scopt.PoseGoal` (a link pose, m and quaternion (x, y, z, w)), and the
    final configuration is then chosen by the optimizer (`pose_goal`); path_constraints:
    `scopt.OrientationConstraint`s and `scopt.PositionConstraint`s to hold at every state
    (checked densely); options: planner options from the scene file (names of `PlannerOptions` fields), which
    keyword arguments to `scopt.plan` override.
    """

    robot: Robot
    world: CollisionWorld
    start: np.ndarray
    goal: np.ndarray
    options: dict = field(default_factory=dict)
    name: str = ""
    source: str = ""
    #: (n,) joint acceleration limits, rad/s^2 (m/s^2 prismatic), from the scene's
    #: `acceleration_limits:`; None: the robot's joint_limits.yaml (`scopt.timing`)
    acceleration_limits: np.ndarray | None = None
    #: `scopt.OrientationConstraint`s / `scopt.PositionConstraint`s that hold at every state
    path_constraints: list = field(default_factory=list)

    def __post_init__(self):
        n = self.robot.dof
        if isinstance(self.goal, PoseGoal):
            self.goal.check(self.robot)
        for label in ("start", "goal"):
            if label == "goal" and isinstance(self.goal, PoseGoal):
                continue
            value = np.asarray(getattr(self, label), dtype=float).reshape(-1)
            if value.shape != (n,):
                raise PlanningError(
                    f"{label} must have {n} values ({', '.join(self.robot.joint_names)}), got {value.shape[0]}"
                )
            if not np.all(np.isfinite(value)):
                raise PlanningError(f"{label} must be finite, got {value.tolist()}")
            if np.max(np.abs(value)) > MAX_JOINT_VALUE:
                raise PlanningError(f"{label} has a joint value beyond the limit of {MAX_JOINT_VALUE:g} (rad or m), "
                                    f"got {value.tolist()}")
            setattr(self, label, value)
        if self.acceleration_limits is not None:
            a = np.asarray(self.acceleration_limits, dtype=float).reshape(-1)
            if a.shape != (n,) or not np.all(a > 0) or not np.all(np.isfinite(a)):
                raise PlanningError(f"acceleration_limits must be {n} positive numbers, got {a.tolist()}")
            self.acceleration_limits = a
        self.path_constraints = list(self.path_constraints or [])
        for c in self.path_constraints:
            if not isinstance(c, (OrientationConstraint, PositionConstraint)):
                raise PlanningError(f"path_constraints: expected scopt.OrientationConstraint or PositionConstraint "
                                    f"objects, got {type(c).__name__}")
            c.check(self.robot)
        if self.world.robot is not self.robot:
            raise PlanningError("the collision world was built for another robot object")

    @property
    def pose_goal(self) -> PoseGoal | None:
        """The goal when it is a `PoseGoal`, else None (a joint goal)."""
        return self.goal if isinstance(self.goal, PoseGoal) else None

    def with_goal(self, goal) -> "Problem":
        """The same robot, world, start and options with another goal (joint values or a PoseGoal)."""
        return Problem(self.robot, self.world, self.start, goal, dict(self.options), self.name, self.source,
                       acceleration_limits=self.acceleration_limits, path_constraints=list(self.path_constraints))

    @property
    def joint_names(self) -> list:
        """The planning group's joints, in the order of start, goal and trajectories."""
        return list(self.robot.joint_names)
