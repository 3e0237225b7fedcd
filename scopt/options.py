"""PlannerOptions: every tunable of the planners in one documented dataclass.

Units: m for distances, rad (or m for prismatic joints) for joint motions, s for times.
The defaults work on the shipped scenes and on MotionBenchMaker-style Panda problems.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields, replace


@dataclass(frozen=True)
class PlannerOptions:
    """Tunables of `scopt.plan` (SCP and CHOMP). Scene files may set any of them under `planner:`."""

    # --- discretization and cost
    waypoints: int = 24  #: waypoints including start and goal (N + 1)
    velocity_weight: float = 0.0  #: weight of sum ||q_{k+1} - q_k||^2 / 2
    acceleration_weight: float = 1.0  #: weight of sum ||q_{k+1} - 2 q_k + q_{k-1}||^2 / 2 (the lesson's cost)
    jerk_weight: float = 0.0  #: weight of the squared third differences / 2
    # --- collision
    safety_margin: float = 0.01  #: clearance the optimizer aims for, m (validity only needs > 0)
    collision_buffer: float = 0.04  #: pairs closer than margin + buffer enter the QP (linearization buffer), m
    swept_collision: bool = True  #: also constrain the swept hull of each link between waypoints
    self_collision: bool = True  #: constrain robot-vs-robot distances
    # --- limits
    velocity_limits: bool = False  #: enforce |q_{k+1} - q_k| <= v_max * dt per step
    duration: float | None = None  #: trajectory duration, s (for dt = duration / N); None: no velocity limits
    # --- SQP (TrajOpt-style l1 exact penalty, box trust region)
    penalty_initial: float = 20.0  #: initial l1 penalty mu on constraint violation (per m)
    penalty_scale: float = 10.0  #: mu *= scale while constraints stay violated
    penalty_max: float = 2e4  #: stop increasing mu beyond this; status 'infeasible'
    trust_region_initial: float = 0.3  #: initial box trust region, rad
    trust_region_min: float = 1e-4  #: converged for this penalty when the box is smaller, rad
    trust_region_max: float = 1.0  #: largest trust region, rad
    trust_expand: float = 2.0  #: trust region factor after an accepted step
    trust_shrink: float = 0.3  #: trust region factor after a rejected step
    accept_ratio: float = 0.1  #: accept a step when true / model improvement exceeds this
    cost_tolerance: float = 1e-4  #: converged when the model improvement is below this (absolute)
    relative_cost_tolerance: float = 1e-4  #: ... or below this fraction of the merit
    constraint_tolerance: float = 1e-4  #: constraint violation counted as satisfied, m
    stuck_violation: float = 0.02  #: give up an initialization whose violation stays above this after a penalty level converges, m
    max_iterations: int = 60  #: budget of QP solves per initialization
    time_limit: float = 30.0  #: wall-time budget of the whole plan call, s
    # --- QP solver
    qp_regularization: float = 1e-2  #: proximal weight rho/2 ||x - x_k||^2 added to each QP (conditioning)
    qp_regularization_final: float = 1e-4  #: once feasible, rho falls by 100x per convergence down to this
    solver: str = "osqp"  #: any sparse solver qpsolvers knows: osqp, clarabel, proxqp, piqp, highs, scs
    qp_fallback_solver: str | None = "clarabel"  #: solver asked when `solver` fails on a QP (None: shrink at once)
    # --- restarts
    restarts: int = 8  #: extra initializations tried when the straight line does not end valid
    seed: int = 0  #: seed of the (deterministic) restart sequence and tie-breaking bump
    init_perturbation: float = 1e-3  #: seeded bump added to every initialization to break symmetric saddles, rad
    # --- validation
    validation_resolution: float = 0.01  #: dense check: largest joint step between checked states, rad
    # --- CHOMP
    chomp_iterations: int = 400  #: CHOMP iteration budget
    chomp_step: float = 1.0  #: largest CHOMP step size alpha tried by the backtracking line search
    chomp_obstacle_weight: float = 50.0  #: weight lambda_c of the obstacle cost
    chomp_epsilon: float = 0.05  #: width eps of CHOMP's hinge zone beyond the safety margin, m
    chomp_barrier: bool = False  #: use -log(d - delta) (delta = safety_margin) for points clear of delta
    chomp_max_joint_step: float = 0.1  #: largest joint motion of one CHOMP iteration, rad (or m)
    chomp_backtracks: int = 12  #: step halvings tried per CHOMP iteration before declaring a stall
    chomp_window: int = 10  #: CHOMP stops when U fell by less than chomp_tolerance (relative) over this many iterations
    chomp_tolerance: float = 1e-3  #: relative decrease of U over chomp_window counted as converged
    chomp_subdivisions: int = 2  #: CHOMP evaluates its obstacle cost at the waypoints and chomp_subdivisions - 1 states between each pair
    chomp_perturbation: float = 1e-3  #: amplitude of the seeded bump added to CHOMP's initialization (breaks symmetric saddles), rad (or m)
    # --- output
    verbose: bool = False  #: print the iteration table

    def updated(self, **changes) -> "PlannerOptions":
        """A copy with `changes` applied (unknown names raise ValueError listing the valid ones)."""
        check_option_names(changes)
        return replace(self, **changes)

    def to_dict(self) -> dict:
        return asdict(self)


def option_names() -> list:
    """Names of every planner option."""
    return [f.name for f in fields(PlannerOptions)]


def check_option_names(options: dict) -> None:
    """Raise ValueError naming the first unknown option and listing the valid ones."""
    valid = set(option_names())
    for key in options:
        if key not in valid:
            raise ValueError(f"unknown planner option {key!r}; valid options: {', '.join(option_names())}")


def option_types() -> dict:
    """Expected Python type of each option, for validating scene files."""
    out = {}
    for f in fields(PlannerOptions):
        t = str(f.type)
        out[f.name] = {"int": int, "float": float, "bool": bool, "str": str}.get(t.split(" ")[0], float)
    return out
