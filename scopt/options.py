"""PlannerOptions: every tunable of the planners in one documented, checked dataclass.

Units: m for distances, rad (or m for prismatic joints) for joint motions, s for times.
The defaults work on the shipped scenes and on MotionBenchMaker-style Panda problems.

This module is the one place where option values are converted and checked, whoever gives
them: keyword arguments of `scopt.plan`, a scene file's `planner:` mapping, or `--set
key=value` on the command line. Each field carries an `OptionSpec` (kind, range, choices);
`PlannerOptions.__post_init__` checks every field, so no invalid `PlannerOptions` exists.
"""

from __future__ import annotations

import functools
import math
from dataclasses import MISSING, asdict, dataclass, field, fields, replace

from .errors import OptionError

#: QP solvers qpsolvers can reach for the SCP optimizer (see `scopt.qp.SOLVER_PACKAGES`)
SOLVER_NAMES = ("osqp", "clarabel", "proxqp", "piqp", "highs", "scs")


@dataclass(frozen=True)
class OptionSpec:
    """What values an option takes: kind (bool, int, float, str), bounds, choices, None allowed."""

    kind: type
    low: float | None = None  #: smallest allowed value (inclusive unless low_open)
    high: float | None = None  #: largest allowed value (inclusive)
    low_open: bool = False  #: the value must be strictly greater than `low`
    choices: tuple | None = None
    nullable: bool = False

    def describe(self) -> str:
        """What is allowed, in words: 'a number > 0', 'an integer in [3, 10000]', ..."""
        if self.choices is not None:
            text = "one of " + ", ".join(self.choices)
        elif self.kind is bool:
            text = "true or false"
        else:
            noun = "an integer" if self.kind is int else "a finite number"
            fmt = (lambda v: str(int(v))) if self.kind is int else (lambda v: f"{v:g}")
            lo = None if self.low is None else (f"> {fmt(self.low)}" if self.low_open else f">= {fmt(self.low)}")
            if lo and self.high is not None:
                text = f"{noun} {lo} and <= {fmt(self.high)}"
            elif lo:
                text = f"{noun} {lo}"
            elif self.high is not None:
                text = f"{noun} <= {fmt(self.high)}"
            else:
                text = noun
        return text + (" (or none)" if self.nullable else "")


def _opt(default, kind, doc="", **spec):
    return field(default=default, metadata={"spec": OptionSpec(kind, **spec), "doc": doc})


_POS = dict(low=0.0, low_open=True)  # strictly positive
_NONNEG = dict(low=0.0)
_FRACTION = dict(low=0.0, high=1.0, low_open=True)


@dataclass(frozen=True)
class PlannerOptions:
    """Tunables of `scopt.plan` (SCP and CHOMP). Scene files may set any of them under `planner:`."""

    # --- discretization and cost
    waypoints: int = _opt(24, int, "waypoints including start and goal (N + 1)", low=3, high=2000)
    velocity_weight: float = _opt(0.0, float, "weight of sum ||q_{k+1} - q_k||^2 / 2", **_NONNEG, high=1e6)
    acceleration_weight: float = _opt(1.0, float, "weight of sum ||q_{k+1} - 2 q_k + q_{k-1}||^2 / 2",
                                      **_NONNEG, high=1e6)
    jerk_weight: float = _opt(0.0, float, "weight of the squared third differences / 2", **_NONNEG, high=1e6)
    # --- collision
    safety_margin: float = _opt(0.01, float, "clearance the optimizer aims for, m (validity only needs > 0)",
                                **_NONNEG, high=1.0)
    collision_buffer: float = _opt(0.04, float, "pairs closer than margin + buffer enter the QP, m",
                                   **_NONNEG, high=1.0)
    swept_collision: bool = _opt(True, bool, "also constrain the swept hull of each link between waypoints")
    self_collision: bool = _opt(True, bool, "constrain robot-vs-robot distances")
    wrap_continuous_goal: bool = _opt(True, bool, "plan a continuous joint's goal to its equivalent (mod 2 pi) "
                                      "nearest the start inside the limits; false: the literal value")
    # --- limits
    velocity_limits: bool = _opt(False, bool, "enforce |q_{k+1} - q_k| <= v_max * dt per step")
    duration: float | None = _opt(None, float, "trajectory duration, s (dt = duration / N); none: no velocity limits",
                                  **_POS, high=1e6, nullable=True)
    # --- SQP (TrajOpt-style l1 exact penalty, box trust region)
    penalty_initial: float = _opt(20.0, float, "initial l1 penalty mu on constraint violation (per m)", **_POS, high=1e9)
    penalty_scale: float = _opt(10.0, float, "mu *= scale while constraints stay violated", low=1.0, low_open=True,
                                high=1e6)
    penalty_max: float = _opt(2e4, float, "stop increasing mu beyond this; status 'infeasible'", **_POS, high=1e12)
    trust_region_initial: float = _opt(0.3, float, "initial box trust region, rad", **_POS, high=100.0)
    trust_region_min: float = _opt(1e-4, float, "converged for this penalty when the box is smaller, rad",
                                   **_POS, high=100.0)
    trust_region_max: float = _opt(1.0, float, "largest trust region, rad", **_POS, high=100.0)
    trust_expand: float = _opt(2.0, float, "trust region factor after an accepted step", low=1.0, high=100.0)
    trust_shrink: float = _opt(0.3, float, "trust region factor after a rejected step", low=0.0, high=1.0,
                               low_open=True)
    accept_ratio: float = _opt(0.1, float, "accept a step when true / model improvement exceeds this",
                               **_NONNEG, high=1.0)
    early_rejection: str = _opt("sensors", str, "reject a step on its violations without the swept hulls when "
                                "those already reject it: always, sensors (worlds with a point cloud or octree, "
                                "whose swept queries are the dear part), never", choices=("always", "sensors", "never"))
    cost_tolerance: float = _opt(1e-4, float, "converged when the model improvement is below this (absolute)",
                                 **_NONNEG, high=1e6)
    relative_cost_tolerance: float = _opt(1e-4, float, "... or below this fraction of the merit", **_NONNEG, high=1.0)
    constraint_tolerance: float = _opt(1e-4, float, "constraint violation counted as satisfied, m", **_NONNEG, high=0.1)
    stuck_violation: float = _opt(0.02, float, "give up an initialization whose violation stays above this after a "
                                  "penalty level converges, m", **_POS, high=10.0)
    stall_window: int = _opt(15, int, "give up an initialization whose violation is above stuck_violation and has "
                             "not fallen by a tenth over this many QP solves (0: never): a path caught on the "
                             "wrong side of a thin obstacle crawls, and a restart is worth more", low=0, high=100000)
    max_iterations: int = _opt(60, int, "budget of QP solves per initialization", low=0, high=100000)
    work_budget: float = _opt(4.0, float, "total work over all initializations, in per-initialization budgets "
                              "(max_iterations QP solves for SCP, chomp_iterations for CHOMP): decides when "
                              "restarts stop, the same on any machine", low=1.0, high=1000.0)
    time_limit: float = _opt(120.0, float, "wall-time safety limit of the whole plan call, s (the work budget "
                             "normally ends planning first; when this binds the status says so)", **_POS, high=1e6)
    # --- QP solver
    qp_regularization: float = _opt(1e-2, float, "proximal weight rho/2 ||x - x_k||^2 added to each QP while the "
                                    "path is infeasible (it keeps the steps of that phase stable)", **_NONNEG, high=1e6)
    qp_regularization_final: float = _opt(1e-4, float, "the proximal weight once the path is feasible (a strong "
                                          "one would damp the smoothing steps)",
                                          **_NONNEG, high=1e6)
    solver: str = _opt("clarabel", str, "sparse QP solver: clarabel (interior point), osqp (ADMM), proxqp, "
                       "piqp, highs, scs", choices=SOLVER_NAMES)
    qp_fallback_solver: str | None = _opt("clarabel", str, "solver asked when `solver` fails on a QP "
                                          "(none: shrink at once)", choices=SOLVER_NAMES, nullable=True)
    # --- restarts
    restarts: int = _opt(8, int, "extra initializations tried when the straight line does not end valid",
                         low=0, high=1000)
    seed: int = _opt(0, int, "seed of the (deterministic) restart sequence and tie-breaking bump",
                     low=0, high=2**63 - 1)
    init_perturbation: float = _opt(1e-3, float, "seeded bump added to every initialization to break symmetric "
                                    "saddles, rad", **_NONNEG, high=1.0)
    # --- validation
    validation_resolution: float = _opt(0.01, float, "dense check: largest joint step between checked states, rad "
                                        "(at most 0.05: coarser checks are not a certificate)",
                                        low=1e-4, high=0.05)
    # --- CHOMP
    chomp_iterations: int = _opt(400, int, "CHOMP iteration budget", low=0, high=1000000)
    chomp_step: float = _opt(1.0, float, "largest CHOMP step size alpha tried by the line search", **_POS, high=1e3)
    chomp_obstacle_weight: float = _opt(50.0, float, "weight lambda_c of the obstacle cost", **_POS, high=1e9)
    chomp_epsilon: float = _opt(0.05, float, "width eps of CHOMP's hinge zone beyond the safety margin, m",
                                **_POS, high=1.0)
    chomp_barrier: bool = _opt(False, bool, "use -log(d - delta) (delta = safety_margin) for points clear of delta")
    chomp_max_joint_step: float = _opt(0.1, float, "largest joint motion of one CHOMP iteration, rad (or m)",
                                       **_POS, high=10.0)
    chomp_backtracks: int = _opt(12, int, "step halvings tried per CHOMP iteration before declaring a stall",
                                 low=0, high=100)
    chomp_window: int = _opt(10, int, "CHOMP stops when U fell by less than chomp_tolerance over this many "
                             "iterations", low=1, high=100000)
    chomp_tolerance: float = _opt(1e-3, float, "relative decrease of U over chomp_window counted as converged",
                                  **_NONNEG, high=1.0)
    chomp_subdivisions: int = _opt(2, int, "CHOMP checks the waypoints and chomp_subdivisions - 1 states between "
                                   "each pair", low=1, high=100)
    # --- output
    verbose: bool = _opt(False, bool, "print the iteration table")

    def __post_init__(self):
        for f in fields(self):
            object.__setattr__(self, f.name, check_option(f.name, getattr(self, f.name)))
        _check_consistency(self)

    def updated(self, **changes) -> "PlannerOptions":
        """A copy with `changes` applied; raises OptionError for an unknown name or a bad value."""
        check_option_names(changes)
        return replace(self, **changes)

    def to_dict(self) -> dict:
        return asdict(self)


def _check_consistency(o: PlannerOptions) -> None:
    """Checks that involve more than one option."""
    if not (o.velocity_weight > 0 or o.acceleration_weight > 0):
        # Jerk alone leaves q_k = c k (k - N) free: the reduced Hessian would be singular.
        raise OptionError("acceleration_weight", o.acceleration_weight,
                          "> 0 when velocity_weight is 0 (jerk alone does not fix the path)")
    if not o.trust_region_min <= o.trust_region_initial <= o.trust_region_max:
        raise OptionError("trust_region_initial", o.trust_region_initial,
                          f"between trust_region_min ({o.trust_region_min:g}) and trust_region_max "
                          f"({o.trust_region_max:g})")
    if o.qp_regularization_final > o.qp_regularization:
        raise OptionError("qp_regularization_final", o.qp_regularization_final,
                          f"<= qp_regularization ({o.qp_regularization:g})")
    if o.penalty_initial > o.penalty_max:
        raise OptionError("penalty_initial", o.penalty_initial, f"<= penalty_max ({o.penalty_max:g})")


def option_names() -> list:
    """Names of every planner option."""
    return [f.name for f in fields(PlannerOptions)]


def option_spec(name: str) -> OptionSpec:
    """The `OptionSpec` of option `name` (OptionError when there is no such option)."""
    spec = _specs().get(name)
    if spec is None:
        raise OptionError(name, None, "a planner option; valid options: " + ", ".join(option_names()), unknown=True)
    return spec


@functools.lru_cache(maxsize=1)
def _specs() -> dict:
    """name -> OptionSpec of every option (a planner run looks them up ~50 times)."""
    return {f.name: f.metadata["spec"] for f in fields(PlannerOptions)}


def option_default(name: str):
    """The default value of option `name`."""
    for f in fields(PlannerOptions):
        if f.name == name:
            return f.default if f.default is not MISSING else None
    raise OptionError(name, None, "a planner option", unknown=True)


def option_doc(name: str) -> str:
    """One-line description of option `name` with its unit."""
    for f in fields(PlannerOptions):
        if f.name == name:
            return f.metadata.get("doc", "")
    raise OptionError(name, None, "a planner option", unknown=True)


def check_option_names(options) -> None:
    """Raise OptionError naming the first unknown option and listing the valid ones."""
    valid = set(option_names())
    for key in options:
        if key not in valid:
            raise OptionError(key, None, "a planner option; valid options: " + ", ".join(option_names()), unknown=True)


def check_option(name: str, value):
    """The value of option `name`, converted to its kind and checked against its range.

    Accepts Python/YAML values: bool for flags, int (or an integral float) for counts, int or
    float for numbers. Raises OptionError naming the option, the value and what is allowed.
    """
    spec = option_spec(name)
    if value is None:
        if spec.nullable:
            return None
        raise OptionError(name, value, spec.describe())
    if spec.kind is bool:
        if isinstance(value, bool):
            return value
        try:
            import numpy as np

            if isinstance(value, np.bool_):
                return bool(value)
        except ImportError:  # pragma: no cover
            pass
        raise OptionError(name, value, spec.describe())
    if spec.kind is str:
        if not isinstance(value, str) or (spec.choices is not None and value not in spec.choices):
            raise OptionError(name, value, spec.describe())
        return value
    number = _as_number(value)
    if number is None or not math.isfinite(number):
        raise OptionError(name, value, spec.describe())
    if spec.kind is int:
        if number != int(number):
            raise OptionError(name, value, spec.describe())
        number = int(number)
    else:
        number = float(number)
    below = spec.low is not None and (number <= spec.low if spec.low_open else number < spec.low)
    above = spec.high is not None and number > spec.high
    if below or above:
        raise OptionError(name, value, spec.describe())
    return number


def _as_number(value):
    """int/float (incl. numpy scalars) as a Python number; bool, str and others give None."""
    if isinstance(value, bool):
        return None
    if isinstance(value, int):
        if abs(value) < 2**63:
            return value
        try:
            return float(value)
        except OverflowError:  # beyond the float range: refused as not finite
            return math.inf
    try:
        import numpy as np

        if isinstance(value, np.integer):
            return int(value)
        if isinstance(value, np.floating):
            return float(value)
    except ImportError:  # pragma: no cover
        pass
    if isinstance(value, float):
        return value
    return None


def check_options(options: dict) -> dict:
    """Every (name, value) of `options` converted and checked (`check_option`), unknown names refused."""
    if not isinstance(options, dict):
        raise OptionError("planner", options, "a mapping of option names to values")
    check_option_names(options)
    return {k: check_option(k, v) for k, v in options.items()}


def parse_option_text(name: str, text: str):
    """The value of option `name` from command-line text (`--set name=text`), checked.

    true/false (also yes/no, 1/0) for flags, none/null for optional options, numbers in any
    Python notation (1e-3) for numeric ones, the bare name for solvers.
    """
    spec = option_spec(name)
    raw = text.strip()
    low = raw.lower()
    if spec.nullable and low in ("none", "null", ""):
        return None
    if spec.kind is bool:
        table = {"true": True, "yes": True, "1": True, "on": True, "false": False, "no": False, "0": False, "off": False}
        if low not in table:
            raise OptionError(name, text, spec.describe())
        return table[low]
    if spec.kind is str:
        return check_option(name, raw)
    try:
        value = int(raw) if spec.kind is int and low.lstrip("+-").isdigit() else float(raw)
    except ValueError:
        raise OptionError(name, text, spec.describe()) from None
    return check_option(name, value)


def parse_option_assignments(pairs) -> dict:
    """Options from "name=value" texts (the CLI's repeatable `--set`), each checked."""
    out = {}
    for text in pairs:
        if "=" not in text:
            from .errors import _short

            raise OptionError(str(text)[:40], None, "name=value, e.g. --set max_iterations=100", unknown=True,
                              message=f"--set {_short(text)}: expected name=value, e.g. --set max_iterations=100")
        key, value = (s.strip() for s in text.split("=", 1))
        out[key] = parse_option_text(key, value)
    return out


def resolve_options(*layers: dict) -> PlannerOptions:
    """Defaults, then each mapping of `layers` in turn (later wins); None values are skipped."""
    merged: dict = {}
    for layer in layers:
        check_option_names(layer)
        merged.update({k: v for k, v in layer.items() if v is not None or option_spec(k).nullable})
    return PlannerOptions(**merged)
