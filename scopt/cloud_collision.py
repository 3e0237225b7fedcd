"""Distance queries against sensor obstacles (point clouds, octrees): one nearest box per
robot body and sensor obstacle.

A point cloud is thousands of merged boxes (`scopt.point_cloud`). Treated as that many
independent obstacles, a body near a sensed surface meets dozens of them, each an exact FCL
call and a row of the QP, and every query pays for dense (states x bodies x obstacles)
prefilter arrays (the previous design: 19x the primitives' planning time). Here a sensor
obstacle is one obstacle, as a primitive is: for each configuration (or swept segment) and
body the query reports the one box nearest to the body. The distance to a union of boxes is
the smallest of the boxes' distances (when apart; inside, the deepest box's penetration),
so that row is the distance to the cloud, with FCL's witnesses and normal as its gradient
wherever the nearest box stays the same (tests/test_cloud_collision.py checks it against
every box and by finite differences).

The nearest box is found by branch and bound, per (configuration, body, cloud):

1. candidates: the boxes within the query distance of the body's bounding sphere, past the
   clearance grid (`_Group.clearance`, a lower bound on the distance to every box per point)
   and then through blocks of clusters, the clusters (`CLUSTER_CELL` cells of the box
   centres) and their subclusters (`SUBCLUSTER_CELL` cells);
2. bounds without FCL: below, the separation of the body's 26-DOP (the extent of its hull
   vertices along 13 fixed axes, one matrix product per body and pose) from the box; above,
   the distance to the box of the body point attaining that extent;
3. exact FCL calls: first the candidate of least upper bound, then, lowest lower bound
   first, every candidate whose bound is below the best distance d found less
   `nearest_tolerance(d, exact_at)` (0.1 mm at the distance `exact_at` the caller names,
   its safety margin where the QP's hinge acts, and a tenth of the distance from it more:
   looser for the look-ahead rows and deep penetrations), and every one not above
   zero while d is positive, so that the sign is always exact: the dense validation's
   certificate rests on it. A key is beyond the query distance once no bound is below the
   distance whose answer could reach it within that tolerance. Each separated answer that
   improves a key raises its other candidates' lower bounds by the plane through its body
   witness (`_Planes`): the body lies beyond it, so the boxes behind it are no nearer.

A swept segment works the same way on the convex hull of the body at both ends, whose 26-DOP
is the union of the two ends' DOPs, with two more bounds from the discrete rows at the ends
(the hull lies within the body's motion of either end; the contact normals there are
separating axes) and two shortcuts: an end's nearest box whose discrete answer is also the
hull's (`CloudQueries._from_end`) needs no hull, and a hull goes to FCL as the certified
subset of its points near the box (`CloudQueries._swept_exact`): building FCL's convex costs
~7 us a point, the distance far less.

Queries without sensor obstacles never come here; the primitive obstacles of a world with
clouds go through an ordinary `CollisionWorld` of their own (`CloudQueries.base`), so the
two kinds of obstacle share nothing but the result. All lengths are meters.
"""

from __future__ import annotations

import math

import numpy as np

from .collision import (
    _SWEPT_CERTIFICATE,
    CollisionWorld,
    ContactSet,
    _carried,
    _confirmed_distance,
    _normals,
    _rows_to_set,
    _sphere_to_primitive,
    _SweptHull,
)
from .errors import ModelError
from .geometry import Sphere

#: m: a nearest-box answer d is within NEAREST_TOLERANCE + NEAREST_RELATIVE |d - exact_at|
#: of the true smallest signed distance over the boxes (`nearest_tolerance`; never below it;
#: the sign always exact): exact at the distance the caller names (the optimizer's safety
#: margin, where its hinge acts), looser for the rows that only look ahead and for deep
#: penetrations (a depth to a tenth: measured to the 0.1 mm, a body deep in a surface of many
#: boxes took 5.4 FCL calls a row)
NEAREST_TOLERANCE = 1e-4
NEAREST_RELATIVE = 0.1


def nearest_tolerance(d, exact_at: float = 0.0):
    """How far (m) a nearest-box answer d (m, scalar or array) may lie above the true smallest
    distance: 0.1 mm at `exact_at` (m) and a tenth of the distance from it more. Centred on
    0, a row at a 1 cm margin would be known to 1.1 mm only: the merit of two nearby
    trajectories then differs by that noise times the penalty, and the SQP rejects good
    steps near a feasible optimum whose gain is smaller."""
    return NEAREST_TOLERANCE + NEAREST_RELATIVE * np.abs(d - exact_at)


def nearest_reach(limit: float, exact_at: float = 0.0) -> float:
    """The smallest true distance x (m) whose answer could reach a positive query distance
    `limit` within the tolerance: x + nearest_tolerance(x, exact_at) = limit. A key with
    every bound at or above it is beyond the query. Not above zero: the limit itself."""
    if limit <= 0:
        return limit
    if limit >= exact_at + NEAREST_TOLERANCE:
        return (limit - NEAREST_TOLERANCE + NEAREST_RELATIVE * exact_at) / (1.0 + NEAREST_RELATIVE)
    return (limit - NEAREST_TOLERANCE - NEAREST_RELATIVE * exact_at) / (1.0 - NEAREST_RELATIVE)
#: m: side of the cells whose boxes (by centre) form one cluster of the prefilter
CLUSTER_CELL = 0.15
#: m: side of the cells that split each cluster into the prefilter's second level
SUBCLUSTER_CELL = 0.05
#: clusters per side of the cells that group them above the first level (SUPER_CLUSTER x CLUSTER_CELL)
SUPER_CLUSTER = 3
#: m: a swept hull's FCL object holds its points within this of its nearest point to a box
SUBSET_BAND = 0.03
#: hulls of at most this many points go to FCL whole
SUBSET_MIN = 40
#: m: smallest cell of a cloud's clearance grid (`_Group.clearance`), which holds at most
#: CLEARANCE_CELLS cells (coarser cells for larger clouds)
CLEARANCE_CELL = 0.02
CLEARANCE_CELLS = 1_000_000
#: m: how far a convex body may reach past the plane through its FCL witness, normal to the
#: witness pair (GJK's tolerance, and more): subtracted from `_search`'s plane bounds
PLANE_SLACK = 1e-5


def _dop_axes() -> np.ndarray:
    """The 13 unit axes of a 26-DOP: coordinate axes, face and body diagonals."""
    a = np.array([(1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 1, 0), (1, -1, 0), (1, 0, 1), (1, 0, -1),
                  (0, 1, 1), (0, 1, -1), (1, 1, 1), (1, 1, -1), (1, -1, 1), (1, -1, -1)], float)
    return a / np.linalg.norm(a, axis=1, keepdims=True)


_AXES = _dop_axes()
_ABS_AXES = np.abs(_AXES)


class _Group:
    """One sensor obstacle's boxes: outer obstacle indices (K,), the frame in which they are
    axis-aligned (rotation R: local = R^T world), their local corners lo, hi (K, 3), the
    clusters of the prefilter and which bodies are checked against which box."""

    def __init__(self, world, g: int):
        idx = np.nonzero(world._obs_group == g)[0]
        R = world._obs_pose[idx, :3, :3]
        if not np.allclose(R, R[0], atol=1e-9):
            raise ModelError(f"sensor obstacle {world._group_names[g]!r}: its boxes must share one frame")
        self.name = world._group_names[g]
        self.index = idx
        self.R = np.ascontiguousarray(R[0])
        centre = world._obs_pose[idx, :3, 3] @ self.R
        self.lo = centre + world._obs_bounds[idx, 0]
        self.hi = centre + world._obs_bounds[idx, 1]
        self.centre = 0.5 * (self.lo + self.hi)
        self.half = 0.5 * (self.hi - self.lo)
        # The boxes' extent along the DOP axes (K, 13): centre . a -+ half . |a|.
        along = self.centre @ _AXES.T
        spread = self.half @ _ABS_AXES.T
        self.low, self.high = along - spread, along + spread
        key = np.floor(self.centre / CLUSTER_CELL).astype(np.int64)
        cluster_keys, cluster = np.unique(key, axis=0, return_inverse=True)
        cluster = cluster.reshape(-1)
        self.members = np.argsort(cluster, kind="stable")
        counts = np.bincount(cluster)
        self.starts = np.concatenate([[0], np.cumsum(counts)])
        self.cluster_lo = np.minimum.reduceat(self.lo[self.members], self.starts[:-1], axis=0)
        self.cluster_hi = np.maximum.reduceat(self.hi[self.members], self.starts[:-1], axis=0)
        self.all_lo, self.all_hi = self.lo.min(axis=0), self.hi.max(axis=0)
        self._clearance_grid()
        # coordinate-major copies: numpy's loops are slow on a last axis of 3
        self.lo_t, self.hi_t = np.ascontiguousarray(self.lo.T), np.ascontiguousarray(self.hi.T)
        self.cluster_lo_t, self.cluster_hi_t = np.ascontiguousarray(self.cluster_lo.T), np.ascontiguousarray(self.cluster_hi.T)
        # Above the clusters: their SUPER_CLUSTER^3 blocks, the clusters of block g being
        # super_members[super_starts[g]:super_starts[g + 1]].
        _, block = np.unique(np.floor_divide(cluster_keys, SUPER_CLUSTER), axis=0, return_inverse=True)
        block = block.reshape(-1)
        self.super_members = np.argsort(block, kind="stable")
        self.super_starts = np.concatenate([[0], np.cumsum(np.bincount(block))])
        self.super_lo_t = np.ascontiguousarray(
            np.minimum.reduceat(self.cluster_lo[self.super_members], self.super_starts[:-1], axis=0).T)
        self.super_hi_t = np.ascontiguousarray(
            np.maximum.reduceat(self.cluster_hi[self.super_members], self.super_starts[:-1], axis=0).T)
        # The second level: each cluster's boxes by SUBCLUSTER_CELL cells, the subclusters of
        # cluster c being sub_first[c]:sub_first[c + 1], their boxes sub_members[sub_starts[f]:sub_starts[f + 1]].
        self.cluster_of = cluster
        fine = np.floor(self.centre / SUBCLUSTER_CELL).astype(np.int64)
        _, sub = np.unique(np.column_stack([cluster, fine]), axis=0, return_inverse=True)  # sorted by cluster first
        sub = sub.reshape(-1)
        self.sub_members = np.argsort(sub, kind="stable")
        self.sub_starts = np.concatenate([[0], np.cumsum(np.bincount(sub))])
        sub_cluster = cluster[self.sub_members[self.sub_starts[:-1]]]
        self.sub_first = np.searchsorted(sub_cluster, np.arange(len(counts) + 1))
        self.sub_lo_t = np.ascontiguousarray(np.minimum.reduceat(self.lo[self.sub_members], self.sub_starts[:-1], axis=0).T)
        self.sub_hi_t = np.ascontiguousarray(np.maximum.reduceat(self.hi[self.sub_members], self.sub_starts[:-1], axis=0).T)
        #: (B, K) whether body b is checked against box k (a moving link, no allowed pair)
        self.checked = world._pair_id[:, idx] >= 0 if len(world._pair_id) else np.zeros((0, len(idx)), bool)
        self.bodies = np.nonzero(self.checked.any(axis=1))[0]
        #: the same for the static pairs (links no planning joint moves: `static_distances`)
        self.static_checked = np.zeros_like(self.checked)
        static = world.static_world_pairs[world._obs_group[world.static_world_pairs[:, 1]] == g]
        self.static_checked[static[:, 0], np.searchsorted(idx, static[:, 1])] = True
        self.static_bodies = np.nonzero(self.static_checked.any(axis=1))[0]

    def _clearance_grid(self):
        """A coarse grid over the boxes' extent whose cells hold a lower bound (m) on the distance
        from any point of the cell to any box: `clearance`."""
        from scipy.ndimage import distance_transform_edt

        extent = self.all_hi - self.all_lo
        cell = max(CLEARANCE_CELL, float(np.cbrt(np.prod(extent + CLEARANCE_CELL) / CLEARANCE_CELLS)))
        shape = np.maximum(np.ceil(extent / cell).astype(np.int64), 1)
        occupied = np.zeros(shape, bool)
        first = np.clip(np.floor((self.lo - self.all_lo) / cell).astype(np.int64), 0, shape - 1)
        last = np.clip(np.ceil((self.hi - self.all_lo) / cell).astype(np.int64), first + 1, shape)
        for (a, b, c), (d, e, f) in zip(first.tolist(), last.tolist()):
            occupied[a:d, b:e, c:f] = True
        # A point x in cell i and a box point y in (occupied) cell j: |x - y| >= |c_i - c_j| - sqrt(3) cell.
        self.grid_cell, self.grid_shape = cell, shape
        self.grid_bound = ((distance_transform_edt(~occupied) - np.sqrt(3.0)) * cell - 1e-6).astype(np.float32)

    def clearance(self, points) -> np.ndarray:
        """Lower bounds (Q,) on the distance (m) from points (Q, 3), local frame, to the
        nearest box: from the clearance grid (-inf outside it)."""
        cell = np.floor((points - self.all_lo) / self.grid_cell).astype(np.int64)
        inside = np.all((cell >= 0) & (cell < self.grid_shape), axis=1)
        out = np.full(len(points), -np.inf)
        c = cell[inside]
        out[inside] = self.grid_bound[c[:, 0], c[:, 1], c[:, 2]]
        return out

    def candidates(self, centres, radius, limit):
        """Boxes that may lie within `limit` (m) of balls (centres (Q, 3) local, radii (Q,)):
        (query row (C,), box (C,), lower bound on the ball-box distance (C,))."""
        reach2 = (radius + limit) ** 2
        out = np.maximum(self.all_lo - centres, 0.0) + np.maximum(centres - self.all_hi, 0.0)
        near = np.nonzero(np.einsum("qi,qi->q", out, out) < reach2)[0]  # the whole cloud's box first
        near = near[self.clearance(centres[near]) < radius[near] + limit]  # then the clearance grid
        if not len(near):
            return np.zeros(0, int), np.zeros(0, int), np.zeros(0)
        gap2 = np.zeros((len(near), len(self.super_starts) - 1))  # (Q', blocks), axis by axis (numpy is slow on a last axis of 3)
        for a in range(3):
            c = centres[near, a][:, None]
            out = np.maximum(self.super_lo_t[a] - c, 0.0)
            out += np.maximum(c - self.super_hi_t[a], 0.0)
            out *= out
            gap2 += out
        q, g = np.nonzero(gap2 < reach2[near, None])
        if not len(q):
            return np.zeros(0, int), np.zeros(0, int), np.zeros(0)
        q, j = _expand(near[q], self.super_starts[g], self.super_starts[g + 1])  # the blocks' clusters
        cl = self.super_members[j]
        keep = self._gap2(centres, q, cl, self.cluster_lo_t, self.cluster_hi_t) < reach2[q]
        q, cl = q[keep], cl[keep]
        if not len(q):
            return np.zeros(0, int), np.zeros(0, int), np.zeros(0)
        q, f = _expand(q, self.sub_first[cl], self.sub_first[cl + 1])  # the clusters' subclusters
        keep = self._gap2(centres, q, f, self.sub_lo_t, self.sub_hi_t) < reach2[q]
        q, f = q[keep], f[keep]
        q, j = _expand(q, self.sub_starts[f], self.sub_starts[f + 1])
        k = self.sub_members[j]
        gap2 = self._gap2(centres, q, k, self.lo_t, self.hi_t)
        keep = gap2 < reach2[q]
        q, k, gap2 = q[keep], k[keep], gap2[keep]
        # In the one-level order (query, cluster, box), so that ties are met as they always were.
        # q is non-decreasing already: timsort merges the runs.
        order = np.argsort((q * len(self.cluster_lo) + self.cluster_of[k]) * len(self.lo) + k, kind="stable")
        q, k = q[order], k[order]
        return q, k, np.sqrt(gap2[order]) - radius[q]

    @staticmethod
    def _gap2(centres, q, k, lo_t, hi_t) -> np.ndarray:
        """Squared distances (C,) from points centres[q] to the boxes k of corners lo_t, hi_t
        (3, K), axis by axis."""
        gap2 = np.zeros(len(k))
        for a in range(3):
            c = centres[q, a]
            out = np.maximum(lo_t[a][k] - c, 0.0)
            out += np.maximum(c - hi_t[a][k], 0.0)
            gap2 += out * out
        return gap2


class CloudQueries:
    """The queries of a `CollisionWorld` that holds sensor obstacles: its primitives through an
    ordinary `CollisionWorld` (`base`), its sensor obstacles one nearest box per body each.
    Results index the outer world's obstacles (every box of every cloud)."""

    def __init__(self, world):

        self.world = world
        self.prim = np.nonzero(world._obs_group < 0)[0]  # base obstacle -> world obstacle
        self.to_base = np.full(len(world.obstacles), -1, dtype=int)
        self.to_base[self.prim] = np.arange(len(self.prim))
        links, self_collision, allowed = world._settings
        self.base = CollisionWorld(world.robot, [world.obstacles[i] for i in self.prim], links=links,
                                   self_collision=self_collision, allowed_pairs=allowed)
        self.groups = [_Group(world, g) for g in range(len(world._group_names))]
        bodies = world.robot.collision_bodies
        self.sphere = np.array([isinstance(b.shape, Sphere) for b in bodies], bool)
        self.nearest_calls = 0  # exact calls made by the cloud queries (also counted in world.exact_calls)
        # The points that attain a body's DOP extents, every body's in one table: a polytope's
        # hull vertices (its frame), a sphere's -r a and +r a for the 13 axes a (the cloud's).
        blocks = [np.concatenate([-b.shape.radius * _AXES, b.shape.radius * _AXES]) if sphere else model
                  for b, model, sphere in zip(bodies, world._hull_models, self.sphere)]
        self._extreme_first = np.cumsum([0] + [len(x) for x in blocks])[:-1]
        self._extreme_points = np.concatenate(blocks) if blocks else np.zeros((0, 3))
        self._dop_cache = (None, None)

    # ----------------------------------------------------------------- helpers

    def _from_base(self, c):
        """A base ContactSet with its obstacles renumbered to the world's."""
        world_rows = c.obstacle >= 0
        if world_rows.any():
            c.obstacle = c.obstacle.copy()
            c.obstacle[world_rows] = self.prim[c.obstacle[world_rows]]
        return c

    def _to_base(self, c):
        """The rows of a world ContactSet that the base world knows (self pairs, primitives),
        renumbered to the base's obstacles."""
        world_rows = c.obstacle >= 0
        keep = ~world_rows
        keep[world_rows] = self.to_base[c.obstacle[world_rows]] >= 0
        out = c.select(keep)
        world_rows = out.obstacle >= 0
        out.obstacle[world_rows] = self.to_base[out.obstacle[world_rows]]
        return out

    def forget(self) -> None:
        """Empty the base world's memory and this cloud's pose cache (`CollisionWorld.forget`)."""
        self.base.forget()
        self._dop_cache = (None, None)

    def _base_call(self, method, *args, **kwargs):
        before = self.base.exact_calls
        out = getattr(self.base, method)(*args, **kwargs)
        self.world.exact_calls += self.base.exact_calls - before
        return self._from_base(out)

    def _dop(self, grp, poses, m, b):
        """The 26-DOP of body b[i] at waypoint m[i] in the group's frame: (low, high) (I, 13),
        and `_Extremes`: which body points attain them. Computed only for the (waypoint,
        body) pairs asked for (those with candidate boxes), and kept for the next query of the
        same poses (the swept query follows the discrete one)."""
        key = (id(grp), poses.shape, poses.tobytes())
        if self._dop_cache[0] != key:
            M, B = poses.shape[:2]
            self._dop_cache = (key, (np.zeros((M, B), bool), np.zeros((M, B, 13)), np.zeros((M, B, 13)),
                                     np.zeros((M, B, 13), np.int64), np.zeros((M, B, 13), np.int64),
                                     np.zeros((M, B, 3, 3)), np.zeros((M, B, 3))))
        done, low, high, i_low, i_high, rotation, translation = self._dop_cache[1]
        missing = ~done[m, b]
        if missing.any():
            B = poses.shape[1]
            pair = np.unique(m[missing] * B + b[missing])
            pm, pb = pair // B, pair % B
            for body in np.unique(pb).tolist():
                rows = pm[pb == body]
                (low[rows, body], high[rows, body], i_low[rows, body], i_high[rows, body], rotation[rows, body],
                 translation[rows, body]) = self._body_dop(grp, poses[rows, body], body)
            done[pm, pb] = True
        rows = np.broadcast_to(np.arange(len(m))[:, None], (len(m), 13))
        return low[m, b], high[m, b], _Extremes(i_low[m, b], i_high[m, b], rows, rows, rotation[m, b],
                                                translation[m, b], self._extreme_points)

    def _body_dop(self, grp, T, body):
        """(low, high) (I, 13) of one body at poses T (I, 4, 4) along the group's DOP axes, the
        rows of `_extreme_points` attaining them (I, 13) each, and the map of those points to
        the cloud's frame (rotation (I, 3, 3), translation (I, 3)). The points are made only
        for the candidates that need them (`_separation`): most pairs never do."""
        W = self.world
        A = _AXES @ grp.R.T  # (13, 3): the axes in the world frame, as rows
        first = self._extreme_first[body]
        if self.sphere[body]:  # its extreme points along the axes: the centre -+ r a, cloud frame
            c = T[:, :3, :3] @ W.robot.collision_bodies[body].sphere_center + T[:, :3, 3]
            r = W.robot.collision_bodies[body].shape.radius
            along = c @ A.T
            rows = np.broadcast_to(first + np.arange(13), along.shape)
            return (along - r, along + r, rows, rows + 13, np.broadcast_to(np.eye(3), (len(T), 3, 3)),
                    c @ grp.R)
        offset = T[:, :3, 3] @ A.T  # (I, 13)
        V = W._hull_models[body]
        h = (A @ T[:, :3, :3]) @ V.T  # (I, 13, V): the axes in the body's frame, against its vertices
        i_low, i_high = h.argmin(axis=2), h.argmax(axis=2)
        to_local = np.einsum("ji,mjk->mik", grp.R, T[:, :3, :3])  # R_g^T R_body
        return h.min(axis=2) + offset, h.max(axis=2) + offset, i_low + first, i_high + first, to_local, T[:, :3, 3] @ grp.R

    @staticmethod
    def _box_gap(low, high, grp, k, u) -> np.ndarray:
        """Lower bounds (C,) on the distance between convex body u[i] of DOP (low, high) (U, 13)
        and box k[i]: the gap between the body's bounding box in the cloud's frame (the DOP's
        first three axes) and the box. The DOP's own bound (`_separation`) is never lower, so
        a candidate this bound puts beyond the query distance needs no DOP test."""
        above = low[u, :3] - grp.high[k, :3]
        np.maximum(above, grp.low[k, :3] - high[u, :3], out=above)
        return above.max(axis=1)

    @staticmethod
    def _separation(low, high, at, grp, k, u):
        """Bounds (C,) on the signed distance between convex body u[i] of DOP (low, high)
        (U, 13), attained at the body points `at` (`_Extremes`), and box k[i]. Lower: the
        largest gap along the axes (negative: the smallest overlap). Upper: the distance to
        the box of the body point attaining that axis's extent (the body holds it), or minus
        its depth inside."""
        above, below = low[u] - grp.high[k], grp.low[k] - high[u]  # (C, 13): body above / below the box
        j_above, j_below = above.argmax(axis=1), below.argmax(axis=1)
        r = np.arange(len(k))
        a, b = above[r, j_above], below[r, j_below]
        point = at.point(u, np.where(a >= b, j_above, j_below), a >= b)  # (C, 3)
        lo, hi = grp.lo[k], grp.hi[k]
        out = np.maximum(lo - point, 0.0) + np.maximum(point - hi, 0.0)
        outside = np.sqrt(np.einsum("ci,ci->c", out, out))
        depth = np.minimum(point - lo, hi - point).min(axis=1)
        return np.maximum(a, b), np.where(outside > 0, outside, -np.maximum(depth, 0.0))

    @staticmethod
    def _plane_bounds(grp, k) -> _Planes:
        """`_search`'s plane bounds for candidate boxes k (C,) of a group (`_Planes`)."""
        return _Planes(grp.centre[k], grp.half[k], grp.R)

    @staticmethod
    def _search(key, bound, exact, first=None, limit=np.inf, plane=None, exact_at=0.0):
        """Branch and bound over candidates grouped by `key` (C,) with lower bounds `bound`
        (C,) on their distances: `exact(i)` -> (distance, ...) of candidate i. Per key, the
        candidates are measured lowest bound first while a bound is below the best distance d
        found less `nearest_tolerance(d, exact_at)`, or not above zero while d is
        positive (so that the sign is exact), or, while d is not below `limit` (the query
        distance), below the distance `nearest_reach(limit, exact_at)`
        whose answer could reach the limit (so that every key nearer than that is reported:
        one left out is within the tolerance of the limit); candidates marked
        `first` (C,) bool go before the others of their key. Returns {key: (distance, i, result)}, each key's nearest.

        `plane` (`_Planes` of the candidates): lower bounds on the candidates' distances from
        the plane through a separated answer's body witness pa normal to pb -> pa (the convex
        body lies beyond it); each separated answer that improves a key raises its remaining
        candidates' bounds by it, and a candidate whose own bound no longer qualifies is
        passed over. Boxes on the far side of that plane (the rest of a sensed surface
        behind the nearest box) need no FCL call."""
        if not len(key):
            return {}
        priority = first
        order = np.lexsort((bound, key) if priority is None else (bound, ~priority, key))
        key, bound = key[order], bound[order]
        starts = np.nonzero(np.r_[True, key[1:] != key[:-1]])[0]
        ends = np.r_[starts[1:], len(key)]
        # The least bound of each key's remaining candidates: the bounds themselves, sorted,
        # but where some go first the suffix minimum.
        rest = bound.copy()
        if priority is not None:
            for a in np.unique(np.searchsorted(starts, np.nonzero(priority[order])[0], side="right") - 1).tolist():
                j0, j1 = starts[a], ends[a]
                rest[j0:j1] = np.minimum.accumulate(bound[j0:j1][::-1])[::-1]
        # A key is beyond a positive limit once no bound is below the nearest distance whose
        # answer, within the tolerance, could reach the limit.
        reach = nearest_reach(limit, exact_at)
        if plane is not None:
            plane = plane.sorted(order)
        ptr = starts.copy()
        best = np.full(len(starts), np.inf)
        found: dict = {}
        active = np.arange(len(starts))
        while len(active):
            active = active[ptr[active] < ends[active]]
            lb, b = rest[ptr[active]], best[active]
            with np.errstate(invalid="ignore"):  # inf - inf before a key's first call
                below = lb < np.where(np.isinf(b), np.inf, b - nearest_tolerance(b, exact_at))
            active = active[below | ((b > 0) & (lb <= 0)) | ((b >= limit) & (lb < reach))]
            for a in active.tolist():
                j = int(ptr[a])
                d = best[a]
                if plane is not None and d < np.inf:  # the candidate's own bound, raised by a plane
                    lb = bound[j]  # (nearest_tolerance written out: once per candidate)
                    if not (lb < d - NEAREST_TOLERANCE - NEAREST_RELATIVE * abs(d - exact_at) or (d > 0 and lb <= 0)
                            or (d >= limit and lb < reach)):
                        continue
                i = int(order[j])
                result = exact(i)
                if result[0] < d:
                    best[a] = result[0]
                    found[int(key[j])] = (result[0], i, result)
                    j1 = ends[a]
                    if plane is not None and result[0] > 0 and j + 1 < j1 and result[1] is not None:
                        raised = bound[j + 1:j1]  # a view: raised in place
                        np.maximum(raised, plane.between(j + 1, j1, result[1], result[2]), out=raised)
                        rest[j + 1:j1] = np.minimum.accumulate(raised[::-1])[::-1]
            ptr[active] += 1
        return found

    # ----------------------------------------------------------------- discrete

    def distances(self, frames, query_distance, world, self_collision, self_query_distance=None,
                  path_positions=None, confirm_below=0.0, exact_at=0.0, state_minimum=False):
        """`CollisionWorld.distances_from_frames` of the outer world."""

        base = self._base_call("distances_from_frames", frames, query_distance, world, self_collision,
                               self_query_distance, path_positions, confirm_below, state_minimum=state_minimum)
        if not world or not self.groups:
            return base
        cloud = self._nearest(self.world.body_poses(frames), query_distance, confirm_below=confirm_below,
                              exact_at=exact_at, state_minimum=state_minimum)
        return ContactSet.concatenate([base, cloud])

    def static_distances(self, poses, query_distance) -> dict:
        """{pair name: distance} of the static bodies (posed by `poses` (B, 4, 4)) within
        `query_distance` of a sensor obstacle: its nearest box each."""
        c = self._nearest(poses[None], query_distance, static=True)
        W, found = self.world, {}
        for b, o, d in zip(c.body.tolist(), c.obstacle.tolist(), c.distance.tolist()):
            name = f"{W.robot.collision_bodies[b].link} - {W.obstacles[o].name} (static)"
            found[name] = min(found.get(name, np.inf), d)
        return found

    def _nearest(self, poses, query_distance, static=False, confirm_below=0.0, exact_at=0.0, state_minimum=False):
        """The nearest box of each cloud to each checked body (with `static`, each static
        body) at each waypoint, within `query_distance`: a ContactSet, each answer within
        `nearest_tolerance(d, exact_at)`. GJK answers between 0 and `confirm_below` (m) are
        measured again in the other order, the smaller kept
        (`CollisionWorld.distances_from_frames`). With `state_minimum`, only each waypoint's
        nearest (body, box) of each cloud, to the same tolerance and with the sign as exact: a
        body's candidates are then measured only while their bounds are below the waypoint's
        best answer, not the body's own (no witness-plane bounds: a plane bounds its own body's
        boxes only)."""

        W = self.world
        centres = W._sphere_centres(poses)  # (M, B, 3)
        rot = np.ascontiguousarray(poses[..., :3, :3])
        trans = np.ascontiguousarray(poses[..., :3, 3])
        M, B = poses.shape[:2]
        rows = []
        for grp in self.groups:
            checked, checked_bodies = (grp.static_checked, grp.static_bodies) if static else (grp.checked, grp.bodies)
            if not len(checked_bodies):
                continue
            mb = np.stack(np.meshgrid(np.arange(M), checked_bodies, indexing="ij"), -1).reshape(-1, 2)
            local = centres[mb[:, 0], mb[:, 1]] @ grp.R
            q, k, sphere_gap = grp.candidates(local, W._body_radius[mb[:, 1]], query_distance)
            m, b = mb[q, 0], mb[q, 1]
            ok = checked[b, k]
            m, b, k, sphere_gap = m[ok], b[ok], k[ok], sphere_gap[ok]
            if not len(m):
                continue
            # The DOP once per (waypoint, body) with candidates; its bounding box first.
            keys, u = np.unique(m * B + b, return_inverse=True)
            u = u.reshape(-1)
            low, high, at = self._dop(grp, poses, keys // B, keys % B)
            bound = np.maximum(sphere_gap, self._box_gap(low, high, grp, k, u))
            near = bound < query_distance
            m, b, k, bound, u = m[near], b[near], k[near], bound[near], u[near]
            separation, upper = self._separation(low, high, at, grp, k, u)
            bound = np.maximum(bound, separation)
            keep = bound < query_distance
            m, b, k, bound, upper = m[keep], b[keep], k[keep], bound[keep], upper[keep]
            key = m if state_minimum else m * B + b
            o = grp.index[k]
            fits = W._fits_inside(centres[m, b], W._body_radius[b], o)
            posed = {}

            def exact(i, m=m, b=b, o=o, fits=fits, posed=posed):
                mi, bi, oi = int(m[i]), int(b[i]), int(o[i])
                W.exact_calls += 1
                self.nearest_calls += 1
                if W._analytic[bi, oi]:
                    return _sphere_to_primitive(centres[mi, bi], W._body_radius[bi], W.obstacles[oi].shape, W._obs_pose[oi])
                if fits[i]:
                    inside = W._engulfed(centres[mi, bi], W._body_radius[bi], oi)
                    if inside is not None:
                        return inside
                obj = W._body_fcl[bi]
                if posed.get(bi) != mi:
                    W.backend.set_pose(obj, rot[mi, bi], trans[mi, bi])
                    posed[bi] = mi
                d, pa, pb, calls = _confirmed_distance(W.backend.distance, obj, W._obs_fcl[oi], confirm_below)
                W.exact_calls += calls - 1
                return d, np.array(pa), np.array(pb), None

            plane = None if state_minimum else self._plane_bounds(grp, k)
            for d, i, (_, pa, pb, n) in self._search(key, bound, exact, _least(key, upper), query_distance,
                                                     plane, exact_at).values():
                if d < query_distance:
                    rows.append((int(m[i]), int(b[i]), int(o[i]), d, pa, pb, n,
                                 centres[m[i], b[i]] - W._obs_pose[o[i], :3, 3]))
        if not rows:
            return ContactSet.empty(False)
        mm, bb, oo, d, pa, pb, nn, fb = zip(*rows)
        d, pa, pb = np.array(d, float), np.array(pa, float), np.array(pb, float)
        n = _normals(d, pa, pb, np.array(fb, float))
        for i, ni in enumerate(nn):
            if ni is not None:
                n[i] = ni
        return ContactSet(np.array(mm), np.array(bb), np.full(len(d), -1), np.array(oo), d, pa, pb, n,
                          np.ones(len(d)), pa.copy(), False)

    # ----------------------------------------------------------------- swept

    def swept(self, frames, query_distance, discrete=None, midpoints=None, exact_at=0.0):
        """`CollisionWorld.swept_distances_from_frames` of the outer world."""
        base_discrete = None if discrete is None else (self._to_base(discrete[0]), discrete[1])
        base_mid = None if midpoints is None else (midpoints[0], self._to_base(midpoints[1]), midpoints[2])
        base = self._base_call("swept_distances_from_frames", frames, query_distance, base_discrete, base_mid)
        poses = self.world.body_poses(frames)
        if poses.shape[0] < 2 or not self.groups:
            return base
        cloud = self._nearest_swept(poses, query_distance, discrete, exact_at)
        return ContactSet.concatenate([base, cloud], swept=True)

    def _nearest_swept(self, poses, query_distance, discrete, exact_at=0.0):
        """The nearest box of each cloud to each checked body's swept hull on each
        segment, within `query_distance`: a swept ContactSet, each answer within
        `nearest_tolerance(d, exact_at)`."""

        W = self.world
        centres = W._sphere_centres(poses)
        M, B = poses.shape[:2]
        S = M - 1
        moved = np.abs(poses[1:] - poses[:-1]).max(axis=(2, 3)) >= 1e-12  # (S, B)
        motion = W._hull_motion(poses[:-1], poses[1:])  # (S, B)
        rows = []
        hulls: dict = {}
        for g, grp in enumerate(self.groups):
            if not len(grp.bodies):
                continue
            sb = np.stack(np.meshgrid(np.arange(S), grp.bodies, indexing="ij"), -1).reshape(-1, 2)
            s, b = sb[:, 0], sb[:, 1]
            keep = moved[s, b]
            lower = np.full(len(s), -np.inf)
            normals: dict = {}  # (waypoint, body) -> the discrete row's normal
            at_end: dict = {}  # (waypoint, body, obstacle) -> the discrete row
            if discrete is not None:  # the hull lies within the body's motion of the body at either end
                contacts, used_query = discrete
                mine = contacts.obstacle >= 0
                mine[mine] = W._obs_group[contacts.obstacle[mine]] == g
                near = np.full((M, B), used_query)
                cm, cb, co = contacts.config[mine], contacts.body[mine], contacts.obstacle[mine]
                np.minimum.at(near, (cm, cb), contacts.distance[mine])
                for row, key, n, obstacle in zip(np.nonzero(mine)[0].tolist(), zip(cm.tolist(), cb.tolist()),
                                                 contacts.normal[mine], co.tolist()):
                    normals[key] = n
                    at_end[key[0], key[1], obstacle] = row
                lower = np.maximum(near[s, b], near[s + 1, b]) - motion[s, b] - W._hull_excess[b]
                keep &= lower < query_distance
            s, b, lower = s[keep], b[keep], lower[keep]
            if not len(s):
                continue
            mid = 0.5 * (centres[s, b] + centres[s + 1, b])
            radius = W._body_radius[b] + 0.5 * np.linalg.norm(centres[s + 1, b] - centres[s, b], axis=1)
            q, k, sphere_gap = grp.candidates(mid @ grp.R, radius, query_distance)
            s, b, lower = s[q], b[q], lower[q]
            ok = grp.checked[b, k]
            s, b, k, sphere_gap, lower = s[ok], b[ok], k[ok], sphere_gap[ok], lower[ok]
            if not len(s):
                continue
            # The hull's DOP once per (segment, body): the union of its ends'; its bounding box first.
            keys, u = np.unique(s * B + b, return_inverse=True)
            u = u.reshape(-1)
            ks, kb = keys // B, keys % B
            low0, high0, at0 = self._dop(grp, poses, ks, kb)
            low1, high1, at1 = self._dop(grp, poses, ks + 1, kb)
            h_low, h_high = np.minimum(low0, low1), np.maximum(high0, high1)
            bound = np.maximum(np.maximum(sphere_gap, lower), self._box_gap(h_low, h_high, grp, k, u))
            near = bound < query_distance
            s, b, k, bound, u = s[near], b[near], k[near], bound[near], u[near]
            separation, upper = self._separation(h_low, h_high, _Extremes.either(at0, at1, low0 <= low1, high0 >= high1),
                                                 grp, k, u)
            bound = np.maximum(bound, separation)
            keep = bound < query_distance
            s, b, k, bound, upper = s[keep], b[keep], k[keep], bound[keep], upper[keep]
            if normals and len(s):  # a separating axis along the body's contact normals at the ends
                bound = np.maximum(bound, self._normal_separation(grp, poses, s, b, k, normals))
                keep = bound < query_distance
                s, b, k, bound, upper = s[keep], b[keep], k[keep], bound[keep], upper[keep]
            key = s * B + b
            o = grp.index[k]
            # A candidate that is an end's nearest box goes first: its discrete answer may be
            # the hull's (`_from_end`), and then no hull is built for the others either when
            # their bounds are no lower.
            ends_of = None
            if at_end:  # each candidate's discrete rows at the segment's ends, -1 for none: (C, 2)
                O = len(W.obstacles)
                row_keys = np.array([(m_ * B + b_) * O + o_ for m_, b_, o_ in at_end], dtype=np.int64)
                row_of = np.array(list(at_end.values()))
                ends_of = np.stack([_lookup(row_keys, row_of, ((s + end).astype(np.int64) * B + b) * O + o)
                                    for end in (0, 1)], axis=1)
            first = _least(key, upper)  # and each key's candidate of least upper bound
            if ends_of is not None:
                first |= (ends_of >= 0).any(axis=1)

            def exact(i, s=s, b=b, o=o, k=k, ends_of=ends_of, grp=grp):
                si, bi, oi = int(s[i]), int(b[i]), int(o[i])
                if ends_of is not None and (ends_of[i] >= 0).any():
                    found = self._from_end(poses, si, bi, [int(e) if e >= 0 else None for e in ends_of[i]], discrete[0])
                    if found is not None:
                        return found
                return self._swept_exact(grp, hulls, poses, si, bi, oi, int(k[i]), centres)

            plane = self._plane_bounds(grp, k)
            for d, i, (_, pa, pb, n, split) in self._search(key, bound, exact, first, query_distance, plane,
                                                            exact_at).values():
                if d >= query_distance:
                    continue
                alpha, w0, w1 = split()
                rows.append((int(s[i]), int(b[i]), -1, int(o[i]), d, w0, pb, n, alpha, w1))
        if not rows:
            return ContactSet.empty(True)
        return _rows_to_set(rows, swept=True)

    def _normal_separation(self, grp, poses, s, b, k, normals) -> np.ndarray:
        """Lower bounds (C,) on the distance of the swept hull of body b[i] over segment s[i]
        to box k[i]: its gap along the body's contact normals with the cloud at the segment's
        ends (-inf without any)."""
        W = self.world
        B = poses.shape[1]
        uniq, first, inverse = np.unique(s * B + b, return_index=True, return_inverse=True)
        n = np.full((len(uniq), 2, 3), np.nan)  # each key's normals at the segment's two ends
        for u, i in enumerate(first.tolist()):
            for end in (0, 1):
                found = normals.get((int(s[i]) + end, int(b[i])))
                if found is not None:
                    n[u, end] = found
        has = ~np.isnan(n[..., 0])  # (U, 2)
        if not has.any():
            return np.full(len(s), -np.inf)
        n0 = np.where(has[..., None], n, 0.0)
        lowest = np.full((len(uniq), 2), -np.inf)  # the hull's lowest point along each normal
        us, ub = s[first], b[first]
        for body in np.unique(ub).tolist():
            rows = np.nonzero(ub == body)[0]
            T = np.stack([poses[us[rows], body], poses[us[rows] + 1, body]], axis=1)  # (U, 2 poses, 4, 4)
            along_t = np.einsum("ugi,upi->upg", n0[rows], T[..., :3, 3])  # (U, poses, normals)
            if self.sphere[body]:
                c = np.einsum("upij,j->upi", T[..., :3, :3], W.robot.collision_bodies[body].sphere_center) + T[..., :3, 3]
                low = np.einsum("ugi,upi->upg", n0[rows], c) - W.robot.collision_bodies[body].shape.radius
            else:
                local = np.einsum("upji,ugj->upgi", T[..., :3, :3], n0[rows])  # the normals in the body frame
                low = (local @ W._hull_models[body].T).min(axis=3) + along_t
            lowest[rows] = low.min(axis=1)
        nl = n0 @ grp.R  # (U, 2, 3) in the cloud's frame
        u = inverse.reshape(-1)
        support = np.einsum("ci,cgi->cg", grp.centre[k], nl[u]) + np.einsum("ci,cgi->cg", grp.half[k], np.abs(nl[u]))
        gap = np.where(has[u], lowest[u] - support, -np.inf)
        return gap.max(axis=1)

    def _from_end(self, poses, s, b, rows, contacts):
        """The swept answer of body b over segment s against a box from that box's discrete
        row at one end (rows: [row at s or None, row at s + 1 or None] of `contacts`), when
        it is also the hull's: no point of the body at the other end reaches further along
        -n than the body at that end (the subset test of `CollisionWorld._contact_certificates`,
        the body at one end being a subset of the hull). Needs a body whose shape is the hull of
        its points (a polytope; a sphere, whose hull is the capsule). Else None."""
        W = self.world
        body = W.robot.collision_bodies[b]
        if not (self.sphere[b] or body.shape.hull_is_shape):
            return None
        T = (poses[s, b], poses[s + 1, b])
        for side in sorted((side for side in (0, 1) if rows[side] is not None), key=lambda e: contacts.distance[rows[e]]):
            i = rows[side]
            n = contacts.normal[i]
            if self.sphere[b]:
                heights = [n @ (t[:3, :3] @ body.sphere_center + t[:3, 3]) for t in T]
                ok = heights[1 - side] >= heights[side] - _SWEPT_CERTIFICATE
            else:
                V = W._hull_models[b]
                heights = [(V @ (t[:3, :3].T @ n)).min() + n @ t[:3, 3] for t in T]
                ok = heights[1 - side] >= heights[side] - _SWEPT_CERTIFICATE
            if not ok:
                continue
            pa = contacts.point[i]
            there = _carried(pa, T[side], T[1 - side])
            w0, w1 = (pa, there) if side == 0 else (there, pa)
            alpha = 1.0 - side
            return contacts.distance[i], pa, contacts.other_point[i], n, lambda a=alpha, u=w0, v=w1: (a, u, v)
        return None

    def _swept_exact(self, grp, hulls, poses, s, b, o, k, centres):
        """FCL distance (d, pa, pb, normal, hull) of body b's hull over segment s to box o
        (cloud box k), on a certified subset of the hull's points where one serves.

        The subset holds the hull points within `SUBSET_BAND` of the nearest point to the box
        the hull is first asked about (FCL's convex costs 2-7 us per point to build, its
        distance far less), and serves that box only: for the hull's other boxes its
        certificate mostly failed, two FCL calls for one (90 of 106 calls per query on
        box_panda). Its answer
        (d, n) is the whole hull's when no point of the hull reaches further along -n than
        the subset does (the same support value): for separated bodies the plane through the
        witness then supports both, and for penetrating ones EPA's depth along n is attained
        by both. Otherwise the whole hull answers."""
        W = self.world
        entry = hulls.get((s, b))
        if entry is None:
            hull = _SweptHull.build(W.robot.collision_bodies[b], W._swept_model(b), poses[s, b], poses[s + 1, b])
            entry = hulls[s, b] = [hull, None, None, k]  # hull, subset mask, subset FCL object, its box
        hull = entry[0]
        if hull is None:  # a sphere turning about its centre: its discrete rows say it all
            return np.inf, None, None, None, None
        fallback = 0.5 * (centres[s, b] + centres[s + 1, b]) - W._obs_pose[o, :3, 3]
        self.nearest_calls += 1
        if hull.capsule is None and len(hull.points) > SUBSET_MIN:
            if entry[1] is None:
                local = hull.points @ grp.R
                outside = np.linalg.norm(local - np.clip(local, grp.lo[k], grp.hi[k]), axis=1)
                inside = np.minimum((local - grp.lo[k]).min(axis=1), (grp.hi[k] - local).min(axis=1))
                signed = np.where(outside > 0, outside, -inside)
                mask = signed <= signed.min() + SUBSET_BAND
                entry[1] = mask
                entry[2] = W.backend.hull(hull.points[mask]) if mask.sum() < 0.75 * len(mask) else None
            if entry[2] is not None and entry[3] == k:  # the subset is near its own box only
                d, pa, pb = W._exact(entry[2], W._obs_fcl[o])
                if np.linalg.norm(pa - pb) > 1e-9:
                    n = W._normal(d, pa, pb, fallback)
                    h = hull.points @ n
                    if h.min() >= h[entry[1]].min() - _SWEPT_CERTIFICATE:
                        return d, pa, pb, n, lambda: hull.split(pa, n)
                self.nearest_calls += 1
        d, pa, pb = W._exact(hull.fcl_object(W.backend), W._obs_fcl[o])
        n = W._normal(d, pa, pb, fallback)
        return d, pa, pb, n, lambda: hull.split(pa, n)


class _Planes:
    """Candidate boxes (centres, half sides (C, 3), cloud frame R) for witness-plane bounds:
    for a separated answer with body witness pa and box witness pb (world frame), a box's gap
    below the plane through pa normal to n = (pa - pb) / |pa - pb| is n . pa minus the box's
    support along n, less PLANE_SLACK; the convex body lies on the far side of that plane,
    so that gap bounds the box's distance from below."""

    def __init__(self, centre, half, R):
        self.centre, self.half, self.R = centre, half, R

    def sorted(self, order) -> _Planes:
        """The same candidates in the order `order` (so that a key's run is a slice)."""
        return _Planes(self.centre[order], self.half[order], self.R)

    def between(self, j0: int, j1: int, pa, pb) -> np.ndarray:
        """Bounds (j1 - j0,) for candidates j0:j1. (The plane's level n . pa is taken in the
        world frame, where pa is: the same number as in the cloud's, one product fewer.)"""
        n = pa - pb
        squared = float(n @ n)
        if squared < 1e-18:
            return np.full(j1 - j0, -np.inf)
        length = math.sqrt(squared)
        level = float(n @ pa) / length - PLANE_SLACK
        n = (n / length) @ self.R  # in the cloud's frame
        return level - (self.centre[j0:j1] @ n + self.half[j0:j1] @ np.abs(n))

    def __call__(self, idx, pa, pb) -> np.ndarray:
        """Bounds (I,) for candidates idx."""
        return _Planes(self.centre[idx], self.half[idx], self.R).between(0, len(idx), pa, pb)


class _Extremes:
    """Which body points attain the DOP extents of U (waypoint, body) pairs, made into points
    only where asked: along axis j the low extent of pair u is attained at table point
    low_row[u, j] (of `points`) mapped by rotation[pose_low[u, j]], translation[pose_low[u, j]]
    into the cloud's frame; likewise the high extent. (A swept hull's pose rows pick either end.)"""

    def __init__(self, low_row, high_row, pose_low, pose_high, rotation, translation, points):
        self.low_row, self.high_row, self.pose_low, self.pose_high = low_row, high_row, pose_low, pose_high
        self.rotation, self.translation, self.points = rotation, translation, points

    def point(self, u, j, low) -> np.ndarray:
        """The points (C, 3), cloud frame, attaining the low (where `low`) or high extent of
        pair u[i] along axis j[i]."""
        row = np.where(low, self.low_row[u, j], self.high_row[u, j])
        pose = np.where(low, self.pose_low[u, j], self.pose_high[u, j])
        return np.einsum("cik,ck->ci", self.rotation[pose], self.points[row]) + self.translation[pose]

    def all(self, low: bool) -> np.ndarray:
        """Every pair's points (U, 13, 3) attaining its low (or high) extents."""
        U = len(self.low_row)
        u, j = np.repeat(np.arange(U), 13), np.tile(np.arange(13), U)
        return self.point(u, j, np.full(len(u), low)).reshape(U, 13, 3)

    @staticmethod
    def either(first: _Extremes, second: _Extremes, low_first, high_first) -> _Extremes:
        """The extremes of the union of two bodies' DOPs (the two ends of a swept segment): per
        pair and axis, the first's where `low_first` / `high_first` (U, 13), else the second's."""
        U = len(first.low_row)
        return _Extremes(np.where(low_first, first.low_row, second.low_row),
                         np.where(high_first, first.high_row, second.high_row),
                         np.where(low_first, first.pose_low, second.pose_low + U),
                         np.where(high_first, first.pose_high, second.pose_high + U),
                         np.concatenate([first.rotation, second.rotation]),
                         np.concatenate([first.translation, second.translation]), first.points)


def _expand(rows: np.ndarray, begin: np.ndarray, end: np.ndarray) -> tuple:
    """Every (rows[i], j) for j in begin[i]:end[i], in that order: two arrays (J,)."""
    size = end - begin
    total = int(size.sum())
    j = np.repeat(begin - np.cumsum(size) + size, size) + np.arange(total)
    return np.repeat(rows, size), j


def _lookup(keys: np.ndarray, values: np.ndarray, wanted: np.ndarray) -> np.ndarray:
    """values[i] where keys[i] == wanted[j] (distinct keys), -1 where no key matches: (J,)."""
    order = np.argsort(keys, kind="stable")
    sorted_keys = keys[order]
    at = np.clip(np.searchsorted(sorted_keys, wanted), 0, max(len(keys) - 1, 0))
    found = sorted_keys[at] == wanted if len(keys) else np.zeros(len(wanted), bool)
    return np.where(found, values[order][at] if len(keys) else -1, -1)


def _least(key, value) -> np.ndarray:
    """Mask (C,) of each key's candidate of least `value` (C,)."""
    mask = np.zeros(len(key), dtype=bool)
    if not len(key):
        return mask
    order = np.lexsort((value, key))
    first = np.r_[True, key[order][1:] != key[order][:-1]]
    mask[order[first]] = True
    return mask
