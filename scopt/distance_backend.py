"""The library behind `CollisionWorld`'s exact signed distances: python-fcl, in one place.

A backend makes the collision objects of robot bodies, obstacles and swept hulls and
measures one pair: `distance(a, b)` -> (signed distance m, witness on a, witness on b),
world frame. `collision.py` and `cloud_collision.py` call nothing else of the library (the
shapes' `to_fcl` makes the geometry), so another one can be measured behind the same
interface by writing one class.

That was done for coal 3.0.3 (the maintained successor of hpp-fcl; commit 988afa5 has its
`CoalBackend`), and it is not kept: the 70 mbm-dev plans were 70/70 valid but 1.41x slower
(median 0.131 -> 0.185 s). Its distance call costs about half of python-fcl's from Python
(discrete queries 28.9 -> 24.0 ms a plan), but for a convex of more than 32 points coal's
support function walks the face graph, so every swept hull needs qhull's faces (a
face-less point set gave errors up to 0.3 m), where python-fcl scans the points and a
hull is its points only (swept queries 44.7 -> 108.7 ms a plan). The 100,000-point cloud
check: 0.92 s against 0.68 s.
"""

from __future__ import annotations

import threading

import fcl
import numpy as np

from .errors import ModelError
from .geometry import Shape, fcl_convex_points

_FAR = float(np.finfo(float).max)  # DistanceResult.min_distance before a query

#: the backends by name
NAMES = ("fcl",)


def get_backend(name: str | None = None) -> FclBackend:
    """The backend called `name` (None: "fcl"), one instance per process. Raises ModelError
    naming the choices for another name."""
    name = "fcl" if name is None else str(name)
    if name not in NAMES:
        raise ModelError(f"unknown distance backend {name!r}; expected one of: {', '.join(NAMES)}")
    return _FCL


class FclBackend:
    """python-fcl: CollisionObjects, `fcl.distance` with signed distances and witnesses."""

    name = "fcl"

    def __init__(self):
        self.request = fcl.DistanceRequest(enable_nearest_points=True, enable_signed_distance=True)
        self._local = threading.local()

    def body(self, geometry) -> fcl.CollisionObject:
        """A posable object of a geometry (`geometry` of a body's shape, built once per shape)."""
        return fcl.CollisionObject(geometry, fcl.Transform())

    def geometry(self, shape: Shape):
        """The library's geometry of a shape, in its frame."""
        return shape.to_fcl()

    def obstacle(self, shape: Shape, pose: np.ndarray) -> fcl.CollisionObject:
        """A static object of `shape` at `pose` (4, 4)."""
        return fcl.CollisionObject(self.geometry(shape), fcl.Transform(pose[:3, :3], pose[:3, 3]))

    def hull(self, points: np.ndarray) -> fcl.CollisionObject:
        """The convex hull of points (P, 3), world frame (a swept body)."""
        return fcl.CollisionObject(fcl_convex_points(points), fcl.Transform())

    def capsule(self, radius: float, length: float, R: np.ndarray, t: np.ndarray) -> fcl.CollisionObject:
        """A capsule along the z axis of rotation R (3, 3), centred at t (3,), m."""
        return fcl.CollisionObject(fcl.Capsule(radius, length), fcl.Transform(R, t))

    @staticmethod
    def set_pose(obj, R: np.ndarray, t: np.ndarray) -> None:
        """Pose a body's object: rotation R (3, 3) and translation t (3,), C-contiguous."""
        obj.setRotation(R)
        obj.setTranslation(t)

    def distance(self, a, b) -> tuple:
        """(signed distance, witness on a, witness on b) of two objects, m, world frame."""
        result = getattr(self._local, "result", None)
        if result is None:
            result = self._local.result = fcl.DistanceResult()
        result.min_distance = _FAR  # what a new result starts from
        d = fcl.distance(a, b, self.request, result)
        pa, pb = result.nearest_points
        return d, pa, pb


_FCL = FclBackend()
