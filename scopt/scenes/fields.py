"""Scene-file plumbing shared by the formats: YAML reading, the typed field checker
`Fields`, and the checks and constants both formats use.

Every bad input raises `SceneError` with one line: "<file>: <field>: <what was expected>".
"""

from __future__ import annotations

import math
import os
import re
from pathlib import Path

import numpy as np
import yaml

from ..collision import CollisionWorld
from ..errors import ModelError, RobotModelError, SceneError
from ..files import parse_error_text, read_input_text
from ..geometry import MAX_POSITION, unit_quaternion
from ..robot import MAX_JOINT_VALUE
from ..urdf import cached_description, select_group

__all__ = [
    "JOINT_LIMIT",
    "LIMIT_TOLERANCE",
    "MAX_ITEMS",
    "MAX_NESTING",
    "MAX_VALUES",
    "Fields",
    "check_limits",
    "check_obstacle_names",
    "join_field",
    "kind_of",
    "make_world",
    "read_yaml",
    "robot_for_group",
]

LIMIT_TOLERANCE = 1e-9  # rad or m: values this close outside a limit count as inside
JOINT_LIMIT = (MAX_JOINT_VALUE, "rad or m")  #: Fields.number's limit for a joint value
MAX_NESTING = 32  #: deepest nesting of lists and mappings in a scene or request file
MAX_ITEMS = 100_000  #: longest list in a scene or request file (obstacles, mesh vertices, ...)
MAX_VALUES = 2_000_000  #: most values (scalars, lists, mappings) in one file, YAML aliases expanded


# =========================================================================== YAML reading


class _Loader(yaml.SafeLoader):
    """SafeLoader that reads 1e-3 as a float (YAML 1.2), rejects duplicate keys and stops at
    MAX_NESTING levels of nesting (deeper files would exhaust Python's recursion)."""

    _depth = 0

    def compose_node(self, parent, index):
        self._depth += 1
        try:
            if self._depth > MAX_NESTING:
                raise yaml.composer.ComposerError(None, None, f"nested more than {MAX_NESTING} levels deep",
                                                  self.peek_event().start_mark)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1


_FastLoader = None
if yaml.__with_libyaml__:  # PyYAML built with libyaml (its wheels are)

    class _FastLoader(yaml.CSafeLoader):
        """`_Loader` on libyaml's parser, 5-8x faster on a MoveIt scene. Its composer recurses
        in C, so `read_yaml` measures a document's nesting from the parser's events first."""


# YAML 1.1 (PyYAML) reads "1e-3" as a string; accept exponents without a dot, as YAML 1.2 does.
for _loader in (_Loader, _FastLoader):
    if _loader is not None:
        _loader.add_implicit_resolver(
            "tag:yaml.org,2002:float",
            re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
            list("-+0123456789"),
        )


def _construct_mapping(loader, node, deep=False):
    loader.flatten_mapping(node)
    seen = {}
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=deep)
        try:
            hash(key)
        except TypeError:
            raise yaml.constructor.ConstructorError(
                None, None, "found an unhashable key (a list or mapping used as a key)", key_node.start_mark
            ) from None
        if key in seen:
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicate key {key!r}", key_node.start_mark
            )
        seen[key] = True
    return yaml.SafeLoader.construct_mapping(loader, node, deep=deep)


for _loader in (_Loader, _FastLoader):
    if _loader is not None:
        _loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


def _fast_load(text: str):
    """(document,) as libyaml reads it (a tuple: the document itself may be None), or None when
    libyaml cannot say (no libyaml, nested more than MAX_NESTING levels, any error): the
    pure-Python `_Loader` then reads it, with its checks and its error messages."""
    if _FastLoader is None:
        return None
    try:
        depth = 0
        for event in yaml.parse(text, Loader=yaml.CSafeLoader):  # libyaml's parser: iterative
            if isinstance(event, (yaml.SequenceStartEvent, yaml.MappingStartEvent)):
                depth += 1
                if depth > MAX_NESTING:
                    return None
            elif isinstance(event, (yaml.SequenceEndEvent, yaml.MappingEndEvent)):
                depth -= 1
        return (yaml.load(text, Loader=_FastLoader),)  # noqa: S506 - a CSafeLoader subclass
    except Exception:  # noqa: BLE001 - the Python loader gives the error its message
        return None


def read_yaml(path: Path, what: str) -> dict:
    """The top-level mapping of a YAML file; SceneError for unreadable or malformed files."""
    text = read_input_text(path, what)
    try:
        fast = _fast_load(text)
        data = fast[0] if fast is not None else yaml.load(text, Loader=_Loader)  # noqa: S506 - SafeLoader
    except yaml.YAMLError as exc:
        raise SceneError(f"malformed YAML: {_yaml_error_text(exc)}", path=str(path)) from None
    except ValueError as exc:  # a constructor's: a date such as 2001-13-45, an integer of 5000 digits
        raise SceneError(f"malformed YAML: {parse_error_text(exc)}", path=str(path)) from None
    _check_size(data, path)
    if data is None:
        raise SceneError(f"the {what} file is empty; expected a mapping of fields", path=str(path))
    if not isinstance(data, dict):
        raise SceneError(f"expected a mapping of fields at the top level, got {kind_of(data)}", path=str(path))
    return data




def _check_size(data, path: Path) -> None:
    """SceneError when the loaded document, aliases expanded, nests deeper than MAX_NESTING or
    holds more than MAX_VALUES values (a YAML alias bomb, a list that contains itself)."""
    stack, count = [(data, 1)], 0
    while stack:
        value, depth = stack.pop()
        count += 1
        if count > MAX_VALUES:
            raise SceneError(f"more than {MAX_VALUES} values (YAML aliases expanded); a scene needs far fewer",
                             path=str(path))
        if isinstance(value, (list, dict)):
            if depth > MAX_NESTING:
                raise SceneError(f"nested more than {MAX_NESTING} levels deep (YAML aliases expanded)", path=str(path))
            stack.extend((v, depth + 1) for v in (value.values() if isinstance(value, dict) else value))


def _yaml_error_text(exc: yaml.YAMLError) -> str:
    problem = getattr(exc, "problem", None)
    mark = getattr(exc, "problem_mark", None)
    if problem is None:
        return " ".join(str(exc).split())
    context = getattr(exc, "context", None)
    text = f"{context}, {problem}" if context else problem
    if mark is not None:
        text += f" (line {mark.line + 1}, column {mark.column + 1})"
    return " ".join(text.split())


# =========================================================================== field checking


def kind_of(value) -> str:
    """Short description of a YAML value for error messages."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return f"boolean {value}".lower()
    if isinstance(value, (int, float)):
        text = repr(value)
        return f"number {text}" if len(text) <= 40 else f"number {text[:12]}... ({len(text)} digits)"
    if isinstance(value, str):
        text = value if len(value) <= 40 else value[:37] + "..."
        return f"string {text!r}"
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, list):
        return f"a list of {len(value)}"
    return type(value).__name__


def join_field(field: str, key) -> str:
    if isinstance(key, int):
        return f"{field}[{key}]"
    return f"{field}.{key}" if field else str(key)


class Fields:
    """Typed access to YAML values with errors naming the file and the field path."""

    def __init__(self, path: Path):
        self.path = path

    def error(self, field: str | None, message: str) -> SceneError:
        return SceneError(message, path=str(self.path), field=field or None)

    def mapping(self, value, field: str) -> dict:
        if not isinstance(value, dict):
            raise self.error(field, f"expected a mapping, got {kind_of(value)}")
        for key in value:
            if not isinstance(key, str):
                raise self.error(field, f"expected field names (strings) as keys, got {kind_of(key)}")
        return value

    def check_keys(self, value: dict, field: str, allowed, required=(), what="field", context="") -> None:
        for key in value:
            if key not in allowed:
                raise self.error(join_field(field, key), f"unknown {what} {key!r}{context}; valid {what}s: {', '.join(allowed)}")
        for key in required:
            if key not in value:
                raise self.error(join_field(field, key), f"missing required {what} (needed: {', '.join(required)})")

    def require(self, value: dict, key: str, field: str):
        if key not in value:
            raise self.error(join_field(field, key), "missing required field")
        return value[key]

    def list(self, value, field: str, length: int | None = None) -> list:
        if not isinstance(value, list):
            raise self.error(field, f"expected a list, got {kind_of(value)}")
        if length is not None and len(value) != length:
            raise self.error(field, f"expected a list of {length} values, got {len(value)}")
        if len(value) > MAX_ITEMS:
            raise self.error(field, f"a list of {len(value)} items; at most {MAX_ITEMS} are read")
        return value

    def string(self, value, field: str) -> str:
        if not isinstance(value, str):
            raise self.error(field, f"expected a string, got {kind_of(value)}")
        return value

    def boolean(self, value, field: str) -> bool:
        if not isinstance(value, bool):
            raise self.error(field, f"expected true or false, got {kind_of(value)}")
        return value

    def number(self, value, field: str, positive: bool = False, nonnegative: bool = False,
               limit: tuple | None = None) -> float:
        """A finite number (positive / non-negative when asked); limit: (largest |value|, unit)."""
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.error(field, f"expected a number, got {kind_of(value)}")
        try:
            x = float(value)
        except OverflowError:  # an integer beyond the float range
            x = math.inf
        if not math.isfinite(x):
            raise self.error(field, f"expected a finite number, got {kind_of(value)}")
        if positive and not x > 0:
            raise self.error(field, f"expected a positive number, got {value!r}")
        if nonnegative and not x >= 0:
            raise self.error(field, f"expected a non-negative number, got {value!r}")
        if limit is not None and abs(x) > limit[0]:
            raise self.error(field, f"{x:g} is beyond the limit of {limit[0]:g} {limit[1]}".rstrip()
                                    + " (see docs/errors.md)")
        return x

    def vector(self, value, field: str, length: int, positive: bool = False, limit: tuple | None = None) -> np.ndarray:
        items = self.list(value, field, length)
        return np.array([self.number(v, join_field(field, i), positive=positive, limit=limit)
                         for i, v in enumerate(items)])

    def xyz(self, value, field: str, keys=("x", "y", "z"), limit: tuple | None = None) -> np.ndarray:
        """A vector given as a list or as a mapping {x, y, z(, w)} (ROS message style)."""
        if isinstance(value, dict):
            self.check_keys(value, field, keys, required=keys, what="component")
            return np.array([self.number(value[k], join_field(field, k), limit=limit) for k in keys])
        return self.vector(value, field, len(keys), limit=limit)

    def position(self, value, field: str) -> np.ndarray:
        """A position (3,), m, as a list or {x, y, z}, within MAX_POSITION of the origin."""
        return self.xyz(value, field, limit=(MAX_POSITION, "m"))

    def quaternion(self, value, field: str) -> np.ndarray:
        """A unit quaternion (x, y, z, w) from any finite non-zero one (scaled first, so neither
        1e200 nor 1e-200 components overflow or vanish)."""
        q = self.xyz(value, field, keys=("x", "y", "z", "w"))
        try:
            return unit_quaternion(q)
        except ModelError:
            raise self.error(field, f"quaternion (x, y, z, w) must be non-zero, got {q.tolist()}") from None

    def file(self, value, field: str) -> Path:
        """A path relative to this file's folder (absolute paths are kept)."""
        text = self.string(value, field)
        if not text:
            raise self.error(field, "expected a file path, got an empty string")
        p = Path(os.path.expanduser(text))
        return p if p.is_absolute() else self.path.parent / p


# =========================================================================== shared checks


#: the ways of choosing a planning group (`scopt.load_robot`): one replaces the others
GROUP_CHOICES = ("group", "base_link", "tip_link", "joints")


def merge_choice(scene: dict, caller: dict) -> dict:
    """The scene's robot choices (package_path, group, ...) with the caller's on top: a group
    chosen by the caller replaces the scene's, whichever way each chose it."""
    out = dict(scene)
    if any(k in caller for k in GROUP_CHOICES):
        for k in GROUP_CHOICES:
            out.pop(k, None)
    out.update(caller)
    return out


def robot_for_group(f: Fields, urdf, srdf, group, group_field: str, source_field: str | None, selection=None):
    """The robot (cached, a fresh copy) with planning group `group` (None: the default group).

    selection: package_path and the group choices of `scopt.load_robot` (base_link,
    tip_link, joints, fixed_positions, default_state).

    A description that cannot be loaded is reported at `source_field` of this file (the field
    that names the robot), or, when None (the caller gave the URDF/SRDF), as the description's
    own error, which names its file; a missing group is reported at `group_field`."""
    selection = dict(selection or {})
    package_path = selection.pop("package_path", None)
    try:
        robot = cached_description(urdf, srdf, package_path)
    except RobotModelError as exc:
        if source_field is None:
            raise
        raise f.error(source_field, f"cannot load the robot: {exc}") from None
    try:
        return select_group(robot, group, **selection)
    except RobotModelError as exc:
        raise f.error(group_field, str(exc)) from None


def check_limits(f: Fields, robot, q: np.ndarray, field_of) -> None:
    """SceneError for the first joint of q outside its limits; field_of(i) names the field."""
    for i, name in enumerate(robot.joint_names):
        lo, hi, v = robot.lower[i], robot.upper[i], q[i]
        if v < lo - LIMIT_TOLERANCE or v > hi + LIMIT_TOLERANCE:
            raise f.error(field_of(i), f"joint {name} = {v:g} is outside its limits [{lo:g}, {hi:g}]")


def check_obstacle_names(f: Fields, robot, names: list, field_of) -> None:
    links = set(robot.link_names)
    seen = set()
    for i, name in enumerate(names):
        if name in seen:
            raise f.error(field_of(i), f"obstacle name {name!r} is used twice; names must be unique")
        if name in links:
            raise f.error(field_of(i), f"obstacle name {name!r} is also a link of {robot.name}; choose another name")
        seen.add(name)


def make_world(f: Fields, robot, obstacles, links, self_collision, allowed, field: str) -> CollisionWorld:
    try:
        return CollisionWorld(robot, obstacles, links=links, self_collision=self_collision, allowed_pairs=allowed)
    except ModelError as exc:  # pre-checked; kept so that nothing escapes unexplained
        raise f.error(field, str(exc)) from None
