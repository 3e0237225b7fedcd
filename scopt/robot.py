"""Robot model: a kinematic tree with a planning group, batched kinematics and collision bodies.

Positions are joint values in rad (revolute, continuous) or m (prismatic), ordered as
`robot.joint_names`, the planning group's joints. Joints outside the group are held at
`robot.fixed_positions`. Link frames are 4x4 homogeneous transforms in the robot's base
(world) frame, ordered as `robot.link_names`.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np

from .errors import ModelError, UnknownNameError
from .geometry import Shape

#: largest joint value scopt reads (start, goal, trajectory files), rad or m: beyond any real
#: joint range, and small enough that a dense check at 1e-4 rad stays countable
MAX_JOINT_VALUE = 1000.0


@dataclass(frozen=True)
class Joint:
    """One URDF joint: `origin` (4, 4) places the child frame in the parent at zero motion."""

    name: str
    type: str  # revolute | continuous | prismatic | fixed
    parent: str
    child: str
    origin: np.ndarray
    axis: np.ndarray
    lower: float = -np.inf
    upper: float = np.inf
    velocity: float = np.inf
    mimic: tuple | None = None  # (master joint name, multiplier, offset)

    @property
    def movable(self) -> bool:
        return self.type in ("revolute", "continuous", "prismatic")


@dataclass(frozen=True)
class CollisionBody:
    """A convex collision shape fixed in a link: `origin` (4, 4) places it in the link frame."""

    link: str
    link_index: int
    shape: Shape
    origin: np.ndarray
    sphere_center: np.ndarray  # (3,) in the shape's frame (link frame @ origin), m
    sphere_radius: float  # m
    hull_points: np.ndarray  # (P, 3) in the shape's frame: their hull contains the shape


@dataclass
class Kinematics:
    """Link frames and joint axes of a batch of configurations, for Jacobians of many points.

    frames: (M, L, 4, 4) link frames; axes, origins: (M, K, 3) world axis and point of each
    movable joint of the tree.
    """

    robot: "Robot"
    frames: np.ndarray
    axes: np.ndarray
    origins: np.ndarray

    def point_jacobians(self, config_index, link_index, points_world) -> np.ndarray:
        """Positional Jacobians (P, 3, n) of world points (P, 3) moving with links (P,) at configs (P,)."""
        r = self.robot
        ci = np.asarray(config_index, dtype=int)
        li = np.asarray(link_index, dtype=int)
        p = np.asarray(points_world, dtype=float).reshape(-1, 3)
        axes = self.axes[ci]  # (P, K, 3)
        lever = p[:, None, :] - self.origins[ci]  # (P, K, 3)
        cols = np.where(r._tree_prismatic[None, :, None], axes, _cross(axes, lever))  # (P, K, 3)
        cols = cols * r._ancestor[li][:, :, None]  # (P, K, 3), zero for non-ancestors
        # Map tree joints to group columns (with mimic multipliers): (K, n).
        J = np.einsum("pkc,kn->pcn", cols, r._tree_to_group)
        return J

    def angular_jacobians(self, config_index, link_index) -> np.ndarray:
        """Angular Jacobians (P, 3, n) of links (P,) at configs (P,): the link's world angular
        velocity (rad/s) per group joint velocity (a prismatic joint contributes 0)."""
        r = self.robot
        ci = np.asarray(config_index, dtype=int)
        li = np.asarray(link_index, dtype=int)
        cols = np.where(r._tree_prismatic[None, :, None], 0.0, self.axes[ci])  # (P, K, 3)
        cols = cols * r._ancestor[li][:, :, None]
        return np.einsum("pkc,kn->pcn", cols, r._tree_to_group)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b over the last axis (3) of two same-shape arrays: `np.cross`'s arithmetic, bit for
    bit, without its axis bookkeeping (which cost more than the products on the Jacobians)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    out = np.empty(a.shape)
    np.subtract(a1 * b2, a2 * b1, out=out[..., 0])
    np.subtract(a2 * b0, a0 * b2, out=out[..., 1])
    np.subtract(a0 * b1, a1 * b0, out=out[..., 2])
    return out


@dataclass
class Robot:
    """A kinematic tree with a planning group and its collision bodies.

    Build it with `scopt.load_robot(...)`; the constructor takes already-parsed joints.
    """

    name: str
    root: str
    links: list  # link names in topological order (parents first)
    joints: list  # list[Joint], one per non-root link, in `links` order
    joint_names: list  # planning group, in order
    collision_bodies: list = field(default_factory=list)
    disabled_collisions: set = field(default_factory=set)  # frozenset({link_a, link_b})
    fixed_positions: dict = field(default_factory=dict)
    group_states: dict = field(default_factory=dict)  # name -> {joint: value}
    planning_groups: dict = field(default_factory=dict)  # SRDF group name -> its joint names
    source: str = ""  # the URDF file
    srdf_source: str = ""  # the SRDF file ("" without one)
    #: link -> `scopt.meshes.MeshConversion` per collision mesh (hull or decomposition; not for shipped robots)
    mesh_conversions: dict = field(default_factory=dict)
    #: pairs disabled by scopt's own rules when no SRDF was given: frozenset({a, b}) -> reason ("Default")
    auto_disabled: dict = field(default_factory=dict)

    def __post_init__(self):
        self.link_names = list(self.links)
        self._link_index = {name: i for i, name in enumerate(self.link_names)}
        self._joint_by_name = {j.name: j for j in self.joints}
        for name in self.joint_names:
            if name not in self._joint_by_name or not self._joint_by_name[name].movable:
                movable = [j.name for j in self.joints if j.movable]
                raise ModelError(f"planning group joint {name!r} is not a movable joint of {self.name}; "
                                 f"movable joints: {', '.join(movable) or '(none)'}")
        group_index = {name: i for i, name in enumerate(self.joint_names)}
        self.lower = np.array([self._joint_by_name[n].lower for n in self.joint_names], float)
        self.upper = np.array([self._joint_by_name[n].upper for n in self.joint_names], float)
        self.velocity_limits = np.array([self._joint_by_name[n].velocity for n in self.joint_names], float)
        # Per link: parent link index, joint origin, motion kind.
        child_joint = {j.child: j for j in self.joints}
        self._parent = np.array([self._link_index[child_joint[l].parent] if l in child_joint else -1 for l in self.link_names])
        self._link_joint = [child_joint.get(l) for l in self.link_names]
        tree = [j for j in (child_joint.get(l) for l in self.link_names) if j is not None and j.movable]
        self._tree_joints = tree
        self._tree_index = {j.name: k for k, j in enumerate(tree)}
        K, n = len(tree), len(self.joint_names)
        self._tree_prismatic = np.array([j.type == "prismatic" for j in tree], bool)
        self._tree_to_group = np.zeros((K, n))
        self._tree_offset = np.zeros(K)
        for k, j in enumerate(tree):
            if j.name in group_index:
                self._tree_to_group[k, group_index[j.name]] = 1.0
            elif j.mimic is not None and j.mimic[0] in group_index:
                self._tree_to_group[k, group_index[j.mimic[0]]] = j.mimic[1]
                self._tree_offset[k] = j.mimic[2]
        # Ancestor mask: link l moves with tree joint k.
        self._ancestor = np.zeros((len(self.link_names), K))
        for li, lname in enumerate(self.link_names):
            cur = li
            while cur >= 0:
                j = self._link_joint[cur]
                if j is not None and j.movable:
                    self._ancestor[li, self._tree_index[j.name]] = 1.0
                cur = self._parent[cur]
        self._refresh_fixed()
        self._index_bodies()

    # ----------------------------------------------------------------- configuration

    @property
    def dof(self) -> int:
        """Number of joints in the planning group."""
        return len(self.joint_names)

    def link_index(self, link: str) -> int:
        """Index of `link` in `link_names`; UnknownNameError (a KeyError) listing the valid names otherwise."""
        try:
            return self._link_index[link]
        except KeyError:
            raise UnknownNameError(f"unknown link {link!r}; links of {self.name}: {', '.join(self.link_names)}") from None

    def joint(self, name: str) -> Joint:
        """The joint called `name`; UnknownNameError (a KeyError) listing the joints otherwise."""
        try:
            return self._joint_by_name[name]
        except KeyError:
            raise self._unknown_joint(name) from None

    def _unknown_joint(self, name: str) -> UnknownNameError:
        return UnknownNameError(f"unknown joint {name!r}; joints of {self.name}: {', '.join(self.all_joint_names)}")

    @property
    def all_joint_names(self) -> list:
        """Every joint of the URDF tree, movable or fixed."""
        return [j.name for j in self.joints]

    def set_fixed_positions(self, positions: dict) -> None:
        """Hold joints outside the planning group at `positions` (name -> rad or m)."""
        for name, value in positions.items():
            if name not in self._joint_by_name:
                raise self._unknown_joint(name)
            if name in self.joint_names:
                continue
            self.fixed_positions[name] = float(value)
        self._refresh_fixed()

    def _refresh_fixed(self):
        K = len(self._tree_joints)
        self._tree_fixed = np.zeros(K)
        for k, j in enumerate(self._tree_joints):
            if j.name in self.joint_names:
                continue
            if j.mimic is not None and j.mimic[0] in self.joint_names:
                self._tree_fixed[k] = self._tree_offset[k]
            elif j.mimic is not None:
                master = self.fixed_positions.get(j.mimic[0], 0.0)
                self._tree_fixed[k] = j.mimic[1] * master + j.mimic[2]
            else:
                self._tree_fixed[k] = self.fixed_positions.get(j.name, 0.0)

    def within_limits(self, positions, tolerance: float = 1e-9) -> np.ndarray:
        """Boolean mask (M,) (or scalar) of configurations inside the joint limits."""
        q = np.asarray(positions, dtype=float)
        return np.all((q >= self.lower - tolerance) & (q <= self.upper + tolerance), axis=-1)

    # ----------------------------------------------------------------- kinematics

    def kinematics(self, positions) -> Kinematics:
        """Link frames and joint axes for configurations (M, n); see `Kinematics`."""
        q = np.atleast_2d(np.asarray(positions, dtype=float))
        if q.shape[-1] != self.dof:
            raise ModelError(f"positions must have {self.dof} columns ({', '.join(self.joint_names)}), got shape {q.shape}")
        M, L, K = q.shape[0], len(self.link_names), len(self._tree_joints)
        tree_q = q @ self._tree_to_group.T + self._tree_fixed  # (M, K)
        frames = np.empty((M, L, 4, 4))
        axes = np.zeros((M, K, 3))
        origins = np.zeros((M, K, 3))
        eye = np.eye(4)
        for li in range(L):
            pi = self._parent[li]
            j = self._link_joint[li]
            if pi < 0:
                frames[:, li] = eye
                continue
            base = frames[:, pi] @ j.origin  # joint frame at zero motion, (M, 4, 4)
            if not j.movable:
                frames[:, li] = base
                continue
            k = self._tree_index[j.name]
            axis_w = base[:, :3, :3] @ j.axis
            axes[:, k] = axis_w
            origins[:, k] = base[:, :3, 3]
            if j.type == "prismatic":
                motion = np.broadcast_to(eye, (M, 4, 4)).copy()
                motion[:, :3, 3] = tree_q[:, k, None] * j.axis
            else:
                motion = _axis_angle_transforms(j.axis, tree_q[:, k])
            frames[:, li] = base @ motion
        return Kinematics(self, frames, axes, origins)

    def forward_kinematics(self, positions) -> np.ndarray:
        """Every link frame: positions (M, n) -> (M, L, 4, 4); a single (n,) gives (L, 4, 4)."""
        q = np.asarray(positions, dtype=float)
        frames = self.kinematics(q).frames
        return frames[0] if q.ndim == 1 else frames

    def point_jacobian(self, positions, link: str, point=(0.0, 0.0, 0.0)) -> np.ndarray:
        """Positional Jacobian d p / d q of `point` (3,), m, fixed in `link`'s frame.

        positions (M, n) -> (M, 3, n); a single (n,) gives (3, n).
        """
        q = np.asarray(positions, dtype=float)
        kin = self.kinematics(q)
        li = self.link_index(link)
        M = kin.frames.shape[0]
        T = kin.frames[:, li]
        p_world = T[:, :3, :3] @ np.asarray(point, float) + T[:, :3, 3]
        J = kin.point_jacobians(np.arange(M), np.full(M, li), p_world)
        return J[0] if q.ndim == 1 else J

    def angular_jacobian(self, positions, link: str) -> np.ndarray:
        """Angular Jacobian d omega / d qdot (world frame, rad per rad or per m) of `link`.

        positions (M, n) -> (M, 3, n); a single (n,) gives (3, n).
        """
        q = np.asarray(positions, dtype=float)
        kin = self.kinematics(q)
        M = kin.frames.shape[0]
        J = kin.angular_jacobians(np.arange(M), np.full(M, self.link_index(link)))
        return J[0] if q.ndim == 1 else J

    def link_position(self, positions, link: str, point=(0.0, 0.0, 0.0)) -> np.ndarray:
        """World position (M, 3) (or (3,)) of `point` fixed in `link`."""
        frames = self.forward_kinematics(positions)
        T = frames[..., self.link_index(link), :, :]
        return T[..., :3, :3] @ np.asarray(point, float) + T[..., :3, 3]

    # ----------------------------------------------------------------- collision bodies

    def _index_bodies(self):
        self.collision_links = sorted({b.link for b in self.collision_bodies}, key=self._link_index.get)

    def moves_with_group(self, link: str) -> bool:
        """True when a planning-group joint (or a mimic of one) moves `link`; False for a link
        whose pose no plan can change (the base, links behind held joints)."""
        ancestors = self._ancestor[self._link_index[link]] > 0
        return bool(np.any(np.abs(self._tree_to_group[ancestors]).sum(axis=1) > 0))

    def moves_rigidly_with(self, link_a: str, link_b: str) -> bool:
        """True when no group joint (or mimic of one) lies between the two links."""
        a, b = self._ancestor[self._link_index[link_a]], self._ancestor[self._link_index[link_b]]
        differing = np.abs(a - b) > 0
        return not np.any(np.abs(self._tree_to_group[differing]).sum(axis=1) > 0)

    def lever_arms(self, moving, seen_from, centres, radii) -> np.ndarray:
        """(n, P) per planning joint and pair p, the farthest any point within radii[p] (m) of
        centres[p] (3,) in link moving[p]'s frame can move, seen from link seen_from[p]'s frame
        (link indices; the root: the world), per unit motion of that joint: m per rad (m per
        m for a prismatic joint); 0 for joints that do not move one relative to the other.

        Motion bounds along a path: between two configurations such a point moves at most
        sum_j |dq_j| arm_j. A revolute joint turns the far side about its child frame's
        origin, and the point's distance from there is at most the lengths of the joint
        offsets along the tree between them (a held prismatic joint's offset grown by its
        value) plus |centre| + radius. Mimic joints count with their multipliers; inf for a
        revolute joint whose lever crosses a moving prismatic joint."""
        moving, seen_from = np.atleast_1d(moving), np.atleast_1d(seen_from)
        centres, radii = np.asarray(centres, float).reshape(-1, 3), np.atleast_1d(np.asarray(radii, float))
        hop = [0.0] * len(self.link_names)  # link frame origin -> parent's, bound (m)
        for li, j in enumerate(self._link_joint):
            if j is not None:
                hop[li] = float(np.linalg.norm(j.origin[:3, 3]))
                if j.type == "prismatic":  # a held one's offset; a moving one: no bound
                    k = self._tree_index[j.name]
                    moving_joint = np.abs(self._tree_to_group[k]).sum() > 0
                    hop[li] += np.inf if moving_joint else abs(float(self._tree_fixed[k]))
        parent = self._parent.tolist()
        kind = [None if j is None or not j.movable else (self._tree_index[j.name], j.type == "prismatic")
                for j in self._link_joint]

        def chain(li):
            out = []
            while li >= 0:
                out.append(li)
                li = parent[li]
            return out

        arm_tree = np.zeros((len(self._tree_joints), len(moving)))
        extents = np.linalg.norm(centres, axis=1) + radii
        for p, (mv, sf) in enumerate(zip(moving.tolist(), seen_from.tolist())):
            up_moving, up_seen = chain(mv), chain(sf)
            seen_set = set(up_seen)
            common = next(li for li in up_moving if li in seen_set)
            reach = {}  # path link -> bound on its frame origin's distance to the moving link's frame
            total = 0.0
            for li in up_moving[:up_moving.index(common)]:  # from the moving link up
                reach[li] = total
                total += hop[li]
            for li in reversed(up_seen[:up_seen.index(common)]):  # from below the common ancestor down
                total += hop[li]
                reach[li] = total
            for li, r in reach.items():
                if kind[li] is not None:
                    k, prismatic = kind[li]
                    arm_tree[k, p] = 1.0 if prismatic else r + extents[p]
        weight = np.abs(self._tree_to_group)  # (K, n)
        finite = np.where(np.isinf(arm_tree), 0.0, arm_tree)
        arms = weight.T @ finite
        arms[(weight.T @ np.isinf(arm_tree)) > 0] = np.inf
        return arms

    def adjacent(self, link_a: str, link_b: str) -> bool:
        """True when a joint connects the two links directly, or through links without geometry."""
        with_geometry = set(self.collision_links)

        def parent_with_geometry(link):
            cur = self._parent[self._link_index[link]]
            while cur >= 0 and self.link_names[cur] not in with_geometry:
                cur = self._parent[cur]
            return self.link_names[cur] if cur >= 0 else None

        return parent_with_geometry(link_a) == link_b or parent_with_geometry(link_b) == link_a

    def self_collision_pairs(self, extra_allowed=()) -> list:
        """Link pairs checked for self-collision: all pairs of links with geometry, less the
        SRDF's disabled pairs, adjacent links, links that move rigidly together and `extra_allowed`."""
        allowed = set(self.disabled_collisions) | {frozenset(p) for p in extra_allowed}
        links = self.collision_links
        pairs = []
        for i, a in enumerate(links):
            for b in links[i + 1 :]:
                if frozenset((a, b)) in allowed or self.adjacent(a, b) or self.moves_rigidly_with(a, b):
                    continue
                pairs.append((a, b))
        return pairs

    def __repr__(self) -> str:
        return f"Robot({self.name!r}, dof={self.dof}, links={len(self.link_names)}, bodies={len(self.collision_bodies)})"


def _axis_angle_transforms(axis: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """Rotations about a unit `axis` (3,) by `angles` (M,) rad, as (M, 4, 4) transforms.

    Entry by entry c + a C or a C -+ b s (c, s: cosine and sine, C = 1 - c; a, b from the axis).
    A term whose coefficient is +0.0 adds exactly +0.0, so it is left out (a joint about a
    frame axis needs 5 of the 9 products): the same bits as the full formula, 0.7 of the
    time. (Turning two columns of the parent frame instead changes the last bits, and
    planar scenes then meet FCL's EPA in exact ties it breaks differently from process to
    process.) Which entries need which terms is worked out once per axis (`_rotation_recipe`)."""
    c, s = np.cos(angles), np.sin(angles)
    C = 1 - c
    T = np.zeros((len(angles), 4, 4))
    for i, j, kind, a, b in _rotation_recipe(np.asarray(axis, dtype=float).tobytes()):
        if kind == 0:  # diagonal, +0.0 coefficient
            T[:, i, j] = c + 0.0
        elif kind == 1:  # diagonal
            T[:, i, j] = c + a * C
        elif kind == 2:  # off-diagonal, +0.0 coefficient: 0.0 + b s
            T[:, i, j] = 0.0 + b * s
        elif kind == 3:  # 0.0 - b s
            T[:, i, j] = 0.0 - b * s
        elif kind == 4:
            T[:, i, j] = a * C + b * s
        else:
            T[:, i, j] = a * C - b * s
    T[:, 3, 3] = 1.0
    return T


@functools.lru_cache(maxsize=256)
def _rotation_recipe(axis: bytes) -> tuple:
    """The entries of `_axis_angle_transforms` for the axis (its 3 float64 as bytes: the sign of
    a zero matters, and -0.0 == 0.0 as a float key): (row, column, kind, a, b) per entry that
    is not +0.0 for every angle; kind 0/1 a diagonal c (+ a C), 2-5 an off-diagonal 0.0 + b s,
    0.0 - b s, a C + b s, a C - b s."""
    x, y, z = (float(v) for v in np.frombuffer(axis, dtype=float))

    def vanishes(k: float) -> bool:  # +0.0: k C is +0.0 for every C >= 0
        return k == 0.0 and math.copysign(1.0, k) > 0

    def diagonal(i, k):
        return (i, i, 0, 0.0, 0.0) if vanishes(k) else (i, i, 1, k, 0.0)

    def off(i, j, a, b, sign):
        if vanishes(a):
            if b == 0.0:
                return None  # +0.0 -+ (+-0.0) is +0.0: the zeros already there
            return (i, j, 2, 0.0, b) if sign > 0 else (i, j, 3, 0.0, b)
        return (i, j, 4, a, b) if sign > 0 else (i, j, 5, a, b)

    entries = [diagonal(0, x * x), off(0, 1, x * y, z, -1), off(0, 2, x * z, y, 1),
               off(1, 0, y * x, z, 1), diagonal(1, y * y), off(1, 2, y * z, x, -1),
               off(2, 0, z * x, y, -1), off(2, 1, z * y, x, 1), diagonal(2, z * z)]
    return tuple(e for e in entries if e is not None)


def make_collision_body(link: str, link_index: int, shape: Shape, origin: np.ndarray) -> CollisionBody:
    """A CollisionBody with its bounding sphere and hull points precomputed (shape frame)."""
    centre, radius = shape.bounding_sphere()
    return CollisionBody(link, link_index, shape, np.asarray(origin, float), centre, radius, shape.hull_points())
