"""scopt's own exceptions: users see these, never another package's internals."""

from __future__ import annotations


class ScoptError(Exception):
    """Base class of every error scopt raises on purpose."""


class SceneError(ScoptError):
    """A scene, request, URDF, SRDF or mesh file is malformed or inconsistent.

    The message is one line naming the file, the field and what was expected.
    """

    def __init__(self, message: str, *, path: str | None = None, field: str | None = None):
        self.path = None if path is None else str(path)
        self.field = field
        parts = []
        if self.path:
            parts.append(self.path)
        if field:
            parts.append(field)
        prefix = ": ".join(parts)
        super().__init__(f"{prefix}: {message}" if prefix else message)


class RobotModelError(SceneError):
    """A robot description (URDF/SRDF/mesh) cannot be used."""


class SolverNotFound(ScoptError):
    """The requested QP solver is not installed; the message names the pip extra."""


class PlanningError(ScoptError):
    """The problem cannot be planned as posed (e.g. wrong dimensions)."""


class OptionError(ScoptError, ValueError):
    """A planner option has an unknown name or a value outside what it allows.

    option: the option's name; value: what was given; allowed: what the option takes, in
    words. The message is one line: "option NAME = VALUE: expected ALLOWED".
    """

    def __init__(self, option: str, value, allowed: str, *, unknown: bool = False, message: str | None = None):
        self.option, self.value, self.allowed, self.unknown = option, value, allowed, unknown
        if message is None:
            if unknown:
                message = f"unknown planner option {_short(option)}; expected {allowed}"
            else:
                message = f"option {option} = {_short(value)}: expected {allowed}"
        super().__init__(message)


def _short(value) -> str:
    """repr(value), cut to 40 characters: a 5000-digit value stays a one-line message."""
    text = repr(value)
    return text if len(text) <= 40 else f"{text[:30]}... ({len(text)} characters)"


class ModelError(ScoptError, ValueError):
    """A robot model, shape or collision world was built with inconsistent arguments in code."""


class UnknownNameError(ModelError, KeyError):
    """A link, joint or other named part asked for in code does not exist (the message lists
    the valid names). Also a KeyError, so lookups keep their usual exception."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class OutputError(ScoptError):
    """A file cannot be written where asked.

    kind: "exists" (and overwriting was not asked for), "input" (it is one of the command's
    input files), "not_regular" (a folder, device, pipe or socket), "no_folder" (its folder
    does not exist) or "write" (the operating system refused). reason: the words after the
    path, e.g. "file exists". The message is one line: "PATH: REASON".
    """

    def __init__(self, path, reason: str, kind: str):
        self.path, self.reason, self.kind = str(path), reason, kind
        super().__init__(f"{self.path}: {reason}")


class TimingError(ScoptError):
    """A trajectory cannot be timed as asked (no acceleration limits for the robot, a bad
    scaling, a trajectory file without time); the message is one line naming what was expected."""


class UsageError(ScoptError):
    """Bad command-line arguments (exit status 2, one line on stderr)."""


class PlottingUnavailable(ScoptError):
    """matplotlib is not installed (the message says how to install it)."""


class RobotModelWarning(UserWarning):
    """A robot description scopt can use but not as written: an SRDF group naming a joint,
    link or subgroup the URDF lacks (the message names them), a MoveIt request listing
    joints the robot does not have. Filter it with `warnings.filterwarnings`."""
