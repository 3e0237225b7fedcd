"""CollisionWorld: signed distances between a robot and obstacles (and itself) through FCL
(python-fcl, called only through `scopt.distance_backend`).

Distances are in m, positive when apart and negative when penetrating. Every reported pair
carries witness points on both bodies and the unit normal pointing from the other body to
the robot body, so that d(q + dq) ~ d(q) + n^T J(q) dq.

Exact FCL calls are made only for pairs whose bounding volumes (a sphere around each robot
body, an oriented box around each obstacle) can be within the query distance.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass, field

import numpy as np

from .distance_backend import get_backend
from .errors import ModelError, UnknownNameError
from .geometry import Box, Shape, Sphere, hull_triangles, hull_vertex_subset, pose_matrix, reserve_hull_staging

#: m: static pairs farther apart than this (bounding volumes) are not measured nor listed
_STATIC_QUERY = 0.1
#: obstacles beyond this many (a point cloud's boxes) are prefiltered through spatial clusters
_CLUSTER_ABOVE = 64
_SWEPT_CERTIFICATE = 1e-9  # m: slack of the support-value test that certifies a subset's answer


#: shape -> vertices of the hull of its hull points: one qhull run per shape and process,
#: not per CollisionWorld (a robot's shapes outlive the worlds of many problems).
_HULL_VERTICES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()

#: How far (m) a swept hull handed to FCL may lie inside the body's swept hull. FCL gets the
#: hull of a subset of the body's hull vertices at both poses that is within this of every
#: vertex (`geometry.hull_vertex_subset`), and the distance it returns is lowered by the same
#: amount: the whole swept hull lies inside that smaller hull grown by a ball of this radius,
#: so every swept answer is a lower bound on the whole hull's, at most this much low
#: (conservative). A hull's FCL build and GJK's support scans cost in proportion to its
#: points. Measured at 1 mm on the Panda (FCL then gets 1340 instead of 3210 hull points per
#: collision evaluation): an evaluation 1.12x cheaper (`benchmarks/collision_eval.py`), but
#: planning the 70 mbm-dev problems only 1.01-1.03x (the plans' paths change; QPs 897 -> 895),
#: and scenes/panda_cage.yaml, which plans from the straight line with the whole hulls, ends
#: in a local minimum from every initialization at 0.25, 0.5 and 1 mm (not at 2 mm): the SQP
#: is that sensitive on its thin bars. So the default is 0, the whole hull. Set it (before
#: the first CollisionWorld) for robots with many-vertex hulls.
SWEPT_MODEL_TOLERANCE = 0.0
#: m: single-configuration queries are computed at least this far and remembered
#: (`CollisionWorld._single_state`), the last _STATE_MEMO_SIZE of them
_STATE_MEMO_QUERY = 0.02
_STATE_MEMO_SIZE = 16
#: states per block in the near-pair search of a long run of states (`_near_world_pairs`)
_GAP_BLOCK = 8
#: Along a run of states (the dense check's), a pair's exact answer d at one state bounds it at
#: every later state by d less how far the body (for a self pair: one body relative to the
#: other) can have travelled since (`_hull_motion`, `_joint_travel`): states where the smaller
#: bound of the pair's last two answers is still beyond the query distance are skipped, the
#: rows the query reports unchanged. Two answers, because FCL's GJK now and then overestimates
#: one distance by millimetres (the UR5's base_link - upper_arm_link: 22.0 mm between states at
#: 15.7 mm), and one such answer must not vouch for the states after it (`_answered`).
_MOTION_BOUNDS = True
#: m taken off each such bound: FCL's distance tolerance (1e-6) twice over, with room to spare
_MOTION_SLACK = 1e-5
#: shape -> (tolerance, indices of its swept-hull subset in its hull vertices) (`_swept_subset`)
_SWEPT_VERTICES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


#: shape -> its FCL geometry, shared by the CollisionObjects of every world that uses the
#: shape (python-fcl's objects keep a reference to their geometry and never delete it).
_FCL_GEOMETRY: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _fcl_geometry(shape):
    """The FCL geometry of a shape, built once per shape and process."""
    try:
        return _FCL_GEOMETRY[shape]
    except (KeyError, TypeError):
        pass
    geometry = get_backend().geometry(shape)
    try:
        _FCL_GEOMETRY[shape] = geometry
    except TypeError:  # an unhashable shape: built again next time
        pass
    return geometry


def _hull_vertices(body) -> np.ndarray | tuple:
    """Vertices (V, 3) of the hull of `body.hull_points` (shape frame); () for a sphere."""
    if isinstance(body.shape, Sphere):
        return ()
    try:
        return _HULL_VERTICES[body.shape]
    except (KeyError, TypeError):
        pass
    try:
        used = hull_triangles(body.hull_points)[0]
    except ValueError:  # flat: every point may be a vertex
        used = np.arange(len(body.hull_points))
    model = np.ascontiguousarray(body.hull_points[used])
    try:
        _HULL_VERTICES[body.shape] = model
    except TypeError:  # an unhashable shape: computed again next time
        pass
    return model


def _swept_subset(body) -> tuple:
    """(indices (V',) into body's hull vertices (`_hull_vertices`), tolerance m): the fewest of
    them, in their order, whose hull is within the tolerance (SWEPT_MODEL_TOLERANCE) of every
    hull vertex (`geometry.hull_vertex_subset`), computed once per shape and process; every
    vertex and tolerance 0 when the subset would keep them all."""
    model = _hull_vertices(body)
    tolerance = SWEPT_MODEL_TOLERANCE
    if tolerance <= 0.0:
        return np.arange(len(model)), 0.0
    try:
        kept_at, subset = _SWEPT_VERTICES[body.shape]
    except (KeyError, TypeError):
        kept_at = None
    if kept_at != tolerance:
        subset = hull_vertex_subset(model, tolerance)
        subset.flags.writeable = False
        try:
            _SWEPT_VERTICES[body.shape] = (tolerance, subset)
        except TypeError:  # an unhashable shape: computed again next time
            pass
    return subset, (tolerance if len(subset) < len(model) else 0.0)


_EYE3 = np.eye(3)
_LAST_ROW = np.array([0.0, 0.0, 0.0, 1.0])


@dataclass(frozen=True, eq=False)
class Obstacle:
    """A named obstacle: a shape placed in the world by `pose` (4, 4), a rigid transform whose
    translation is at most `geometry.MAX_POSITION` m from the origin."""

    name: str
    shape: Shape
    pose: np.ndarray = field(default_factory=lambda: np.eye(4))

    def __post_init__(self):
        from .geometry import MAX_POSITION

        if not isinstance(self.name, str) or not self.name:
            raise ModelError(f"an obstacle needs a non-empty name (a string), got {self.name!r}")
        if not isinstance(self.shape, Shape):
            raise ModelError(f"obstacle {self.name!r}: shape must be a scopt Shape, got {type(self.shape).__name__}")
        T = np.array(self.pose, dtype=float)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise ModelError(f"obstacle {self.name!r}: pose must be a finite (4, 4) transform, got shape {T.shape}"
                             + ("" if T.shape != (4, 4) else " with non-finite entries"))
        R = T[:3, :3]
        # np.allclose / np.isclose's tests written out (they cost more than the rest of an obstacle).
        (a, b, c), (d, e, f), (g, h, i) = R.tolist()
        det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
        if (np.any(np.abs(R.T @ R - _EYE3) > 1e-6 + 1e-5 * _EYE3) or abs(det - 1.0) > 1e-6 + 1e-5
                or np.any(np.abs(T[3] - _LAST_ROW) > 1e-8 + 1e-5 * _LAST_ROW)):
            raise ModelError(f"obstacle {self.name!r}: pose must be a rigid transform (a proper rotation, "
                             "last row 0 0 0 1)")
        if np.max(np.abs(T[:3, 3])) > MAX_POSITION:
            raise ModelError(f"obstacle {self.name!r}: position {T[:3, 3].tolist()} is beyond the limit of "
                             f"{MAX_POSITION:g} m from the origin")
        object.__setattr__(self, "pose", T)

    @staticmethod
    def at(name: str, shape: Shape, position=(0, 0, 0), quaternion_xyzw=(0, 0, 0, 1)) -> Obstacle:
        """Obstacle placed by position (m) and quaternion (x, y, z, w), ROS order."""
        return Obstacle(name, shape, pose_matrix(position, quaternion_xyzw))


#: a ContactSet's array fields, in its constructor's order
_CONTACT_FIELDS = ("config", "body", "other_body", "obstacle", "distance", "point", "other_point", "normal", "alpha",
                   "point_next")


@dataclass
class ContactSet:
    """Pairs reported by a distance query, one row each (P rows).

    config: waypoint index (for swept pairs, the segment's first waypoint k);
    body, other_body: robot collision body indices (other_body = -1 for world pairs);
    obstacle: obstacle index (-1 for self pairs); distance (P,), m;
    point: witness point on the robot body (P, 3), world; other_point (P, 3) on the other body;
    normal (P, 3) unit, from the other body to the robot body;
    alpha (P,): weight of waypoint k (1 for discrete pairs; for swept pairs the witness is
    alpha * p(q_k) + (1 - alpha) * p(q_{k+1})); point_next (P, 3): the robot witness at q_{k+1}
    (swept pairs; equals `point` for discrete ones).
    """

    config: np.ndarray
    body: np.ndarray
    other_body: np.ndarray
    obstacle: np.ndarray
    distance: np.ndarray
    point: np.ndarray
    other_point: np.ndarray
    normal: np.ndarray
    alpha: np.ndarray
    point_next: np.ndarray
    swept: bool = False

    def __len__(self) -> int:
        return len(self.distance)

    @staticmethod
    def empty(swept: bool = False) -> ContactSet:
        z = np.zeros(0)
        zi = np.zeros(0, dtype=int)
        z3 = np.zeros((0, 3))
        return ContactSet(zi, zi, zi, zi, z, z3, z3, z3, z, z3, swept)

    @staticmethod
    def concatenate(sets, swept: bool = False) -> ContactSet:
        """One set holding the rows of `sets` (ContactSets), in that order."""
        sets = [c for c in sets if len(c)]
        if not sets:
            return ContactSet.empty(swept)
        return ContactSet(*(np.concatenate([getattr(c, f) for c in sets]) for f in _CONTACT_FIELDS), swept)

    def select(self, mask) -> ContactSet:
        return ContactSet(self.config[mask], self.body[mask], self.other_body[mask], self.obstacle[mask],
                          self.distance[mask], self.point[mask], self.other_point[mask], self.normal[mask],
                          self.alpha[mask], self.point_next[mask], self.swept)


class CollisionWorld:
    """A robot among obstacles: signed distances for configurations and trajectories.

    `links` limits which robot links collide (default: every link with geometry);
    `allowed_pairs` adds link pairs (or link-obstacle pairs) that are never checked;
    `self_collision` turns robot-vs-robot checks on or off.
    """

    def __init__(self, robot, obstacles=(), links=None, self_collision: bool = True, allowed_pairs=()):
        self.robot = robot
        #: the library of the exact distances (`scopt.distance_backend`)
        self.backend = get_backend()
        self._settings = (links, self_collision, tuple(tuple(p) for p in allowed_pairs))
        # A sensor obstacle (scopt.PointCloud, an octree) stands for its boxes (`as_obstacles()`);
        # an allowed pair that names it allows each of its boxes.
        expanded = [(item.as_obstacles(), item.name) if hasattr(item, "as_obstacles") else ([item], getattr(item, "name", ""))
                    for item in obstacles]
        self.obstacles = [o for boxes, _ in expanded for o in boxes]
        group = [name for boxes, name in expanded for _ in boxes]
        # The sensor obstacle each obstacle came from (index into _group_names), -1 for none.
        self._group_names = [name for (boxes, name), item in zip(expanded, obstacles) if hasattr(item, "as_obstacles")]
        sensor = iter(range(len(self._group_names)))
        self._obs_group = np.array([k for (boxes, _), item in zip(expanded, obstacles)
                                    for k in [next(sensor) if hasattr(item, "as_obstacles") else -1] for _ in boxes],
                                   dtype=int)
        names = [o.name for o in self.obstacles]
        if len(set(names)) != len(names):
            twice = sorted({n for n in names if names.count(n) > 1})
            raise ModelError(f"obstacle names must be unique; used more than once: {', '.join(map(repr, twice))}")
        allowed = {frozenset(p) for p in allowed_pairs}
        if links is None:
            links = robot.collision_links
        unknown = [l for l in links if l not in robot.collision_links]
        if unknown:
            raise UnknownNameError(f"links without collision geometry: {', '.join(map(str, unknown))}; "
                                   f"links of {robot.name} with geometry: {', '.join(robot.collision_links)}")
        self.links = list(links)
        self.body_indices = np.array([i for i, b in enumerate(robot.collision_bodies) if b.link in self.links], dtype=int)
        bodies = robot.collision_bodies
        self._body_fcl = [self.backend.body(_fcl_geometry(b.shape)) for b in bodies]
        self._body_link = np.array([b.link_index for b in bodies], dtype=int)
        self._body_origin = np.array([b.origin for b in bodies]).reshape(-1, 4, 4)
        self._offset_bodies = np.nonzero(~np.all(self._body_origin == np.eye(4), axis=(1, 2)))[0]
        self._body_centre = np.array([b.sphere_center for b in bodies]).reshape(-1, 3)
        self._body_radius = np.array([b.sphere_radius for b in bodies])
        # Obstacles: FCL objects (static) and oriented bounding boxes.
        self._obs_fcl = _FclObjects(self.obstacles, self.backend)
        self._obs_pose = np.array([o.pose for o in self.obstacles]).reshape(-1, 4, 4)
        # R^T t of each obstacle: the world origin's offset in its frame, local = R^T x - this.
        self._obs_offset = np.einsum("oj,oji->oi", self._obs_pose[:, :3, 3], self._obs_pose[:, :3, :3])
        self._obs_bounds = _local_bounds([o.shape for o in self.obstacles])
        # No ball larger than half an obstacle's thinnest box side fits inside it (`_engulfed`).
        self._obs_inradius = 0.5 * (self._obs_bounds[:, 1] - self._obs_bounds[:, 0]).min(axis=1)
        self._clusters = (self._cluster_obstacles(self._obs_pose, self._obs_bounds)
                          if len(self.obstacles) > _CLUSTER_ABOVE else None)
        # World pairs (body, obstacle) that may be checked. A body of a link that no planning
        # joint moves is "static": its distance cannot change, so it is neither optimized nor
        # checked, only reported (`static_distances`).
        moving = {link for link in self.links if robot.moves_with_group(link)}
        # Obstacles by the names an allowed pair may use: their own, or their sensor obstacle's.
        named: dict = {}
        for i, (own, source) in enumerate(zip(names, group)):
            named.setdefault(own, []).append(i)
            if source != own:
                named.setdefault(source, []).append(i)
        world_pairs, static_pairs = [], []
        for b in self.body_indices.tolist():  # body order, then obstacle order
            link = bodies[b].link
            free = np.ones(len(names), bool)
            for p in allowed:
                if link in p:
                    free[named.get(next(iter(p - {link}), link), [])] = False
            column = np.nonzero(free)[0]
            (world_pairs if link in moving else static_pairs).append(
                np.column_stack([np.full(len(column), b), column]))
        self.world_pairs = (np.concatenate(world_pairs) if world_pairs else np.zeros((0, 2))).astype(int)
        #: (body, obstacle) pairs of static links, and (body, body) pairs of two static links
        self.static_world_pairs = (np.concatenate(static_pairs) if static_pairs else np.zeros((0, 2))).astype(int)
        static_links = [link for link in self.links if link not in moving]
        disabled = set(robot.disabled_collisions) | allowed
        static_link_pairs = {frozenset((a, c)) for i, a in enumerate(static_links) for c in static_links[i + 1:]
                             if frozenset((a, c)) not in disabled and not robot.adjacent(a, c)} if self_collision else set()
        self.static_self_pairs = np.array(
            [(a, c) for ai, a in enumerate(self.body_indices) for c in self.body_indices[ai + 1:]
             if frozenset((bodies[a].link, bodies[c].link)) in static_link_pairs], dtype=int).reshape(-1, 2)
        self._static = None
        self._pair_id = np.full((len(bodies), max(1, len(self.obstacles))), -1, dtype=int)
        self._pair_id[self.world_pairs[:, 0], self.world_pairs[:, 1]] = np.arange(len(self.world_pairs))
        self._hull_excess = np.array([b.shape.hull_excess() for b in bodies])
        # Bodies whose FCL shape is exactly the hull of their hull points (polytopes): their
        # discrete answers are answers for those points at one pose (`_contact_certificates`).
        self._hull_is_shape = np.array([b.shape.hull_is_shape for b in bodies], dtype=bool)
        # GJK stops within ~1e-5 m on curved shapes; a sphere body against an obstacle with a
        # closed form (`Shape.sphere_distance`) is done exactly.
        closed_form = np.array([g >= 0 or o.shape.sphere_distance(np.zeros(3), 1.0) is not None  # a cloud's boxes have one
                                for o, g in zip(self.obstacles, self._obs_group)], bool)
        sphere_body = self._sphere_body = np.array([isinstance(b.shape, Sphere) for b in bodies], bool)
        self._analytic = np.zeros((len(bodies), max(1, len(self.obstacles))), dtype=bool)
        self._analytic[:, :len(self.obstacles)] = sphere_body[:, None] & closed_form[None, :]
        # Self pairs (body_a, body_b).
        link_pairs = robot.self_collision_pairs(extra_allowed=allowed_pairs) if self_collision else []
        link_pairs = {frozenset(p) for p in link_pairs if p[0] in self.links and p[1] in self.links}
        self.self_pairs = np.array(
            [(a, b) for ai, a in enumerate(self.body_indices) for b in self.body_indices[ai + 1:]
             if frozenset((bodies[a].link, bodies[b].link)) in link_pairs], dtype=int).reshape(-1, 2)
        # Every body's hull vertices (hull points, for spheres) in the shape frame, for the
        # separating-axis prefilters.
        self._hull_models = [np.asarray(_hull_vertices(b) if not isinstance(b.shape, Sphere) else b.hull_points, float)
                             for b in bodies]
        self._swept_models = [() if isinstance(b.shape, Sphere) else m for b, m in zip(bodies, self._hull_models)]
        reserve_hull_staging(2 * max((len(m) for m in self._swept_models), default=0))
        # Per body: which of the swept model's 2V points (both poses) FCL gets, and how far that
        # hull may lie inside the whole one (subtracted from its answers; `SWEPT_MODEL_TOLERANCE`).
        self._swept_fcl = []
        for b, model in zip(bodies, self._swept_models):
            if not len(model):
                self._swept_fcl.append((None, 0.0))
                continue
            idx, excess = _swept_subset(b)
            self._swept_fcl.append((None if excess == 0.0 else np.concatenate([idx, idx + len(model)]), excess))
        self.exact_calls = 0  # running count of exact FCL distance calls
        self._self_lever_arms: dict = {}  # self pair -> its lever arms (`_self_arms`)
        # Per self pair, the direction from its second body to its first at its last separated
        # exact answer, in the first body's frame, and the first body's lowest vertex along it
        # (a row of 4; nan: none yet): a separating axis to try first (`_remembered_separation`).
        # Written and read a whole row at a time, so an axis never meets another's bound.
        self._self_axis = np.full((len(self.self_pairs), 4), np.nan)
        self._state_memo: dict = {}  # single configurations' queries (`_single_state`)
        # Sensor obstacles are queried one nearest box per body each (`scopt.cloud_collision`).
        self._cloud = None
        if self._group_names:
            from .cloud_collision import CloudQueries

            self._cloud = CloudQueries(self)

    @property
    def has_sensor_obstacles(self) -> bool:
        """Whether a point cloud or octree is among the obstacles (`scopt.cloud_collision`)."""
        return self._cloud is not None

    def forget(self) -> None:
        """Empty what the world remembers between queries: the single-configuration memo, the
        self pairs' separating directions and a sensor obstacle's caches. Answers never
        depend on it, only how many FCL calls they take (`exact_calls`): a benchmark calls
        this to time each run as the first."""
        self._state_memo.clear()
        self._self_axis[:] = np.nan
        if self._cloud is not None:
            self._cloud.forget()

    def with_obstacles(self, obstacles) -> CollisionWorld:
        """The same robot, links, self-collision setting and allowed pairs among other obstacles."""
        links, self_collision, allowed = self._settings
        return CollisionWorld(self.robot, obstacles, links=links, self_collision=self_collision, allowed_pairs=allowed)

    # ----------------------------------------------------------------- poses

    def body_poses(self, frames: np.ndarray) -> np.ndarray:
        """World poses (M, B, 4, 4) of every collision body, from link frames (M, L, 4, 4)."""
        poses = frames[:, self._body_link]
        if len(self._offset_bodies):  # most bodies sit at their link's frame: no product for them
            k = self._offset_bodies
            poses[:, k] = poses[:, k] @ self._body_origin[k]
        return poses

    def _sphere_centres(self, poses):
        return (poses[..., :3, :3] @ self._body_centre[:, :, None])[..., 0] + poses[..., :3, 3]

    # ----------------------------------------------------------------- exact queries

    def _exact(self, obj_a, obj_b):
        d, pa, pb = self.backend.distance(obj_a, obj_b)
        self.exact_calls += 1
        return d, np.array(pa), np.array(pb)

    @staticmethod
    def _normal(d, pa, pb, fallback):
        """Unit normal from pb to pa (flipped when penetrating); `fallback` when they touch."""
        v = pa - pb
        norm = math.sqrt(float(v @ v))  # np.linalg.norm's value, without its per-call cost
        if norm > 1e-9:
            n = v / norm
            return n if d >= 0 else -n
        norm = math.sqrt(float(fallback @ fallback))
        return fallback / norm if norm > 1e-12 else np.array([0.0, 0.0, 1.0])

    def _set_pose(self, b, T):
        obj = self._body_fcl[b]
        self.backend.set_pose(obj, np.ascontiguousarray(T[:3, :3]), np.ascontiguousarray(T[:3, 3]))
        return obj

    # ----------------------------------------------------------------- public queries

    def source_obstacles(self, obstacle: np.ndarray) -> np.ndarray:
        """What each obstacle index (a ContactSet's `obstacle`, -1 for a self pair) stands for:
        itself for a primitive, -2 - k for any box of sensor obstacle k (a cloud is one obstacle
        to whoever keys rows by obstacle: its row at a state is its nearest box, which changes)."""
        obstacle = np.asarray(obstacle, dtype=int)
        if not len(self._group_names) or not len(obstacle):
            return obstacle
        group = np.where(obstacle >= 0, self._obs_group[np.maximum(obstacle, 0)], -1)
        return np.where(group >= 0, -2 - group, obstacle)

    def distances(self, positions, query_distance: float = np.inf, world: bool = True, self_collision: bool = True,
                  along_path: bool = False, confirm_below: float = 0.0, exact_at: float = 0.0,
                  state_minimum: bool = False) -> ContactSet:
        """Pairs within `query_distance` (m) at each configuration: positions (n,) or (M, n).
        `along_path`: the configurations are successive states of a path, close together
        (the dense check's); the same rows, fewer exact calls. `confirm_below` (m): FCL answers
        between 0 and this are measured again with the two objects swapped, the smaller kept;
        `exact_at` (m): where a sensor obstacle's answers are tightest; `state_minimum`: only each
        configuration's smallest distance is kept as it is, pairs that cannot be nearer are left
        out (see `distances_from_frames`)."""
        q = np.atleast_2d(np.asarray(positions, dtype=float))
        if len(q) == 1 and self._cloud is None and not confirm_below:
            return self._single_state(q, float(query_distance), world, self_collision)
        frames = self.robot.kinematics(q).frames
        return self.distances_from_frames(frames, query_distance, world, self_collision,
                                          path_positions=q if along_path else None, confirm_below=confirm_below,
                                          exact_at=exact_at, state_minimum=state_minimum)

    def _single_state(self, q, query_distance: float, world: bool, self_collision: bool) -> ContactSet:
        """`distances` of one configuration q (1, n), remembered: a plan asks about its start
        and goal several times (the endpoint check, the endpoint clearances) at different
        query distances. Each is computed at least to `_STATE_MEMO_QUERY` (m) and a nearer
        query takes the rows under its distance, the rows and order a direct query gives."""
        key = (q.tobytes(), world, self_collision)
        hit = self._state_memo.get(key)
        if hit is None or hit[0] < query_distance:
            used = max(query_distance, _STATE_MEMO_QUERY)
            hit = (used, self.distances_from_frames(self.robot.kinematics(q).frames, used, world, self_collision))
            if len(self._state_memo) >= _STATE_MEMO_SIZE:
                self._state_memo.pop(next(iter(self._state_memo)))  # the oldest
            self._state_memo[key] = hit
        return hit[1].select(hit[1].distance < query_distance)  # a copy: callers may rebind its fields

    def distances_from_frames(self, frames, query_distance=np.inf, world=True, self_collision=True,
                              self_query_distance=None, path_positions=None, confirm_below=0.0,
                              exact_at=0.0, state_minimum=False) -> ContactSet:
        """As `distances`, from precomputed link frames (M, L, 4, 4); self pairs within
        `self_query_distance` (m; default `query_distance`).

        `path_positions` (M, n), the frames' joint positions, when the frames are successive
        states of a path (the dense check's): a pair's exact answer at one state then bounds
        it at the later ones by how far its bodies can have moved since (`_MOTION_BOUNDS`),
        and states where that bound stays beyond the query are not computed. The rows are
        the same.

        `confirm_below` (m): a GJK answer between 0 and this is measured again with the two
        objects swapped and the smaller distance kept. FCL's GJK now and then stops on a
        distance too large, by up to a centimetre (about 1 in 1,000 successive answers along
        the Panda's and the UR5's dense checks), and the other order converges: where the sign
        is at stake, one answer is not enough (the dense check passes its query distance).

        A sensor obstacle (point cloud, octree) gives one row per waypoint and body: its
        nearest box (`scopt.cloud_collision`), its distance within
        `cloud_collision.nearest_tolerance(d, exact_at)` of the true one (0.1 mm at `exact_at`,
        m: an optimizer passes its safety margin, where its hinge acts; the sign always exact).
        Other obstacles' answers are exact whatever `exact_at`.

        `state_minimum` (the dense check's: it needs each state's smallest distance, its sign and
        its pair, not every pair's): at each waypoint the candidate pairs are measured lowest
        lower bound first, and a pair whose bound is not below the smallest answer found at that
        waypoint is left out (its distance cannot be smaller), world and self pairs alike; a
        sensor obstacle gives only each waypoint's nearest body, to its tolerance. Each
        waypoint's smallest distance is the same as without it."""
        if self._cloud is not None:
            return self._cloud.distances(frames, query_distance, world, self_collision, self_query_distance,
                                         path_positions, confirm_below, exact_at, state_minimum)
        self_query = query_distance if self_query_distance is None else self_query_distance
        poses = self.body_poses(frames)
        centres = self._sphere_centres(poses)
        M = len(poses)
        # python-fcl converts contiguous arrays three times faster than strided views.
        rotations, translations = np.ascontiguousarray(poses[..., :3, :3]), np.ascontiguousarray(poses[..., :3, 3])
        # Per pair: waypoint, body, other body, obstacle, distance, witnesses, fallback normal.
        cfg, bod, oth, obs, dist, pa_l, pb_l = [], [], [], [], [], [], []
        normals = {}  # row -> exact normal (closed-form pairs)
        posed = [-1] * len(self._body_fcl)  # waypoint each body's FCL object is posed at
        body_fcl, obs_fcl = self._body_fcl, self._obs_fcl
        distance, set_pose = self.backend.distance, self.backend.set_pose
        exact = 0
        best = np.full(M, np.inf) if state_minimum else None  # each waypoint's smallest answer so far
        if world and len(self.world_pairs):
            m_c, b_c, o_c = self._near_world_pairs(centres, query_distance)
            general = ~self._analytic[b_c, o_c]
            lower = self._pair_gap(centres[m_c, b_c], self._body_radius[b_c], o_c) if state_minimum else None
            if np.any(general):  # GJK pairs: a separating axis of the obstacle's box first
                keep = np.ones(len(m_c), dtype=bool)
                separation = self._box_separation(rotations, translations, (m_c[general],), b_c[general],
                                                  o_c[general])
                keep[general] = separation < query_distance
                if state_minimum:
                    lower[general] = np.maximum(lower[general], separation)
                    lower = lower[keep]
                m_c, b_c, o_c = m_c[keep], b_c[keep], o_c[keep]
            if state_minimum:  # each waypoint's pairs lowest bound first
                lower = _separated_bounds(lower)
                order = np.lexsort((lower, m_c))
                m_c, b_c, o_c, lower = m_c[order], b_c[order], o_c[order], lower[order].tolist()
            fits = self._fits_inside(centres[m_c, b_c], self._body_radius[b_c], o_c).tolist()  # may be engulfed
            analytic = self._analytic[b_c, o_c].tolist()
            exact += len(m_c)
            along = path_positions is not None and _MOTION_BOUNDS and M > 1 and np.isfinite(query_distance)
            if along:  # bodies' travel from state 0 (`_hull_motion` summed); pair -> best d + travel at its answer
                travel = _cumulative(self._hull_motion(poses[:-1], poses[1:], centres[:-1], centres[1:])).tolist()
                proven, O = {}, len(self.obstacles)
            for k, (m, b, o) in enumerate(zip(m_c.tolist(), b_c.tolist(), o_c.tolist())):
                if state_minimum and lower[k] >= best[m]:
                    exact -= 1  # no nearer than this waypoint's answer so far
                    continue
                if along:
                    key = b * O + o
                    last = proven.get(key)
                    if last is not None and last[1] - travel[m][b] >= query_distance:
                        exact -= 1  # beyond the query here too: the earlier answers less the travel since
                        continue
                if analytic[k]:  # a sphere against a primitive: exact, no GJK tolerance
                    d, pa, pb, n = _sphere_to_primitive(centres[m, b], self._body_radius[b],
                                                        self.obstacles[o].shape, self._obs_pose[o])
                    if d < query_distance:
                        normals[len(dist)] = n
                elif fits[k] and (inside := self._engulfed(centres[m, b], self._body_radius[b], o)) is not None:
                    d, pa, pb, n = inside  # wholly inside the obstacle: no EPA on a deep penetration
                    normals[len(dist)] = n
                else:
                    if posed[b] != m:
                        set_pose(body_fcl[b], rotations[m, b], translations[m, b])
                        posed[b] = m
                    d, pa, pb, calls = _confirmed_distance(distance, body_fcl[b], obs_fcl[o], confirm_below)
                    exact += calls - 1
                if along:
                    proven[key] = _answered(last, d + travel[m][b] - _MOTION_SLACK)
                if state_minimum and d < best[m]:
                    best[m] = d
                if d < query_distance:
                    cfg.append(m), bod.append(b), oth.append(-1), obs.append(o), dist.append(d)
                    pa_l.append(pa), pb_l.append(pb)
        if self_collision and len(self.self_pairs):
            a_idx, c_idx = self.self_pairs[:, 0], self.self_pairs[:, 1]
            gap = (np.linalg.norm(centres[:, a_idx] - centres[:, c_idx], axis=2)
                   - self._body_radius[a_idx] - self._body_radius[c_idx])  # (M, pairs)
            m_sel, p_sel = np.nonzero(gap < self_query)
            lower = gap[m_sel, p_sel] if state_minimum else None
            if len(m_sel) and np.isfinite(self_query):  # separating axes: the pair's last separating direction,
                separation = self._remembered_separation(rotations, translations, m_sel, p_sel)
                keep = separation < self_query
                m_sel, p_sel = m_sel[keep], p_sel[keep]
                if state_minimum:
                    lower = np.maximum(lower, separation)[keep]
            if len(m_sel):  # then the line between the bounding spheres' centres
                separation = self._centre_separation(rotations, translations, centres, m_sel, a_idx[p_sel],
                                                     c_idx[p_sel])
                keep = separation < self_query
                m_sel, p_sel = m_sel[keep], p_sel[keep]
                if state_minimum:
                    lower = np.maximum(lower, separation)[keep]
            if state_minimum and len(m_sel):  # each waypoint's pairs lowest bound first
                lower = _separated_bounds(lower)
                order = np.lexsort((lower, m_sel))
                m_sel, p_sel, lower = m_sel[order], p_sel[order], lower[order].tolist()
            separated = []  # (pair, state, witness on a, witness on c) of the separated answers
            exact += len(m_sel)
            along = (path_positions is not None and _MOTION_BOUNDS and M > 1 and len(m_sel)
                     and np.isfinite(self_query))
            if along:  # as for the world pairs, with the travel of one body relative to the other
                used, column = np.unique(p_sel, return_inverse=True)
                travel, proven = _joint_travel(path_positions, self._self_arms(used)).tolist(), {}
                column = column.tolist()
            for k, (m, p, a, c) in enumerate(zip(m_sel.tolist(), p_sel.tolist(), a_idx[p_sel].tolist(),
                                                 c_idx[p_sel].tolist())):
                if state_minimum and lower[k] >= best[m]:
                    exact -= 1
                    continue
                if along:
                    u = column[k]
                    last = proven.get(p)
                    if last is not None and last[1] - travel[m][u] >= self_query:
                        exact -= 1
                        continue
                if posed[a] != m:
                    set_pose(body_fcl[a], rotations[m, a], translations[m, a])
                    posed[a] = m
                if posed[c] != m:
                    set_pose(body_fcl[c], rotations[m, c], translations[m, c])
                    posed[c] = m
                d, pa, pc, calls = _confirmed_distance(distance, body_fcl[a], body_fcl[c], confirm_below)
                exact += calls - 1
                if d > 0.0:
                    separated.append((p, m, pa, pc))
                if along:
                    proven[p] = _answered(last, d + travel[m][u] - _MOTION_SLACK)
                if state_minimum and d < best[m]:
                    best[m] = d
                if d < self_query:
                    cfg.append(m), bod.append(a), oth.append(c), obs.append(-1), dist.append(d)
                    pa_l.append(pa), pb_l.append(pc)
            if separated:
                self._remember_axes(rotations, separated)
        self.exact_calls += exact
        if not dist:
            return ContactSet.empty(False)
        d = np.array(dist)
        pa, pb = np.array(pa_l), np.array(pb_l)
        cfg, bod, oth, obs = np.array(cfg), np.array(bod), np.array(oth), np.array(obs)
        # Where the witnesses coincide: from the other body's (or obstacle's) origin to the body's centre.
        fallback = centres[cfg, bod]
        w = obs >= 0
        fallback[w] -= self._obs_pose[obs[w], :3, 3]
        fallback[~w] -= centres[cfg[~w], oth[~w]]
        n = _normals(d, pa, pb, fallback)
        for i, ni in normals.items():
            n[i] = ni
        return ContactSet(cfg, bod, oth, obs, d, pa, pb, n, np.ones(len(d)), pa.copy(), False)

    def _self_arms(self, pairs: np.ndarray) -> tuple:
        """(n, P) lever arms of the self pairs `pairs` (indices into self_pairs, (P,);
        `Robot.lever_arms`): the second body seen from the first, and the first from the
        second. Each pair's are computed on first use and kept (the dense check meets a few)."""
        missing = [p for p in pairs.tolist() if p not in self._self_lever_arms]
        if missing:
            i, j = self.self_pairs[missing, 0], self.self_pairs[missing, 1]
            # each body's bounding-sphere centre in its link's frame
            centre = (self._body_origin[:, :3, :3] @ self._body_centre[:, :, None])[..., 0] + self._body_origin[:, :3, 3]
            link = self._body_link
            views = [self.robot.lever_arms(link[mv], link[sf], centre[mv], self._body_radius[mv])
                     for mv, sf in ((j, i), (i, j))]
            for k, p in enumerate(missing):
                self._self_lever_arms[p] = (views[0][:, k], views[1][:, k])
        stored = [self._self_lever_arms[p] for p in pairs.tolist()]
        return np.array([s[0] for s in stored]).T, np.array([s[1] for s in stored]).T

    def _remembered_separation(self, rotations, translations, m, p) -> np.ndarray:
        """Lower bounds (K,) on the distance of self pair p[k] at state m[k]: the gap between the
        two bodies' hull vertices along the pair's remembered direction (`_self_axis`, carried
        with the first body); -inf where there is none. Any direction is a separating axis,
        so this only decides which pairs FCL need not measure: the rows stay the same. A
        pair that the robot's structure keeps just beyond the query (the Panda's link5 and
        link7, about 2.2 cm apart at most joint 6 angles) is rarely told apart by the
        bounding spheres, but stays separated along the same direction."""
        out = np.full(len(m), -np.inf)
        remembered = self._self_axis[p]  # one read: axis and bound together
        k = np.nonzero(~np.isnan(remembered[:, 0]))[0]
        if not len(k):
            return out
        m, p, remembered = m[k], p[k], remembered[k]
        a, c = self.self_pairs[p, 0], self.self_pairs[p, 1]
        u = np.einsum("kij,kj->ki", rotations[m, a], remembered[:, :3])  # world
        low_a = remembered[:, 3] + np.einsum("ki,ki->k", u, translations[m, a])
        _, high_c = self._vertex_ranges(c, np.einsum("kji,kj->ki", rotations[m, c], u), want=(False, True))
        out[k] = low_a - high_c - np.einsum("ki,ki->k", u, translations[m, c])
        return out

    def _remember_axes(self, rotations, separated) -> None:
        """Keep each self pair's direction from its second body's witness to its first's at its
        last separated answer (`separated`: (pair, state, witness on a, witness on c)), in the
        first body's frame, with that body's lowest vertex along it."""
        last = {p: (m, pa, pc) for p, m, pa, pc in separated}  # the last answer of each pair
        p = np.fromiter(last, dtype=np.int64, count=len(last))
        m = np.array([v[0] for v in last.values()])
        gap = np.array([v[1] for v in last.values()]) - np.array([v[2] for v in last.values()])
        length = np.sqrt(np.einsum("ki,ki->k", gap, gap))
        ok = length > 1e-9
        p, m, gap, length = p[ok], m[ok], gap[ok], length[ok]
        if not len(p):
            return
        a = self.self_pairs[p, 0]
        axis = np.einsum("kji,kj->ki", rotations[m, a], gap / length[:, None])  # in the first body's frame
        self._self_axis[p] = np.column_stack([axis, self._vertex_ranges(a, axis, want=(True, False))[0]])

    def _box_separation(self, rotations, translations, states, b, o) -> np.ndarray:
        """Lower bounds (K,) on the distance to obstacle o[k] of body b[k] at the states `states`
        (a tuple of index arrays (K,): one waypoint, or a segment's two ends for its swept
        hull; poses as (M, B, 3, 3) rotations and (M, B, 3) translations): the gap between the
        body's hull vertices at those poses and the obstacle's bounding box along the box's
        axes (a separating axis), m."""
        Rt, to = self._obs_pose[o, :3, :3].transpose(0, 2, 1), self._obs_pose[o, :3, 3]
        # Row i of Rt R is obstacle axis i in the body frame: the body's extent along it is the
        # range of vertices . (Rt R)_i, one matrix product per body over all its candidates.
        A = np.stack([Rt @ rotations[m, b] for m in states], axis=1)  # (K, S, 3, 3)
        c = np.stack([np.einsum("kij,kj->ki", Rt, translations[m, b] - to) for m in states], axis=1)  # origins
        low, high = self._vertex_ranges(b, A.reshape(-1, 3))
        low = (low.reshape(c.shape) + c).min(axis=1)
        high = (high.reshape(c.shape) + c).max(axis=1)
        lo, hi = self._obs_bounds[o, 0], self._obs_bounds[o, 1]
        return np.maximum(lo - high, low - hi).max(axis=1)

    def _centre_separation(self, rotations, translations, centres, m, a, c) -> np.ndarray:
        """Lower bounds (K,) on the distance between bodies a[k] and c[k] at waypoint m[k]: the
        gap between their hull vertices along the line joining their bounding spheres' centres."""
        u = centres[m, c] - centres[m, a]
        u /= np.maximum(np.linalg.norm(u, axis=1), 1e-12)[:, None]
        ua = np.einsum("kji,kj->ki", rotations[m, a], u)  # u in each body's own frame
        uc = np.einsum("kji,kj->ki", rotations[m, c], u)
        K = len(m)
        low, high = self._vertex_ranges(np.concatenate([a, c]), np.concatenate([ua, uc]))  # one pass for both
        top_a = high[:K] + np.einsum("ki,ki->k", u, translations[m, a])
        low_c = low[K:] + np.einsum("ki,ki->k", u, translations[m, c])
        return low_c - top_a

    def _vertex_ranges(self, bodies, directions, want=(True, True)) -> tuple:
        """(min, max) over body bodies[k // r]'s hull vertices of v . directions[k] (r = rows
        per body: len(directions) // len(bodies)), in the body's frame; one product per body.
        `want`: which of the two to compute (None in place of the other)."""
        bodies = np.asarray(bodies)
        r = len(directions) // max(1, len(bodies))
        low = np.empty(len(directions)) if want[0] else None
        high = np.empty(len(directions)) if want[1] else None
        if r == 0:
            return low, high
        by_body = np.argsort(bodies, kind="stable")
        order = (by_body[:, None] * r + np.arange(r)).ravel()  # rows grouped by body
        counts = np.bincount(bodies, minlength=len(self._hull_models))
        ends = np.cumsum(counts) * r
        for b in np.nonzero(counts)[0].tolist():
            rows = order[ends[b] - counts[b] * r:ends[b]]
            heights = directions[rows] @ self._hull_models[b].T  # (rows, V)
            if want[0]:
                low[rows] = heights.min(axis=1)
            if want[1]:
                high[rows] = heights.max(axis=1)
        return low, high

    def _engulfed(self, centre, radius, o):
        """(distance, robot point, obstacle point, normal) for a body whose bounding sphere
        (centre (3,) world, radius m) lies wholly inside obstacle o, else None.

        The distance, -(depth - radius), is an upper bound on the body's signed distance (every
        point of the body is at least that deep), so the pair is reported as the collision it
        is; the robot point is the sphere's centre (fixed in the link, for the gradient) and
        the normal the obstacle's outward one at its nearest surface point."""
        T = self._obs_pose[o]
        found = self.obstacles[o].shape.engulfed(T[:3, :3].T @ (centre - T[:3, 3]), radius)
        if found is None:
            return None
        depth, normal_local = found
        n = T[:3, :3] @ normal_local
        return -(depth - radius), np.array(centre, float), centre + depth * n, n

    def _near_world_pairs(self, centres, query_distance: float) -> tuple:
        """(state, body, obstacle) index arrays of the world pairs whose bounding-sphere gap
        (`_world_gap`) at centres (M, B, 3) is below `query_distance` (m), in that
        lexicographic order.

        A long run of nearby states (the dense check's) is first bounded in blocks of
        `_GAP_BLOCK` consecutive states: the sphere about a block's middle state grown by the
        farthest a centre strays from it within the block holds every state's sphere, so its
        gap is a lower bound for all of them, and only the block pairs under the query are
        checked state by state (the same gap formula, pair by pair)."""
        M, B = centres.shape[:2]
        O = len(self.obstacles)
        if M < 4 * _GAP_BLOCK or self._clusters is not None:
            return np.nonzero(self._world_gap(centres, limit=query_distance) < query_distance)
        blocks = -(-M // _GAP_BLOCK)
        owner = np.arange(M) // _GAP_BLOCK
        middle = np.minimum(np.arange(blocks) * _GAP_BLOCK + _GAP_BLOCK // 2, M - 1)
        stray = np.sqrt(((centres - centres[middle][owner]) ** 2).sum(axis=2))  # (M, B)
        grown = np.zeros((blocks, B))
        np.maximum.at(grown, owner, stray)
        coarse = self._world_gap(centres[middle], self._body_radius[None, :] + grown, limit=query_distance)
        k, b, o = np.nonzero(coarse < query_distance)
        if len(k) * _GAP_BLOCK > 0.5 * M * B * O:  # little to spare: the plain pass is cheaper
            return np.nonzero(self._world_gap(centres, limit=query_distance) < query_distance)
        if not len(k):
            empty = np.zeros(0, dtype=np.int64)
            return empty, empty, empty
        # Every state of each selected block, in (state, body, obstacle) order.
        first = k * _GAP_BLOCK
        size = np.minimum(first + _GAP_BLOCK, M) - first
        offset = np.arange(size.sum()) - np.repeat(np.cumsum(size) - size, size)
        m = np.repeat(first, size) + offset
        b, o = np.repeat(b, size), np.repeat(o, size)
        order = np.argsort((m * B + b) * O + o, kind="stable")
        m, b, o = m[order], b[order], o[order]
        gap = self._pair_gap(centres[m, b], self._body_radius[b], o)
        keep = gap < query_distance
        return m[keep], b[keep], o[keep]

    def _pair_gap(self, centres, radius, o) -> np.ndarray:
        """`_world_gap` of single pairs: balls (centres (K, 3), radii (K,)) against obstacles o (K,)."""
        R = self._obs_pose[o, :3, :3]
        local = np.einsum("ki,kij->kj", centres, R) - self._obs_offset[o]
        lo, hi = self._obs_bounds[o, 0], self._obs_bounds[o, 1]
        out = np.maximum(np.maximum(lo - local, local - hi), 0.0)
        return np.sqrt(np.einsum("ki,ki->k", out, out)) - radius

    def _world_gap(self, centres, radius=None, limit: float = np.inf) -> np.ndarray:
        """Lower bounds (M, B, O) on the distance of every body's bounding sphere (centres
        (M, B, 3), radii (M, B), default the bodies' own) to every obstacle's box; inf where
        the pair is not checked. With many obstacles (a point cloud's boxes) they are first
        bounded through their clusters' boxes (`_clusters`); entries whose cluster is at
        least `limit` (m) away keep that cluster bound, a lower bound too."""
        M, B, O = centres.shape[0], centres.shape[1], len(self.obstacles)
        rad = self._body_radius[None, :] if radius is None else radius
        if self._clusters is not None:
            return self._clustered_gap(centres, np.broadcast_to(rad, (M, B)), limit)
        R = self._obs_pose[:, :3, :3]
        # local_i = sum_j (c - t)_j R_ji for every obstacle at once: one (M B, 3) x (3, 3 O) product.
        local = (centres.reshape(-1, 3) @ R.transpose(1, 0, 2).reshape(3, 3 * O)).reshape(M, B, O, 3)
        local -= self._obs_offset
        lo, hi = self._obs_bounds[:, 0], self._obs_bounds[:, 1]
        out = np.maximum(np.maximum(lo - local, local - hi), 0.0)  # per axis, outside the box
        gap = np.sqrt(np.einsum("mboi,mboi->mbo", out, out)) - rad[:, :, None]
        gap[:, self._pair_id[:, :len(self.obstacles)] < 0] = np.inf
        return gap

    def _fits_inside(self, centres, radius, o) -> np.ndarray:
        """Whether each ball (centres (K, 3) world, radii (K,) m) lies inside obstacle o[k]'s
        bounding box (K,) bool: only those can be engulfed by the obstacle (`_engulfed`)."""
        if not len(o):
            return np.zeros(0, dtype=bool)
        T = self._obs_pose[o]
        local = np.einsum("kji,kj->ki", T[:, :3, :3], centres - T[:, :3, 3])
        inner = np.minimum(local - self._obs_bounds[o, 0], self._obs_bounds[o, 1] - local).min(axis=1)
        return (inner >= radius) & (radius <= self._obs_inradius[o])

    def _clustered_gap(self, centres, radius, limit) -> np.ndarray:
        """`_world_gap` through the obstacle clusters: (M, B, O) lower bounds."""
        members, starts, box_lo, box_hi = self._clusters
        O = len(self.obstacles)
        cluster_gap = (np.linalg.norm(centres[:, :, None] - np.clip(centres[:, :, None], box_lo, box_hi), axis=3)
                       - radius[:, :, None])  # (M, B, C)
        gap = np.repeat(cluster_gap, np.diff(starts), axis=2)[:, :, np.argsort(members)]  # each obstacle its cluster's
        m, b, c = np.nonzero(cluster_gap < limit)
        if len(m):
            size = starts[c + 1] - starts[c]
            o = members[np.repeat(starts[c], size) + np.arange(size.sum()) - np.repeat(np.cumsum(size) - size, size)]
            m, b = np.repeat(m, size), np.repeat(b, size)
            T = self._obs_pose[o]
            local = np.einsum("kji,kj->ki", T[:, :3, :3], centres[m, b] - T[:, :3, 3])
            lo, hi = self._obs_bounds[o, 0], self._obs_bounds[o, 1]
            out = np.maximum(np.maximum(lo - local, local - hi), 0.0)  # as in `_world_gap`, bit for bit
            gap[m, b, o] = np.sqrt(np.einsum("ki,ki->k", out, out)) - radius[m, b]
        gap[:, self._pair_id[:, :O] < 0] = np.inf
        return gap

    @staticmethod
    def _cluster_obstacles(poses, bounds, cell: float = 0.15):
        """Obstacles grouped by the cell (side `cell`, m) of their centre: (members (O,) in
        cluster order, cluster starts (C + 1,), cluster boxes lo, hi (C, 3), world frame, each
        holding its members' boxes)."""
        corners = np.stack(np.meshgrid([0, 1], [0, 1], [0, 1], indexing="ij"), -1).reshape(8, 3)
        local = bounds[:, 0][:, None] + corners[None] * (bounds[:, 1] - bounds[:, 0])[:, None]  # (O, 8, 3)
        world = np.einsum("oij,okj->oki", poses[:, :3, :3], local) + poses[:, None, :3, 3]
        lo, hi = world.min(axis=1), world.max(axis=1)
        key = np.floor((lo + hi) / 2 / cell).astype(np.int64)
        _, cluster = np.unique(key, axis=0, return_inverse=True)
        cluster = cluster.reshape(-1)
        members = np.argsort(cluster, kind="stable")
        counts = np.bincount(cluster)
        starts = np.concatenate([[0], np.cumsum(counts)])
        box_lo = np.minimum.reduceat(lo[members], starts[:-1], axis=0)
        box_hi = np.maximum.reduceat(hi[members], starts[:-1], axis=0)
        return members, starts, box_lo, box_hi

    def swept_distances(self, positions, query_distance: float = np.inf, exact_at: float = 0.0) -> ContactSet:
        """Robot-vs-world pairs for each segment q_k -> q_{k+1} of positions (M, n).

        Each body is replaced by the convex hull of its geometry at both ends of the segment
        (a sphere by the exact capsule). `alpha` splits the witness point between the two
        waypoints, so an optimizer can split the gradient between them. `exact_at`: see
        `distances_from_frames`.
        """
        q = np.atleast_2d(np.asarray(positions, dtype=float))
        frames = self.robot.kinematics(q).frames
        return self.swept_distances_from_frames(frames, query_distance, exact_at=exact_at)

    def swept_distances_from_frames(self, frames, query_distance=np.inf, discrete=None, midpoints=None,
                                    exact_at=0.0) -> ContactSet:
        """As `swept_distances`, from precomputed link frames (M, L, 4, 4).

        Optional discrete results sharpen the prefilter so that most hulls need not be built:
        `discrete` = (ContactSet of these frames, the query distance it used) and
        `midpoints` = (frames (M-1, L, 4, 4) of the segment midpoints q_k/2 + q_{k+1}/2, their
        ContactSet, its query distance). The swept hull of a body lies within D of the body
        at either end and within D_m of it at the midpoint (D, D_m: largest displacements of
        its hull points), so its distance is at least max(d_k - D, d_{k+1} - D, d_mid - D_m).
        A sensor obstacle gives one row per segment and body: its nearest box, within
        `cloud_collision.nearest_tolerance(d, exact_at)` (see `distances_from_frames`).
        """
        if self._cloud is not None:
            return self._cloud.swept(frames, query_distance, discrete, midpoints, exact_at)
        poses = self.body_poses(frames)
        centres = self._sphere_centres(poses)
        M = poses.shape[0]
        if M < 2 or not len(self.world_pairs):
            return ContactSet.empty(swept=True)
        S, P = M - 1, len(self.world_pairs)
        s_idx, p_idx = np.divmod(np.arange(S * P), P)
        b_idx, o_idx = self.world_pairs[p_idx, 0], self.world_pairs[p_idx, 1]
        radius = self._body_radius + 0.5 * np.linalg.norm(centres[1:] - centres[:-1], axis=2)  # (S, B)
        gap = self._world_gap(0.5 * (centres[1:] + centres[:-1]), radius,
                              limit=query_distance)[:, self.world_pairs[:, 0], self.world_pairs[:, 1]].ravel()
        excess = self._hull_excess[b_idx]
        if discrete is not None:
            contacts, used_query = discrete
            bound = self._pair_bounds(contacts, used_query, M)
            motion = self._hull_motion(poses[:-1], poses[1:])  # (S, B)
            lower = np.maximum(bound[s_idx, p_idx], bound[s_idx + 1, p_idx]) - motion[s_idx, b_idx] - excess
            gap = np.maximum(gap, lower)
        if midpoints is not None:
            mid_frames, contacts, used_query = midpoints
            mid_poses = self.body_poses(mid_frames)
            bound = self._pair_bounds(contacts, used_query, S)
            motion = np.maximum(self._hull_motion(poses[:-1], mid_poses), self._hull_motion(mid_poses, poses[1:]))
            gap = np.maximum(gap, bound[s_idx, p_idx] - motion[s_idx, b_idx] - excess)
        cand = np.nonzero(gap < query_distance)[0]
        cs, cb, co = s_idx[cand], b_idx[cand], o_idx[cand]  # segment-major: cs is non-decreasing
        moved = np.abs(poses[1:] - poses[:-1]).max(axis=(2, 3)) >= 1e-12  # (S, B)
        # The separation of each candidate's swept hull (a polytope body's hull vertices at both
        # ends of its segment) from the obstacle's box along the box's own axes: a lower bound
        # on the hull's distance that needs neither the hull's points nor FCL (tight for boards,
        # walls; `_box_separation`).
        keep = np.ones(len(cand), dtype=bool)
        sel = np.nonzero(~self._sphere_body[cb] & moved[cs, cb])[0]
        if len(sel):
            s, b, o = cs[sel], cb[sel], co[sel]
            separation = self._box_separation(poses[..., :3, :3], poses[..., :3, 3], (s, s + 1), b, o)
            keep[sel] = separation - self._hull_excess[b] < query_distance
            sel = sel[keep[sel]]
            if len(sel):  # then along the line from the box to the body (diagonal to a box)
                line = self._line_separation(poses, centres, (cs[sel], cs[sel] + 1), cb[sel], co[sel])
                keep[sel] = line - self._hull_excess[cb[sel]] < query_distance
        kept = np.nonzero(keep)[0]
        cs, cb, co = cs[kept], cb[kept], co[kept]
        # Candidates answered from the pair's contacts at the segment's ends and midpoint,
        # without FCL: a separating axis along a contact normal, or a contact at one end that
        # is also the swept hull's (see `_contact_certificates`).
        answered, certified = self._contact_certificates(cs, cb, co, poses, moved, discrete, midpoints, query_distance)
        # The hull points (both poses) of the polytope bodies' segments that FCL measures, body by body.
        stacked = {}  # body -> (segments (sorted), their hull points (K, 2V, 3))
        ask = np.nonzero(~answered)[0]
        for b in np.unique(cb[ask]).tolist():
            segs = np.unique(cs[ask][cb[ask] == b])
            segs = segs[moved[segs, b]]
            if self._sphere_body[b] or not len(segs):
                continue
            vertices = self._swept_model(b)
            T0, T1 = poses[segs, b], poses[segs + 1, b]
            stacked[b] = (segs, np.concatenate([vertices @ T0[:, :3, :3].transpose(0, 2, 1) + T0[:, None, :3, 3],
                                                vertices @ T1[:, :3, :3].transpose(0, 2, 1) + T1[:, None, :3, 3]],
                                               axis=1))
        rows = list(certified)
        hulls = {}
        for j in ask.tolist():
            s, b, o = int(cs[j]), int(cb[j]), int(co[j])
            fallback = 0.5 * (centres[s, b] + centres[s + 1, b]) - self._obs_pose[o, :3, 3]
            key = (s, b)
            if key not in hulls:
                at = _stacked_points(stacked, s, b)
                hulls[key] = (None if not moved[s, b] else self._swept_hull(b, at, poses[s, b], poses[s + 1, b])
                              if at is not None else self._swept_hull_of(b, poses[s, b], poses[s + 1, b]))
            hull = hulls[key]
            if hull is None:  # the body did not move
                d, pa, pb = self._exact(self._set_pose(b, poses[s, b]), self._obs_fcl[o])
                if d < query_distance:
                    rows.append((j, (s, b, -1, o, d, pa, pb, self._normal(d, pa, pb, fallback), 1.0, pa)))
                continue
            d, pa, pb = self._exact(hull.fcl_object(self.backend), self._obs_fcl[o])
            if d - hull.excess >= query_distance:
                continue
            n = self._normal(d, pa, pb, fallback)
            alpha, w0, w1 = hull.split(pa, n)
            if hull.excess:  # the answer for the hull grown by `excess`: its witnesses move out by that
                d, w0, w1 = d - hull.excess, w0 - hull.excess * n, w1 - hull.excess * n
            rows.append((j, (s, b, -1, o, d, w0, pb, n, alpha, w1)))
        rows.sort(key=lambda r: r[0])
        return _rows_to_set([r for _, r in rows], swept=True)

    def _lowest_along(self, ends, b, u) -> np.ndarray:
        """(K, E): the least u[k] . p (world, u unit) over body b[k]'s hull vertices p at each
        of the poses `ends` (a list of E arrays (K, 4, 4)): u.t + min_v (R^T u).v, one product
        per body (`_vertex_ranges`), no hull points made."""
        rows = np.stack([np.einsum("kji,kj->ki", T[:, :3, :3], u) for T in ends], axis=1)  # in the body's frame
        low = self._vertex_ranges(b, rows.reshape(-1, 3), want=(True, False))[0].reshape(len(u), -1)
        low += np.stack([np.einsum("ki,ki->k", u, T[:, :3, 3]) for T in ends], axis=1)
        return low

    def _line_separation(self, poses, centres, states, b, o) -> np.ndarray:
        """Lower bounds (K,) on the distance to obstacle o[k] of body b[k] at the states
        `states` (a tuple of index arrays (K,): a segment's two ends for its swept hull, or one
        state): the gap along the line from the nearest point of the obstacle's bounding
        box to the mean of the body's bounding-sphere centres there, between the body's hull
        vertices at those poses and the obstacle's support; -inf where that mean is inside the
        box. A body beside a box's edge or corner is separated along none of the box's own
        axes, but along this line. (The swept query uses it: over the 70 mbm-dev plans 4,115
        hulls were built only to be found beyond its query, 2,577 of them 5 cm or more away.
        For the discrete queries it did not pay: most pairs that pass the box's axes there are
        within the query.)"""
        To = self._obs_pose[o]
        mid = sum(centres[m, b] for m in states) / len(states)
        local = np.einsum("kji,kj->ki", To[:, :3, :3], mid - To[:, :3, 3])  # in the obstacle's frame
        out = local - np.clip(local, self._obs_bounds[o, 0], self._obs_bounds[o, 1])
        length = np.sqrt(np.einsum("ki,ki->k", out, out))
        bound = np.full(len(b), -np.inf)
        k = np.nonzero(length > 1e-9)[0]
        if not len(k):
            return bound
        b, o = b[k], o[k]
        u = np.einsum("kij,kj->ki", To[k, :3, :3], out[k] / length[k, None])  # world, from the box to the body
        low = self._lowest_along([poses[m[k], b] for m in states], b, u)
        support = np.empty(len(k))
        for obstacle in np.unique(o).tolist():
            at = np.nonzero(o == obstacle)[0]
            support[at] = self._support_many(obstacle, u[at])
        bound[k] = low.min(axis=1) - support
        return bound

    def _contact_certificates(self, cs, cb, co, poses, moved, discrete, midpoints, query_distance):
        """Swept candidates (segment cs, body cb, obstacle co; arrays (K,)) answered from the
        discrete contacts of the same pair at the segment's ends (`discrete`) and midpoint
        (`midpoints`), in one pass over all candidates without FCL. `moved` (S, B): which
        bodies move over which segment.

        For every contact normal n of the pair, the hull's points (a polytope body's hull
        vertices at both poses) give min_p n.p; with the obstacle's support max_x n.x that is a separating axis, a
        lower bound on the hull's distance: at least the query distance, the pair is
        answered (no row). Else, for a polytope body, a contact (d, n) at one end is the
        hull's own answer when no point of the other end reaches further along -n than the
        body at that end (the subset test: both hulls share the supporting plane, and for a
        penetrating pair EPA's depth along n is attained by both); the witness then lies at
        that end (alpha 1 at q_k, 0 at q_{k+1}). The lowest such distance of the pair is
        taken (contacts in the order discrete, midpoint, each by row). Returns (answered (K,)
        bool, [(candidate, row)]) with the rows of the answered pairs within the query.
        """
        K = len(cs)
        answered = np.zeros(K, dtype=bool)
        certified = []
        sources = [(discrete[0] if discrete is not None else None, ((0, 0), (-1, 1))),
                   (midpoints[1] if midpoints is not None else None, ((0, -1),))]
        parts = []  # per contact entry: segment, body, obstacle, row, side (-1: midpoint), source
        for src, (contacts, offsets) in enumerate(sources):
            if contacts is None or not K:
                continue
            w = np.nonzero(contacts.obstacle >= 0)[0]
            for off, side in offsets:
                parts.append(np.stack([contacts.config[w] + off, contacts.body[w], contacts.obstacle[w], w,
                                       np.full(len(w), side), np.full(len(w), src)], axis=1))
        if not parts:
            return answered, certified
        entries = np.concatenate(parts).astype(np.int64)
        # Entry order within a pair as the contacts come: discrete before midpoint, then by row.
        entries = entries[np.lexsort((entries[:, 3], entries[:, 5]))]
        B, O = len(self.robot.collision_bodies), len(self.obstacles)
        cand_key = (cs.astype(np.int64) * B + cb) * O + co
        by_key = np.argsort(cand_key, kind="stable")
        e_key = (entries[:, 0] * B + entries[:, 1]) * O + entries[:, 2]
        pos = np.clip(np.searchsorted(cand_key[by_key], e_key), 0, max(K - 1, 0))
        hit = (entries[:, 0] >= 0) & (cand_key[by_key][pos] == e_key)
        # Only candidates of polytope bodies that moved.
        e_cand = by_key[pos]
        hit[hit] = moved[entries[hit, 0], entries[hit, 1]] & ~self._sphere_body[entries[hit, 1]]
        entries, e_cand = entries[hit], e_cand[hit]
        if not len(entries):
            return answered, certified
        normal = np.empty((len(entries), 3))
        for src, (contacts, _) in enumerate(sources):
            sel = entries[:, 5] == src
            if sel.any():
                normal[sel] = contacts.normal[entries[sel, 3]]
        E = len(entries)
        # min_p n.p over the body's vertices at each end of the segment
        s, b = entries[:, 0], entries[:, 1]
        heights = self._lowest_along([poses[s, b], poses[s + 1, b]], b, normal)
        first, second = heights[:, 0], heights[:, 1]
        lowest = np.minimum(first, second)
        side = entries[:, 4]
        own = np.where(side == 1, second, first)
        other = np.where(side == 1, first, second)
        support = np.empty(E)
        for o in np.unique(entries[:, 2]).tolist():
            sel = np.nonzero(entries[:, 2] == o)[0]
            support[sel] = self._support_many(o, normal[sel])
        separation = np.full(K, -np.inf)
        np.maximum.at(separation, e_cand, lowest - support)
        answered |= separation >= query_distance
        # Contacts at one end that are the hull's answer, lowest distance first per pair.
        ok = self._hull_is_shape[entries[:, 1]] & (entries[:, 4] >= 0) & (other >= own - _SWEPT_CERTIFICATE) & ~answered[e_cand]
        idx = np.nonzero(ok)[0]
        if len(idx):
            contacts = discrete[0]
            dist = contacts.distance[entries[idx, 3]]
            idx = idx[np.lexsort((idx, dist, e_cand[idx]))]  # by candidate, distance, entry order
            first_of = np.ones(len(idx), dtype=bool)
            first_of[1:] = e_cand[idx[1:]] != e_cand[idx[:-1]]
            chosen = idx[first_of]
            answered[e_cand[chosen]] = True
            chosen = chosen[contacts.distance[entries[chosen, 3]] < query_distance]
            if len(chosen):
                j, i, side = e_cand[chosen], entries[chosen, 3], entries[chosen, 4]
                s, b = cs[j], cb[j]
                here, there = poses[s + side, b], poses[s + 1 - side, b]  # the contact's end, the other end
                pa = contacts.point[i]
                moved_to = _carried_many(pa, here, there)  # the same body point at the other end
                for k, (jk, ik, sk) in enumerate(zip(j.tolist(), i.tolist(), side.tolist())):
                    w0, w1 = (pa[k], moved_to[k]) if sk == 0 else (moved_to[k], pa[k])
                    certified.append((jk, (int(s[k]), int(b[k]), -1, int(co[jk]), contacts.distance[ik], w0,
                                           contacts.other_point[ik], contacts.normal[ik], 1.0 - sk, w1)))
        return answered, certified

    def _support(self, o, n) -> float:
        """Support value max_x n.x of obstacle o over its shape, for a world direction n (3,)."""
        return float(self._support_many(o, np.asarray(n, float)[None])[0])

    def _support_many(self, o, directions) -> np.ndarray:
        """Support values (G,) of obstacle o along world directions (G, 3), exact for every
        shape. With them, min_p n.p - max_x n.x is a lower bound on any convex body's distance
        to the obstacle (a separating axis)."""
        T = self._obs_pose[o]
        u = directions @ T[:3, :3]  # the directions in the obstacle's frame
        return directions @ T[:3, 3] + self.obstacles[o].shape.support(u)

    def _swept_model(self, b):
        """The vertices (V, 3) that body b's swept hulls are made of (shape frame): its hull's
        vertices; () for a sphere (its swept hull is a capsule). FCL gets a subset of them
        (`_swept_fcl`, `SWEPT_MODEL_TOLERANCE`)."""
        return self._swept_models[b]

    def _swept_hull_of(self, b, T0, T1) -> _SweptHull | None:
        """Body b's swept hull between poses T0 and T1, as FCL sees it; None when it does not move."""
        hull = _SweptHull.build(self.robot.collision_bodies[b], self._swept_model(b), T0, T1)
        return hull if hull is None or hull.capsule is not None else self._swept_hull(b, hull.points, T0, T1)

    def _swept_hull(self, b, points, T0, T1) -> _SweptHull:
        """Body b's swept hull from its model's points at T0 and T1 (2V, 3), as FCL sees it."""
        subset, excess = self._swept_fcl[b]
        return _SweptHull.of_points(points if subset is None else points[subset], T0, T1, excess)

    def _pair_bounds(self, contacts: ContactSet, used_query: float, M: int) -> np.ndarray:
        """Lower bounds (M, P) on every world pair's distance from a discrete query's result."""
        bound = np.full((M, len(self.world_pairs)), used_query)
        world_rows = contacts.obstacle >= 0
        pid = self._pair_id[contacts.body[world_rows], contacts.obstacle[world_rows]]
        ok = pid >= 0
        np.minimum.at(bound, (contacts.config[world_rows][ok], pid[ok]), contacts.distance[world_rows][ok])
        return bound

    def _hull_motion(self, poses_a, poses_b, centres_a=None, centres_b=None) -> np.ndarray:
        """Upper bound (S, B) on the displacement of any point of each body between two poses, m
        (the poses' bounding-sphere centres when the caller has them).

        A point at distance <= r from the bounding-sphere centre c moves by at most
        |c_b - c_a| + 2 sin(theta / 2) r, theta the rotation angle between the poses.
        """
        ca = self._sphere_centres(poses_a) if centres_a is None else centres_a
        cb = self._sphere_centres(poses_b) if centres_b is None else centres_b
        chord = _rotation_change(poses_a[..., :3, :3], poses_b[..., :3, :3])  # = 2 sin(theta / 2)
        return np.linalg.norm(cb - ca, axis=-1) + chord * self._body_radius

    # ----------------------------------------------------------------- summaries

    def describe_pair(self, contacts: ContactSet, i: int) -> str:
        """Human-readable name of pair `i` of `contacts`, e.g. 'panda_hand - shelf_top'."""
        a = self.robot.collision_bodies[contacts.body[i]].link
        if contacts.obstacle[i] >= 0:
            return f"{a} - {self.obstacles[contacts.obstacle[i]].name}"
        return f"{a} - {self.robot.collision_bodies[contacts.other_body[i]].link} (self)"

    def static_distances(self) -> list:
        """(pair name, signed distance m) of the static pairs within `_STATIC_QUERY` (10 cm),
        nearest first: links that no planning joint moves, against the obstacles or each other
        (one distance per link pair).

        Their distance is the same in every plan, so they are left out of the optimization and
        of the dense check; a base touching its table is reported here instead."""
        if self._static is None:
            frames = self.robot.kinematics(np.zeros(self.robot.dof)).frames
            poses = self.body_poses(frames)[0]
            centres = self._sphere_centres(poses[None])[0]
            bodies = self.robot.collision_bodies
            found: dict = {}
            static_pairs = self.static_world_pairs
            if self._cloud is not None:  # a sensor obstacle: its nearest box to each static body
                found.update(self._cloud.static_distances(poses, _STATIC_QUERY))
                static_pairs = static_pairs[self._obs_group[static_pairs[:, 1]] < 0]
            for b, o in static_pairs:
                box = self._obs_bounds[o]
                T = self._obs_pose[o]
                local = T[:3, :3].T @ (centres[b] - T[:3, 3])
                if np.linalg.norm(local - np.clip(local, box[0], box[1])) - self._body_radius[b] > _STATIC_QUERY:
                    continue
                inside = self._engulfed(centres[b], self._body_radius[b], o)  # no EPA on a deep penetration
                d = inside[0] if inside is not None else self._exact(self._set_pose(b, poses[b]), self._obs_fcl[o])[0]
                name = f"{bodies[b].link} - {self.obstacles[o].name} (static)"
                found[name] = min(found.get(name, np.inf), float(d))
            for a, c in self.static_self_pairs:
                if (np.linalg.norm(centres[a] - centres[c]) - self._body_radius[a] - self._body_radius[c]
                        > _STATIC_QUERY):
                    continue
                d = self._exact(self._set_pose(a, poses[a]), self._set_pose(c, poses[c]))[0]
                name = f"{bodies[a].link} - {bodies[c].link} (static, self)"
                found[name] = min(found.get(name, np.inf), float(d))
            self._static = sorted(found.items(), key=lambda item: item[1])
        return list(self._static)

    def static_contacts(self, within: float) -> list:
        """`static_distances` closer than `within` (m): static pairs touching, penetrating or
        inside the safety margin."""
        return [(name, d) for name, d in self.static_distances() if d < within]

    def is_collision_free(self, positions, margin: float = 0.0) -> np.ndarray:
        """Mask (M,) of configurations whose every checked pair is at least `margin` (m) apart."""
        q = np.atleast_2d(np.asarray(positions, dtype=float))
        contacts = self.distances(q, query_distance=margin)
        ok = np.ones(len(q), dtype=bool)
        ok[contacts.config[contacts.distance < margin]] = False
        return ok


class _FclObjects:
    """The obstacles' collision objects (in `backend`'s library), each made on first use (a
    point cloud's thousands of boxes are mostly never near the robot)."""

    __slots__ = ("_backend", "_made", "_obstacles")

    def __init__(self, obstacles, backend):
        self._obstacles = obstacles
        self._made = [None] * len(obstacles)
        self._backend = backend

    def __len__(self) -> int:
        return len(self._made)

    def __getitem__(self, i):
        obj = self._made[i]
        if obj is None:
            o = self._obstacles[i]
            obj = self._made[i] = self._backend.obstacle(o.shape, o.pose)
        return obj


def _local_bounds(shapes) -> np.ndarray:
    """`Shape.local_bounds` (S, 2, 3) of many shapes, boxes (a point cloud's) in one go."""
    out = np.empty((len(shapes), 2, 3))
    boxes = [i for i, s in enumerate(shapes) if type(s) is Box]
    if boxes:
        half = 0.5 * np.array([shapes[i].size for i in boxes], float)
        out[boxes, 0], out[boxes, 1] = -half, half
    for i, s in enumerate(shapes):
        if type(s) is not Box:
            out[i] = s.local_bounds()
    return out


def _rotation_change(Ra: np.ndarray, Rb: np.ndarray) -> np.ndarray:
    """||Rb - Ra||_2 of rotations (..., 3, 3): the farthest a unit vector moves between them,
    2 sin(theta / 2) for the angle theta of Ra^T Rb. Computed as sqrt(||Rb - Ra||_F^2 / 2),
    equal for rotations (singular values 2 sin(theta / 2) twice and 0), without the
    cancellation of sqrt(3 - trace) at small angles."""
    D = (Rb - Ra).reshape(Ra.shape[:-2] + (9,))
    return np.sqrt(0.5 * np.einsum("...i,...i->...", D, D))


def _separated_bounds(lower: np.ndarray) -> np.ndarray:
    """The positive lower bounds (K,) kept, the others -inf: a bound of zero or less (bounding
    spheres or boxes that overlap) says nothing about how deep a pair penetrates, so such a
    pair is never left out of a state's smallest distance (`distances_from_frames(...,
    state_minimum=True)`)."""
    return np.where(lower > 0.0, lower, -np.inf)


def _confirmed_distance(distance, a, b, confirm_below: float) -> tuple:
    """(d, witness on a, witness on b, FCL calls) of `distance(a, b)` (a backend's); an answer
    between 0 and `confirm_below` (m) is measured again with a and b swapped and the smaller
    kept (GJK's early stops err only upward; see `CollisionWorld.distances_from_frames`)."""
    d, pa, pb = distance(a, b)
    if not 0.0 < d < confirm_below:
        return d, pa, pb, 1
    d2, qb, qa = distance(b, a)
    return (d2, qa, qb, 2) if d2 < d else (d, pa, pb, 2)


def _answered(last: tuple | None, bound: float) -> tuple:
    """A pair's motion-bound state after an exact answer whose bound (distance + travel so far,
    less the slack) is `bound`: (that bound, the smaller of it and the previous answer's, or
    -inf while there is no previous answer). States are skipped on the second entry only."""
    return (bound, -np.inf if last is None else min(last[0], bound))


def _cumulative(steps: np.ndarray) -> np.ndarray:
    """Running sums (M, ...) of steps (M - 1, ...) from 0 at the first state."""
    out = np.zeros((len(steps) + 1,) + steps.shape[1:])
    np.cumsum(steps, axis=0, out=out[1:])
    return out


def _joint_travel(positions: np.ndarray, arms: tuple) -> np.ndarray:
    """(M, P) how far one body of each pair can have moved relative to the other from state 0
    to state m of positions (M, n): per step sum_j |dq_j| arm_j (`Robot.lever_arms`), the
    smaller of the two views (arms: (n, P) for each)."""
    step = np.abs(np.diff(positions, axis=0))
    with np.errstate(invalid="ignore"):  # 0 * inf: a joint that did not move
        travel = np.minimum(step @ arms[0], step @ arms[1])
    return _cumulative(np.where(np.isnan(travel), np.inf, travel))


def _normals(d, pa, pb, fallback) -> np.ndarray:
    """`CollisionWorld._normal` for many pairs: d (P,), pa, pb, fallback (P, 3)."""
    v = pa - pb
    norm = np.sqrt(np.einsum("pi,pi->p", v, v))
    ok = norm > 1e-9
    n = v / np.where(ok, norm, 1.0)[:, None]
    n[ok & (d < 0)] *= -1.0
    if not ok.all():
        f = fallback[~ok]
        fn = np.sqrt(np.einsum("pi,pi->p", f, f))
        n[~ok] = np.where((fn > 1e-12)[:, None], f / np.where(fn > 1e-12, fn, 1.0)[:, None], [0.0, 0.0, 1.0])
    return n


def _sphere_to_primitive(centre, radius, shape, pose):
    """Exact signed distance of a sphere (centre (3,), world; radius, m) to an obstacle whose
    shape has a closed form (`Shape.sphere_distance`).

    Returns (distance, witness on the sphere, witness on the obstacle, unit normal from the
    obstacle to the sphere), all in world coordinates.
    """
    R, t = pose[:3, :3], pose[:3, 3]
    d, surface, normal, _ = shape.sphere_distance(R.T @ (centre - t), radius)
    n_world = R @ normal
    return d, centre - radius * n_world, R @ surface + t, n_world


def _rows_to_set(rows, swept: bool) -> ContactSet:
    if not rows:
        return ContactSet.empty(swept)
    if not swept:
        m, b, c, o, d, pa, pb, n = zip(*rows)
        pa = np.array(pa)
        return ContactSet(np.array(m), np.array(b), np.array(c), np.array(o), np.array(d), pa,
                          np.array(pb), np.array(n), np.ones(len(rows)), pa.copy(), False)
    s, b, c, o, d, w0, pb, n, alpha, w1 = zip(*rows)
    return ContactSet(np.array(s), np.array(b), np.array(c), np.array(o), np.array(d), np.array(w0),
                      np.array(pb), np.array(n), np.array(alpha), np.array(w1), True)


def _rotation_z_to(direction: np.ndarray) -> np.ndarray:
    """A rotation (3, 3) taking the z axis to the unit `direction`."""
    z = direction
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return np.column_stack([x, y, z])


class _SweptHull:
    """The convex hull of one body at two poses, as an FCL object, with the bookkeeping to
    split a witness point on it between the two poses.

    `points` are the body's hull vertices at both poses, or a subset of them within `excess`
    (m) of every vertex (`SWEPT_MODEL_TOLERANCE`); FCL gets them as a bare point set, since
    GJK and EPA need only the support function, so no triangulation is ever built. The
    caller lowers FCL's answer by `excess`: the answer for these points' hull grown by a
    ball of that radius, which holds the whole swept hull.

    Splitting (TrajOpt, Schulman et al. 2014, sec. V, with support points): the witness p on
    the hull lies in the hull's face whose outward normal is -n (n: the contact normal, from
    the obstacle to the robot), i.e. p = sum_i l_i v_i over the points v_i of the set on the
    supporting plane, l >= 0, sum l = 1, found by a small non-negative least squares. Then
    alpha = sum of the l_i of the pose-0 points, and p0, p1 are the l-weighted means of each
    pose's points: the gradient alpha n^T J(q_k, p0) + (1 - alpha) n^T J(q_{k+1}, p1) is the
    derivative of the swept distance while the closest feature stays the same.
    """

    __slots__ = ("_object", "capsule", "excess", "first", "points", "poses")

    @staticmethod
    def build(body, model, T0, T1):
        """The hull of `body` between poses T0 and T1 (model: `CollisionWorld._swept_model`);
        None when the body does not move."""
        if np.abs(T1 - T0).max() < 1e-12:
            return None
        h = _SweptHull()
        h.poses = (T0, T1)
        h._object, h.excess = None, 0.0
        if isinstance(body.shape, Sphere):  # exact: a capsule between the two centres
            a = T0[:3, :3] @ body.sphere_center + T0[:3, 3]
            b = T1[:3, :3] @ body.sphere_center + T1[:3, 3]
            length = np.linalg.norm(b - a)
            if length < 1e-12:
                return None
            h.capsule = (a, b, body.shape.radius)
            return h
        return _SweptHull.of_points(np.concatenate([model @ T0[:3, :3].T + T0[:3, 3], model @ T1[:3, :3].T + T1[:3, 3]]),
                                    T0, T1)

    @staticmethod
    def of_points(points, T0, T1, excess: float = 0.0):
        """The hull of a body whose hull vertices at T0 and T1 are `points` (2V, 3), in that order;
        `excess` (m): how far the body's whole swept hull may stick out of theirs."""
        h = _SweptHull()
        h.poses, h._object, h.capsule, h.excess = (T0, T1), None, None, excess
        h.points = points
        h.first = np.arange(len(points)) < len(points) // 2
        return h

    def fcl_object(self, backend):
        """The hull's collision object in `backend`'s library (`scopt.distance_backend`), built
        on first use."""
        if self._object is None:
            if self.capsule is not None:
                a, b, radius = self.capsule
                length = float(np.linalg.norm(b - a))
                self._object = backend.capsule(radius, length, _rotation_z_to((b - a) / length), 0.5 * (a + b))
            else:
                self._object = backend.hull(self.points)
        return self._object

    def split(self, witness: np.ndarray, normal: np.ndarray):
        """(alpha, p0, p1) for a witness point on the hull; see the class docstring."""
        if self.capsule is not None:
            a, b, r = self.capsule
            axis = b - a
            centre = witness + r * normal  # the witness sits r below the closest centre
            t = min(max(float((centre - a) @ axis / (axis @ axis)), 0.0), 1.0)
            return 1.0 - t, a - r * normal, b - r * normal
        height = self.points @ normal  # the witness side of the hull minimizes n.p
        lowest = height.min()
        lam = idx = None
        for tol in (1e-6, 1e-4, 1e-3):
            idx = np.nonzero(height <= lowest + tol)[0]
            lam, err = _convex_weights(self.points[idx], witness)
            if err <= 1e-6:
                break
        else:  # an unreliable normal (touching bodies): the nearest points reproduce the witness
            idx = np.sort(np.argsort(np.linalg.norm(self.points - witness, axis=1), kind="stable")[:8])
            lam, err = _convex_weights(self.points[idx], witness)
        first = self.first[idx]
        lam0, pts = lam[first], self.points[idx]
        alpha = float(lam0.sum())
        p0 = (lam0 @ pts[first]) / alpha if alpha > 1e-12 else None
        p1 = (lam[~first] @ pts[~first]) / (1.0 - alpha) if alpha < 1.0 - 1e-12 else None
        # A pose without weight: the same body point at that pose (it carries no gradient).
        if p0 is None:
            p0 = self.at_other_pose(p1, 1)
        if p1 is None:
            p1 = self.at_other_pose(p0, 0)
        return alpha, p0, p1

    def at_other_pose(self, point, side: int):
        """Where the body point at `point` (world, on pose `side`: 0 or 1) is at the other pose."""
        return _carried(point, *(self.poses if side == 0 else self.poses[::-1]))


def _stacked_points(stacked: dict, s: int, b: int):
    """Body b's hull points (2V, 3) over segment s from `stacked` (body -> (segments, points)),
    or None when they were not computed."""
    if b not in stacked:
        return None
    segs, pts = stacked[b]
    g = int(np.searchsorted(segs, s))
    return pts[g] if g < len(segs) and segs[g] == s else None


def _carried(point: np.ndarray, Ta: np.ndarray, Tb: np.ndarray) -> np.ndarray:
    """Where the body point at world `point` with the body at pose Ta (4, 4) is with it at Tb."""
    return Tb[:3, :3] @ (Ta[:3, :3].T @ (point - Ta[:3, 3])) + Tb[:3, 3]


def _carried_many(points: np.ndarray, Ta: np.ndarray, Tb: np.ndarray) -> np.ndarray:
    """`_carried` of K points (K, 3) with poses Ta, Tb (K, 4, 4): R_b R_a^T (p - t_a) + t_b."""
    local = np.einsum("kji,kj->ki", Ta[:, :3, :3], points - Ta[:, :3, 3])
    return np.einsum("kij,kj->ki", Tb[:, :3, :3], local) + Tb[:, :3, 3]


def _convex_weights(points: np.ndarray, target: np.ndarray):
    """Weights l >= 0, sum l = 1 (K,) with sum l_i points_i closest to target; and the miss, m."""
    # Python floats for the scalars: np.clip and np.linalg.norm cost 10-25 us on a scalar or a
    # 3-vector, this runs once per swept row (the same values: norm is sqrt(v . v)).
    K = len(points)
    if K == 1:
        v = points[0] - target
        return np.ones(1), math.sqrt(float(v @ v))
    D = (points - target).T  # (3, K)
    if K == 2:
        e = D[:, 1] - D[:, 0]
        t = min(max(float(-(D[:, 0] @ e) / max(e @ e, 1e-300)), 0.0), 1.0)
        lam = np.array([1.0 - t, t])
    else:
        scale = max(float(np.abs(D).max()), 1e-12)
        A = np.vstack([D / scale, np.ones((1, K))])
        b = np.zeros(4)
        b[3] = 1.0
        from scipy.optimize import nnls  # here: scipy.optimize is half of `import scopt`

        lam = nnls(A, b)[0]
        total = lam.sum()
        lam = lam / total if total > 1e-12 else np.full(K, 1.0 / K)
    miss = D @ lam
    return lam, math.sqrt(float(miss @ miss))
