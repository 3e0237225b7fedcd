"""scopt: smooth, collision-free joint trajectories by sequential convex optimization.

The public surface: load a robot or a scene, plan, validate, retime.
"""

from .batch import plan_many
from .collision import CollisionWorld, ContactSet, Obstacle
from .errors import (ModelError, OptionError, OutputError, PlanningError, RobotModelError, RobotModelWarning, SceneError,
                     ScoptError, SolverNotFound, TimingError)
from .goals import OrientationConstraint, PoseGoal, PositionConstraint
from .geometry import Box, Capsule, ConvexMesh, Cylinder, Sphere, load_convex_mesh, pose_matrix
from .octomap import OctreeObstacle
from .options import PlannerOptions
from .planner import plan
from .point_cloud import PointCloud
from .point_files import read_point_file
from .problem import Problem
from .result import Result
from .robot import Robot
from .scenes import load_scene
from .timing import TimedTrajectory, retime
from .urdf import load_robot, shipped_robots
from .validate import ValidationReport, validate

__version__ = "0.1.0"

__all__ = [
    "Box", "Capsule", "CollisionWorld", "ContactSet", "ConvexMesh", "Cylinder", "ModelError", "Obstacle", "OctreeObstacle",
    "OptionError", "OrientationConstraint", "OutputError", "PlannerOptions", "PlanningError", "PointCloud", "PoseGoal",
    "PositionConstraint", "Problem", "Result", "Robot", "RobotModelError", "RobotModelWarning", "SceneError", "ScoptError",
    "SolverNotFound", "Sphere",
    "TimedTrajectory", "TimingError", "ValidationReport", "load_convex_mesh", "load_robot", "load_scene", "plan",
    "plan_many", "pose_matrix", "read_point_file", "retime", "shipped_robots", "validate",
]
