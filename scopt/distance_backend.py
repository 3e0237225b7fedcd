"""The library behind `CollisionWorld`'s exact signed distances: python-fcl (default) or coal.

Both compute GJK distances and EPA penetrations between the same convex shapes (FCL's
algorithms; coal is the maintained successor of hpp-fcl, an FCL descendant). A backend
makes the collision objects of robot bodies, obstacles and swept hulls and measures one
pair: `distance(a, b)` -> (signed distance m, witness on a, witness on b), world frame.

coal is optional (`pip install -e '.[coal]'`). What it changes is the cost from Python:
a distance call about half of python-fcl's, and a swept hull made by copying a template
of the same size and writing its points in place (a few microseconds, where python-fcl
copies its vertices one by one). The default stays python-fcl: see `docs/architecture.md`
for the measurement behind that choice.
"""

from __future__ import annotations

import threading

import fcl
import numpy as np

from .errors import ModelError
from .geometry import Box, Capsule, ConvexMesh, Cylinder, Shape, Sphere, fcl_convex_points

_FAR = float(np.finfo(float).max)  # DistanceResult.min_distance before a query

#: coal scans a convex's points for its support up to this many; beyond, it walks the faces
_SCAN_POINTS = 32

#: the backends by name
NAMES = ("fcl", "coal")


def get_backend(name: str | None) -> FclBackend | CoalBackend:
    """The backend called `name` ("fcl", "coal"; None: "fcl"); one instance per name and process.
    Raises ModelError naming the choices, or how to install coal when it is missing."""
    name = "fcl" if name is None else str(name)
    if name not in NAMES:
        raise ModelError(f"unknown distance backend {name!r}; expected one of: {', '.join(NAMES)}")
    with _LOCK:
        backend = _BACKENDS.get(name)
        if backend is None:
            backend = _BACKENDS[name] = FclBackend() if name == "fcl" else CoalBackend()
    return backend


_BACKENDS: dict = {}
_LOCK = threading.Lock()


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
        return shape.to_fcl()

    def obstacle(self, shape: Shape, pose: np.ndarray) -> fcl.CollisionObject:
        """A static object of `shape` at `pose` (4, 4)."""
        return fcl.CollisionObject(shape.to_fcl(), fcl.Transform(pose[:3, :3], pose[:3, 3]))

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


class _CoalObject:
    """A coal geometry and its pose (coal keeps them apart; FCL's objects hold both)."""

    __slots__ = ("geometry", "transform")

    def __init__(self, geometry, transform):
        self.geometry, self.transform = geometry, transform


class CoalBackend:
    """coal: the same shapes and queries; swept hulls from templates written in place."""

    name = "coal"

    def __init__(self):
        try:
            import coal
        except ImportError:
            raise ModelError("the coal distance backend needs the coal package: pip install coal "
                             "(or the project's extra: pip install -e '.[coal]')") from None
        self._coal = coal
        self.request = coal.DistanceRequest()
        self.request.enable_signed_distance = True
        self._local = threading.local()  # per thread: its DistanceResult
        self._template = None  # a Convex of _SCAN_POINTS points, copied and rewritten per small hull
        self._identity = coal.Transform3s()

    def _result(self):
        result = getattr(self._local, "result", None)
        if result is None:
            result = self._local.result = self._coal.DistanceResult()
        return result

    def geometry(self, shape: Shape):
        """The coal geometry of a shape, in its frame."""
        coal = self._coal
        if type(shape) is Box:
            return coal.Box(*map(float, shape.size))
        if type(shape) is Sphere:
            return coal.Sphere(float(shape.radius))
        if type(shape) is Cylinder:
            return coal.Cylinder(float(shape.radius), float(shape.length))
        if type(shape) is Capsule:
            return coal.Capsule(float(shape.radius), float(shape.length))
        if isinstance(shape, ConvexMesh):
            triangles = coal.StdVec_Triangle()
            triangles.extend([coal.Triangle(int(a), int(b), int(c)) for a, b, c in shape.faces])
            return coal.Convex(_points(coal, shape.vertices), triangles)
        raise ModelError(f"the coal backend has no geometry for a {type(shape).__name__}")

    def body(self, geometry) -> _CoalObject:
        return _CoalObject(geometry, self._coal.Transform3s())

    def obstacle(self, shape: Shape, pose: np.ndarray) -> _CoalObject:
        R, t = np.ascontiguousarray(pose[:3, :3], float), np.ascontiguousarray(pose[:3, 3], float)
        return _CoalObject(self.geometry(shape), self._coal.Transform3s(R, t))

    def hull(self, points: np.ndarray) -> _CoalObject:
        """The hull of points (P, 3). Up to `_SCAN_POINTS` points: a copy of a template of that
        size with the points written in place (coal scans every point for the support, and
        repeated points do not change it). More points: qhull's hull with its faces, because
        coal's support for a large convex walks the face graph and a point set without faces
        gives wrong distances (measured: errors up to 0.3 m)."""
        points = np.asarray(points, dtype=float)
        n = len(points)
        if n > _SCAN_POINTS:
            convex = self._coal.Convex.convexHull(_points(self._coal, points), False, None)
            return _CoalObject(convex, self._identity)
        template = self._template
        if template is None:
            template = self._template = self._coal.Convex(_points(self._coal, np.zeros((_SCAN_POINTS, 3))),
                                                          self._coal.StdVec_Triangle())
        convex = template.clone()
        view = convex.points()
        view[:n] = points
        view[n:] = points[-1]
        convex.computeLocalAABB()
        return _CoalObject(convex, self._identity)

    def capsule(self, radius: float, length: float, R: np.ndarray, t: np.ndarray) -> _CoalObject:
        return _CoalObject(self._coal.Capsule(float(radius), float(length)),
                           self._coal.Transform3s(np.ascontiguousarray(R, float), np.ascontiguousarray(t, float)))

    @staticmethod
    def set_pose(obj, R: np.ndarray, t: np.ndarray) -> None:
        obj.transform.setRotation(R)
        obj.transform.setTranslation(t)

    def distance(self, a, b) -> tuple:
        result = self._result()
        result.clear()
        d = self._coal.distance(a.geometry, a.transform, b.geometry, b.transform, self.request, result)
        return d, result.getNearestPoint1(), result.getNearestPoint2()


def _points(coal, points: np.ndarray):
    """coal's vector of points from an array (P, 3)."""
    out = coal.StdVec_Vec3s()
    out.extend([np.array(p, dtype=float) for p in np.asarray(points, float)])
    return out
