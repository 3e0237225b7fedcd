"""Cost and constraint terms of the trajectory problem: the extension point of both optimizers.

The decision vector x stacks the free waypoints q_1..q_{N-1} (waypoint-major, n joints each);
q_0 = start and q_N = goal are fixed (`TrajectoryLayout`). With a pose goal
(`scopt.PoseGoal`) the last waypoint is free too (`TrajectoryLayout.free_goal`): x stacks
q_1..q_N and `PoseGoalTerm` pulls q_N onto the pose. A term sees the full trajectory
(N+1, n). Four kinds, each an abstract base class that the optimizers treat generically:

- `QuadraticCost`: an exact convex quadratic 1/2 x^T H x + g^T x + c (smoothness, a user's
  joint-centering cost, ...).
- `HingePenalty`: sum_i max(0, h_i(x)), l1 penalized; `linearize` gives h(x0 + dx) ~ h(x0) +
  A dx. Collision clearance is one: h_i = d_required_i - sd_i.
- `EqualityPenalty`: sum_i |h_i(x)| for constraints h(x) = 0 (pose goals), l1 penalized.
- `LinearConstraint`: hard rows G x <= h (per-step velocity limits).

`scopt.plan` builds the default list (`default_terms`) and appends the user's `terms=`;
each term is `setup` once with the layout before the optimizer runs, and reports its value
under its own `name` in `Result.metrics["costs"]`.
"""

from __future__ import annotations

import functools
import time
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from .collision import ContactSet
from .csr import csr_from_blocks
from .errors import ModelError
from .geometry import Sphere

#: waypoints over which the required clearance ramps up from an endpoint that is itself
#: closer than the margin (`EndpointClearance`; shared by SCP and CHOMP)
ENDPOINT_RAMP = 3


@dataclass(frozen=True)
class TrajectoryLayout:
    """Where the decision vector x sits in a trajectory (num_waypoints, dof): the free
    waypoints, waypoint-major.

    Joint goal (free_goal False, the default): waypoints 1..N-1 are free, start and goal
    (dof,) fixed. Pose goal (free_goal True): waypoints 1..N are free (the last one is
    where the pose is reached), only the start is fixed; `goal` is then unused (None or
    a seed configuration)."""

    num_waypoints: int
    dof: int
    start: np.ndarray
    goal: np.ndarray | None
    free_goal: bool = False

    @property
    def last_free(self) -> int:
        """Index of the last free waypoint: N - 1, or N with a free goal."""
        return self.num_waypoints - (1 if self.free_goal else 2)

    @property
    def free(self) -> slice:
        """The slice of the free waypoints in a trajectory."""
        return slice(1, self.last_free + 1)

    @property
    def num_free(self) -> int:
        """Number of free waypoints (N - 1, or N with a free goal)."""
        return self.last_free

    @property
    def size(self) -> int:
        """Length of x: dof * num_free."""
        return self.dof * self.num_free

    def vector(self, trajectory: np.ndarray) -> np.ndarray:
        """x (size,) of a trajectory (num_waypoints, dof)."""
        return np.asarray(trajectory, float)[self.free].reshape(-1)

    def trajectory(self, x: np.ndarray) -> np.ndarray:
        """The trajectory (num_waypoints, dof) with free waypoints x and the fixed endpoint(s)."""
        free = np.asarray(x, float).reshape(self.num_free, self.dof)
        if self.free_goal:
            return np.vstack([self.start, free])
        return np.vstack([self.start, free, self.goal])

    def is_free(self, waypoint) -> np.ndarray:
        """Mask of waypoint indices that are decision variables."""
        waypoint = np.asarray(waypoint)
        return (waypoint >= 1) & (waypoint <= self.last_free)

    def columns(self, waypoint) -> np.ndarray:
        """Columns (P, dof) of x for free waypoint indices (P,)."""
        return (np.asarray(waypoint)[:, None] - 1) * self.dof + np.arange(self.dof)[None, :]


# --------------------------------------------------------------------------- smoothness math


def difference_matrix(num_waypoints: int, order: int) -> sp.csr_matrix:
    """Finite-difference operator of `order` (1, 2, 3) over waypoints: (M - order, M)."""
    stencils = {1: [-1.0, 1.0], 2: [1.0, -2.0, 1.0], 3: [-1.0, 3.0, -3.0, 1.0]}
    stencil = stencils[order]
    rows = num_waypoints - order
    if rows <= 0:
        return sp.csr_matrix((0, num_waypoints))
    diags = [np.full(rows, c) for c in stencil]
    return sp.diags(diags, offsets=list(range(order + 1)), shape=(rows, num_waypoints), format="csr")


def smoothness_hessian_full(num_waypoints: int, weights: dict) -> sp.csr_matrix:
    """Banded Hessian (M, M) of sum_order w/2 ||D_order q||^2 over all M waypoints of one joint."""
    H = sp.csr_matrix((num_waypoints, num_waypoints))
    for order, w in weights.items():
        if w:
            D = difference_matrix(num_waypoints, order)
            H = H + w * (D.T @ D)
    return H.tocsr()


def reduced_smoothness(num_waypoints: int, weights: dict, free_goal: bool = False):
    """Hessian on the free waypoints and the coupling to the fixed endpoints.

    Returns (H_int (M-2, M-2), H_ie (M-2, 2)) for one joint: with endpoints e = (q_0, q_N),
    cost = 1/2 x^T H_int x + x^T H_ie e + const. With `free_goal` the last waypoint is free:
    (H_int (M-1, M-1), H_ie (M-1, 1)) with e = (q_0,).
    """
    H = smoothness_hessian_full(num_waypoints, weights).tocsc()
    interior = np.arange(1, num_waypoints if free_goal else num_waypoints - 1)
    ends = np.array([0]) if free_goal else np.array([0, num_waypoints - 1])
    return H[interior][:, interior].tocsc(), H[interior][:, ends].toarray()


@functools.lru_cache(maxsize=16)
def _smoothness_blocks(num_waypoints: int, dof: int, weights: tuple, free_goal: bool):
    """(H_int (x) I_dof (csc), H_ie) of `reduced_smoothness`, read-only and kept: every plan
    of the same size and weights needs the same ones (about 10 ms of scipy calls each)."""
    H_int, H_ie = reduced_smoothness(num_waypoints, dict(weights), free_goal)
    H = sp.kron(H_int, sp.identity(dof, format="csc"), format="csc")
    for a in (H.data, H.indices, H.indptr, H_ie):
        a.setflags(write=False)
    return H, H_ie


def smoothness_value(positions: np.ndarray, weights: dict) -> float:
    """sum_order w/2 ||D_order Q||^2 of a trajectory (M, n)."""
    total = 0.0
    for order, w in weights.items():
        if w and len(positions) > order:
            d = np.diff(positions, n=order, axis=0)
            total += 0.5 * w * float(np.sum(d * d))
    return total


# --------------------------------------------------------------------------- term kinds


@dataclass
class Quadratic:
    """1/2 x^T H x + g^T x + c over the decision vector."""

    H: sp.csc_matrix
    g: np.ndarray
    c: float


@dataclass
class Linearization:
    """h(x) ~ A x + b (rows linearized at x0). For a `HingePenalty` the penalty is
    sum max(0, .) of the rows, for an `EqualityPenalty` sum |.|."""

    A: sp.csr_matrix
    b: np.ndarray


#: the older name of `Linearization`
HingeLinearization = Linearization


class Term(ABC):
    """A cost or constraint on the trajectory. `name` labels it in metrics and logs."""

    name = "term"
    #: set by terms built for a layout with (True) or without (False) a free last waypoint;
    #: None: works with either
    free_goal: bool | None = None

    def setup(self, layout: TrajectoryLayout) -> None:
        """Called once by `scopt.plan` before optimizing, with the trajectory layout.

        A term built for a given number of waypoints (`num_waypoints`) refuses another layout."""
        built_for = getattr(self, "num_waypoints", None)
        if built_for is not None and built_for != layout.num_waypoints:
            raise ModelError(f"term {self.name!r} was built for {built_for} waypoints, the plan has "
                             f"{layout.num_waypoints}")
        if self.free_goal is not None and bool(self.free_goal) != bool(layout.free_goal):
            raise ModelError(f"term {self.name!r} was built for a {'free' if self.free_goal else 'fixed'} last "
                             f"waypoint, the plan's is {'free' if layout.free_goal else 'fixed'}")
        self.layout = layout

    def _x(self, trajectory: np.ndarray) -> np.ndarray:
        """x of a trajectory under this term's layout (fixed endpoints before `setup`)."""
        layout = getattr(self, "layout", None)
        if layout is not None:
            return layout.vector(trajectory)
        return np.asarray(trajectory, float)[1:-1].reshape(-1)

    @abstractmethod
    def value(self, trajectory: np.ndarray) -> float:
        """The term's contribution at a trajectory (N+1, n): a cost, or the penalty's sum (m, rad)."""


class QuadraticCost(Term):
    """An exact convex quadratic cost of the free waypoints."""

    @abstractmethod
    def quadratic(self) -> Quadratic:
        """H (size, size), g (size,), c over x (see `TrajectoryLayout`)."""

    def value(self, trajectory: np.ndarray) -> float:
        q = self.quadratic()
        x = self._x(trajectory)
        return 0.5 * float(x @ (q.H @ x)) + float(q.g @ x) + q.c

    def gradient(self, trajectory: np.ndarray) -> np.ndarray:
        """d cost / d x (size,) at the trajectory."""
        q = self.quadratic()
        return q.H @ self._x(trajectory) + q.g


class _RowTerm(Term):
    """A term made of residual rows h_i(x) with a linearization."""

    @abstractmethod
    def residuals(self, trajectory: np.ndarray) -> np.ndarray:
        """h (P,) at the trajectory."""

    @abstractmethod
    def linearize(self, trajectory: np.ndarray) -> Linearization:
        """A, b with h(x) ~ A x + b near the trajectory's x."""


class HingePenalty(_RowTerm):
    """Inequalities h_i(x) <= 0, penalized by sum_i max(0, h_i(x)) (l1, exact for a large penalty)."""

    def value(self, trajectory: np.ndarray) -> float:
        """sum_i max(0, h_i) at the trajectory."""
        return float(np.sum(np.maximum(0.0, self.residuals(trajectory))))


class EqualityPenalty(_RowTerm):
    """Equalities h_i(x) = 0, penalized by sum_i |h_i(x)| (l1)."""

    def value(self, trajectory: np.ndarray) -> float:
        """sum_i |h_i| at the trajectory."""
        return float(np.sum(np.abs(self.residuals(trajectory))))


class LinearConstraint(Term):
    """Hard linear inequality rows G x <= h, kept exactly in every QP."""

    @abstractmethod
    def rows(self) -> tuple:
        """(G (R, size) sparse, h (R,))."""

    def value(self, trajectory: np.ndarray) -> float:
        """Largest row violation max(0, G x - h) at the trajectory (0 when satisfied)."""
        G, h = self.rows()
        x = self._x(trajectory)
        return float(np.max(np.maximum(0.0, G @ x - h), initial=0.0))


@dataclass
class TermSet:
    """The terms of one problem, sorted by kind; names made unique (a second 'collision' is 'collision_2')."""

    costs: list
    penalties: list
    equalities: list
    constraints: list

    @staticmethod
    def of(terms) -> "TermSet":
        """Sort `terms` by kind; anything that is not a `Term` is refused with a clear error."""
        out = TermSet([], [], [], [])
        seen: dict = {}
        for term in terms:
            if isinstance(term, QuadraticCost):
                out.costs.append(term)
            elif isinstance(term, HingePenalty):
                out.penalties.append(term)
            elif isinstance(term, EqualityPenalty):
                out.equalities.append(term)
            elif isinstance(term, LinearConstraint):
                out.constraints.append(term)
            else:
                raise ModelError(f"terms: expected QuadraticCost, HingePenalty, EqualityPenalty or LinearConstraint "
                                 f"instances (scopt.terms), got {type(term).__name__}")
            base = str(getattr(term, "name", "") or type(term).__name__)
            count = seen.get(base, 0) + 1
            seen[base] = count
            term.label = base if count == 1 else f"{base}_{count}"
        return out

    def __iter__(self):
        yield from self.costs
        yield from self.penalties
        yield from self.equalities
        yield from self.constraints

    def setup(self, layout: TrajectoryLayout) -> None:
        self.layout = layout
        for term in self:
            term.setup(layout)

    def find(self, kind: type):
        """The first term that is an instance of `kind`, or None."""
        return next((t for t in self if isinstance(t, kind)), None)

    def values(self, trajectory: np.ndarray) -> dict:
        """{label: value} of every term at the trajectory (costs; penalty sums, m or rad)."""
        return {t.label: t.value(trajectory) for t in self}


# --------------------------------------------------------------------------- smoothness


class SmoothnessCost(QuadraticCost):
    """Velocity, acceleration and jerk cost (finite differences) with fixed endpoints folded in.

    goal None: the last waypoint is free (a pose goal, `TrajectoryLayout.free_goal`)."""

    name = "smoothness"

    def __init__(self, num_waypoints: int, dof: int, start, goal, velocity=0.0, acceleration=1.0, jerk=0.0):
        self.weights = {1: float(velocity), 2: float(acceleration), 3: float(jerk)}
        if not (self.weights[1] > 0 or self.weights[2] > 0):
            # Jerk alone leaves q_k = c k (k - N) free: the reduced Hessian would be singular.
            raise ModelError("a velocity or acceleration weight must be positive (jerk alone does not fix the path)")
        self.num_waypoints, self.dof = num_waypoints, dof
        self.free_goal = goal is None
        self.start = np.asarray(start, float)
        self.goal = None if goal is None else np.asarray(goal, float)
        self._H, H_ie = _smoothness_blocks(num_waypoints, dof, tuple(sorted(self.weights.items())), self.free_goal)
        ends = np.stack([self.start] if self.free_goal else [self.start, self.goal])  # (1 or 2, n)
        self._g = (H_ie @ ends).reshape(-1)  # waypoint-major
        if self.free_goal:
            full = np.vstack([self.start, np.zeros((num_waypoints - 1, dof))])
        else:
            full = np.vstack([self.start, np.zeros((num_waypoints - 2, dof)), self.goal])
        self._c = smoothness_value(full, self.weights)

    def quadratic(self) -> Quadratic:
        return Quadratic(self._H, self._g, self._c)

    def value(self, trajectory: np.ndarray) -> float:
        return smoothness_value(trajectory, self.weights)

    def gradient(self, trajectory: np.ndarray) -> np.ndarray:
        """d cost / d x at the trajectory's free waypoints, (size,)."""
        x = np.asarray(trajectory, float)[1:len(trajectory) - (0 if self.free_goal else 1)].reshape(-1)
        return self._H @ x + self._g


# --------------------------------------------------------------------------- limits


class VelocityLimits(LinearConstraint):
    """|q_{k+1} - q_k| <= v_max * dt for every step, as hard rows (endpoints folded into h).

    goal None: the last waypoint is free (a pose goal)."""

    name = "velocity_limits"

    def __init__(self, num_waypoints: int, dof: int, start, goal, max_step):
        self.max_step = np.broadcast_to(np.asarray(max_step, float), (dof,))
        self.free_goal = goal is None
        D = difference_matrix(num_waypoints, 1)  # (N, N+1)
        Dx = sp.kron(D[:, 1:] if self.free_goal else D[:, 1:-1], sp.identity(dof), format="csr")
        offset = np.outer(D[:, 0].toarray().ravel(), start).ravel()
        if not self.free_goal:
            offset = offset + np.outer(D[:, -1].toarray().ravel(), goal).ravel()
        step = np.tile(self.max_step, num_waypoints - 1)
        finite = np.isfinite(step)
        self._G = sp.vstack([Dx[finite], -Dx[finite]], format="csr")
        self._h = np.concatenate([step[finite] - offset[finite], step[finite] + offset[finite]])

    def rows(self):
        return self._G, self._h


# --------------------------------------------------------------------------- collision


class EndpointClearance:
    """The clearance each pair must reach: the safety margin, relaxed next to an endpoint.

    Many real goals sit closer to an object than any sensible margin (a grasp: 2.7 mm in the
    MotionBenchMaker problems). For a pair that is closer than the margin at the start or the
    goal, the requirement rises linearly from half its clearance there to the margin over
    `ramp` waypoints, so such endpoints stay reachable. A swept segment asks what the nearer of
    its two waypoints asks: its hull holds both poses, so next to an endpoint it can be no
    farther than the endpoint's own clearance (asking more left that row unsatisfiable, and
    the SQP raised its penalty for nothing). Shared by the SCP and CHOMP optimizers.

    With a pose goal the final configuration is not known in advance: `goal` may then be
    several reference configurations (K, n) (the IK solutions the initializations end at)
    or None; a pair near the goal in any of them is relaxed by its smallest clearance.
    """

    def __init__(self, world, start, goal, num_waypoints: int, margin: float,
                 self_collision: bool = True, ramp: int = ENDPOINT_RAMP):
        self.margin, self.ramp = float(margin), max(1, int(ramp))
        self.segments = num_waypoints - 1
        # A sensor obstacle's boxes count as one obstacle: its row at a state is its nearest
        # box, which changes along the path, while the endpoint's clearance is the cloud's.
        self._source = world.source_obstacles
        goals = np.zeros((0, len(start))) if goal is None else np.atleast_2d(np.asarray(goal, float))
        near_goal: dict = {}
        for q in goals:
            for key, d in self._near_pairs(world, q, self_collision).items():
                near_goal[key] = min(near_goal.get(key, np.inf), d)
        self.at_endpoint = [self._near_pairs(world, start, self_collision), near_goal]

    def _near_pairs(self, world, q, self_collision) -> dict:
        """(body, obstacle, other_body) -> distance, for pairs closer than the margin at q."""
        c = world.distances(q, query_distance=self.margin, self_collision=self_collision)
        out: dict = {}
        for key, d in zip(self._keys(c), c.distance.tolist()):
            out[key] = min(out.get(key, np.inf), d)
        return out

    def _keys(self, c) -> list:
        """(body, obstacle, other_body) of each pair of ContactSet c, a sensor obstacle's boxes as one."""
        return list(zip(c.body.tolist(), self._source(c.obstacle).tolist(), c.other_body.tolist()))

    def _relaxing(self, contacts, position):
        """(row, endpoint clearance m, ramp m) for each endpoint closer than the margin that
        relaxes row i of `contacts` at `position` (P,), waypoint units; a segment (k + 0.5)
        counts the whole waypoints to its nearer end (the ramp's floor)."""
        if not (self.at_endpoint[0] or self.at_endpoint[1]):
            return
        for i, key in enumerate(self._keys(contacts)):
            for clearance, steps in ((self.at_endpoint[0].get(key), position[i]),
                                     (self.at_endpoint[1].get(key), self.segments - position[i])):
                if clearance is not None:
                    yield i, clearance, self.margin * np.floor(steps) / self.ramp

    @staticmethod
    def _bulge_limit(clearance: float, ramp: float) -> float:
        """The most a relaxed swept row may ask of its hull for its bulge, m: 0.9 of the
        endpoint's clearance (which bounds the hull's: the hull holds the endpoint's pose) plus
        the ramp."""
        return 0.9 * max(0.0, clearance) + ramp

    def bulge_cap(self, contacts, position) -> np.ndarray:
        """The most a relaxed swept row may ask for its bulge (P,), m (`required`), the smallest
        over the endpoints that relax it; inf for a row no endpoint relaxes."""
        cap = np.full(len(contacts), np.inf)
        for i, clearance, ramp in self._relaxing(contacts, position):
            cap[i] = min(cap[i], self._bulge_limit(clearance, ramp))
        return cap

    def required(self, contacts, position, bulge=None) -> np.ndarray:
        """Required clearance (P,), m, for the pairs of `contacts` at `position` (P,): the place
        along the trajectory in waypoint units (k for waypoint k, k + 0.5 for a segment).

        `bulge` (P,), m, for swept rows: how far the body's true sweep over the segment strays
        from the hull of its two poses (`CollisionPenalty`). A relaxed segment asks at least
        that much of its hull, up to `_bulge_limit`, so that the curved sweep clears the
        obstacle where the relaxation alone let the hull pass within a millimetre of it."""
        req = np.full(len(contacts), self.margin)
        for i, clearance, ramp in self._relaxing(contacts, position):  # a segment asks what its nearer end asks
            asked = max(0.0, clearance) * 0.5 + ramp
            if bulge is not None:
                asked = max(asked, min(bulge[i], self._bulge_limit(clearance, ramp)))
            req[i] = min(req[i], asked)
        return req


def distance_gradients(kinematics, config_rows, contacts, link_of) -> np.ndarray:
    """d sd / d q (P, n) of every pair of `contacts` at kinematics rows `config_rows` (P,).

    The witness points are held fixed in their links (exact, envelope theorem): n^T J(p) for
    a world pair, n^T (J(p) - J(p_other)) for a self pair; link_of maps body -> link index.
    """
    config_rows = np.asarray(config_rows)
    J = kinematics.point_jacobians(config_rows, link_of[contacts.body], contacts.point)
    g = np.einsum("pc,pcn->pn", contacts.normal, J)
    selfp = contacts.other_body >= 0
    if np.any(selfp):
        Jo = kinematics.point_jacobians(config_rows[selfp], link_of[contacts.other_body[selfp]],
                                        contacts.other_point[selfp])
        g[selfp] -= np.einsum("pc,pcn->pn", contacts.normal[selfp], Jo)
    return g


#: trajectories whose collision queries CollisionPenalty keeps, the least recently used
#: dropped first: the SQP's kept iterate is asked again after up to a few rejected
#: candidates (for the next linearization, and at the end for the result's values)
_QUERY_CACHE_SIZE = 6


class CollisionPenalty(HingePenalty):
    """l1 hinge on d_required - sd for every near pair: discrete at waypoints, swept between them.

    d_required is the safety margin, relaxed near an endpoint that is itself closer than the
    margin (`EndpointClearance`), so grasps a few millimetres from an object stay feasible.
    World pairs with sd > d_required + buffer are not linearized (their hinge is zero nearby);
    swept and self pairs only within a quarter of the buffer (`near_buffer`).
    free_goal: the last waypoint is a decision variable (a pose goal); `goal` is then None
    or the reference configurations (K, n) of the endpoint rule (`EndpointClearance`).
    """

    name = "collision"

    def __init__(self, world, start, goal, num_waypoints: int, margin: float, buffer: float,
                 swept: bool = True, self_collision: bool = True, ramp: int = ENDPOINT_RAMP,
                 free_goal: bool = False):
        self.world, self.robot = world, world.robot
        self.num_waypoints = num_waypoints
        self.margin, self.buffer = float(margin), float(buffer)
        self.swept, self.self_collision, self.ramp = swept, self_collision, max(1, int(ramp))
        # Swept and self pairs enter within a smaller buffer. Swept hulls are the expensive
        # part of a query. A self pair's distance moves only with the joints between its two
        # links, and on the Panda the pairs this leaves out were half of every QP's rows and
        # never near active: link5 - link7 sits at 20-38 mm, link5 - hand at 32-50 mm, on
        # every waypoint and midpoint (3 of 8,538 such rows within 5 mm of their margin over 14
        # mbm-dev plans). A step that brings one closer is rejected and cut (`SCP._with_cuts`).
        self.near_buffer = 0.25 * self.buffer
        self.dof = self.robot.dof
        self.free_goal = bool(free_goal)
        self.start = np.asarray(start, float)
        self.goal = None if goal is None else np.asarray(goal, float)
        self.requirement = EndpointClearance(world, self.start, self.goal, num_waypoints, self.margin,
                                             self_collision, self.ramp)
        # The last few queries by trajectory bytes (LRU): the SQP evaluates a candidate, may
        # reject it, and then asks again about the iterate it kept (for the linearization,
        # the result).
        self._cache: dict = {}
        self._ends = None  # (N + 1, query, near), the fixed endpoints' discrete ContactSet
        #: seconds spent in the discrete (waypoints, midpoints) and swept queries, running totals
        self.query_timings = {"discrete_s": 0.0, "swept_s": 0.0}

    # -- queries
    def _query(self, trajectory: np.ndarray, discrete_only: bool = False):
        """(kinematics, [(kind, ContactSet)]) at the trajectory: "discrete" (internal
        waypoints), "swept" (segments), "midpoint" (self pairs at segment midpoints), in that
        order. `discrete_only`: without the swept part, the expensive one; a later full query
        of the same trajectory reuses the rest."""
        key = trajectory.tobytes()
        entry = self._cache.get(key)
        if entry is not None:
            self._cache[key] = self._cache.pop(key)  # now the most recently used
        else:
            entry = self._discrete_query(trajectory)
            if len(self._cache) >= _QUERY_CACHE_SIZE:
                self._cache.pop(next(iter(self._cache)))  # the least recently used
            self._cache[key] = entry
        kin, parts, d_all = entry
        if discrete_only or not self.swept or any(kind == "swept" for kind, _ in parts):
            return kin, [part for part in parts if not discrete_only or part[0] != "swept"]
        # Swept rows only where a hull may come within the margin plus a small buffer:
        # beyond it their hinge is exactly zero, so the merit stays exact, and hulls are the
        # expensive part of a query. (World pairs at the midpoints would sharpen its
        # prefilter, but cost more than the hulls they spare: 11 % more per query on the
        # collision_eval cases, the same rows.)
        t0 = time.perf_counter()
        swept = self.world.swept_distances_from_frames(kin.frames[:len(trajectory)], self.margin + self.near_buffer,
                                                       discrete=(d_all, self.margin + self.buffer),
                                                       exact_at=self.margin)
        self.query_timings["swept_s"] += time.perf_counter() - t0
        parts.insert(1, ("swept", swept))
        return kin, parts

    def _discrete_query(self, trajectory: np.ndarray):
        """(kinematics, [("discrete", ...), ("midpoint", ...)], the discrete ContactSet of
        every waypoint) at the trajectory: all but the swept part of `_query`."""
        world = self.world
        N1 = len(trajectory)
        mids = 0.5 * (trajectory[:-1] + trajectory[1:])
        kin = self.robot.kinematics(np.vstack([trajectory, mids]) if self.swept else trajectory)
        frames = kin.frames[:N1]
        query = self.margin + self.buffer
        parts = []
        t0 = time.perf_counter()
        # Discrete pairs at internal waypoints (world and self), and self pairs at the midpoints.
        near = self.margin + self.near_buffer
        midpoints = self.swept and self.self_collision and len(world.self_pairs)
        d_all, m = self._discrete(frames, query, near, kin.frames[N1:] if midpoints else None)
        internal = (d_all.config >= 1) & (d_all.config <= self._last_free(N1))
        parts.append(("discrete", d_all.select(internal)))
        if midpoints:
            parts.append(("midpoint", m))
        self.query_timings["discrete_s"] += time.perf_counter() - t0
        return kin, parts, d_all

    def _discrete(self, frames, query: float, near: float, midpoint_frames=None) -> tuple:
        """(`CollisionWorld.distances_from_frames` of the trajectory's frames (N+1, L, 4, 4),
        world pairs within `query`, self pairs within `near` (m), in its row order; the self
        pairs at `midpoint_frames` (or None)). The fixed endpoints' rows (the start, and the
        goal unless it is free) come from the first query's answer, which every later query
        would repeat; the self pairs of the moving waypoints and the midpoints are one query
        (a query's fixed cost is a third of the midpoints' own)."""
        world, N1 = self.world, len(frames)
        at = self.margin  # a sensor obstacle's answers are tightest where the hinge acts
        if N1 < 4:
            whole = world.distances_from_frames(frames, query, True, self.self_collision, near, exact_at=at)
            mids = (world.distances_from_frames(midpoint_frames, near, world=False, self_collision=True)
                    if midpoint_frames is not None else None)
            return whole, mids
        ends = [0] if self.free_goal else [0, N1 - 1]  # the waypoints no step moves
        key = (N1, query, near)
        if self._ends is None or self._ends[0] != key:
            self._ends = (key, world.distances_from_frames(frames[ends], query, True, self.self_collision, near,
                                                           exact_at=at))
        fixed = self._ends[1]
        inner = frames[1:N1 if self.free_goal else N1 - 1]
        mids = None
        if midpoint_frames is None:
            moving = world.distances_from_frames(inner, query, True, self.self_collision, near, exact_at=at)
        else:  # world pairs at the moving waypoints; self pairs there and at the midpoints, in one query
            moving = world.distances_from_frames(inner, query, True, False, exact_at=at)
            both = world.distances_from_frames(np.concatenate([inner, midpoint_frames]), near, world=False,
                                               self_collision=True)
            at_waypoint = both.config < len(inner)
            mids = both.select(~at_waypoint)
            mids.config = mids.config - len(inner)
            moving = ContactSet.concatenate([moving, both.select(at_waypoint)])
        moving.config = moving.config + 1
        parts = [fixed.select(fixed.config == 0), moving]
        if not self.free_goal:
            goal = fixed.select(fixed.config == 1)
            goal.config = np.full(len(goal), N1 - 1)
            parts.append(goal)
        merged = ContactSet.concatenate(parts)
        # The order one query over all waypoints gives: world rows, then self rows, each by waypoint.
        order = np.lexsort((merged.config, merged.obstacle < 0))
        return merged.select(order), mids

    def _rows(self, trajectory, discrete_only: bool = False):
        """Residuals h = d_required - sd and, lazily, their gradients; `discrete_only`: the
        rows that need no swept query (`lower_residuals`)."""
        kin, parts = self._query(trajectory, discrete_only)
        out = []
        for kind, c in parts:
            if not len(c):
                continue
            position = c.config + (0.0 if kind == "discrete" else 0.5)
            req = self.requirement.required(c, position)
            bulging = None
            if kind == "swept":  # relaxed rows (next to an endpoint) ask at least their segment's bulge
                relaxed = np.nonzero(req < self.requirement.margin)[0]  # next to an endpoint
                geo = (self._bulge_geometry(kin, c.config[relaxed], c.body[relaxed], len(trajectory))
                       if len(relaxed) else None)
                if geo is not None:
                    sub = c.select(relaxed)
                    req[relaxed] = self.requirement.required(sub, position[relaxed], geo[0])
                    bulging = self._bulge_rows(sub, geo, self.requirement.bulge_cap(sub, position[relaxed]))
            out.append((kind, c, req - c.distance))
            if bulging is not None:
                out.append(("bulge", *bulging))
        return kin, out

    def _bulge_rows(self, c, geo, cap: np.ndarray):
        """One row per (segment, body) of the relaxed swept rows `c`: bulge - cap <= 0, with
        its smallest cap (`EndpointClearance.bulge_cap`, (P,) m); `geo`: the rows'
        `_bulge_geometry`. A relaxed row asks its hull
        for at most the cap, so a segment whose curved sweep strays farther than that from its
        hull may touch what the hull clears; this row shortens such a segment instead (the
        bulge, a sagitta, shrinks with the square of its length). Returns (ContactSet, h) or
        None; the set holds, per row, the segment (config), body, the obstacle of the row
        that set the cap, the bulge (distance), its vertex at q_s, q_{s+1} and the midpoint
        configuration (point, point_next, other_point) and its direction (normal)."""
        finite = np.nonzero(np.isfinite(cap))[0]
        if not len(finite):
            return None
        key = c.config[finite] * len(self.robot.collision_bodies) + c.body[finite]
        order = np.lexsort((cap[finite], key))
        first = np.ones(len(order), dtype=bool)
        first[1:] = key[order[1:]] != key[order[:-1]]
        pick = finite[order[first]]  # the row with the smallest cap of each (segment, body)
        value, p0, p1, pm, direction = (part[pick] for part in geo)
        rows = ContactSet(c.config[pick], c.body[pick], np.full(len(pick), -1), c.obstacle[pick], value,
                          p0, pm, direction, np.full(len(pick), 0.5), p1, True)
        return rows, value - cap[pick]

    def _bulge_geometry(self, kin, segments, bodies, N1: int):
        """(bulge (R,), m; its vertex at q_s, q_{s+1} and the midpoint configuration (R, 3)
        each; the unit direction (R, 3) from the chord's midpoint to it) of body bodies[i] over
        segment segments[i]: the hull vertex farthest, at the midpoint configuration, from the
        midpoint of its two end positions. None without midpoint kinematics."""
        if len(kin.frames) < 2 * N1 - 1:
            return None
        world = self.world
        R = len(segments)
        value, direction = np.zeros(R), np.zeros((R, 3))
        p0, p1, pm = np.zeros((R, 3)), np.zeros((R, 3)), np.zeros((R, 3))
        for s in np.unique(segments).tolist():
            poses = world.body_poses(kin.frames[[s, s + 1, N1 + s]])  # (3, B, 4, 4): ends, midpoint
            for i in np.nonzero(segments == s)[0].tolist():
                b = int(bodies[i])
                V = world._hull_models[b] if not isinstance(self.robot.collision_bodies[b].shape, Sphere) \
                    else self.robot.collision_bodies[b].sphere_center[None]
                x0, x1, xm = (V @ T[:3, :3].T + T[:3, 3] for T in (poses[0, b], poses[1, b], poses[2, b]))
                gap = xm - 0.5 * (x0 + x1)
                norms = np.sqrt((gap * gap).sum(axis=1))
                v = int(np.argmax(norms))
                value[i] = norms[v]
                if norms[v] > 1e-12:
                    direction[i] = gap[v] / norms[v]
                p0[i], p1[i], pm[i] = x0[v], x1[v], xm[v]
        return value, p0, p1, pm, direction

    def bulge_gradients(self, kin, rows, N1: int) -> tuple:
        """d bulge / d q_s and d bulge / d q_{s+1} (R, n) of bulge rows (`_bulge_rows`), their
        vertex held fixed in its link (envelope theorem): the bulge u.(p(q_mid) - (p(q_s) +
        p(q_{s+1})) / 2), q_mid = (q_s + q_{s+1}) / 2, moves by u^T (J_mid - J_end) / 2."""
        link_of = np.array([b.link_index for b in self.robot.collision_bodies])[rows.body]
        Jm = kin.point_jacobians(N1 + rows.config, link_of, rows.other_point)
        J0 = kin.point_jacobians(rows.config, link_of, rows.point)
        J1 = kin.point_jacobians(rows.config + 1, link_of, rows.point_next)
        u = rows.normal
        return 0.5 * np.einsum("pc,pcn->pn", u, Jm - J0), 0.5 * np.einsum("pc,pcn->pn", u, Jm - J1)

    def residuals(self, trajectory: np.ndarray, discrete_only: bool = False) -> np.ndarray:
        """Every row's residual (`discrete_only`: the `lower_residuals` rows)."""
        _, rows = self._rows(trajectory, discrete_only)
        if not rows:
            return np.zeros(0)
        return np.concatenate([h for _, _, h in rows])

    def lower_residuals(self, trajectory: np.ndarray) -> np.ndarray:
        """The residuals of the rows that need no swept query (waypoints, midpoint self pairs):
        a subset of `residuals`, so their hinge sum is a lower bound on its hinge sum. The SQP
        rejects a step on it when it can, before paying for the swept hulls."""
        return self.residuals(trajectory, discrete_only=True)

    def contacts(self, trajectory: np.ndarray):
        """The (kind, ContactSet, residual) triples found at the trajectory."""
        return self._rows(trajectory)[1]

    def _last_free(self, N1: int) -> int:
        return N1 - 1 if self.free_goal else N1 - 2

    def linearize(self, trajectory: np.ndarray, discrete_only: bool = False) -> Linearization:
        """A, b of every row (`discrete_only`: of the `lower_residuals` rows) at the trajectory."""
        kin, rows = self._rows(trajectory, discrete_only)
        n, N1 = self.dof, len(trajectory)
        nx = n * self._last_free(N1)
        values, columns, kept, b_all = [], [], [], []
        bodies = self.robot.collision_bodies
        link_of = np.array([b.link_index for b in bodies])
        for kind, c, h in rows:
            if kind == "discrete":
                grads = distance_gradients(kin, c.config, c, link_of)
                blocks = self._blocks(c.config, -grads, None, None, N1)
            elif kind == "swept":
                J0 = kin.point_jacobians(c.config, link_of[c.body], c.point)
                J1 = kin.point_jacobians(c.config + 1, link_of[c.body], c.point_next)
                g0 = c.alpha[:, None] * np.einsum("pc,pcn->pn", c.normal, J0)
                g1 = (1 - c.alpha)[:, None] * np.einsum("pc,pcn->pn", c.normal, J1)
                blocks = self._blocks(c.config, -g0, c.config + 1, -g1, N1)
            elif kind == "bulge":  # h = bulge - cap: the bulge's own gradient
                g0, g1 = self.bulge_gradients(kin, c, N1)
                blocks = self._blocks(c.config, g0, c.config + 1, g1, N1)
            else:  # midpoint self pairs: q_mid = (q_k + q_{k+1}) / 2
                grads = distance_gradients(kin, N1 + c.config, c, link_of)
                blocks = self._blocks(c.config, -0.5 * grads, c.config + 1, -0.5 * grads, N1)
            for out, part in zip((values, columns, kept), blocks):
                out.append(part)
            b_all.append(h)
        if not b_all:
            return Linearization(sp.csr_matrix((0, nx)), np.zeros(0))
        A = csr_from_blocks(np.concatenate(values), np.concatenate(columns), np.concatenate(kept), nx)
        h = np.concatenate(b_all)
        x0 = trajectory[1:self._last_free(N1) + 1].reshape(-1)
        return Linearization(A, h - A @ x0)

    def _blocks(self, waypoint, grads, next_waypoint, next_grads, N1) -> tuple:
        """(values, columns, kept), each (P, 2n), of rows whose gradient is `grads` (P, n) at
        `waypoint` (P,) and `next_grads` at `next_waypoint` (or nothing: None): a waypoint's
        block is kept when it is free (the endpoints are not variables)."""
        n, last = self.dof, self._last_free(N1)

        def block(w, g):  # one waypoint's n columns, kept when that waypoint is free
            inside = np.repeat(((w >= 1) & (w <= last))[:, None], n, axis=1)
            return g, (w[:, None] - 1) * n + np.arange(n)[None, :], inside

        first = block(waypoint, grads)
        second = (block(next_waypoint, next_grads) if next_waypoint is not None else
                  (np.zeros_like(first[0]), np.zeros_like(first[1]), np.zeros_like(first[2])))
        return tuple(np.hstack(pair) for pair in zip(first, second))


# --------------------------------------------------------------------------- pose goal


#: PoseGoalTerm aims at this fraction of the goal's tolerances (the rest absorbs the
#: linearization error of the last accepted step, so the validated pose is within them)
POSE_TARGET_FRACTION = 0.5


class PoseGoalTerm(HingePenalty):
    """The last waypoint reaches a `scopt.PoseGoal`: its pose error within the tolerances.

    The error e (`scopt.goals.pose_errors`: position, m, then orientation, rad: the rotation
    vector log(R_goal^T R), or its 2 tilt components with a free axis) must lie in a box
    deadband |e_i| <= t, written as two hinge rows e_i - t <= 0 and -e_i - t <= 0, l1
    penalized like the collision rows and linearized with the link's positional and angular
    Jacobians at every convexification. t = fraction * tolerance / sqrt(rows of the group),
    so the box sits inside the ball |e| <= fraction * tolerance (fraction =
    POSE_TARGET_FRACTION). Why a box of hinges and not |e| = 0 or a hinge on the norm: the
    rows are affine in e, so the QP model is exact up to the Jacobian's linearization and the
    merit's trust-region ratio stays near 1 (a linearized norm ignores the tangential drift);
    and inside the deadband the pose costs nothing, so the smoothness and clearance terms may
    use the tolerance. With a zero-width deadband it is the l1 equality of TrajOpt
    (Schulman et al. 2014, sec. IV-C). Needs a free last waypoint (`TrajectoryLayout.free_goal`).
    """

    name = "pose_goal"
    free_goal = True

    def __init__(self, robot, goal, fraction: float = POSE_TARGET_FRACTION):
        goal.check(robot)
        self.robot, self.goal = robot, goal
        self.link_index = robot.link_index(goal.link)
        rows_o = goal.orientation_rows
        t_pos = fraction * goal.position_tolerance / np.sqrt(3.0)
        t_rot = fraction * goal.orientation_tolerance / np.sqrt(max(rows_o, 1))
        self.deadband = np.concatenate([np.full(3, t_pos), np.full(rows_o, t_rot)])

    def errors(self, q) -> tuple:
        """(e (rows,), d e / d q (rows, n)) at configuration q (n,)."""
        kin = self.robot.kinematics(np.asarray(q, float)[None])
        T = kin.frames[:, self.link_index]
        p = T[:, :3, :3] @ self.goal.offset + T[:, :3, 3]
        from .goals import pose_errors

        e, J = pose_errors(self.goal, T, True, kin.angular_jacobians([0], [self.link_index]),
                           kin.point_jacobians([0], [self.link_index], p))
        return e[0], J[0]

    def residuals(self, trajectory: np.ndarray) -> np.ndarray:
        from .goals import pose_errors

        T = self.robot.kinematics(np.asarray(trajectory, float)[-1][None]).frames[:, self.link_index]
        e = pose_errors(self.goal, T)[0]
        return np.concatenate([e - self.deadband, -e - self.deadband])

    def linearize(self, trajectory: np.ndarray) -> Linearization:
        layout = self.layout
        q = np.asarray(trajectory, float)[-1]
        e, J = self.errors(q)
        n, size = layout.dof, layout.size
        A_last = np.vstack([J, -J])  # (2 rows, n)
        A = sp.hstack([sp.csr_matrix((len(A_last), size - n)), sp.csr_matrix(A_last)], format="csr")
        h = np.concatenate([e - self.deadband, -e - self.deadband])
        return Linearization(A, h - A_last @ q)


class PathOrientationTerm(HingePenalty):
    """A `scopt.goals.OrientationConstraint` at every free waypoint: the orientation error
    (rad; the 2 tilt components with an axis) in a box deadband of hinge rows, as
    `PoseGoalTerm` does, aiming at POSE_TARGET_FRACTION of the tolerance. The dense check
    (`scopt.validate`) checks the constraint at every interpolated state."""

    name = "path_orientation"

    def __init__(self, robot, constraint, fraction: float = POSE_TARGET_FRACTION):
        constraint.check(robot)
        self.robot, self.constraint = robot, constraint
        self.link_index = robot.link_index(constraint.link)
        self.deadband = fraction * constraint.tolerance / np.sqrt(constraint.rows)

    def _waypoints(self, trajectory):
        layout = getattr(self, "layout", None)
        last = layout.last_free if layout is not None else len(trajectory) - 2
        return np.arange(1, last + 1)

    def _errors(self, trajectory, with_jacobian):
        from .goals import orientation_errors

        k = self._waypoints(trajectory)
        kin = self.robot.kinematics(np.asarray(trajectory, float)[k])
        R = kin.frames[:, self.link_index, :3, :3]
        c = self.constraint
        if not with_jacobian:
            return k, orientation_errors(c.rotation, c.axis, R)
        J = kin.angular_jacobians(np.arange(len(k)), np.full(len(k), self.link_index))
        e, dE = orientation_errors(c.rotation, c.axis, R, True, J)
        return k, (e, dE)

    def residuals(self, trajectory: np.ndarray) -> np.ndarray:
        _, e = self._errors(trajectory, False)
        e = e.ravel()
        return np.concatenate([e - self.deadband, -e - self.deadband])

    def linearize(self, trajectory: np.ndarray) -> Linearization:
        k, (e, dE) = self._errors(trajectory, True)
        n, r = self.layout.dof, e.shape[1]
        P = len(k)
        rows = np.repeat(np.arange(P * r), n)
        cols = (np.repeat(k - 1, r * n) * n + np.tile(np.arange(n), P * r))
        D = sp.csr_matrix((dE.ravel(), (rows, cols)), shape=(P * r, self.layout.size))
        A = sp.vstack([D, -D], format="csr")
        x0 = self.layout.vector(trajectory)
        h = np.concatenate([e.ravel() - self.deadband, -e.ravel() - self.deadband])
        return Linearization(A, h - A @ x0)


class PathPositionTerm(HingePenalty):
    """A `scopt.goals.PositionConstraint` at every free waypoint: |N (p - c)| <= t as two
    hinge rows per band row, aiming at POSE_TARGET_FRACTION of the half-widths of a line or
    plane band, 1 mm inside a box's walls, linearized with the point's positional Jacobian."""

    name = "path_position"

    def __init__(self, robot, constraint, fraction: float = POSE_TARGET_FRACTION):
        constraint.check(robot)
        self.robot, self.constraint = robot, constraint
        self.link_index = robot.link_index(constraint.link)
        half = constraint.half_widths
        if constraint.kind == "box":  # 1 mm inside the walls (at most half the box)
            self.deadband = np.maximum(half - 1e-3, 0.5 * half)
        else:
            self.deadband = fraction * half

    def _rows(self, trajectory, with_jacobian):
        layout = getattr(self, "layout", None)
        last = layout.last_free if layout is not None else len(trajectory) - 2
        k = np.arange(1, last + 1)
        kin = self.robot.kinematics(np.asarray(trajectory, float)[k])
        T = kin.frames[:, self.link_index]
        p = T[:, :3, :3] @ self.constraint.offset + T[:, :3, 3]
        N = self.constraint.normals
        d = (p - self.constraint.position) @ N.T  # (P, R)
        if not with_jacobian:
            return k, d, None
        J = kin.point_jacobians(np.arange(len(k)), np.full(len(k), self.link_index), p)  # (P, 3, n)
        return k, d, np.einsum("rc,pcn->prn", N, J)

    def residuals(self, trajectory: np.ndarray) -> np.ndarray:
        _, d, _ = self._rows(trajectory, False)
        t = np.tile(self.deadband, len(d))
        return np.concatenate([d.ravel() - t, -d.ravel() - t])

    def linearize(self, trajectory: np.ndarray) -> Linearization:
        k, d, dD = self._rows(trajectory, True)
        n, r, P = self.layout.dof, d.shape[1], len(k)
        rows = np.repeat(np.arange(P * r), n)
        cols = np.repeat(k - 1, r * n) * n + np.tile(np.arange(n), P * r)
        D = sp.csr_matrix((dD.ravel(), (rows, cols)), shape=(P * r, self.layout.size))
        A = sp.vstack([D, -D], format="csr")
        t = np.tile(self.deadband, P)
        h = np.concatenate([d.ravel() - t, -d.ravel() - t])
        return Linearization(A, h - A @ self.layout.vector(trajectory))


# --------------------------------------------------------------------------- the default list


def default_terms(problem, options, goal_configurations=None) -> list:
    """The terms `scopt.plan` optimizes by default: smoothness (velocity, acceleration and jerk
    weights), collision clearance (discrete, swept, self) and, when asked, velocity limits.

    With a pose goal (`problem.pose_goal`) the last waypoint is free: the terms are built for
    `TrajectoryLayout(..., free_goal=True)`, a `PoseGoalTerm` is added, and
    `goal_configurations` (K, n) (the IK solutions the initializations end at) are the
    references of the collision term's endpoint rule. Each of `problem.path_constraints`
    adds a `PathOrientationTerm` or a `PathPositionTerm`."""
    M, robot = options.waypoints, problem.robot
    pose = getattr(problem, "pose_goal", None)
    goal = None if pose is not None else problem.goal
    references = goal_configurations if pose is not None else problem.goal
    terms = [SmoothnessCost(M, robot.dof, problem.start, goal, options.velocity_weight,
                            options.acceleration_weight, options.jerk_weight),
             CollisionPenalty(problem.world, problem.start, references, M, options.safety_margin,
                              options.collision_buffer, options.swept_collision, options.self_collision,
                              free_goal=pose is not None)]
    if options.velocity_limits and options.duration:
        dt = options.duration / (M - 1)
        terms.append(VelocityLimits(M, robot.dof, problem.start, goal, robot.velocity_limits * dt))
    if pose is not None:
        terms.append(PoseGoalTerm(robot, pose))
    from .goals import PositionConstraint

    for constraint in getattr(problem, "path_constraints", ()) or ():
        kind = PathPositionTerm if isinstance(constraint, PositionConstraint) else PathOrientationTerm
        terms.append(kind(robot, constraint))
    return terms
