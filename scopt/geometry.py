"""Collision shapes, rigid poses and their conversion to FCL objects.

All lengths are meters. Quaternions are (x, y, z, w), ROS order.
Every shape is centred in its own frame the way FCL expects it (boxes, cylinders and
capsules centred on the origin, cylinder and capsule axes along z).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import fcl
import numpy as np

from .errors import SceneError

# --------------------------------------------------------------------------- poses


def quaternion_to_matrix(quaternion_xyzw) -> np.ndarray:
    """Rotation matrix (3, 3) of a unit quaternion given as (x, y, z, w), ROS order."""
    x, y, z, w = np.asarray(quaternion_xyzw, dtype=float)
    norm = np.sqrt(x * x + y * y + z * z + w * w)
    if not np.isfinite(norm) or norm < 1e-9:
        raise ValueError("quaternion (x, y, z, w) must be finite and non-zero")
    x, y, z, w = x / norm, y / norm, z / norm, w / norm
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


def _circle_polygon(radius: float, sides: int = 16) -> np.ndarray:
    """Vertices (sides, 2) of a regular polygon circumscribing a circle of `radius`."""
    angles = np.linspace(0.0, 2 * np.pi, sides, endpoint=False)
    r_out = radius / np.cos(np.pi / sides)
    return r_out * np.stack([np.cos(angles), np.sin(angles)], axis=1)


@dataclass(frozen=True)
class Box:
    """Box with full side lengths `size` = (x, y, z), m, centred on its frame."""

    size: tuple

    def __post_init__(self):
        size = tuple(float(s) for s in self.size)
        if len(size) != 3 or not all(np.isfinite(s) and s > 0 for s in size):
            raise ValueError(f"box size must be three positive lengths (m), got {self.size}")
        object.__setattr__(self, "size", size)

    def to_fcl(self):
        return fcl.Box(*self.size)

    def local_bounds(self) -> np.ndarray:
        h = np.array(self.size) / 2
        return np.stack([-h, h])

    def hull_points(self) -> np.ndarray:
        h = np.array(self.size) / 2
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
        return signs * h


@dataclass(frozen=True)
class Sphere:
    """Sphere of `radius`, m, centred on its frame."""

    radius: float

    def __post_init__(self):
        r = float(self.radius)
        if not (np.isfinite(r) and r > 0):
            raise ValueError(f"sphere radius must be a positive length (m), got {self.radius}")
        object.__setattr__(self, "radius", r)

    def to_fcl(self):
        return fcl.Sphere(self.radius)

    def local_bounds(self) -> np.ndarray:
        r = self.radius
        return np.array([[-r, -r, -r], [r, r, r]])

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


@dataclass(frozen=True)
class Cylinder:
    """Cylinder of `radius` and `length` (m) along its z axis, centred on its frame."""

    radius: float
    length: float

    def __post_init__(self):
        r, h = float(self.radius), float(self.length)
        if not (np.isfinite(r) and r > 0 and np.isfinite(h) and h > 0):
            raise ValueError(f"cylinder radius and length must be positive (m), got {self.radius}, {self.length}")
        object.__setattr__(self, "radius", r)
        object.__setattr__(self, "length", h)

    def to_fcl(self):
        return fcl.Cylinder(self.radius, self.length)

    def local_bounds(self) -> np.ndarray:
        r, h = self.radius, self.length / 2
        return np.array([[-r, -r, -h], [r, r, h]])

    def hull_points(self) -> np.ndarray:
        ring = _circle_polygon(self.radius)
        h = self.length / 2
        return np.vstack([np.column_stack([ring, np.full(len(ring), z)]) for z in (-h, h)])


@dataclass(frozen=True)
class Capsule:
    """Capsule: a cylinder of `radius` and `length` (m, between cap centres) along z, plus caps."""

    radius: float
    length: float

    def __post_init__(self):
        r, h = float(self.radius), float(self.length)
        if not (np.isfinite(r) and r > 0 and np.isfinite(h) and h >= 0):
            raise ValueError(f"capsule radius must be positive and length non-negative (m), got {self.radius}, {self.length}")
        object.__setattr__(self, "radius", r)
        object.__setattr__(self, "length", h)

    def to_fcl(self):
        return fcl.Capsule(self.radius, self.length)

    def local_bounds(self) -> np.ndarray:
        r, h = self.radius, self.length / 2 + self.radius
        return np.array([[-r, -r, -h], [r, r, h]])

    def hull_points(self) -> np.ndarray:
        cap = Sphere(self.radius).hull_points()
        h = self.length / 2
        return np.vstack([cap + [0, 0, -h], cap + [0, 0, h]])


@dataclass(frozen=True, eq=False)
class ConvexMesh:
    """Convex polytope given by its vertices (V, 3), m, and outward triangles (F, 3).

    Built with `ConvexMesh.from_points`, which takes the convex hull, so the faces are
    always those of a convex body and FCL can return penetration depths.
    """

    vertices: np.ndarray
    faces: np.ndarray
    source: str = ""

    @staticmethod
    def from_points(points, source: str = "") -> "ConvexMesh":
        """Convex hull of `points` (P, 3), m."""
        pts = np.asarray(points, dtype=float).reshape(-1, 3)
        if len(pts) < 4 or not np.all(np.isfinite(pts)):
            raise ValueError("a convex mesh needs at least four finite points")
        used, faces, _ = hull_triangles(pts)
        verts = pts[used]
        # Orient every triangle outward (qhull does not promise an order).
        centre = verts.mean(axis=0)
        a, b, c = verts[faces[:, 0]], verts[faces[:, 1]], verts[faces[:, 2]]
        normal = np.cross(b - a, c - a)
        flip = np.einsum("ij,ij->i", normal, a - centre) < 0
        faces[flip] = faces[flip][:, ::-1]
        return ConvexMesh(verts, faces, source)

    def to_fcl(self):
        return fcl_convex(self.vertices, self.faces)

    def local_bounds(self) -> np.ndarray:
        return np.stack([self.vertices.min(axis=0), self.vertices.max(axis=0)])

    def hull_points(self) -> np.ndarray:
        return self.vertices


Shape = Box | Sphere | Cylinder | Capsule | ConvexMesh


def hull_triangles(points: np.ndarray) -> tuple:
    """Convex hull of points (P, 3): the indices of its vertices in `points` (V,), its
    triangles (F, 3) as indices into those vertices, and their planes (F, 4), outward
    normal and offset. Raises ValueError when the points span no volume."""
    from scipy.spatial import ConvexHull, QhullError

    try:
        hull = ConvexHull(points, qhull_options="Qt")  # triangulated facets; twice as fast as the default
    except QhullError as exc:
        raise ValueError(f"points do not span a volume ({str(exc).splitlines()[0]})") from None
    used = np.sort(hull.vertices)
    remap = np.empty(len(points), dtype=np.int64)
    remap[used] = np.arange(len(used))
    return used, remap[hull.simplices], hull.equations


def fcl_convex_points(points: np.ndarray) -> fcl.Convex:
    """FCL convex of a point cloud (P, 3) without faces: the convex hull of the points.

    FCL's GJK and EPA only evaluate the support function, which python-fcl's FCL computes by
    scanning the vertices; faces are needed by neither (tests/test_collision.py checks this
    against the qhull-faced hull, penetrating cases included). Points inside the hull are
    harmless.
    """
    return fcl.Convex(np.ascontiguousarray(points, dtype=float), 0, [])


def fcl_convex(vertices: np.ndarray, triangles: np.ndarray) -> fcl.Convex:
    """FCL convex of a hull's vertices (V, 3) and triangles (F, 3).

    FCL needs the face connectivity (its support-point walk), not an outward order. The faces
    go in as a list: python-fcl copies them one element at a time, and numpy scalars are slow.
    """
    faces = np.empty((len(triangles), 4), dtype=np.int64)
    faces[:, 0] = 3
    faces[:, 1:] = triangles
    return fcl.Convex(np.ascontiguousarray(vertices, dtype=float), len(triangles), faces.ravel().tolist())


def load_convex_mesh(path: str | Path, scale=(1.0, 1.0, 1.0)) -> ConvexMesh:
    """Convex hull of the mesh file at `path` (.obj, .stl, .dae, ... as trimesh reads them).

    Raises SceneError naming the file when it cannot be read or has no volume.
    """
    import trimesh

    path = Path(path)
    if not path.is_file():
        raise SceneError("mesh file not found", path=str(path))
    try:
        mesh = trimesh.load(str(path), force="mesh", process=True)
    except Exception as exc:  # trimesh raises many kinds; report them as ours
        raise SceneError(f"cannot read mesh ({type(exc).__name__}: {exc})", path=str(path)) from None
    vertices = np.asarray(getattr(mesh, "vertices", np.empty((0, 3))), dtype=float)
    if len(vertices) < 4:
        raise SceneError("mesh has fewer than four vertices", path=str(path))
    vertices = vertices * np.asarray(scale, dtype=float)
    try:
        return ConvexMesh.from_points(vertices, source=str(path))
    except ValueError as exc:
        raise SceneError(f"mesh is not usable as a convex body: {exc}", path=str(path)) from None


def shape_bounding_sphere(shape: Shape) -> tuple[np.ndarray, float]:
    """Centre (3,) and radius (m) of a sphere around `shape`, in the shape's frame."""
    pts = shape.hull_points()
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre = (lo + hi) / 2
    if isinstance(shape, Sphere):
        return np.zeros(3), shape.radius
    if isinstance(shape, Capsule):
        return np.zeros(3), shape.length / 2 + shape.radius
    if isinstance(shape, Cylinder):
        return np.zeros(3), float(np.hypot(shape.radius, shape.length / 2))
    return centre, float(np.max(np.linalg.norm(pts - centre, axis=1)))


def fcl_transform(T: np.ndarray) -> fcl.Transform:
    """FCL transform of a homogeneous matrix (4, 4)."""
    return fcl.Transform(np.ascontiguousarray(T[:3, :3]), np.ascontiguousarray(T[:3, 3]))
