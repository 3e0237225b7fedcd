"""Point-cloud obstacles: a sensor's points, voxelized and merged into axis-aligned boxes.

A `PointCloud` becomes `Box` obstacles (`PointCloud.as_obstacles`) with real penetration
depth, witnesses and normals; a `CollisionWorld` queries them as one obstacle, the nearest
box per robot body (`scopt.cloud_collision`), discrete and swept, and the dense validation
certifies against every box. The boxes come from the occupied cells of a grid of
`resolution` (m): runs of cells along one axis, joined into slabs along a second and into
blocks along the third (`merge_cells`, the axis order with the fewest boxes). Each box
covers every point of its cells and lies inside their union: with `fit="cells"` (the
default) it is the whole cells, each occupied cell a solid cube of the resolution, as an
OctoMap treats it (conservative: the validation certifies against every occupied cell);
with `fit="points"` a box is the tight bounding box of those points, reaching to a cell's
wall wherever an occupied neighbour cell lies beyond it (so that the surface between two
cells' points stays covered), at least `MIN_THICKNESS` thick (for grasps closer to a sensed
object than a cell).

All lengths are meters; quaternions are (x, y, z, w), ROS order.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .collision import Obstacle
from .errors import ModelError
from .geometry import MAX_EXTENT, MAX_POSITION, Box, hull_triangles

#: m: thinnest side of a box fitted to its points (a flat patch of points has none)
MIN_THICKNESS = 0.001
#: most points one cloud may hold
MAX_POINTS = 5_000_000
#: finest and coarsest grid resolution, m
RESOLUTION_RANGE = (0.001, 1.0)
FITS = ("points", "cells")


def voxel_cells(points: np.ndarray, resolution: float) -> tuple[np.ndarray, np.ndarray]:
    """The occupied cells (K, 3) (integer indices: cell i spans [i r, (i + 1) r) along each
    axis) of points (P, 3), m, and each point's cell row (P,)."""
    index = np.floor(np.asarray(points, float) / resolution).astype(np.int64)
    return unique_rows(index)


def unique_rows(index: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """np.unique(index, axis=0, return_inverse=True) of integer rows (P, 3): the distinct rows,
    sorted, and each row's place among them. Packed into one int64 key per row where the span
    allows (numpy's row-wise unique sorts a void view, ~10x slower on a million points)."""
    index = np.asarray(index, dtype=np.int64).reshape(-1, 3)
    if not len(index):
        return np.zeros((0, 3), np.int64), np.zeros(0, np.int64)
    lo = index.min(axis=0)
    span = index.max(axis=0) - lo + 1
    if float(span[0]) * float(span[1]) * float(span[2]) >= 2.0 ** 62:
        return np.unique(index, axis=0, return_inverse=True)
    shifted = index - lo
    key = (shifted[:, 0] * span[1] + shifted[:, 1]) * span[2] + shifted[:, 2]  # x, then y, then z: row order
    keys, inverse = np.unique(key, return_inverse=True)
    rows = np.column_stack([keys // (span[1] * span[2]), (keys // span[2]) % span[1], keys % span[2]]) + lo
    return rows, inverse.reshape(-1)


def _join(lo: np.ndarray, hi: np.ndarray, axis: int) -> tuple[np.ndarray, np.ndarray]:
    """Boxes of cells (lo, hi exclusive, (B, 3) ints) joined along `axis` where two boxes have
    the same extent in the other axes and touch along `axis`."""
    others = [a for a in range(3) if a != axis]
    fields = (lo[:, others[0]], hi[:, others[0]], lo[:, others[1]], hi[:, others[1]], lo[:, axis])
    order = _lexicographic_order(fields) if len(lo) else np.zeros(0, np.int64)
    lo, hi = lo[order], hi[order]
    same = np.all(lo[1:, others] == lo[:-1, others], axis=1) & np.all(hi[1:, others] == hi[:-1, others], axis=1)
    starts = np.ones(len(lo), dtype=bool)
    starts[1:] = ~(same & (lo[1:, axis] == hi[:-1, axis]))
    first = np.nonzero(starts)[0]
    last = np.append(first[1:], len(lo)) - 1
    new_lo, new_hi = lo[first].copy(), hi[first].copy()
    new_hi[:, axis] = hi[last, axis]
    return new_lo, new_hi


def _lexicographic_order(fields) -> np.ndarray:
    """np.lexsort(fields[::-1]) (the first field most significant) of integer columns whose
    rows are distinct: one int64 key per row where the span allows (a sort of one key is
    several times cheaper than lexsort's five passes), else lexsort itself."""
    low = min(int(f.min()) for f in fields)
    span = max(int(f.max()) for f in fields) - low + 1
    if float(span) ** len(fields) >= 2.0 ** 62:
        return np.lexsort(fields[::-1])
    key = np.zeros(len(fields[0]), np.int64)
    for f in fields:
        key = key * span + (f - low)
    return np.argsort(key)


def merge_cells(cells: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned boxes covering exactly the occupied cells (K, 3), as (lo, hi) integer
    corners (B, 3) each, hi exclusive; the boxes do not overlap.

    Greedy: runs along one axis, then joined along the second and the third; of the three
    orders (x-y-z, y-z-x, z-x-y) the one with the fewest boxes is kept."""
    cells = np.asarray(cells, dtype=np.int64).reshape(-1, 3)
    if not len(cells):
        return np.zeros((0, 3), np.int64), np.zeros((0, 3), np.int64)
    best = None
    for order in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
        lo, hi = cells, cells + 1
        for axis in order:
            lo, hi = _join(lo, hi, axis)
        if best is None or len(lo) < len(best[0]):
            best = (lo, hi)
    return best


def cloud_boxes(points: np.ndarray, resolution: float, fit: str = "cells") -> np.ndarray:
    """Boxes (B, 2, 3), lowest and highest corner, m, covering every point (P, 3) of a cloud;
    each lies within the union of the occupied cells it was merged from (see the module)."""
    if fit not in FITS:
        raise ModelError(f"fit = {fit!r}: expected one of {', '.join(FITS)}")
    points = np.asarray(points, float).reshape(-1, 3)
    if not len(points):
        return np.zeros((0, 2, 3))
    cells, inverse = voxel_cells(points, resolution)
    lo, hi = merge_cells(cells)
    cell_lo, cell_hi = lo * resolution, hi * resolution
    if fit == "cells":
        return np.stack([cell_lo, cell_hi], axis=1)
    # Each cell's points' bounds, reaching to the cell's wall wherever an occupied neighbour
    # lies beyond it (the surface runs on between their points), then each box's cells' union.
    inverse = inverse.reshape(-1)
    cell_tight_lo = np.full((len(cells), 3), np.inf)
    cell_tight_hi = np.full((len(cells), 3), -np.inf)
    np.minimum.at(cell_tight_lo, inverse, points)
    np.maximum.at(cell_tight_hi, inverse, points)
    low_side, high_side = _occupied_sides(cells)
    cell_tight_lo = np.where(low_side, cells * resolution, cell_tight_lo)
    cell_tight_hi = np.where(high_side, (cells + 1) * resolution, cell_tight_hi)
    box = _box_of_cells(cells, lo, hi)
    tight_lo = np.full((len(lo), 3), np.inf)
    tight_hi = np.full((len(lo), 3), -np.inf)
    np.minimum.at(tight_lo, box, cell_tight_lo)
    np.maximum.at(tight_hi, box, cell_tight_hi)
    # At least MIN_THICKNESS thick, kept inside the box's cells.
    grow = np.maximum(0.0, MIN_THICKNESS - (tight_hi - tight_lo)) / 2
    tight_lo = np.maximum(tight_lo - grow, cell_lo)
    tight_hi = np.minimum(tight_hi + grow, cell_hi)
    short = tight_hi - tight_lo < MIN_THICKNESS  # against a cell wall: grow inward instead
    tight_hi = np.where(short & (tight_lo == cell_lo), np.minimum(tight_lo + MIN_THICKNESS, cell_hi), tight_hi)
    tight_lo = np.where(short & (tight_hi == cell_hi), np.maximum(tight_hi - MIN_THICKNESS, cell_lo), tight_lo)
    return np.stack([tight_lo, tight_hi], axis=1)


def _occupied_sides(cells: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each cell (K, 3) and axis, whether an occupied cell (of the 26 around it) lies on
    its low side and on its high side along that axis: two (K, 3) masks."""
    base = cells.min(axis=0) - 1
    span = cells.max(axis=0) - base + 2
    def key(c):
        c = c - base
        return (c[:, 0] * span[1] + c[:, 1]) * span[2] + c[:, 2]
    occupied = np.sort(key(cells))
    low = np.zeros(cells.shape, dtype=bool)
    high = np.zeros(cells.shape, dtype=bool)
    for offset in np.stack(np.meshgrid([-1, 0, 1], [-1, 0, 1], [-1, 0, 1], indexing="ij"), -1).reshape(-1, 3):
        if not offset.any():
            continue
        k = key(cells + offset)
        at = np.minimum(np.searchsorted(occupied, k), len(occupied) - 1)
        there = occupied[at] == k
        low |= there[:, None] & (offset < 0)
        high |= there[:, None] & (offset > 0)
    return low, high


def _box_of_cells(cells, lo, hi) -> np.ndarray:
    """For each cell (K, 3) the row of the box (lo, hi) that holds it."""
    sizes = np.prod(hi - lo, axis=1)
    box = np.repeat(np.arange(len(lo)), sizes)
    # Enumerate every box's cells (they are exactly the occupied cells, in some order).
    offsets = np.arange(int(sizes.sum())) - np.repeat(np.cumsum(sizes) - sizes, sizes)
    extent = (hi - lo)[box]
    ix = offsets % extent[:, 0]
    iy = (offsets // extent[:, 0]) % extent[:, 1]
    iz = offsets // (extent[:, 0] * extent[:, 1])
    enumerated = lo[box] + np.stack([ix, iy, iz], axis=1)
    # np.unique sorted the cells by x, then y, then z: sort the enumeration the same way.
    return box[np.lexsort(enumerated.T[::-1])]


def rigid_pose(pose, what: str) -> np.ndarray:
    """`pose` as a (4, 4) float rigid transform; ModelError naming `what` otherwise."""
    T = np.asarray(pose, dtype=float)
    R = T[:3, :3] if T.shape == (4, 4) else None
    if (R is None or not np.all(np.isfinite(T)) or not np.allclose(R.T @ R, np.eye(3), atol=1e-6)
            or not np.isclose(np.linalg.det(R), 1.0, atol=1e-6) or not np.allclose(T[3], (0, 0, 0, 1))):
        raise ModelError(f"{what} must be a finite rigid transform (4, 4) (a proper rotation, last row 0 0 0 1), "
                         f"got shape {T.shape}")
    return T


def _check_points(points, what: str) -> np.ndarray:
    p = np.asarray(points, dtype=float) if not isinstance(points, np.ndarray) else points.astype(float, copy=False)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ModelError(f"{what}: points must be an array (P, 3) of x, y, z in m, got shape {p.shape}")
    if len(p) > MAX_POINTS:
        raise ModelError(f"{what}: {len(p)} points; at most {MAX_POINTS} are taken")
    finite = np.all(np.isfinite(p), axis=1)
    if not finite.all():  # sensors report no-return pixels as nan: drop them, they are not obstacles
        p = p[finite]
    if len(p) and np.abs(p).max() > MAX_POSITION:
        raise ModelError(f"{what}: a point lies {np.abs(p).max():.4g} m from the origin; at most {MAX_POSITION:g} m "
                         "(points in mm need scaling to m)")
    return p


@dataclass(frozen=True, eq=False)
class PointCloud:
    """An obstacle seen as points: `points` (P, 3), m, in the world frame, or in a sensor's
    frame placed by `sensor_pose` (4, 4) (a camera-frame cloud); `resolution`: grid cell
    side, m; `fit`: "cells" (whole cells, the default) or "points" (boxes tight around the
    points).
    Non-finite points (no return) are dropped. Goes wherever an obstacle goes: a
    `CollisionWorld` expands it into its boxes, named "<name>/<k>"."""

    points: np.ndarray
    resolution: float = 0.01
    name: str = "cloud"
    sensor_pose: np.ndarray | None = None
    fit: str = "cells"
    #: m: default padding of `without_robot` (a scene's `self_filter_padding`)
    padding: float = 0.02
    _boxes: list = field(default_factory=list, repr=False)

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name:
            raise ModelError(f"a point cloud needs a non-empty name (a string), got {self.name!r}")
        r = float(self.resolution)
        if not RESOLUTION_RANGE[0] <= r <= RESOLUTION_RANGE[1]:
            raise ModelError(f"point cloud {self.name!r}: resolution = {self.resolution!r}: expected "
                             f"{RESOLUTION_RANGE[0]:g} to {RESOLUTION_RANGE[1]:g} m")
        if self.fit not in FITS:
            raise ModelError(f"point cloud {self.name!r}: fit = {self.fit!r}: expected one of {', '.join(FITS)}")
        p = _check_points(self.points, f"point cloud {self.name!r}")
        if self.sensor_pose is not None:
            T = rigid_pose(self.sensor_pose, f"point cloud {self.name!r}: sensor_pose")
            p = p @ T[:3, :3].T + T[:3, 3]
            object.__setattr__(self, "sensor_pose", None)
        object.__setattr__(self, "points", p)
        object.__setattr__(self, "resolution", r)

    def boxes(self) -> np.ndarray:
        """The merged boxes (B, 2, 3), lowest and highest corner, m (computed once)."""
        if not self._boxes:
            self._boxes.append(cloud_boxes(self.points, self.resolution, self.fit))
        return self._boxes[0]

    def as_obstacles(self) -> list:
        """The cloud as `Obstacle`s: one axis-aligned `Box` per merged box, "<name>/<k>"."""
        return boxes_to_obstacles(self.name, self.boxes())

    def without_robot(self, robot, positions, padding: float | None = None, links=None) -> "PointCloud":
        """The cloud less its points within `padding` (m, default `self.padding`) of the
        robot's collision bodies at joint positions (n,) (rad or m): the robot seen by its own
        camera, as MoveIt's self filter removes it. `links`: only these links' bodies."""
        padding = self.padding if padding is None else padding
        keep = ~robot_mask(robot, positions, self.points, padding, links)
        return PointCloud(self.points[keep], self.resolution, self.name, fit=self.fit, padding=self.padding)


def boxes_to_obstacles(name: str, boxes: np.ndarray, pose: np.ndarray | None = None) -> list:
    """Obstacles "<name>/<k>" of axis-aligned boxes (B, 2, 3), m, in a frame placed by `pose` (4, 4).

    The boxes are checked together (sizes, positions, the pose) and built without the
    per-obstacle checks, which cost more than the rest of a 15,000-box cloud's world."""
    T0 = np.eye(4) if pose is None else rigid_pose(pose, f"sensor obstacle {name!r}: pose")
    boxes = np.asarray(boxes, float).reshape(-1, 2, 3)
    size = boxes[:, 1] - boxes[:, 0]
    centre = (0.5 * (boxes[:, 0] + boxes[:, 1])) @ T0[:3, :3].T + T0[:3, 3]
    if len(boxes) and not (np.all(np.isfinite(size)) and np.all(size > 0) and size.max() <= MAX_EXTENT):
        raise ModelError(f"sensor obstacle {name!r}: box sides must be positive and at most {MAX_EXTENT:g} m")
    if len(boxes) and not (np.all(np.isfinite(centre)) and np.abs(centre).max() <= MAX_POSITION):
        raise ModelError(f"sensor obstacle {name!r}: a box lies beyond {MAX_POSITION:g} m from the origin")
    out = []
    for k, (side, c) in enumerate(zip(size.tolist(), centre.tolist())):
        T = T0.copy()
        T[:3, 3] = c
        box = object.__new__(Box)
        object.__setattr__(box, "size", tuple(side))
        obstacle = object.__new__(Obstacle)
        for attribute, value in (("name", f"{name}/{k}"), ("shape", box), ("pose", T)):
            object.__setattr__(obstacle, attribute, value)
        out.append(obstacle)
    return out


def robot_mask(robot, positions, points: np.ndarray, padding: float = 0.02, links=None) -> np.ndarray:
    """Mask (P,) of the points (P, 3), world, m, within `padding` (m) of a collision body of
    the robot at joint positions (n,): inside the convex hull of the body's hull points
    pushed out by `padding` along every face normal."""
    padding = float(padding)
    if not (np.isfinite(padding) and 0 <= padding <= 1.0):
        raise ModelError(f"self-filter padding = {padding!r}: expected 0 to 1 m")
    q = np.asarray(positions, float).reshape(1, -1)
    frames = robot.kinematics(q).frames[0]
    points = np.asarray(points, float).reshape(-1, 3)
    hit = np.zeros(len(points), dtype=bool)
    for body in robot.collision_bodies:
        if links is not None and body.link not in links:
            continue
        T = frames[body.link_index] @ body.origin
        hull = np.asarray(body.shape.hull_points(), float)
        world = hull @ T[:3, :3].T + T[:3, 3]
        lo, hi = world.min(axis=0) - padding, world.max(axis=0) + padding
        near = np.nonzero(np.all((points >= lo) & (points <= hi), axis=1) & ~hit)[0]
        if not len(near):
            continue
        planes = hull_triangles(world)[2]  # (F, 4): n.x + offset <= 0 inside
        inside = (points[near] @ planes[:, :3].T + planes[:, 3]).max(axis=1) <= padding
        hit[near[inside]] = True
    return hit
