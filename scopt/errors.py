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
