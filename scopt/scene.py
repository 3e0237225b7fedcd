"""Backwards-compatible name of `scopt.scenes` (import `load_scene` from `scopt` or `scopt.scenes`)."""

from .scenes import load_scene

__all__ = ["load_scene"]
