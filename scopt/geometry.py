"""Collision shapes (each owning its bounds, hull, drawing, closed-form distances and scene
parsing), rigid poses and the conversion to FCL objects.

All lengths are meters. Quaternions are (x, y, z, w), ROS order.
Every shape is centred in its own frame the way FCL expects it (boxes, cylinders and
capsules centred on the origin, cylinder and capsule axes along z).
"""

from __future__ import annotations

import threading
import warnings
from abc import ABC, abstractmethod
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar, NamedTuple

import fcl
import numpy as np

from .errors import ModelError, SceneError

#: largest obstacle or link dimension (box side, radius, length, mesh extent), m: a robot cell
#: is a few metres across; anything above is a unit mistake (mm given as m) or a hostile input
MAX_EXTENT = 100.0
#: largest distance of an obstacle (or a URDF joint origin) from the world origin, m
MAX_POSITION = 1000.0
#: most vertices of one mesh (a file's, or a MoveIt message's inline mesh)
MAX_MESH_VERTICES = 100_000

# --------------------------------------------------------------------------- poses


def unit_quaternion(quaternion_xyzw) -> np.ndarray:
    """The unit quaternion (4,) of a finite, non-zero (x, y, z, w); ModelError otherwise.

    Scaled by its largest component first, so that huge (1e200) or tiny (1e-200) components
    neither overflow nor vanish."""
    q = np.asarray(quaternion_xyzw, dtype=float).reshape(-1)
    if q.shape != (4,) or not np.all(np.isfinite(q)):
        raise ModelError(f"quaternion (x, y, z, w) must be four finite numbers, got {q.tolist()}")
    scale = float(np.max(np.abs(q)))
    if scale == 0.0:
        raise ModelError(f"quaternion (x, y, z, w) must be non-zero, got {q.tolist()}")
    q = q / scale
    return q / np.linalg.norm(q)


def quaternion_to_matrix(quaternion_xyzw) -> np.ndarray:
    """Rotation matrix (3, 3) of a quaternion given as (x, y, z, w), ROS order (normalized
    first; `unit_quaternion`)."""
    x, y, z, w = unit_quaternion(quaternion_xyzw)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def rpy_to_matrix(rpy) -> np.ndarray:
    """Rotation matrix (3, 3) of URDF roll-pitch-yaw angles (rad): R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = np.asarray(rpy, dtype=float)
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def pose_matrix(position=(0.0, 0.0, 0.0), quaternion_xyzw=(0.0, 0.0, 0.0, 1.0)) -> np.ndarray:
    """Homogeneous transform (4, 4) from a position (m) and a quaternion (x, y, z, w)."""
    T = np.eye(4)
    T[:3, :3] = quaternion_to_matrix(quaternion_xyzw)
    T[:3, 3] = np.asarray(position, dtype=float)
    return T


# --------------------------------------------------------------------------- shapes

#: scene/URDF type name -> shape class ("box" -> Box, ...), filled as the classes are defined
SHAPE_TYPES: dict = {}

_HULL_SIDES = 16  # sides of the polygon around a cylinder's or capsule's circle in `hull_points`


class SphereDistance(NamedTuple):
    """Closed-form signed distance of a sphere to a shape, in the shape's frame.

    distance: m, negative when they overlap; surface: the closest point on the shape's
    surface (3,); normal: unit (3,), outward from the shape at `surface`, pointing to the
    sphere; inside: whether the sphere's centre is inside the shape.
    """

    distance: float
    surface: np.ndarray
    normal: np.ndarray
    inside: bool


def _sphere_result(centre, surface, normal, inside, radius) -> SphereDistance:
    gap = float(np.linalg.norm(centre - surface))
    return SphereDistance((-gap if inside else gap) - radius, surface, normal, bool(inside))


def _closest_on_ball(c, centre, r):
    """Closest point on a ball's surface to c, the outward normal there, and whether c is inside."""
    v = c - centre
    norm = np.linalg.norm(v)
    normal = v / norm if norm > 1e-12 else np.array([0.0, 0.0, 1.0])
    return centre + r * normal, normal, norm < r


def _circle_polygon(radius: float, sides: int = _HULL_SIDES) -> np.ndarray:
    """Vertices (sides, 2) of a regular polygon circumscribing a circle of `radius`."""
    angles = np.linspace(0.0, 2 * np.pi, sides, endpoint=False)
    r_out = radius / np.cos(np.pi / sides)
    return r_out * np.stack([np.cos(angles), np.sin(angles)], axis=1)


def _sphere_grid(radius, n_lat, n_lon, z_from=-np.pi / 2, z_to=np.pi / 2, offset=0.0) -> list:
    """Quads (list of (4, 3)) on a sphere of `radius` around (0, 0, offset), latitudes z_from..z_to."""
    lat = np.linspace(z_from, z_to, n_lat + 1)
    lon = np.linspace(0, 2 * np.pi, n_lon + 1)
    ring = radius * np.stack([np.cos(lat)[:, None] * np.cos(lon), np.cos(lat)[:, None] * np.sin(lon),
                              np.broadcast_to(np.sin(lat)[:, None], (len(lat), len(lon)))], axis=-1)
    ring[..., 2] += offset
    return [np.array([ring[i, j], ring[i, j + 1], ring[i + 1, j + 1], ring[i + 1, j]])
            for i in range(n_lat) for j in range(n_lon)]


def _box_corners(half) -> np.ndarray:
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
    return signs * np.asarray(half, float)


class Shape(ABC):
    """A convex collision shape in its own frame, with everything scopt asks of a shape.

    A new obstacle type is one subclass (a frozen dataclass): give it `scene_type` and
    `scene_keys`, implement the abstract methods, and override `sphere_distance` when a
    closed form exists. Defining the class registers it in `SHAPE_TYPES`, which the native
    scene format, the URDF reader and the CLI read.
    """

    #: its name in scene files (`type: box`) and its URDF geometry tag
    scene_type: ClassVar[str] = ""
    #: (required, optional) keys of its dimensions in a native scene's obstacle entry
    scene_keys: ClassVar[tuple] = ((), ())
    #: draw its polygon edges (a few large flat faces) rather than a smooth translucent body
    show_edges: ClassVar[bool] = False
    #: the shape is exactly the convex hull of its `hull_points` (a polytope)
    hull_is_shape: ClassVar[bool] = False

    def __deepcopy__(self, memo):
        """A shape is an immutable value: its copy is itself, so a copied robot keeps its
        shapes and what is cached per shape (hull vertices, FCL geometry: `scopt.collision`)."""
        return self

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        if cls.scene_type:
            SHAPE_TYPES[cls.scene_type] = cls

    @classmethod
    @abstractmethod
    def from_fields(cls, f, value: dict, field: str) -> "Shape":
        """The shape of a native scene's obstacle mapping `value` at `field` (keys already
        checked against `scene_keys`); `f` is a `scopt.scenes.Fields` of the scene file."""

    @classmethod
    @abstractmethod
    def from_urdf(cls, attributes: dict, resolve_path) -> "Shape":
        """The shape of a URDF geometry element's attributes (text values); resolve_path(name)
        gives the file of a referenced name. Raises ValueError/KeyError for bad attributes."""

    @abstractmethod
    def to_fcl(self):
        """The FCL geometry (in the shape's frame)."""

    @abstractmethod
    def local_bounds(self) -> np.ndarray:
        """(2, 3): lowest and highest corner of its axis-aligned box in its frame, m."""

    @abstractmethod
    def hull_points(self) -> np.ndarray:
        """(P, 3) points whose convex hull contains the shape (the swept-hull corners)."""

    @abstractmethod
    def describe(self) -> str:
        """Its dimensions in one line, m: 'size 1 x 0.5 x 0.05', 'radius 0.1, length 0.3'."""

    @abstractmethod
    def surface_polygons(self, sides: int = 24) -> list:
        """Polygons (list of (k, 3) arrays) covering its surface in its frame, for drawing;
        `sides`: facets around round shapes."""

    def bounding_sphere(self) -> tuple[np.ndarray, float]:
        """Centre (3,) and radius (m) of a sphere around the shape, in its frame."""
        pts = self.hull_points()
        centre = (pts.min(axis=0) + pts.max(axis=0)) / 2
        return centre, float(np.max(np.linalg.norm(pts - centre, axis=1)))

    def hull_excess(self) -> float:
        """How far the body swept between two poses (the hull of `hull_points` at both) may
        stick out of the shape's own sweep, m: zero for polytopes."""
        return 0.0

    def sphere_distance(self, centre: np.ndarray, radius: float) -> SphereDistance | None:
        """Exact signed distance of a sphere (centre (3,) in this shape's frame, radius m) to
        the shape, or None when there is no closed form (then FCL's GJK computes it)."""
        return None

    def engulfed(self, centre: np.ndarray, radius: float):
        """(depth, outward unit normal) when a sphere (centre (3,) in this shape's frame, m)
        lies wholly inside the shape: depth is its centre's distance to the surface (>= radius),
        the normal the surface's at the nearest point. None when it does not (or cannot be
        told cheaply). FCL's EPA crawls on such deep penetrations (a Panda link inside a
        100 m sphere: 11 s a call), so the collision layer answers them from this."""
        closed = self.sphere_distance(np.asarray(centre, float), 0.0)
        if closed is None or not closed.inside or -closed.distance < radius:
            return None
        return -closed.distance, closed.normal

    def support(self, directions: np.ndarray) -> np.ndarray:
        """Support values (G,) max_x u.x over the shape for directions u (G, 3) in its frame, m
        per unit of u. This default is over `hull_points`, which contain the shape: never
        below the exact value, so separating-axis bounds built on it stay lower bounds."""
        return (np.asarray(directions, float) @ self.hull_points().T).max(axis=1)


def _float_list(text, count: int) -> tuple:
    values = tuple(float(v) for v in str(text).split())
    if len(values) != count:
        raise ModelError(f"expected {count} numbers, got {text!r}")
    return values


@dataclass(frozen=True)
class Box(Shape):
    """Box with full side lengths `size` = (x, y, z), m, centred on its frame."""

    size: tuple
    scene_type: ClassVar[str] = "box"
    scene_keys: ClassVar[tuple] = (("size",), ())
    show_edges: ClassVar[bool] = True

    def __post_init__(self):
        size = tuple(float(s) for s in np.ravel(self.size))
        if len(size) != 3 or not all(np.isfinite(s) and 0 < s <= MAX_EXTENT for s in size):
            raise ModelError(f"box size must be three positive lengths of at most {MAX_EXTENT:g} m, got {self.size}")
        object.__setattr__(self, "size", size)

    @classmethod
    def from_fields(cls, f, value, field):
        return cls(tuple(f.vector(value["size"], f"{field}.size", 3, positive=True, limit=_EXTENT_LIMIT)))

    @classmethod
    def from_urdf(cls, attributes, resolve_path):
        return cls(_float_list(attributes["size"], 3))

    def to_fcl(self):
        return fcl.Box(*self.size)

    def local_bounds(self) -> np.ndarray:
        h = np.array(self.size) / 2
        return np.stack([-h, h])

    hull_is_shape = True

    def support(self, directions):
        return 0.5 * np.abs(np.asarray(directions, float)) @ np.asarray(self.size)

    def hull_points(self) -> np.ndarray:
        return _box_corners(np.array(self.size) / 2)

    def describe(self) -> str:
        return "size " + " x ".join(f"{s:g}" for s in self.size)

    def surface_polygons(self, sides: int = 24) -> list:
        v = self.hull_points()
        faces = [(0, 1, 3, 2), (4, 5, 7, 6), (0, 1, 5, 4), (2, 3, 7, 6), (0, 2, 6, 4), (1, 3, 7, 5)]
        return [v[list(face)] for face in faces]

    def sphere_distance(self, centre, radius):
        h = np.asarray(self.size) / 2
        if np.any(np.abs(centre) > h):
            surface = np.clip(centre, -h, h)
            v = centre - surface
            return _sphere_result(centre, surface, v / np.linalg.norm(v), False, radius)
        i = int(np.argmin(h - np.abs(centre)))  # inside: leave through the nearest face
        sign = 1.0 if centre[i] >= 0 else -1.0
        normal = np.zeros(3)
        normal[i] = sign
        surface = np.array(centre, float)
        surface[i] = sign * h[i]
        return _sphere_result(centre, surface, normal, True, radius)


_EXTENT_LIMIT = (MAX_EXTENT, "m")  # Fields.number's limit for a dimension


def _positive(value: float, what: str, allow_zero: bool = False) -> float:
    """float(value), checked finite, > 0 (>= 0 with allow_zero) and <= MAX_EXTENT; ModelError
    naming `what` otherwise."""
    x = float(value)
    if not (np.isfinite(x) and (x >= 0 if allow_zero else x > 0) and x <= MAX_EXTENT):
        raise ModelError(f"{what} must be {'non-negative' if allow_zero else 'positive'} and at most "
                         f"{MAX_EXTENT:g} (m), got {value}")
    return x


@dataclass(frozen=True)
class Sphere(Shape):
    """Sphere of `radius`, m, centred on its frame."""

    radius: float
    scene_type: ClassVar[str] = "sphere"
    scene_keys: ClassVar[tuple] = (("radius",), ())

    def __post_init__(self):
        object.__setattr__(self, "radius", _positive(self.radius, "sphere radius"))

    @classmethod
    def from_fields(cls, f, value, field):
        return cls(f.number(value["radius"], f"{field}.radius", positive=True, limit=_EXTENT_LIMIT))

    @classmethod
    def from_urdf(cls, attributes, resolve_path):
        return cls(float(attributes["radius"]))

    def to_fcl(self):
        return fcl.Sphere(self.radius)

    def local_bounds(self) -> np.ndarray:
        r = self.radius
        return np.array([[-r, -r, -r], [r, r, r]])

    def support(self, directions):
        return self.radius * np.linalg.norm(np.asarray(directions, float), axis=1)

    def hull_points(self) -> np.ndarray:
        # A circumscribed icosahedron-like polytope (conservative by < 8 % of the radius).
        phi = (1 + 5**0.5) / 2
        v = np.array(
            [[-1, phi, 0], [1, phi, 0], [-1, -phi, 0], [1, -phi, 0], [0, -1, phi], [0, 1, phi],
             [0, -1, -phi], [0, 1, -phi], [phi, 0, -1], [phi, 0, 1], [-phi, 0, -1], [-phi, 0, 1]],
            float,
        )
        v /= np.linalg.norm(v, axis=1, keepdims=True)
        return v * self.radius * 1.26  # inradius of a unit-circumradius icosahedron is 0.795

    def bounding_sphere(self):
        return np.zeros(3), self.radius

    def hull_excess(self) -> float:
        return 0.0  # a sphere is swept exactly (a capsule), not through its hull points

    def describe(self) -> str:
        return f"radius {self.radius:g}"

    def surface_polygons(self, sides: int = 24) -> list:
        return _sphere_grid(self.radius, max(8, sides // 3), max(14, sides))

    def sphere_distance(self, centre, radius):
        return _sphere_result(centre, *_closest_on_ball(centre, np.zeros(3), self.radius), radius)


class _AxialShape(Shape):
    """What cylinders and capsules share: a `radius` and a `length` along z (m), read by name."""

    scene_keys: ClassVar[tuple] = (("radius", "length"), ())
    zero_length: ClassVar[bool] = False  #: whether length 0 is allowed

    def __post_init__(self):
        object.__setattr__(self, "radius", _positive(self.radius, f"{self.scene_type} radius"))
        object.__setattr__(self, "length", _positive(self.length, f"{self.scene_type} length",
                                                     allow_zero=self.zero_length))

    @classmethod
    def from_fields(cls, f, value, field):
        return cls(f.number(value["radius"], f"{field}.radius", positive=True, limit=_EXTENT_LIMIT),
                   f.number(value["length"], f"{field}.length", positive=not cls.zero_length, nonnegative=True,
                            limit=_EXTENT_LIMIT))

    @classmethod
    def from_urdf(cls, attributes, resolve_path):
        return cls(float(attributes["radius"]), float(attributes["length"]))

    def describe(self) -> str:
        return f"radius {self.radius:g}, length {self.length:g}"


@dataclass(frozen=True)
class Cylinder(_AxialShape):
    """Cylinder of `radius` and `length` (m) along its z axis, centred on its frame."""

    radius: float
    length: float
    scene_type: ClassVar[str] = "cylinder"

    def to_fcl(self):
        return fcl.Cylinder(self.radius, self.length)

    def local_bounds(self) -> np.ndarray:
        r, h = self.radius, self.length / 2
        return np.array([[-r, -r, -h], [r, r, h]])

    def support(self, directions):
        u = np.asarray(directions, float)
        return self.radius * np.hypot(u[:, 0], u[:, 1]) + 0.5 * self.length * np.abs(u[:, 2])

    def hull_points(self) -> np.ndarray:
        ring = _circle_polygon(self.radius)
        h = self.length / 2
        return np.vstack([np.column_stack([ring, np.full(len(ring), z)]) for z in (-h, h)])

    def bounding_sphere(self):
        return np.zeros(3), float(np.hypot(self.radius, self.length / 2))

    def hull_excess(self) -> float:
        return self.radius * (1 / np.cos(np.pi / _HULL_SIDES) - 1)

    def surface_polygons(self, sides: int = 24) -> list:
        lo, hi = _rings(self.radius, self.length / 2, sides)
        return [np.array([lo[i], lo[i + 1], hi[i + 1], hi[i]]) for i in range(sides)] + [lo[:-1], hi[:-1]]

    def sphere_distance(self, centre, radius):
        rc, hz = self.radius, self.length / 2
        c = centre
        rho = np.hypot(c[0], c[1])
        u = np.array([c[0] / rho, c[1] / rho, 0.0]) if rho > 1e-12 else np.array([1.0, 0.0, 0.0])
        if rho > rc or abs(c[2]) > hz:
            surface = np.array([0.0, 0.0, np.clip(c[2], -hz, hz)]) + min(rho, rc) * u
            v = c - surface
            return _sphere_result(c, surface, v / np.linalg.norm(v), False, radius)
        if rc - rho < hz - abs(c[2]):  # inside, nearer the mantle than the caps
            return _sphere_result(c, np.array([rc * u[0], rc * u[1], c[2]]), u, True, radius)
        sign = 1.0 if c[2] >= 0 else -1.0
        return _sphere_result(c, np.array([c[0], c[1], sign * hz]), np.array([0.0, 0.0, sign]), True, radius)


def _rings(radius, half, sides):
    """Two closed rings (sides + 1, 3) of `radius` at z = -half and z = +half."""
    a = np.linspace(0, 2 * np.pi, sides + 1)
    ring = np.column_stack([np.cos(a), np.sin(a), np.zeros_like(a)]) * radius
    return ring + [0, 0, -half], ring + [0, 0, half]


@dataclass(frozen=True)
class Capsule(_AxialShape):
    """Capsule: a cylinder of `radius` and `length` (m, between cap centres) along z, plus caps."""

    radius: float
    length: float
    scene_type: ClassVar[str] = "capsule"
    zero_length: ClassVar[bool] = True  # two caps touching: a sphere

    def to_fcl(self):
        return fcl.Capsule(self.radius, self.length)

    def local_bounds(self) -> np.ndarray:
        r, h = self.radius, self.length / 2 + self.radius
        return np.array([[-r, -r, -h], [r, r, h]])

    def support(self, directions):
        u = np.asarray(directions, float)
        return self.radius * np.linalg.norm(u, axis=1) + 0.5 * self.length * np.abs(u[:, 2])

    def hull_points(self) -> np.ndarray:
        cap = Sphere(self.radius).hull_points()
        h = self.length / 2
        return np.vstack([cap + [0, 0, -h], cap + [0, 0, h]])

    def bounding_sphere(self):
        return np.zeros(3), self.length / 2 + self.radius

    def hull_excess(self) -> float:
        return 0.26 * self.radius  # the caps' icosahedra (Sphere.hull_points) reach 1.26 r

    def surface_polygons(self, sides: int = 24) -> list:
        h = self.length / 2
        lo, hi = _rings(self.radius, h, sides)
        faces = [np.array([lo[i], lo[i + 1], hi[i + 1], hi[i]]) for i in range(sides)]
        n_lat, n_lon = max(4, sides // 6), max(14, sides)
        return (faces + _sphere_grid(self.radius, n_lat, n_lon, 0, np.pi / 2, offset=h)
                + _sphere_grid(self.radius, n_lat, n_lon, -np.pi / 2, 0, offset=-h))

    def sphere_distance(self, centre, radius):
        axis_point = np.array([0.0, 0.0, np.clip(centre[2], -self.length / 2, self.length / 2)])
        return _sphere_result(centre, *_closest_on_ball(centre, axis_point, self.radius), radius)


@dataclass(frozen=True, eq=False)
class ConvexMesh(Shape):
    """Convex polytope given by its vertices (V, 3), m, and outward triangles (F, 3).

    Built with `ConvexMesh.from_points`, which takes the convex hull, so the faces are
    always those of a convex body and FCL can return penetration depths. In scene files and
    URDFs it is a mesh file (`load_convex_mesh`).
    """

    vertices: np.ndarray
    faces: np.ndarray
    source: str = ""
    scene_type: ClassVar[str] = "mesh"
    scene_keys: ClassVar[tuple] = (("file",), ("scale",))

    def __post_init__(self):
        v = np.array(self.vertices, dtype=float)  # its own read-only copies: a shape is a value
        faces = np.array(self.faces, dtype=np.int64)
        v.flags.writeable = faces.flags.writeable = False
        object.__setattr__(self, "vertices", v)
        object.__setattr__(self, "faces", faces)
        if v.ndim != 2 or v.shape[1] != 3 or len(v) < 4 or not np.all(np.isfinite(v)):
            raise ModelError(f"a convex mesh needs (V, 3) finite vertices, V >= 4, got shape {v.shape}")
        extent = v.max(axis=0) - v.min(axis=0)
        if np.any(extent > MAX_EXTENT):
            raise ModelError(f"the mesh is {' x '.join(f'{e:.4g}' for e in extent)} m; at most {MAX_EXTENT:g} m "
                             "along each axis (a mesh in mm needs scale: [0.001, 0.001, 0.001])")

    @staticmethod
    def from_points(points, source: str = "") -> "ConvexMesh":
        """Convex hull of `points` (P, 3), m (at most MAX_MESH_VERTICES of them)."""
        pts = np.asarray(points, dtype=float).reshape(-1, 3)
        if len(pts) > MAX_MESH_VERTICES:
            raise ModelError(f"a mesh of {len(pts)} vertices; at most {MAX_MESH_VERTICES} are read")
        if len(pts) < 4 or not np.all(np.isfinite(pts)):
            raise ModelError(f"a convex mesh needs at least four finite points, got {len(pts)}")
        used, faces, _ = hull_triangles(pts)
        verts = pts[used]
        # Orient every triangle outward (qhull does not promise an order).
        centre = verts.mean(axis=0)
        a, b, c = verts[faces[:, 0]], verts[faces[:, 1]], verts[faces[:, 2]]
        normal = np.cross(b - a, c - a)
        flip = np.einsum("ij,ij->i", normal, a - centre) < 0
        faces[flip] = faces[flip][:, ::-1]
        return ConvexMesh(verts, faces, source)

    @classmethod
    def from_fields(cls, f, value, field):
        mesh_path = f.file(value["file"], f"{field}.file")
        scale = (f.vector(value["scale"], f"{field}.scale", 3, positive=True, limit=(1e6, ""))
                 if "scale" in value else np.ones(3))
        try:
            return load_convex_mesh(mesh_path, scale=scale)
        except SceneError as exc:
            raise f.error(f"{field}.file", str(exc)) from None

    @classmethod
    def from_urdf(cls, attributes, resolve_path):
        if not attributes.get("filename"):
            raise KeyError("filename")
        scale = _float_list(attributes["scale"], 3) if "scale" in attributes else (1.0, 1.0, 1.0)
        return load_convex_mesh(resolve_path(attributes["filename"]), scale=scale)

    def to_fcl(self):
        return fcl_convex(self.vertices, self.faces)

    def local_bounds(self) -> np.ndarray:
        return np.stack([self.vertices.min(axis=0), self.vertices.max(axis=0)])

    hull_is_shape = True

    def engulfed(self, centre, radius):
        v = self.vertices
        a, b, c = v[self.faces[:, 0]], v[self.faces[:, 1]], v[self.faces[:, 2]]
        normal = np.cross(b - a, c - a)
        normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-300)
        height = np.einsum("ij,ij->i", normal, np.asarray(centre, float)[None, :] - a)  # > 0 outside a face
        k = int(np.argmax(height))
        if -height[k] < radius:
            return None
        return float(-height[k]), normal[k]

    def hull_points(self) -> np.ndarray:
        return self.vertices

    def describe(self) -> str:
        lo, hi = self.local_bounds()
        return f"{len(self.vertices)} hull vertices, extent " + " x ".join(f"{e:.3g}" for e in hi - lo)

    def surface_polygons(self, sides: int = 24) -> list:
        return [self.vertices[face] for face in self.faces]


def hull_triangles(points: np.ndarray) -> tuple:
    """Convex hull of points (P, 3): the indices of its vertices in `points` (V,), its
    triangles (F, 3) as indices into those vertices, and their planes (F, 4), outward
    normal and offset. Raises ModelError (a ValueError) when the points span no volume."""
    from scipy.spatial import ConvexHull, QhullError

    try:
        hull = ConvexHull(points, qhull_options="Qt")  # triangulated facets; twice as fast as the default
    except QhullError as exc:
        raise ModelError(f"points do not span a volume ({str(exc).splitlines()[0]})") from None
    used = np.sort(hull.vertices)
    remap = np.empty(len(points), dtype=np.int64)
    remap[used] = np.arange(len(used))
    return used, remap[hull.simplices], hull.equations


def hull_vertex_subset(points: np.ndarray, tolerance: float) -> np.ndarray:
    """Sorted indices of a subset of the hull vertices of points (P, 3) whose hull is within
    `tolerance` (m) of every point: a coarse inner model with fewer vertices.

    The swept queries build one FCL convex per segment and body from its vertices at both
    poses, and the build (python-fcl copies point by point) and GJK's support scans cost in
    proportion to the vertex count; a curved link hull at 1 mm needs about 30-70 % of its
    vertices. qhull ignores points less than `tolerance` above a facet ('W'); every
    point is then checked against the subset's hull with FCL (GJK, exact for polytopes) and
    the ones still further than `tolerance` join it, until none is. Flat point sets (no
    volume) keep every point; tolerance 0 keeps every hull vertex.
    """
    from scipy.spatial import ConvexHull, QhullError

    points = np.asarray(points, dtype=float)
    try:
        every = hull_triangles(points)[0]
    except ModelError:
        return np.arange(len(points))
    if tolerance <= 0.0 or len(every) <= 4:
        return every
    try:
        kept = np.unique(ConvexHull(points, qhull_options=f"Qt W{tolerance:.9g}").vertices)
    except QhullError:
        return every
    probe_radius = 1e-5  # a ball around each point: GJK needs a volume on both sides
    probe = fcl.CollisionObject(fcl.Sphere(probe_radius), fcl.Transform())
    request, result = fcl.DistanceRequest(), fcl.DistanceResult()
    while len(kept) < len(every):
        hull = fcl.CollisionObject(fcl_convex_points(points[kept]), fcl.Transform())
        far = []
        for i in np.setdiff1d(every, kept).tolist():
            probe.setTranslation(points[i])
            result.min_distance = 1e300
            if fcl.distance(probe, hull, request, result) + probe_radius > 0.999 * tolerance:
                far.append(i)
        if not far:
            break
        kept = np.union1d(kept, far)
    return kept


def fcl_convex_points(points: np.ndarray) -> fcl.Convex:
    """FCL convex of a point cloud (P, 3) without faces: the convex hull of the points.

    FCL's GJK and EPA only evaluate the support function, which python-fcl's FCL computes by
    scanning the vertices; faces are needed by neither (tests/test_collision.py checks this
    against the qhull-faced hull, penetrating cases included). Points inside the hull are
    harmless. The points go in through this thread's staging buffer (`_StagingBuffer`).
    """
    points = np.asarray(points, dtype=float)
    if _staging_works() and points.ndim == 2 and points.shape[1] == 3:
        return fcl.Convex(_STAGING.rows_holding(points), 0, [])
    return fcl.Convex(np.ascontiguousarray(points), 0, [])


class _StagingBuffer(threading.local):
    """A per-thread (P, 3) buffer whose rows python-fcl reads without converting them.

    python-fcl's Convex copies its vertices one by one, each through `vertex.astype(float64)`
    and a typed memoryview: about 0.8 us a point, 17 % of planning time on the Panda's swept
    hulls. Here each vertex is a holder whose `astype` is a dict lookup returning a ready
    memoryview of one row of the buffer, so only the memoryview read remains (2.7x cheaper
    a hull). FCL copies the values, so the buffer is free for the next build at once; it is
    per thread because a build writes it. `_staging_works` checks the result once against
    python-fcl's own build and falls back to that if they ever differ."""

    def __init__(self):
        self.points = np.empty((0, 3))
        self.rows: list = []

    def reserve(self, n: int) -> None:
        """Room for hulls of n points without growing the buffer during a plan."""
        if n > len(self.rows):
            self.points = np.empty((max(n, 2 * len(self.rows), 256), 3))
            self.rows = [_RowHolder(memoryview(row)) for row in self.points]

    def rows_holding(self, points: np.ndarray) -> list:
        """Holders of the buffer's first len(points) rows, which now hold `points`."""
        n = len(points)
        self.reserve(n)
        self.points[:n] = points
        return self.rows[:n]


class _RowHolder:
    """One staged vertex: `astype(numpy.float64)` gives the memoryview of its buffer row."""

    __slots__ = ("astype",)

    def __init__(self, row: memoryview):
        self.astype = {np.float64: row}.get


_STAGING = _StagingBuffer()
_STAGING_OK: bool | None = None


def reserve_hull_staging(points: int) -> None:
    """Check the staged build (`_staging_works`) and make this thread's staging buffer hold
    hulls of `points` points, so that neither happens inside a plan (a world calls this for
    its bodies' swept hulls: about 5 ms on the Panda otherwise, in its first plan)."""
    if _staging_works():
        _STAGING.reserve(points)


def _staging_works() -> bool:
    """Whether python-fcl builds the same Convex from staged rows as from an array (checked
    once per process, on distances and nearest points to a few boxes)."""
    global _STAGING_OK
    if _STAGING_OK is None:
        points = np.random.default_rng(0).normal(size=(40, 3))
        request = fcl.DistanceRequest(enable_nearest_points=True, enable_signed_distance=True)
        try:
            built = (fcl.Convex(np.ascontiguousarray(points), 0, []), fcl.Convex(_STAGING.rows_holding(points), 0, []))
            _STAGING.points[:len(points)] = 0.0  # the staged build must not depend on the buffer after it
            answers = []
            for convex in built:
                for x in (-3.0, 0.5, 3.0):
                    result = fcl.DistanceResult()
                    d = fcl.distance(fcl.CollisionObject(convex, fcl.Transform()),
                                     fcl.CollisionObject(fcl.Box(0.2, 0.2, 0.2), fcl.Transform(np.array([x, 0.3, 0.0]))),
                                     request, result)
                    answers.append((d, *result.nearest_points[0]))
            _STAGING_OK = bool(np.array_equal(answers[:3], answers[3:]))
        except Exception:  # noqa: BLE001 - a python-fcl that reads vertices another way: its own build
            _STAGING_OK = False
    return _STAGING_OK


def fcl_convex(vertices: np.ndarray, triangles: np.ndarray) -> fcl.Convex:
    """FCL convex of a hull's vertices (V, 3) and triangles (F, 3).

    FCL needs the face connectivity (its support-point walk), not an outward order. The faces
    go in as a list: python-fcl copies them one element at a time, and numpy scalars are slow.
    """
    faces = np.empty((len(triangles), 4), dtype=np.int64)
    faces[:, 0] = 3
    faces[:, 1:] = triangles
    return fcl.Convex(np.ascontiguousarray(vertices, dtype=float), len(triangles), faces.ravel().tolist())


def _check_stl(path: Path) -> None:
    """SceneError unless `path` looks like a binary STL (84-byte header + 50 bytes a triangle)
    or an ASCII one (text starting with "solid")."""
    size = path.stat().st_size
    with open(path, "rb") as fh:
        head = fh.read(84)
    if len(head) == 84 and size == 84 + 50 * int.from_bytes(head[80:84], "little"):
        return
    if head.lstrip().lower().startswith(b"solid"):
        try:
            with open(path, encoding="ascii") as fh:
                fh.read(1 << 16)
            return
        except UnicodeDecodeError:
            pass
    raise SceneError("not a valid STL file (neither binary STL, whose size must be 84 + 50 x its triangle count, "
                     "nor ASCII STL starting with 'solid')", path=str(path))


def read_mesh_file(path: str | Path, scale=(1.0, 1.0, 1.0)):
    """The mesh file at `path` (.obj, .stl, .dae, ... as trimesh reads them) as a trimesh.Trimesh
    with its vertices scaled (m). Raises SceneError naming the file when it cannot be read."""
    import trimesh

    from .files import check_input_file

    path = check_input_file(path, "mesh")
    if path.suffix.lower() == ".stl":
        _check_stl(path)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            mesh = trimesh.load(str(path), force="mesh", process=True)
    except ImportError:  # trimesh reaches for an optional package only for files it cannot parse
        raise SceneError(f"not a readable {path.suffix or 'mesh'} file", path=str(path)) from None
    except Exception as exc:  # trimesh raises many kinds; report them as ours
        raise SceneError(f"cannot read mesh ({type(exc).__name__}: {' '.join(str(exc).split())})",
                         path=str(path)) from None
    vertices = np.asarray(getattr(mesh, "vertices", np.empty((0, 3))), dtype=float)
    if len(vertices) < 4:
        raise SceneError("mesh has fewer than four vertices", path=str(path))
    if len(vertices) > MAX_MESH_VERTICES:
        raise SceneError(f"mesh has {len(vertices)} vertices; at most {MAX_MESH_VERTICES} are read", path=str(path))
    with np.errstate(over="ignore", invalid="ignore"):
        vertices = vertices * np.asarray(scale, dtype=float)
    if not np.all(np.isfinite(vertices)):
        raise SceneError("mesh is not usable as a convex body: its scaled vertices are not finite", path=str(path))
    faces = np.asarray(getattr(mesh, "faces", np.empty((0, 3))), dtype=np.int64).reshape(-1, 3)
    return trimesh.Trimesh(vertices, faces, process=False)


def load_shipped_convex_mesh(path: str | Path, scale=(1.0, 1.0, 1.0)) -> ConvexMesh:
    """Convex hull of one of scopt's own prepared OBJ files (`scopt/robots/*/meshes`): their
    vertex lines read directly, the same vertices in the same order as trimesh gives them, so
    that loading a shipped robot does not import trimesh (0.7 s, most of a `scopt plan`'s
    start-up). Any other file, or one this reading cannot parse, goes to `load_convex_mesh`."""
    try:
        with open(path, encoding="ascii") as fh:
            vertices = np.array([[float(x) for x in line.split()[1:4]] for line in fh if line.startswith("v ")])
    except (OSError, UnicodeDecodeError, ValueError):
        return load_convex_mesh(path, scale)
    if vertices.ndim != 2 or vertices.shape[1] != 3 or len(vertices) < 4:
        return load_convex_mesh(path, scale)
    return _convex_mesh_of(vertices * np.asarray(scale, dtype=float), path)


def load_convex_mesh(path: str | Path, scale=(1.0, 1.0, 1.0)) -> ConvexMesh:
    """Convex hull of the mesh file at `path` (.obj, .stl, .dae, ... as trimesh reads them).

    Raises SceneError naming the file when it cannot be read or has no volume.
    """
    return _convex_mesh_of(read_mesh_file(path, scale).vertices, path)


def _convex_mesh_of(vertices: np.ndarray, path: str | Path) -> ConvexMesh:
    """The convex hull of a mesh file's (scaled) vertices; SceneError naming the file when it has no volume."""
    try:
        return ConvexMesh.from_points(vertices, source=str(path))
    except ValueError as exc:
        raise SceneError(f"mesh is not usable as a convex body: {exc}", path=str(path)) from None
