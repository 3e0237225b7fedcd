"""CollisionWorld: signed distances between a robot and obstacles (and itself) through FCL.

Distances are in m, positive when apart and negative when penetrating. Every reported pair
carries witness points on both bodies and the unit normal pointing from the other body to
the robot body, so that d(q + dq) ~ d(q) + n^T J(q) dq.

Exact FCL calls are made only for pairs whose bounding volumes (a sphere around each robot
body, an oriented box around each obstacle) can be within the query distance.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import fcl
import numpy as np

from .errors import ModelError, UnknownNameError
from .geometry import Shape, Sphere, fcl_convex, hull_triangles, pose_matrix

_REQUEST = fcl.DistanceRequest(enable_nearest_points=True, enable_signed_distance=True)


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
        if (not np.allclose(R.T @ R, np.eye(3), atol=1e-6) or not np.isclose(np.linalg.det(R), 1.0, atol=1e-6)
                or not np.allclose(T[3], (0, 0, 0, 1))):
            raise ModelError(f"obstacle {self.name!r}: pose must be a rigid transform (a proper rotation, "
                             "last row 0 0 0 1)")
        if np.max(np.abs(T[:3, 3])) > MAX_POSITION:
            raise ModelError(f"obstacle {self.name!r}: position {T[:3, 3].tolist()} is beyond the limit of "
                             f"{MAX_POSITION:g} m from the origin")
        object.__setattr__(self, "pose", T)

    @staticmethod
    def at(name: str, shape: Shape, position=(0, 0, 0), quaternion_xyzw=(0, 0, 0, 1)) -> "Obstacle":
        """Obstacle placed by position (m) and quaternion (x, y, z, w), ROS order."""
        return Obstacle(name, shape, pose_matrix(position, quaternion_xyzw))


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
    def empty(swept: bool = False) -> "ContactSet":
        z = np.zeros(0)
        zi = np.zeros(0, dtype=int)
        z3 = np.zeros((0, 3))
        return ContactSet(zi, zi, zi, zi, z, z3, z3, z3, z, z3, swept)

    def select(self, mask) -> "ContactSet":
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
        self.obstacles = list(obstacles)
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
        self._body_fcl = [fcl.CollisionObject(b.shape.to_fcl(), fcl.Transform()) for b in bodies]
        self._body_link = np.array([b.link_index for b in bodies], dtype=int)
        self._body_origin = np.array([b.origin for b in bodies]).reshape(-1, 4, 4)
        self._body_centre = np.array([b.sphere_center for b in bodies]).reshape(-1, 3)
        self._body_radius = np.array([b.sphere_radius for b in bodies])
        # Obstacles: FCL objects (static) and oriented bounding boxes.
        self._obs_fcl = []
        for o in self.obstacles:
            obj = fcl.CollisionObject(o.shape.to_fcl(), fcl.Transform(o.pose[:3, :3], o.pose[:3, 3]))
            self._obs_fcl.append(obj)
        self._obs_pose = np.array([o.pose for o in self.obstacles]).reshape(-1, 4, 4)
        self._obs_bounds = np.array([o.shape.local_bounds() for o in self.obstacles]).reshape(-1, 2, 3)
        # World pairs (body, obstacle) that may be checked.
        self.world_pairs = np.array(
            [(b, oi) for b in self.body_indices for oi, o in enumerate(self.obstacles)
             if frozenset((bodies[b].link, o.name)) not in allowed], dtype=int).reshape(-1, 2)
        self._pair_id = np.full((len(bodies), max(1, len(self.obstacles))), -1, dtype=int)
        self._pair_id[self.world_pairs[:, 0], self.world_pairs[:, 1]] = np.arange(len(self.world_pairs))
        self._hull_excess = np.array([b.shape.hull_excess() for b in bodies])
        # GJK stops within ~1e-5 m on curved shapes; a sphere body against an obstacle with a
        # closed form (`Shape.sphere_distance`) is done exactly.
        closed_form = np.array([o.shape.sphere_distance(np.zeros(3), 1.0) is not None for o in self.obstacles], bool)
        sphere_body = np.array([isinstance(b.shape, Sphere) for b in bodies], bool)
        self._analytic = np.zeros((len(bodies), max(1, len(self.obstacles))), dtype=bool)
        self._analytic[:, :len(self.obstacles)] = sphere_body[:, None] & closed_form[None, :]
        # Self pairs (body_a, body_b).
        link_pairs = robot.self_collision_pairs(extra_allowed=allowed_pairs) if self_collision else []
        link_pairs = {frozenset(p) for p in link_pairs if p[0] in self.links and p[1] in self.links}
        self.self_pairs = np.array(
            [(a, b) for ai, a in enumerate(self.body_indices) for b in self.body_indices[ai + 1:]
             if frozenset((bodies[a].link, bodies[b].link)) in link_pairs], dtype=int).reshape(-1, 2)
        self.exact_calls = 0  # running count of exact FCL distance calls

    # ----------------------------------------------------------------- poses

    def body_poses(self, frames: np.ndarray) -> np.ndarray:
        """World poses (M, B, 4, 4) of every collision body, from link frames (M, L, 4, 4)."""
        return frames[:, self._body_link] @ self._body_origin

    def _sphere_centres(self, poses):
        return np.einsum("mbij,bj->mbi", poses[..., :3, :3], self._body_centre) + poses[..., :3, 3]

    def _obstacle_gap(self, centres, radius, obstacle_index):
        """Lower bound (K,) on the distance between spheres (K, 3)/(K,) and obstacle boxes (K,)."""
        T = self._obs_pose[obstacle_index]
        local = np.einsum("kji,kj->ki", T[:, :3, :3], centres - T[:, :3, 3])
        lo, hi = self._obs_bounds[obstacle_index, 0], self._obs_bounds[obstacle_index, 1]
        outside = np.linalg.norm(local - np.clip(local, lo, hi), axis=1)
        return outside - radius

    # ----------------------------------------------------------------- exact queries

    def _exact(self, obj_a, obj_b):
        result = fcl.DistanceResult()
        d = fcl.distance(obj_a, obj_b, _REQUEST, result)
        self.exact_calls += 1
        pa, pb = np.array(result.nearest_points[0]), np.array(result.nearest_points[1])
        return d, pa, pb

    @staticmethod
    def _normal(d, pa, pb, fallback):
        v = pa - pb
        norm = np.linalg.norm(v)
        if norm > 1e-9:
            n = v / norm
            return n if d >= 0 else -n
        norm = np.linalg.norm(fallback)
        return fallback / norm if norm > 1e-12 else np.array([0.0, 0.0, 1.0])

    def _set_pose(self, b, T):
        obj = self._body_fcl[b]
        obj.setRotation(T[:3, :3])
        obj.setTranslation(T[:3, 3])
        return obj

    # ----------------------------------------------------------------- public queries

    def distances(self, positions, query_distance: float = np.inf, world: bool = True, self_collision: bool = True) -> ContactSet:
        """Pairs within `query_distance` (m) at each configuration: positions (n,) or (M, n)."""
        q = np.atleast_2d(np.asarray(positions, dtype=float))
        frames = self.robot.kinematics(q).frames
        return self.distances_from_frames(frames, query_distance, world, self_collision)

    def distances_from_frames(self, frames, query_distance=np.inf, world=True, self_collision=True) -> ContactSet:
        """As `distances`, from precomputed link frames (M, L, 4, 4)."""
        poses = self.body_poses(frames)
        centres = self._sphere_centres(poses)
        M = poses.shape[0]
        rows = []
        if world and len(self.world_pairs):
            m_idx, p_idx = np.divmod(np.arange(M * len(self.world_pairs)), len(self.world_pairs))
            b_idx, o_idx = self.world_pairs[p_idx, 0], self.world_pairs[p_idx, 1]
            gap = self._obstacle_gap(centres[m_idx, b_idx], self._body_radius[b_idx], o_idx)
            for k in np.nonzero(gap < query_distance)[0]:
                m, b, o = m_idx[k], b_idx[k], o_idx[k]
                if self._analytic[b, o]:  # a sphere against a primitive: exact, no GJK tolerance
                    d, pa, pb, n = _sphere_to_primitive(centres[m, b], self._body_radius[b],
                                                        self.obstacles[o].shape, self._obs_pose[o])
                    self.exact_calls += 1
                else:
                    d, pa, pb = self._exact(self._set_pose(b, poses[m, b]), self._obs_fcl[o])
                    n = None
                if d < query_distance:
                    if n is None:
                        n = self._normal(d, pa, pb, centres[m, b] - self._obs_pose[o, :3, 3])
                    rows.append((m, b, -1, o, d, pa, pb, n))
        if self_collision and len(self.self_pairs):
            m_idx, p_idx = np.divmod(np.arange(M * len(self.self_pairs)), len(self.self_pairs))
            a_idx, c_idx = self.self_pairs[p_idx, 0], self.self_pairs[p_idx, 1]
            gap = (np.linalg.norm(centres[m_idx, a_idx] - centres[m_idx, c_idx], axis=1)
                   - self._body_radius[a_idx] - self._body_radius[c_idx])
            for k in np.nonzero(gap < query_distance)[0]:
                m, a, c = m_idx[k], a_idx[k], c_idx[k]
                obj_a = self._set_pose(a, poses[m, a])
                obj_c = self._set_pose(c, poses[m, c])
                d, pa, pc = self._exact(obj_a, obj_c)
                if d < query_distance:
                    n = self._normal(d, pa, pc, centres[m, a] - centres[m, c])
                    rows.append((m, a, c, -1, d, pa, pc, n))
        return _rows_to_set(rows, swept=False)

    def swept_distances(self, positions, query_distance: float = np.inf) -> ContactSet:
        """Robot-vs-world pairs for each segment q_k -> q_{k+1} of positions (M, n).

        Each body is replaced by the convex hull of its geometry at both ends of the segment
        (a sphere by the exact capsule). `alpha` splits the witness point between the two
        waypoints, so an optimizer can split the gradient between them.
        """
        q = np.atleast_2d(np.asarray(positions, dtype=float))
        frames = self.robot.kinematics(q).frames
        return self.swept_distances_from_frames(frames, query_distance)

    def swept_distances_from_frames(self, frames, query_distance=np.inf, discrete=None, midpoints=None) -> ContactSet:
        """As `swept_distances`, from precomputed link frames (M, L, 4, 4).

        Optional discrete results sharpen the prefilter so that most hulls need not be built:
        `discrete` = (ContactSet of these frames, the query distance it used) and
        `midpoints` = (frames (M-1, L, 4, 4) of the segment midpoints q_k/2 + q_{k+1}/2, their
        ContactSet, its query distance). The swept hull of a body lies within D of the body
        at either end and within D_m of it at the midpoint (D, D_m: largest displacements of
        its hull points), so its distance is at least max(d_k - D, d_{k+1} - D, d_mid - D_m).
        """
        poses = self.body_poses(frames)
        centres = self._sphere_centres(poses)
        M = poses.shape[0]
        if M < 2 or not len(self.world_pairs):
            return ContactSet.empty(swept=True)
        S, P = M - 1, len(self.world_pairs)
        s_idx, p_idx = np.divmod(np.arange(S * P), P)
        b_idx, o_idx = self.world_pairs[p_idx, 0], self.world_pairs[p_idx, 1]
        c0, c1 = centres[s_idx, b_idx], centres[s_idx + 1, b_idx]
        radius = self._body_radius[b_idx] + 0.5 * np.linalg.norm(c1 - c0, axis=1)
        gap = self._obstacle_gap(0.5 * (c0 + c1), radius, o_idx)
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
        rows = []
        hulls, points = {}, {}
        bodies = self.robot.collision_bodies
        for k in np.nonzero(gap < query_distance)[0]:
            s, b, o = s_idx[k], b_idx[k], o_idx[k]
            T0, T1 = poses[s, b], poses[s + 1, b]
            key = (s, b)
            if key not in points:
                hp = bodies[b].hull_points
                points[key] = np.vstack([hp @ T0[:3, :3].T + T0[:3, 3], hp @ T1[:3, :3].T + T1[:3, 3]])
            # Separation of the hull's points from the obstacle's box along the box's own axes:
            # a lower bound on the hull's distance that costs no hull (tight for boards and walls).
            To = self._obs_pose[o]
            local = (points[key] - To[:3, 3]) @ To[:3, :3]
            lo, hi = self._obs_bounds[o]
            separation = max(float(np.max(lo - local.max(axis=0))), float(np.max(local.min(axis=0) - hi)))
            if separation - self._hull_excess[b] >= query_distance:
                continue
            if key not in hulls:
                hulls[key] = _SweptHull.build(bodies[b], T0, T1)
            hull = hulls[key]
            obj = hull.fcl_object if hull is not None else self._set_pose(b, T0)  # None: the body did not move
            d, pa, pb = self._exact(obj, self._obs_fcl[o])
            if d >= query_distance:
                continue
            n = self._normal(d, pa, pb, 0.5 * (c0[k] + c1[k]) - self._obs_pose[o, :3, 3])
            alpha, w0, w1 = hull.split(pa, n) if hull is not None else (1.0, pa, pa)
            rows.append((s, b, -1, o, d, w0, pb, n, alpha, w1))
        return _rows_to_set(rows, swept=True)

    def _pair_bounds(self, contacts: ContactSet, used_query: float, M: int) -> np.ndarray:
        """Lower bounds (M, P) on every world pair's distance from a discrete query's result."""
        bound = np.full((M, len(self.world_pairs)), used_query)
        world_rows = contacts.obstacle >= 0
        pid = self._pair_id[contacts.body[world_rows], contacts.obstacle[world_rows]]
        ok = pid >= 0
        np.minimum.at(bound, (contacts.config[world_rows][ok], pid[ok]), contacts.distance[world_rows][ok])
        return bound

    def _hull_motion(self, poses_a, poses_b) -> np.ndarray:
        """Upper bound (S, B) on the displacement of any point of each body between two poses, m.

        A point at distance <= r from the bounding-sphere centre c moves by at most
        |c_b - c_a| + 2 sin(theta / 2) r, theta the rotation angle between the poses.
        """
        ca = np.einsum("mbij,bj->mbi", poses_a[..., :3, :3], self._body_centre) + poses_a[..., :3, 3]
        cb = np.einsum("mbij,bj->mbi", poses_b[..., :3, :3], self._body_centre) + poses_b[..., :3, 3]
        cos_theta = 0.5 * (np.einsum("mbij,mbij->mb", poses_a[..., :3, :3], poses_b[..., :3, :3]) - 1.0)
        chord = np.sqrt(np.clip(2.0 - 2.0 * cos_theta, 0.0, 4.0))  # = 2 sin(theta / 2)
        return np.linalg.norm(cb - ca, axis=-1) + chord * self._body_radius

    # ----------------------------------------------------------------- summaries

    def describe_pair(self, contacts: ContactSet, i: int) -> str:
        """Human-readable name of pair `i` of `contacts`, e.g. 'panda_hand - shelf_top'."""
        a = self.robot.collision_bodies[contacts.body[i]].link
        if contacts.obstacle[i] >= 0:
            return f"{a} - {self.obstacles[contacts.obstacle[i]].name}"
        return f"{a} - {self.robot.collision_bodies[contacts.other_body[i]].link} (self)"

    def is_collision_free(self, positions, margin: float = 0.0) -> np.ndarray:
        """Mask (M,) of configurations whose every checked pair is at least `margin` (m) apart."""
        q = np.atleast_2d(np.asarray(positions, dtype=float))
        contacts = self.distances(q, query_distance=margin)
        ok = np.ones(len(q), dtype=bool)
        ok[contacts.config[contacts.distance < margin]] = False
        return ok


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

    A witness p on the hull's boundary lies in one of its triangles: p = sum_i l_i v_i, each
    vertex v_i taken from the body at q_k or at q_{k+1}. Then alpha = sum of the l_i of the
    q_k vertices, and p0, p1 are the l-weighted means of each pose's vertices: the gradient
    alpha n^T J(q_k, p0) + (1 - alpha) n^T J(q_{k+1}, p1) is the exact derivative of the
    swept distance while the closest feature stays the same (TrajOpt, Schulman et al. 2014,
    sec. V, does the same with support points).
    """

    __slots__ = ("fcl_object", "vertices", "first", "triangles", "planes", "capsule")

    @staticmethod
    def build(body, T0, T1):
        if np.abs(T1 - T0).max() < 1e-12:
            return None
        h = _SweptHull()
        if isinstance(body.shape, Sphere):  # exact: a capsule between the two centres
            a = T0[:3, :3] @ body.sphere_center + T0[:3, 3]
            b = T1[:3, :3] @ body.sphere_center + T1[:3, 3]
            length = np.linalg.norm(b - a)
            if length < 1e-12:
                return None
            R = _rotation_z_to((b - a) / length)
            h.fcl_object = fcl.CollisionObject(fcl.Capsule(body.shape.radius, length), fcl.Transform(R, 0.5 * (a + b)))
            h.capsule = (a, b, body.shape.radius)
            return h
        pts0 = body.hull_points @ T0[:3, :3].T + T0[:3, 3]
        pts1 = body.hull_points @ T1[:3, :3].T + T1[:3, 3]
        points = np.vstack([pts0, pts1])
        try:
            used, tri, planes = hull_triangles(points)
        except ValueError:
            return None
        h.vertices = np.ascontiguousarray(points[used])
        h.first = used < len(pts0)
        h.triangles = tri
        h.planes = planes  # (F, 4): outward normal and offset
        h.capsule = None
        h.fcl_object = fcl.CollisionObject(fcl_convex(h.vertices, tri), fcl.Transform())
        return h

    def split(self, witness: np.ndarray, normal: np.ndarray):
        """(alpha, p0, p1) for a witness point on the hull; see the class docstring."""
        if self.capsule is not None:
            a, b, r = self.capsule
            axis = b - a
            centre = witness + r * normal  # the witness sits r below the closest centre
            t = float(np.clip((centre - a) @ axis / (axis @ axis), 0.0, 1.0))
            return 1.0 - t, a - r * normal, b - r * normal
        # The triangle that holds the witness: on its plane, inside its edges. A flat face of
        # the hull is split into many coplanar triangles, so look at all of them.
        plane_gap = np.abs(self.planes[:, :3] @ witness + self.planes[:, 3])
        near = np.nonzero(plane_gap <= plane_gap.min() + 1e-6)[0]
        candidates = np.union1d(near, np.argsort(plane_gap)[:8])
        tri = self.vertices[self.triangles[candidates]]  # (C, 3, 3)
        lam = _barycentric_many(witness, tri[:, 0], tri[:, 1], tri[:, 2])  # (C, 3)
        err = plane_gap[candidates] + np.maximum(0.0, -lam.min(axis=1))
        i = int(np.argmin(err))
        f = candidates[i]
        lam = np.clip(lam[i], 0.0, None)
        lam = lam / max(lam.sum(), 1e-15)
        idx = self.triangles[f]
        from_first = self.first[idx]
        alpha = float(lam[from_first].sum())
        verts = self.vertices[idx]
        p0 = (lam[from_first] @ verts[from_first]) / alpha if alpha > 1e-12 else verts[from_first][0] if from_first.any() else witness
        p1 = ((lam[~from_first] @ verts[~from_first]) / (1 - alpha) if alpha < 1 - 1e-12
              else verts[~from_first][0] if (~from_first).any() else witness)
        return alpha, p0, p1


def _barycentric_many(p, a, b, c) -> np.ndarray:
    """Barycentric coordinates (C, 3) of p's projection onto each triangle (a, b, c: (C, 3))."""
    v0, v1, v2 = b - a, c - a, p[None, :] - a
    d00, d01, d11 = (v0 * v0).sum(1), (v0 * v1).sum(1), (v1 * v1).sum(1)
    d20, d21 = (v2 * v0).sum(1), (v2 * v1).sum(1)
    denom = d00 * d11 - d01 * d01
    ok = np.abs(denom) > 1e-18
    denom = np.where(ok, denom, 1.0)
    v = np.where(ok, (d11 * d20 - d01 * d21) / denom, 0.0)
    w = np.where(ok, (d00 * d21 - d01 * d20) / denom, 0.0)
    return np.stack([1.0 - v - w, v, w], axis=1)


