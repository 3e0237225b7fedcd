"""A simulated depth camera: point clouds of a scene's shapes by ray casting, for testing
planning against what a sensor would see.

Rays are intersected with each shape in closed form (box, sphere, cylinder) or with the
convex hull of its hull points (convex meshes exactly; capsules by their hull, a few
percent larger). All lengths are meters; a camera looks along its +z axis (optical frame:
x right, y down), placed by `DepthCamera.looking_at`.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from .errors import ModelError
from .geometry import Box, Cylinder, Sphere, hull_triangles


#: The field of view and resolution of an Intel RealSense D435 in its 848 x 480 depth mode
#: (87 degrees horizontal, 56.5 vertical with square pixels; the datasheet gives 87 x 58 +- 3
#: degrees), a depth camera common on robot cells: `DepthCamera.looking_at(p, t,
#: **REALSENSE_D435)`. Its range limits and noise are not modelled (the camera's defaults,
#: `simulate_scan(noise=)`).
REALSENSE_D435 = {"width": 848, "height": 480, "fov": float(np.radians(87.0))}


@dataclass(frozen=True)
class DepthCamera:
    """A pinhole depth camera: `pose` (4, 4) of its optical frame in the world (z forward,
    x right, y down), `width` x `height` pixels over a horizontal field of view `fov` (rad),
    returns between `min_range` and `max_range` (m)."""

    pose: np.ndarray
    width: int = 320
    height: int = 240
    fov: float = np.radians(60.0)
    min_range: float = 0.1
    max_range: float = 4.0

    @staticmethod
    def looking_at(position, target, up=(0.0, 0.0, 1.0), **kwargs) -> "DepthCamera":
        """A camera at `position` (3,) looking at `target` (3,), m, its image's up near `up`."""
        p, t = np.asarray(position, float), np.asarray(target, float)
        z = t - p
        if np.linalg.norm(z) < 1e-9:
            raise ModelError("a camera cannot look at its own position")
        z /= np.linalg.norm(z)
        x = np.cross(z, np.asarray(up, float))
        if np.linalg.norm(x) < 1e-9:  # looking straight along `up`
            x = np.cross(z, [1.0, 0.0, 0.0])
        x /= np.linalg.norm(x)
        T = np.eye(4)
        T[:3, :3] = np.column_stack([x, np.cross(z, x), z])
        T[:3, 3] = p
        return DepthCamera(T, **kwargs)

    def ray_directions(self) -> np.ndarray:
        """Unit directions (H W, 3) of the pixels' rays, world frame."""
        f = 0.5 * self.width / np.tan(0.5 * self.fov)
        u, v = np.meshgrid(np.arange(self.width) + 0.5 - 0.5 * self.width, np.arange(self.height) + 0.5 - 0.5 * self.height)
        d = np.stack([u.ravel() / f, v.ravel() / f, np.ones(u.size)], axis=1)
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        return d @ self.pose[:3, :3].T


def _slab(o, d, lo, hi):
    """Entry and exit ray parameters (R,) of rays o + t d (R, 3) through the box [lo, hi]."""
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / d
        t0, t1 = (lo - o) * inv, (hi - o) * inv
    t0 = np.where(np.isnan(t0), -np.inf, t0)
    t1 = np.where(np.isnan(t1), np.inf, t1)
    return np.minimum(t0, t1).max(axis=1), np.maximum(t0, t1).min(axis=1)


def _quadratic(a, b, c):
    """Roots t_in <= t_out of a t^2 + 2 b t + c = 0 (R,); (inf, -inf) where there are none."""
    disc = b * b - a * c
    ok = (disc >= 0) & (a > 1e-15)
    root = np.sqrt(np.where(ok, disc, 0.0))
    a_safe = np.where(ok, a, 1.0)
    return np.where(ok, (-b - root) / a_safe, np.inf), np.where(ok, (-b + root) / a_safe, -np.inf)


def ray_interval(shape, origins: np.ndarray, directions: np.ndarray):
    """Entry and exit parameters (R,) of unit rays (R, 3) in the shape's frame through the
    shape; entry > exit where a ray misses."""
    o, d = origins, directions
    if isinstance(shape, Box):
        h = np.asarray(shape.size) / 2
        return _slab(o, d, -h, h)
    if isinstance(shape, Sphere):
        return _quadratic(np.einsum("ij,ij->i", d, d), np.einsum("ij,ij->i", o, d),
                          np.einsum("ij,ij->i", o, o) - shape.radius ** 2)
    if isinstance(shape, Cylinder):
        h = shape.length / 2
        s0, s1 = _slab(o[:, 2:], d[:, 2:], np.array([-h]), np.array([h]))
        c0, c1 = _quadratic(d[:, 0] ** 2 + d[:, 1] ** 2, o[:, 0] * d[:, 0] + o[:, 1] * d[:, 1],
                            o[:, 0] ** 2 + o[:, 1] ** 2 - shape.radius ** 2)
        vertical = d[:, 0] ** 2 + d[:, 1] ** 2 <= 1e-15  # parallel to the axis: inside the circle or not
        in_circle = o[:, 0] ** 2 + o[:, 1] ** 2 <= shape.radius ** 2
        c0 = np.where(vertical, np.where(in_circle, -np.inf, np.inf), c0)
        c1 = np.where(vertical, np.where(in_circle, np.inf, -np.inf), c1)
        return np.maximum(s0, c0), np.minimum(s1, c1)
    planes = _hull_planes(shape)  # n.x + offset <= 0 inside
    a = d @ planes[:, :3].T  # (R, F)
    b = o @ planes[:, :3].T + planes[:, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -b / a
    enter = np.where(a < 0, t, -np.inf).max(axis=1)
    leave = np.where(a > 0, t, np.inf).min(axis=1)
    parallel_out = ((a == 0) & (b > 0)).any(axis=1)
    return np.where(parallel_out, np.inf, enter), leave


@functools.lru_cache(maxsize=256)
def _hull_planes(shape) -> np.ndarray:
    """Face planes (F, 4) of the convex hull of a shape's hull points: n.x + offset <= 0 inside."""
    return hull_triangles(np.asarray(shape.hull_points(), float))[2]


def ray_depths(origin: np.ndarray, directions: np.ndarray, placed_shapes) -> np.ndarray:
    """Distance (R,) along each unit ray from `origin` (3,) to the first shape it enters, m
    (inf: none); placed_shapes: (shape, pose (4, 4)) pairs."""
    depth = np.full(len(directions), np.inf)
    for shape, pose in placed_shapes:
        R, t = pose[:3, :3], pose[:3, 3]
        centre, radius = shape.bounding_sphere()
        c = R @ centre + t - origin  # rays that miss the bounding sphere miss the shape
        along = directions @ c
        near = np.nonzero((c @ c - along ** 2 <= radius ** 2) & (along > -radius))[0]
        if not len(near):
            continue
        o_local = np.broadcast_to((origin - t) @ R, (len(near), 3))
        enter, leave = ray_interval(shape, o_local, directions[near] @ R)
        hit = (enter <= leave) & (enter > 0) & (enter < depth[near])
        depth[near[hit]] = enter[hit]
    return depth


def shadow_points(points: np.ndarray, origin, depth: float, step: float = 0.005) -> np.ndarray:
    """Points (P K, 3) behind each point (P, 3), away from the sensor at `origin` (3,), every
    `step` (m) up to `depth` (m): the space a sensor cannot see behind a surface, which a
    TSDF's truncation band also counts as inside. The points themselves come first."""
    points = np.asarray(points, float).reshape(-1, 3)
    if not (np.isfinite(depth) and 0 <= depth <= 1.0) or not (np.isfinite(step) and step > 0):
        raise ModelError(f"shadow depth = {depth!r} and step = {step!r}: expected 0 to 1 m and a positive step")
    if depth == 0 or not len(points):
        return points
    ray = points - np.asarray(origin, float)
    ray /= np.maximum(np.linalg.norm(ray, axis=1, keepdims=True), 1e-12)
    offsets = np.arange(0.0, depth + 1e-12, step)
    offsets[-1] = depth
    return (points[None] + offsets[:, None, None] * ray[None]).reshape(-1, 3)


@dataclass(frozen=True)
class DepthScan:
    """What depth cameras returned, one row per pixel ray: `points` (P, 3), world, m, where
    each ray ended; `origins` (P, 3), the camera it came from; `returned` (P,) bool: True
    where the ray hit a surface within the camera's range, False where it returned nothing
    within `max_range` (its point is then the ray's end at `max_range`: free space up to
    there, as OctoMap's max-range insertion and a costmap's `inf_is_valid` count it).
    Pixels with a return nearer than `min_range` say nothing and are left out."""

    points: np.ndarray
    origins: np.ndarray
    returned: np.ndarray

    @property
    def hits(self) -> np.ndarray:
        """The points (H, 3), m, where a ray met a surface."""
        return self.points[self.returned]


def simulate_scan(placed_shapes, cameras, noise: float = 0.0, seed: int = 0) -> DepthScan:
    """Every pixel ray of depth `cameras` against the shapes ((shape, pose (4, 4)) pairs):
    where it met the first surface (its depth perturbed by Gaussian noise of standard
    deviation `noise`, m, from a generator seeded with `seed`) or, with no return within
    range, where it ends at the camera's `max_range` (`DepthScan`)."""
    if not (np.isfinite(noise) and 0 <= noise <= 0.1):
        raise ModelError(f"depth noise = {noise!r}: expected 0 to 0.1 m")
    rng = np.random.default_rng(seed)
    placed = [(s, np.asarray(T, float)) for s, T in placed_shapes]
    points, origins, returned = [np.zeros((0, 3))], [np.zeros((0, 3))], [np.zeros(0, bool)]
    for camera in cameras:
        origin = camera.pose[:3, 3]
        directions = camera.ray_directions()
        depth = ray_depths(origin, directions, placed)
        seen = (depth >= camera.min_range) & (depth <= camera.max_range)
        d = depth[seen]
        if noise > 0:
            d = d + rng.normal(0.0, noise, len(d))
        empty = depth > camera.max_range
        points += [origin + directions[seen] * d[:, None], origin + directions[empty] * camera.max_range]
        origins += [np.broadcast_to(origin, (int(seen.sum() + empty.sum()), 3))]
        returned += [np.ones(int(seen.sum()), bool), np.zeros(int(empty.sum()), bool)]
    return DepthScan(np.concatenate(points), np.concatenate(origins), np.concatenate(returned))


def simulate_cloud(placed_shapes, cameras, noise: float = 0.0, seed: int = 0, shadow: float = 0.0,
                   with_origins: bool = False):
    """Points (P, 3), world, m, that depth `cameras` see of the shapes ((shape, pose (4, 4))
    pairs): one point per pixel that hits a shape within the camera's range, its depth
    perturbed by Gaussian noise of standard deviation `noise` (m), from a generator seeded
    with `seed`; with `shadow` > 0 (m), also the points that far behind each hit along its
    ray (`shadow_points`). With `with_origins`, (points, origins (P, 3)): the position of
    the camera that saw each point. `simulate_scan` also gives the rays that returned
    nothing (for `unknown_points`)."""
    scan = simulate_scan(placed_shapes, cameras, noise, seed)
    out, origins = [], []
    hit_origins = scan.origins[scan.returned]
    first = np.sort(np.unique(hit_origins, axis=0, return_index=True)[1]) if len(hit_origins) else []
    for origin in hit_origins[first]:  # camera by camera, in the cameras' order
        mine = scan.returned & np.all(scan.origins == origin, axis=1)
        out.append(shadow_points(scan.points[mine], origin, shadow))
        origins.append(np.broadcast_to(origin, out[-1].shape))
    points = np.concatenate(out) if out else np.zeros((0, 3))
    if with_origins:
        return points, (np.concatenate(origins) if origins else np.zeros((0, 3)))
    return points


def thin_cloud(points: np.ndarray, spacing: float, return_index: bool = False):
    """One point (the first) of `points` (P, 3) per cell of side `spacing` (m): a cloud of
    even density, as a sensor driver's voxel filter gives. With `return_index`, also the
    rows kept."""
    cell = np.floor(np.asarray(points, float) / spacing).astype(np.int64)
    _, first = np.unique(cell, axis=0, return_index=True)
    kept = np.sort(first)
    return (points[kept], kept) if return_index else points[kept]


#: most grid cells `unseen_points` works on (a 2.5 m cube at 1 cm)
MAX_UNSEEN_CELLS = 16_000_000


def unseen_points(points, origins, resolution: float, depth: float, occupied=None) -> np.ndarray:
    """Centres (U, 3), m, of the grid cells (side `resolution`, the cloud's) that no sensor
    saw and that lie within `depth` (m) of a cell holding an obstacle point: the unobserved
    space next to what the sensors saw, which may hold more of the same object (the hidden
    part of a shelf board behind the board above it, the back of a box seen from the front).
    A planner that counts it as occupied adds these points to the cloud; `unknown_points`
    counts all unobserved space in a region instead.

    points (P, 3), world, m; origins (P, 3) or (3,): the sensor each point came from;
    occupied (P,) bool: which points are obstacles (default all; a robot's own points carve
    free space but occupy nothing). A cell is observed free when the segment from a point's
    sensor to the point crosses it (sampled every half cell, up to half a cell before the
    point), occupied when it holds an obstacle point, unknown otherwise; space no ray
    crossed counts as unknown. Unknown space farther than `depth` from every occupied cell
    (the robot's own shadow, say) is left free, as MoveIt's octomap leaves it."""
    from scipy.ndimage import distance_transform_edt

    p = np.asarray(points, float).reshape(-1, 3)
    o = np.broadcast_to(np.asarray(origins, float), p.shape)
    r = float(resolution)
    if not (np.isfinite(depth) and 0 <= depth <= 0.5) or not (np.isfinite(r) and r > 0):
        raise ModelError(f"unseen_points: depth = {depth!r} (0 to 0.5 m) and resolution = {resolution!r} (> 0)")
    occupied = np.ones(len(p), bool) if occupied is None else np.asarray(occupied, bool)
    if depth == 0 or not occupied.any():
        return np.zeros((0, 3))
    reach = int(np.ceil(depth / r))
    cells = np.floor(p[occupied] / r).astype(np.int64)
    base = cells.min(axis=0) - reach - 1
    shape = _grid_shape(base, cells.max(axis=0) + reach + 2 - base, r, "unseen_points")
    occ = np.zeros(shape, bool)
    occ[tuple((cells - base).T)] = True
    free = _observed_free(o, p, np.full(len(p), 0.5 * r), r, base, shape)
    unknown = ~free & ~occ
    near = distance_transform_edt(~occ) * r <= depth + 1e-9
    fill = np.argwhere(unknown & near)
    return (fill + base + 0.5) * r


def unknown_points(points, origins, resolution: float, bounds, occupied=None, returned=None,
                   see_through=None, depth: float | None = None, near: float = 0.0) -> np.ndarray:
    """Centres (U, 3), m, of the grid cells (side `resolution`) that meet `bounds` and that no
    sensor ray crossed and that hold no obstacle point: the unknown space of an occupancy
    map. A planner that treats unknown as occupied (this is what stops a plan from passing
    through the hidden back of an object) adds these points to the cloud; one that treats
    it as free (MoveIt's default) does not.

    points (P, 3), world, m: where each ray ended; origins (P, 3) or (3,): its sensor;
    bounds (2, 3): the lowest and highest corner of the region, m (the workspace, or the
    extent of what was seen: outside it nothing is claimed); occupied (P,) bool: which
    points are obstacles (default all; a robot's own points carve free space up to
    themselves but occupy nothing); returned (P,) bool: False for a ray that returned
    nothing (`DepthScan.returned`), which carves free space up to its end and occupies
    nothing; see_through (P,) bool: rays whose space behind their point also counts as
    observed free, to the region's edge (the robot's own shadow, if the caller decides it
    is free), except within `near` (m) of a cell holding an obstacle point (the
    `unseen_points` rule there); depth (m): only the unknown cells within `depth` behind an obstacle point
    along its ray (the hidden part of what was seen: a shadow band, as a TSDF's truncation
    band, less what other rays saw free); None: all of them. A ray carves the cells its
    segment crosses, sampled every half cell, up to half a cell before a returned point: a
    cell a ray only clips the corner of can stay unknown (the conservative side)."""
    p = np.asarray(points, float).reshape(-1, 3)
    o = np.broadcast_to(np.asarray(origins, float), p.shape)
    r = float(resolution)
    box = np.asarray(bounds, float)
    if not (np.isfinite(r) and r > 0):
        raise ModelError(f"unknown_points: resolution = {resolution!r}: expected > 0 m")
    if depth is not None and not (np.isfinite(depth) and 0 < depth <= 1.0):
        raise ModelError(f"unknown_points: depth = {depth!r}: expected 0 to 1 m, or None")
    if not (np.isfinite(near) and 0 <= near <= 0.5):
        raise ModelError(f"unknown_points: near = {near!r}: expected 0 to 0.5 m")
    if box.shape != (2, 3) or not np.all(np.isfinite(box)) or not np.all(box[1] > box[0]):
        raise ModelError(f"unknown_points: bounds must be (2, 3), lowest then highest corner in m, "
                         f"highest above lowest, got {np.array2string(box, precision=3)}")

    def mask(value, name, default):
        m = np.full(len(p), default) if value is None else np.asarray(value, bool).reshape(-1)
        if len(m) != len(p):
            raise ModelError(f"unknown_points: {name} has {len(m)} entries for {len(p)} points")
        return m

    occupied, returned = mask(occupied, "occupied", True), mask(returned, "returned", True)
    see_through = mask(see_through, "see_through", False)
    base = np.floor(box[0] / r + 1e-9).astype(np.int64)
    shape = _grid_shape(base, np.ceil(box[1] / r - 1e-9).astype(np.int64) - base, r, "unknown_points")
    stop = np.where(returned, 0.5 * r, 0.0)
    free = _observed_free(o, p, stop, r, base, shape)
    obstacle = occupied & returned
    cells = np.floor(p[obstacle] / r).astype(np.int64) - base
    cells = cells[np.all((cells >= 0) & (cells < shape), axis=1)]
    if see_through.any():  # on from the point to the region's edge
        far = p[see_through] + 4.0 * np.sqrt(3) * (shape.max() * r) * _unit(p[see_through] - o[see_through])
        behind = _observed_free(p[see_through], far, np.zeros(int(see_through.sum())), r, base, shape)
        if near > 0:
            from scipy.ndimage import distance_transform_edt

            occ = np.ones(shape, bool)
            occ[tuple(cells.T)] = False
            behind &= distance_transform_edt(occ) * r > near + 1e-9
        free |= behind
    unknown = ~free
    unknown[tuple(cells.T)] = False
    if depth is not None:  # the shadow bands behind the obstacle points
        p_o, o_o = p[obstacle], o[obstacle]
        unknown &= _observed_free(p_o, p_o + depth * _unit(p_o - o_o), np.zeros(len(p_o)), r, base, shape)
    return (np.argwhere(unknown) + base + 0.5) * r


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=1, keepdims=True), 1e-12)


def _grid_shape(base, shape, r: float, what: str) -> np.ndarray:
    """`shape` (3,) of a grid of cells of `r` m from cell `base`, checked against MAX_UNSEEN_CELLS."""
    shape = np.asarray(shape, np.int64)
    if np.prod(shape) > MAX_UNSEEN_CELLS:
        raise ModelError(f"{what}: the region spans {shape.tolist()} cells of {r:g} m; at most "
                         f"{MAX_UNSEEN_CELLS} (a coarser resolution, or crop the cloud)")
    return shape


def _observed_free(a: np.ndarray, b: np.ndarray, stop: np.ndarray, r: float, base, shape) -> np.ndarray:
    """The cells (a bool grid of `shape` from cell `base`, side `r` m) that the segments from
    a (R, 3) to b (R, 3), m, each shortened by `stop` (R,) m at b, cross: sampled every half
    cell along each segment's part inside the grid."""
    shape = np.asarray(shape, np.int64)
    free = np.zeros(int(np.prod(shape)), bool)
    # In cell units: the grid is [0, shape) along each axis.
    a = np.asarray(a, float) / r - base
    v = np.asarray(b, float) / r - base - a
    length = np.linalg.norm(v, axis=1)
    u = v / np.maximum(length, 1e-12)[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        t0, t1 = -a / u, (shape - a) / u
    t0, t1 = np.where(np.isnan(t0), -np.inf, t0), np.where(np.isnan(t1), np.inf, t1)
    enter = np.maximum(np.minimum(t0, t1).max(axis=1), 0.0)
    leave = np.minimum(np.maximum(t0, t1).min(axis=1), length - np.asarray(stop, float) / r)
    steps = np.maximum(0, np.ceil((leave - enter) / 0.5)).astype(np.int64)
    rays = np.nonzero(steps)[0]
    top = shape - 1
    stride = np.array([shape[1] * shape[2], shape[2], 1])
    chunk = np.cumsum(steps[rays]) // 2_000_000  # about 2 million samples at a time
    for c in np.unique(chunk):
        rows = rays[chunk == c]
        n = steps[rows]
        row = np.repeat(np.arange(len(rows)), n)
        k = np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)
        t = enter[rows][row] + 0.5 * k
        at = np.floor(a[rows][row] + t[:, None] * u[rows][row]).astype(np.int64)
        np.clip(at, 0, top, out=at)  # inside the grid but for rounding at its walls
        free[at @ stride] = True
    return free.reshape(shape)


def cameras_around(target, count: int = 3, distance: float = 1.6, elevation=0.8, facing=(0.0, 0.0, 0.0),
                   spread: float = np.radians(100.0), **kwargs) -> list:
    """`count` cameras on an arc around `target` (3,), m: each `distance` from it
    horizontally and `elevation` above, the arc (total angle `spread`, rad) centred on the
    direction from the target to `facing` (the robot's base, say), all looking at the
    target. `elevation` may also be one height per camera (m)."""
    target = np.asarray(target, float)
    heights = np.broadcast_to(np.asarray(elevation, float), (count,))
    toward = np.asarray(facing, float)[:2] - target[:2]
    centre = np.arctan2(toward[1], toward[0]) if np.linalg.norm(toward) > 1e-9 else np.pi
    angles = centre + (np.linspace(-spread / 2, spread / 2, count) if count > 1 else np.zeros(1))
    return [DepthCamera.looking_at(target + [distance * np.cos(a), distance * np.sin(a), h], target, **kwargs)
            for a, h in zip(angles, heights)]
