"""The optimizer interface, the neutral outcome every optimizer returns, and the registry.

An optimizer takes a `Problem`, the problem's `TermSet` and the `PlannerOptions`, and runs
from one initialization within a deadline. `scopt.plan` owns everything around it: the
restarts, the dense validation and the `Result`. A new optimizer is one new module in
`scopt/optimizers/` with a subclass of `Optimizer` decorated by `@register`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np

from ..errors import OptionError

#: statuses an optimizer may end with
STATUSES = ("converged", "infeasible", "max_iterations", "time_limit", "qp_failure")


@dataclass
class OptimizerOutcome:
    """What one optimizer run produced, before dense validation.

    positions (N+1, n); status one of `STATUSES`; iterations: the optimizer's own count;
    qp_solves: QPs solved (0 for a gradient method); cost: the objective's cost part at the
    end (all cost terms); violation_sum / violation_max: sum and largest constraint
    violation at the end, m or rad; stationarity: a first-order residual (KKT for SCP,
    projected gradient for CHOMP); penalty: the last penalty weight; log: one dict per
    iteration; timings: seconds by part (collision_s, qp_build_s, qp_solve_s, total_s).
    """

    positions: np.ndarray
    status: str
    message: str
    iterations: int
    qp_solves: int
    penalty: float
    cost: float
    violation_sum: float
    violation_max: float
    stationarity: float
    log: list = field(default_factory=list)
    timings: dict = field(default_factory=dict)
    work: int | None = None  #: units of work done (QP solves, iterations); None: the iterations

    @property
    def work_done(self) -> int:
        """Work this run used, in its optimizer's unit."""
        return int(self.iterations if self.work is None else self.work)

    @property
    def kkt_residual(self) -> float:
        """The older name of `stationarity`."""
        return self.stationarity


class Optimizer(ABC):
    """Base of the trajectory optimizers. Subclasses set `name` and implement `run`.

    uses_qp_solver: whether the `solver` and `qp_fallback_solver` options apply (the CLI
    and `scopt bench` pair such optimizers with QP solvers). free_goal: whether it optimizes
    the last waypoint of a pose-goal problem (`TrajectoryLayout.free_goal`); otherwise
    `scopt.plan` fixes the last waypoint at an IK solution of the pose.
    """

    name = ""
    uses_qp_solver = False
    free_goal = False
    description = ""
    #: the option that bounds one run's work (the unit of `OptimizerOutcome.work`)
    work_option = "max_iterations"

    def __init__(self, problem, terms, options):
        self.problem, self.terms, self.options = problem, terms, options

    @abstractmethod
    def run(self, initial: np.ndarray, deadline: float, max_work: int | None = None) -> OptimizerOutcome:
        """Optimize from `initial` (N+1, n); stop by `deadline` (a time.perf_counter() value)
        or after `max_work` units of work (QP solves, iterations; default: the option
        `work_option`), with status 'max_iterations'."""


_REGISTRY: dict = {}


def register(cls):
    """Class decorator: make an `Optimizer` subclass available to `scopt.plan` by its `name`."""
    if not (isinstance(cls, type) and issubclass(cls, Optimizer)) or not cls.name:
        raise TypeError("register() takes an Optimizer subclass with a non-empty name")
    _REGISTRY[cls.name] = cls
    return cls


def optimizer_names() -> list:
    """Names of the registered optimizers, in registration order."""
    _load_builtin()
    return list(_REGISTRY)


def get_optimizer(name: str) -> type:
    """The registered optimizer class called `name` (OptionError listing the known ones)."""
    _load_builtin()
    if name not in _REGISTRY:
        raise OptionError("optimizer", name, "one of " + ", ".join(_REGISTRY))
    return _REGISTRY[name]


_BUILTIN_LOADED = False


def _load_builtin() -> None:
    """Import every module of this package once, so each registers its optimizer (listing
    the package's files costs 0.1-0.2 ms, and a plan asks twice)."""
    global _BUILTIN_LOADED
    if _BUILTIN_LOADED:
        return
    import importlib
    import pkgutil

    from .. import optimizers

    for info in pkgutil.iter_modules(optimizers.__path__):
        if info.name != "base":
            importlib.import_module(f"{optimizers.__name__}.{info.name}")
    _BUILTIN_LOADED = True
