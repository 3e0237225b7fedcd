"""Trajectory optimizers behind one interface (`base.Optimizer`), found by name in a registry.

Built in: `scp` (TrajOpt-style sequential convex programming) and `chomp` (covariant
gradient descent). Any further module in this package that registers an optimizer is
found too (see docs/architecture.md, "add an optimizer").
"""

from .base import Optimizer, OptimizerOutcome, get_optimizer, optimizer_names, register
from . import scp as _scp  # noqa: F401  (registers "scp" first: the default)
from . import chomp as _chomp  # noqa: F401

__all__ = ["Optimizer", "OptimizerOutcome", "get_optimizer", "optimizer_names", "register"]
