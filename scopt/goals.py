"""Pose goals: a point of a link must reach a world position, and the link an orientation.

Units SI: positions in m (world frame = the robot's base frame), angles in rad. Quaternions
are (x, y, z, w), ROS order, everywhere in this module.

`PoseGoal` holds the target; the error math (`pose_errors`) is shared by the optimizer's
`scopt.terms.PoseGoalTerm`, the IK (`scopt.ik`) and validation (`scopt.validate`):

- position error e_p = p(q) - p_goal (3,), m, where p is `offset` (link frame) carried by the link;
- orientation error, rad: without `free_axis` the rotation vector e_R = log(R_goal^T R(q))
  (3,), expressed in the goal frame, whose norm is the angle of the relative rotation; with
  `free_axis` k (the link frame's x, y or z) the rotation about k is free and the error is
  the rotation vector taking R_goal^T R(q) e_k onto e_k, whose 2 components orthogonal to
  e_k are kept (its norm: the tilt angle between the link's axis and the target's).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import ModelError
from .geometry import quaternion_to_matrix

AXES = {"x": 0, "y": 1, "z": 2}


def _finite_vector(value, length: int, name: str) -> np.ndarray:
    try:
        v = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ModelError(f"PoseGoal {name}: expected {length} numbers, got {value!r}") from None
    if v.shape != (length,):
        raise ModelError(f"PoseGoal {name}: expected {length} numbers, got {v.shape[0]}")
    if not np.all(np.isfinite(v)):
        raise ModelError(f"PoseGoal {name}: expected finite numbers, got {v.tolist()}")
    return v


def _tolerance(value, name: str) -> float:
    try:
        t = float(value)
    except (TypeError, ValueError):
        raise ModelError(f"PoseGoal {name}: expected a number, got {value!r}") from None
    if not (np.isfinite(t) and t > 0):
        raise ModelError(f"PoseGoal {name}: expected a positive finite number, got {value!r}")
    return t


@dataclass(frozen=True, init=False)
class PoseGoal:
    """The point `offset` (m, link frame) of `link` at `position` (m, world) and, when
    `quaternion_xyzw` (x, y, z, w; normalized here) is given, the link's orientation within
    `orientation_tolerance` (rad, angle of the relative rotation) of it.

    position_tolerance: m, on the distance |p - position|. free_axis: None, or 'x', 'y', 'z':
    the axis of the link frame about which rotation is free (symmetric grasps); only its
    tilt from the target's same axis counts. Without a quaternion the orientation is free.
    """

    link: str
    position: np.ndarray
    quaternion_xyzw: np.ndarray | None
    position_tolerance: float
    orientation_tolerance: float
    offset: np.ndarray
    free_axis: str | None

    def __init__(self, link, position, quaternion_xyzw=None, position_tolerance=1e-3, orientation_tolerance=1e-2,
                 offset=(0.0, 0.0, 0.0), free_axis=None):
        if not isinstance(link, str) or not link:
            raise ModelError(f"PoseGoal link: expected a link name, got {link!r}")
        set_ = object.__setattr__
        set_(self, "link", link)
        set_(self, "position", _finite_vector(position, 3, "position"))
        if quaternion_xyzw is not None:
            q = _finite_vector(quaternion_xyzw, 4, "quaternion_xyzw")
            norm = float(np.linalg.norm(q))
            if norm < 1e-9:
                raise ModelError(f"PoseGoal quaternion_xyzw: (x, y, z, w) must be non-zero, got {q.tolist()}")
            q = q / norm
        else:
            q = None
        set_(self, "quaternion_xyzw", q)
        set_(self, "position_tolerance", _tolerance(position_tolerance, "position_tolerance"))
        set_(self, "orientation_tolerance", _tolerance(orientation_tolerance, "orientation_tolerance"))
        set_(self, "offset", _finite_vector(offset, 3, "offset"))
        if free_axis is not None and free_axis not in AXES:
            raise ModelError(f"PoseGoal free_axis: expected None, 'x', 'y' or 'z', got {free_axis!r}")
        if free_axis is not None and q is None:
            raise ModelError("PoseGoal free_axis: needs a quaternion_xyzw (without one the orientation is free)")
        set_(self, "free_axis", free_axis)

    # ----------------------------------------------------------------- derived

    @property
    def rotation(self) -> np.ndarray | None:
        """R_goal (3, 3), or None when the orientation is free."""
        return None if self.quaternion_xyzw is None else quaternion_to_matrix(self.quaternion_xyzw)

    @property
    def orientation_rows(self) -> int:
        """Number of orientation residuals: 0 (free), 2 (free axis) or 3."""
        if self.quaternion_xyzw is None:
            return 0
        return 2 if self.free_axis is not None else 3

    def check(self, robot) -> None:
        """Refuse a link the robot does not have (UnknownNameError naming the valid links), or one
        that no planning-group joint moves (ModelError)."""
        li = robot.link_index(self.link)
        if not np.any(np.abs(robot._ancestor[li] @ robot._tree_to_group) > 0):
            raise ModelError(f"PoseGoal link: {self.link!r} does not move with any joint of the planning group "
                             f"({', '.join(robot.joint_names)})")

    def describe(self) -> str:
        p = ", ".join(f"{v:.4f}" for v in self.position)
        text = f"pose of {self.link} at ({p}) m"
        if self.quaternion_xyzw is not None:
            q = ", ".join(f"{v:.4f}" for v in self.quaternion_xyzw)
            text += f", quaternion (x, y, z, w) ({q})"
            if self.free_axis:
                text += f", free about {self.free_axis}"
        return text + f"; tolerance {self.position_tolerance * 1000:g} mm, {self.orientation_tolerance:g} rad"

    def to_dict(self) -> dict:
        return {"link": self.link, "position": self.position.tolist(),
                "quaternion_xyzw": None if self.quaternion_xyzw is None else self.quaternion_xyzw.tolist(),
                "position_tolerance": self.position_tolerance, "orientation_tolerance": self.orientation_tolerance,
                "offset": self.offset.tolist(), "free_axis": self.free_axis}

    # ----------------------------------------------------------------- errors

    def errors(self, robot, positions) -> tuple:
        """(position error (M,) m, orientation error (M,) rad) of configurations (M, n): the
        distance of the point from its target and the angle (tilt angle with a free axis; 0
        when the orientation is free)."""
        q = np.atleast_2d(np.asarray(positions, float))
        kin = robot.kinematics(q)
        e = pose_errors(self, kin.frames[:, robot.link_index(self.link)])
        pos = np.linalg.norm(e[:, :3], axis=1)
        rot = np.linalg.norm(e[:, 3:], axis=1) if e.shape[1] > 3 else np.zeros(len(q))
        return pos, rot

    def reached(self, robot, q, slack: float = 1.0) -> bool:
        """True when configuration q (n,) is within the tolerances (times `slack`)."""
        pos, rot = self.errors(robot, q)
        return bool(pos[0] <= slack * self.position_tolerance and rot[0] <= slack * self.orientation_tolerance)


# --------------------------------------------------------------------------- SO(3) math


def skew(v) -> np.ndarray:
    """[v]x (..., 3, 3) of vectors (..., 3)."""
    v = np.asarray(v, float)
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2] = -v[..., 2], v[..., 1]
    out[..., 1, 0], out[..., 1, 2] = v[..., 2], -v[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -v[..., 1], v[..., 0]
    return out


def rotation_log(R) -> np.ndarray:
    """Rotation vectors (..., 3), rad, of rotation matrices (..., 3, 3) (angle in [0, pi])."""
    R = np.asarray(R, float)
    cos = np.clip(0.5 * (np.trace(R, axis1=-2, axis2=-1) - 1.0), -1.0, 1.0)
    theta = np.arccos(cos)
    w = 0.5 * np.stack([R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]], -1)
    s = np.sin(theta)
    small = s < 1e-6
    scale = np.where(small, 1.0 + theta**2 / 6.0, theta / np.where(small, 1.0, s))
    out = w * scale[..., None]
    near_pi = small & (theta > 3.0)
    if np.any(near_pi):  # axis from the symmetric part: R = 2 a a^T - I
        for idx in zip(*np.nonzero(near_pi)) if R.ndim > 2 else [()]:
            B = 0.5 * (R[idx] + np.eye(3))
            k = int(np.argmax(np.diag(B)))
            a = B[:, k] / np.sqrt(max(B[k, k], 1e-12))
            a = a * (1.0 if a @ w[idx] >= 0 else -1.0)
            out[idx] = theta[idx] * a
    return out


def exp_rotation(v) -> np.ndarray:
    """Rotation matrix (3, 3) of a rotation vector (3,), rad."""
    v = np.asarray(v, float)
    t = float(np.linalg.norm(v))
    K = skew(v)
    if t < 1e-9:
        return np.eye(3) + K
    return np.eye(3) + np.sin(t) / t * K + (1 - np.cos(t)) / t**2 * (K @ K)


def left_jacobian_inverse(phi) -> np.ndarray:
    """J_l^{-1}(phi) (..., 3, 3): d log(Exp(w) Exp(phi)) / d w at w = 0."""
    phi = np.asarray(phi, float)
    t = np.linalg.norm(phi, axis=-1)
    K = skew(phi)
    small = t < 1e-6
    ts = np.where(small, 1.0, t)
    c = np.where(small, 1.0 / 12.0, 1.0 / ts**2 - (1 + np.cos(ts)) / (2 * ts * np.sin(np.where(small, 1.0, ts))))
    return np.eye(3) - 0.5 * K + c[..., None, None] * (K @ K)


def _tilt(a, axis: int):
    """Tilt rotation vectors (M, 3) taking unit vectors a (M, 3) (in the goal frame) onto
    e_axis, and their derivatives d/da (M, 3, 3)."""
    e = np.zeros(3)
    e[axis] = 1.0
    c = np.cross(a, e)  # (M, 3), |c| = sin(theta)
    s = np.linalg.norm(c, axis=1)
    w = a @ e
    theta = np.arctan2(s, w)
    small = s < 1e-9
    ss = np.where(small, 1.0, s)
    ratio = np.where(small, 1.0, theta / ss)  # theta / sin(theta), -> 1 at theta = 0
    f = ratio[:, None] * c
    dc = -skew(e)[None]  # c = -e x a
    dc = np.broadcast_to(dc, (len(a), 3, 3))
    ds = np.einsum("mi,mij->mj", c, dc) / ss[:, None]  # (M, 3)
    dw = np.broadcast_to(e, a.shape)
    dtheta = (w[:, None] * ds - s[:, None] * dw) / (s**2 + w**2)[:, None]
    dratio = np.where(small[:, None], 0.0, dtheta / ss[:, None] - (theta / ss**2)[:, None] * ds)
    df = ratio[:, None, None] * dc + c[:, :, None] * dratio[:, None, :]
    return f, df


def pose_errors(goal: PoseGoal, frames, with_jacobian: bool = False, angular=None, positional=None):
    """Errors (M, 3 + orientation_rows) of link frames (M, 4, 4) against `goal`: position (m)
    then orientation (rad) rows, see the module doc.

    With `with_jacobian`, also d error / d q (M, rows, n) from the link's positional Jacobians
    `positional` (M, 3, n) of the offset point and angular Jacobians `angular` (M, 3, n)
    (world angular velocity per joint velocity).
    """
    frames = np.asarray(frames, float).reshape(-1, 4, 4)
    R = frames[:, :3, :3]
    p = R @ goal.offset + frames[:, :3, 3]
    rows = [p - goal.position]
    jac = [positional] if with_jacobian else None
    Rg = goal.rotation
    if Rg is not None:
        out = orientation_errors(Rg, goal.free_axis, R, with_jacobian, angular)
        rows.append(out[0] if with_jacobian else out)
        if with_jacobian:
            jac.append(out[1])
    e = np.concatenate(rows, axis=1)
    if not with_jacobian:
        return e
    return e, np.concatenate(jac, axis=1)


def orientation_errors(Rg, free_axis, R, with_jacobian: bool = False, angular=None):
    """Orientation errors (M, 3) (or (M, 2) with `free_axis`), rad, of rotations R (M, 3, 3)
    against R_g (3, 3) (see the module doc) and, with `with_jacobian`, d error / d q from the
    angular Jacobians `angular` (M, 3, n)."""
    R = np.asarray(R, float).reshape(-1, 3, 3)
    rel = Rg.T @ R  # (M, 3, 3), goal frame -> link frame, in the goal frame
    if free_axis is None:
        phi = rotation_log(rel)
        if not with_jacobian:
            return phi
        # R' = Exp(w dt) R  =>  R_g^T R' = Exp(R_g^T w dt) R_g^T R  =>  d phi = J_l^{-1}(phi) R_g^T w
        return phi, np.einsum("mij,jk,mkn->min", left_jacobian_inverse(phi), Rg.T, angular)
    k = AXES[free_axis]
    a = rel[:, :, k]  # the link's axis k in the goal frame
    f, df = _tilt(a, k)
    keep = [i for i in range(3) if i != k]
    if not with_jacobian:
        return f[:, keep]
    # d a = R_g^T (w x R e_k) = -R_g^T [R e_k]x w
    da = -np.einsum("ij,mjk,mkn->min", Rg.T, skew(R[:, :, k]), angular)
    return f[:, keep], np.einsum("mij,mjn->min", df, da)[:, keep]


@dataclass(frozen=True, init=False)
class OrientationConstraint:
    """A path constraint: at every state of the trajectory `link`'s orientation within
    `tolerance` (rad) of `quaternion_xyzw` (x, y, z, w; normalized here). With `axis`
    ('x', 'y' or 'z' of the link frame) only the tilt of that axis from the target's same
    axis counts, rotation about it is free: `OrientationConstraint("cup", (0, 0, 0, 1),
    0.1, axis="z")` keeps the cup's z axis within 0.1 rad of the vertical ("keep it upright").
    """

    link: str
    quaternion_xyzw: np.ndarray
    tolerance: float
    axis: str | None

    def __init__(self, link, quaternion_xyzw=(0.0, 0.0, 0.0, 1.0), tolerance=0.1, axis=None):
        if not isinstance(link, str) or not link:
            raise ModelError(f"OrientationConstraint link: expected a link name, got {link!r}")
        q = _finite_vector(quaternion_xyzw, 4, "quaternion_xyzw").copy()
        if np.linalg.norm(q) < 1e-9:
            raise ModelError(f"OrientationConstraint quaternion_xyzw: (x, y, z, w) must be non-zero, got {q.tolist()}")
        if axis is not None and axis not in AXES:
            raise ModelError(f"OrientationConstraint axis: expected None, 'x', 'y' or 'z', got {axis!r}")
        set_ = object.__setattr__
        set_(self, "link", link)
        set_(self, "quaternion_xyzw", q / np.linalg.norm(q))
        set_(self, "tolerance", _tolerance(tolerance, "tolerance"))
        set_(self, "axis", axis)

    @property
    def rotation(self) -> np.ndarray:
        return quaternion_to_matrix(self.quaternion_xyzw)

    @property
    def rows(self) -> int:
        return 2 if self.axis is not None else 3

    def check(self, robot) -> None:
        """Refuse a link the robot does not have (UnknownNameError)."""
        robot.link_index(self.link)

    def errors(self, robot, positions) -> np.ndarray:
        """Angle (M,), rad, of the orientation error (the tilt angle with `axis`) at configurations (M, n)."""
        frames = robot.kinematics(np.atleast_2d(np.asarray(positions, float))).frames[:, robot.link_index(self.link)]
        return np.linalg.norm(orientation_errors(self.rotation, self.axis, frames[:, :3, :3]), axis=1)

    def describe(self) -> str:
        q = ", ".join(f"{v:.4f}" for v in self.quaternion_xyzw)
        what = f"the tilt of its {self.axis} axis" if self.axis else "its orientation"
        return f"{self.link}: {what} within {self.tolerance:g} rad of quaternion (x, y, z, w) ({q})"


def pose_of(robot, q, link: str, offset=(0.0, 0.0, 0.0)) -> tuple:
    """(position (3,) m, quaternion (x, y, z, w)) of the point `offset` of `link` at q (n,)."""
    T = robot.forward_kinematics(np.asarray(q, float))[robot.link_index(link)]
    return T[:3, :3] @ np.asarray(offset, float) + T[:3, 3], matrix_to_quaternion(T[:3, :3])


def matrix_to_quaternion(R) -> np.ndarray:
    """Unit quaternion (x, y, z, w), w >= 0, of a rotation matrix (3, 3)."""
    R = np.asarray(R, float)
    tr = np.trace(R)
    if tr > 0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = np.array([(R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s, 0.25 * s])
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(max(1.0 + R[i, i] - R[j, j] - R[k, k], 1e-12))
        q = np.zeros(4)
        q[i] = 0.25 * s
        q[j] = (R[j, i] + R[i, j]) / s
        q[k] = (R[k, i] + R[i, k]) / s
        q[3] = (R[k, j] - R[j, k]) / s
    q /= np.linalg.norm(q)
    return q if q[3] >= 0 else -q


def _orthonormal_complement(d) -> np.ndarray:
    """Two unit rows (2, 3) orthogonal to the unit vector d and to each other."""
    helper = np.eye(3)[int(np.argmin(np.abs(d)))]
    u = np.cross(d, helper)
    u /= np.linalg.norm(u)
    return np.stack([u, np.cross(d, u)])


@dataclass(frozen=True, init=False)
class PositionConstraint:
    """A path constraint: the point `offset` (m, link frame) of `link` stays, at every state,

    - kind 'box': inside a box of full side lengths `size` (3,), m, centred at `position`
      and turned by `quaternion_xyzw` (x, y, z, w);
    - kind 'line': within `tolerance` (m) of the line through `position` along `direction`;
    - kind 'plane': within `tolerance` (m) of the plane through `position` with normal `direction`.

    Build one with `PositionConstraint.box(...)`, `.line(...)` or `.plane(...)`. Internally
    an affine band: rows N (R, 3) and half-widths t (R,) with |N (p - position)| <= t
    (for a line the band is the square around the cylinder of radius `tolerance`; the
    dense check tests the cylinder itself).
    """

    link: str
    kind: str
    position: np.ndarray
    offset: np.ndarray
    normals: np.ndarray
    half_widths: np.ndarray
    tolerance: float

    def __init__(self, link, kind, position, normals, half_widths, tolerance, offset=(0.0, 0.0, 0.0)):
        if not isinstance(link, str) or not link:
            raise ModelError(f"PositionConstraint link: expected a link name, got {link!r}")
        set_ = object.__setattr__
        set_(self, "link", link)
        set_(self, "kind", kind)
        set_(self, "position", _finite_vector(position, 3, "position"))
        set_(self, "offset", _finite_vector(offset, 3, "offset"))
        set_(self, "normals", np.asarray(normals, float).reshape(-1, 3))
        set_(self, "half_widths", np.asarray(half_widths, float).reshape(-1))
        set_(self, "tolerance", float(tolerance))

    @classmethod
    def box(cls, link, position, size, quaternion_xyzw=(0.0, 0.0, 0.0, 1.0), offset=(0.0, 0.0, 0.0)):
        size = _finite_vector(size, 3, "size")
        if np.any(size <= 0):
            raise ModelError(f"PositionConstraint size: expected 3 positive lengths, got {size.tolist()}")
        q = _finite_vector(quaternion_xyzw, 4, "quaternion_xyzw")
        if np.linalg.norm(q) < 1e-9:
            raise ModelError("PositionConstraint quaternion_xyzw: (x, y, z, w) must be non-zero")
        R = quaternion_to_matrix(q)
        return cls(link, "box", position, R.T, 0.5 * size, 0.0, offset)

    @classmethod
    def line(cls, link, position, direction, tolerance=1e-3, offset=(0.0, 0.0, 0.0)):
        d = cls._unit(direction)
        tol = _tolerance(tolerance, "tolerance")
        return cls(link, "line", position, _orthonormal_complement(d), np.full(2, tol / np.sqrt(2.0)), tol, offset)

    @classmethod
    def plane(cls, link, position, normal, tolerance=1e-3, offset=(0.0, 0.0, 0.0)):
        n = cls._unit(normal)
        tol = _tolerance(tolerance, "tolerance")
        return cls(link, "plane", position, n[None], np.full(1, tol), tol, offset)

    @staticmethod
    def _unit(v) -> np.ndarray:
        v = _finite_vector(v, 3, "direction")
        norm = float(np.linalg.norm(v))
        if norm < 1e-9:
            raise ModelError("PositionConstraint direction: expected a non-zero vector")
        return v / norm

    def check(self, robot) -> None:
        robot.link_index(self.link)

    def points(self, robot, positions) -> np.ndarray:
        """World positions (M, 3) of the constrained point at configurations (M, n)."""
        T = robot.kinematics(np.atleast_2d(np.asarray(positions, float))).frames[:, robot.link_index(self.link)]
        return T[:, :3, :3] @ self.offset + T[:, :3, 3]

    def excess(self, robot, positions) -> np.ndarray:
        """How far (M,), m, the point is outside the allowed set (<= 0 inside)."""
        d = (self.points(robot, positions) - self.position) @ self.normals.T  # (M, R)
        if self.kind == "line":
            return np.linalg.norm(d, axis=1) - self.tolerance
        return np.max(np.abs(d) - self.half_widths, axis=1)

    def describe(self) -> str:
        c = ", ".join(f"{v:.3f}" for v in self.position)
        if self.kind == "box":
            return f"{self.link}: inside a box of {2 * self.half_widths} m at ({c})"
        return f"{self.link}: within {self.tolerance * 1000:g} mm of a {self.kind} through ({c})"
