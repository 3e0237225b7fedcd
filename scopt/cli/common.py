"""What the subcommands share: the parser, scene and option arguments, argument types,
output files and the small text formats.

The CLI only parses arguments and prints; the work is done by the library. Errors are one
line on stderr and exit status 2: a bad argument raises `UsageError`, bad input a
`ScoptError` of the library.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ..errors import OutputError, UsageError

EXIT_OK, EXIT_INVALID, EXIT_BAD_INPUT = 0, 1, 2


class Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors are one line ("scopt: error: ...", exit status 2), like scene errors."""

    def error(self, message):
        raise UsageError(f"{message} (see: {self.prog} --help)")


# =========================================================================== scenes


def add_scene_arguments(parser: argparse.ArgumentParser) -> None:
    """The scene to load: a native SCENE file, or a MoveIt scene + request pair."""
    parser.add_argument("scene", nargs="?", metavar="SCENE", help="scopt scene file (YAML)")
    moveit = parser.add_argument_group("MoveIt input (instead of SCENE)")
    moveit.add_argument("--moveit-scene", metavar="S.yaml", help="moveit_msgs/PlanningScene YAML")
    moveit.add_argument("--moveit-request", metavar="R.yaml", help="moveit_msgs/MotionPlanRequest YAML")
    robot = parser.add_argument_group("robot description (instead of the one the scene names)")
    robot.add_argument("--urdf", metavar="U.urdf", help="robot URDF")
    robot.add_argument("--srdf", metavar="S.srdf", help="robot SRDF (planning groups, disabled collisions, states)")
    add_robot_arguments(parser)


def add_robot_arguments(parser: argparse.ArgumentParser) -> None:
    """--package-path and the planning-group choices of `scopt.load_robot`."""
    group = parser.add_argument_group("robot loading (see docs/your_robot.md)")
    group.add_argument("--package-path", action="append", default=[], metavar="DIR",
                       help="folder searched for the packages of package:// mesh URIs, before ROS_PACKAGE_PATH "
                            "and the folders above the URDF; repeatable")
    group.add_argument("--group", metavar="NAME", help="SRDF planning group (replaces the scene's)")
    group.add_argument("--base-link", metavar="LINK", help="plan the chain from LINK (with --tip-link)")
    group.add_argument("--tip-link", metavar="LINK", help="plan the chain to LINK (from --base-link, else the root)")
    group.add_argument("--joints", metavar="J1,J2,...", type=_names, help="plan these joints")
    group.add_argument("--fixed", action="append", default=[], metavar="JOINT=VALUE",
                       help="hold a joint outside the planning group at VALUE (rad or m); repeatable")
    group.add_argument("--default-state", metavar="NAME",
                       help="SRDF group state holding the joints outside the group (default: default, home, ready, ...)")


def add_package_path_argument(parser: argparse.ArgumentParser) -> None:
    """--package-path alone (commands over many problems: bench, batch)."""
    parser.add_argument("--package-path", action="append", default=[], metavar="DIR",
                        help="folder searched for the packages of package:// mesh URIs; repeatable")


def export_package_path(args) -> None:
    """Put --package-path in front of ROS_PACKAGE_PATH, which worker processes inherit (the
    commands over many problems load robots in other processes)."""
    import os

    folders = [str(Path(p).resolve()) for p in getattr(args, "package_path", [])]
    if folders:
        rest = [p for p in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if p]
        os.environ["ROS_PACKAGE_PATH"] = os.pathsep.join(folders + rest)


def _names(text):
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise argparse.ArgumentTypeError(f"expected comma-separated joint names, got {text!r}")
    return names


def robot_choice(args) -> dict:
    """The keyword arguments of `scopt.load_scene` from `add_robot_arguments` (only those given)."""
    fixed = {}
    for text in getattr(args, "fixed", []):
        name, sep, value = text.partition("=")
        try:
            fixed[name.strip()] = float(value)
        except ValueError:
            raise UsageError(f"--fixed {text}: expected JOINT=VALUE with a number (rad or m)") from None
        if not sep or not name.strip() or not np.isfinite(fixed[name.strip()]):
            raise UsageError(f"--fixed {text}: expected JOINT=VALUE with a finite number (rad or m)")
    out = {"package_path": list(getattr(args, "package_path", [])) or None, "group": getattr(args, "group", None),
           "base_link": getattr(args, "base_link", None), "tip_link": getattr(args, "tip_link", None),
           "joints": getattr(args, "joints", None), "fixed_positions": fixed or None,
           "default_state": getattr(args, "default_state", None)}
    return {k: v for k, v in out.items() if v is not None}


def load_problem(args):
    """The Problem named by the arguments of `add_scene_arguments`."""
    from ..scenes import load_scene

    moveit = args.moveit_scene is not None or args.moveit_request is not None
    if args.scene is not None and moveit:
        raise UsageError("give either SCENE or --moveit-scene/--moveit-request, not both")
    if moveit:
        if args.moveit_scene is None or args.moveit_request is None:
            raise UsageError("--moveit-scene and --moveit-request go together; give both")
        return load_scene(args.moveit_scene, args.moveit_request, urdf=args.urdf, srdf=args.srdf, **robot_choice(args))
    if args.scene is None:
        raise UsageError("no scene given; expected SCENE or --moveit-scene S.yaml --moveit-request R.yaml")
    return load_scene(args.scene, urdf=args.urdf, srdf=args.srdf, **robot_choice(args))


def input_files(args) -> list:
    """Every input file the arguments name (scene, MoveIt pair, URDF, SRDF, trajectory):
    outputs may never be written over them."""
    names = ("scene", "scenes", "moveit_scene", "moveit_request", "urdf", "srdf", "trajectory")
    out = []
    for name in names:
        value = getattr(args, name, None)
        out += [v for v in (value if isinstance(value, list) else [value]) if v is not None]
    return out


def add_trajectory_arguments(parser: argparse.ArgumentParser, trajectory_help: str, resolution_help: str) -> None:
    """TRAJ.json after the scene, and the dense check's --resolution."""
    parser.add_argument("trajectory", nargs="?", metavar="TRAJ.json", help=trajectory_help)
    parser.add_argument("--resolution", type=positive_float, default=0.01, metavar="RAD",
                        help=f"{resolution_help}, rad (default 0.01)")


def scene_and_trajectory(args):
    """`SCENE TRAJ` or `--moveit-scene S --moveit-request R TRAJ`: argparse gives the lone
    positional of the MoveIt form to SCENE; move it to TRAJ."""
    moveit = args.moveit_scene is not None or args.moveit_request is not None
    if moveit and args.trajectory is None and args.scene is not None:
        args.scene, args.trajectory = None, args.scene
    if args.trajectory is None:
        raise UsageError("no trajectory given; expected SCENE TRAJ.json "
                         "(or --moveit-scene S --moveit-request R TRAJ.json)")
    return args.trajectory


# =========================================================================== planner options


def add_set_argument(parser) -> None:
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="any planner option (scopt.PlannerOptions field), "
                             "e.g. --set max_iterations=100; repeatable")


def set_options(args) -> dict:
    """The options of every `--set KEY=VALUE`, converted and checked by `scopt.options`."""
    from ..options import parse_option_assignments

    options = {}
    for text in args.set:
        try:
            options.update(parse_option_assignments([text]))
        except OverflowError:  # an integer beyond the float range (scopt.options cannot compare it)
            raise UsageError(f"--set {text.split('=', 1)[0]}=<a {len(text.split('=', 1)[-1])}-digit number>: "
                             "beyond the range of every option") from None
    return options


# =========================================================================== argument types


def _float_type(accept, expected: str):
    """argparse type: a finite number for which `accept(v)` holds, else 'expected <expected>'."""

    def parse(text):
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
        if not np.isfinite(v) or not accept(v):
            raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}")
        return v

    return parse


positive_float = _float_type(lambda v: v > 0, "a positive number")
nonnegative_float = _float_type(lambda v: v >= 0, "a number >= 0")


def bounded_int(high: int):
    """argparse type: an integer in [1, high]."""

    def parse(text):
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if not 1 <= v <= high:
            raise argparse.ArgumentTypeError(f"expected an integer from 1 to {high}, got {text!r}")
        return v

    return parse


positive_int = bounded_int(1_000_000)


def integer(text):
    """argparse type: an integer of at most 18 digits (the option layer checks its range)."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text[:40]!r}") from None
    if abs(v) >= 10**18:
        raise argparse.ArgumentTypeError(f"expected an integer of at most 18 digits, got {len(str(abs(v)))} digits")
    return v


def view_angles(text):
    """ELEVATION,AZIMUTH: two finite angles in degrees, each within [-360, 360]."""
    try:
        elev, azim = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected ELEVATION,AZIMUTH in degrees, e.g. 25,-60; got {text!r}") from None
    if not (abs(elev) <= 360 and abs(azim) <= 360):  # also refuses nan
        raise argparse.ArgumentTypeError(f"expected two finite angles within [-360, 360] degrees, got {text!r}")
    return elev, azim


def check_resolution(resolution: float) -> None:
    """UsageError naming --resolution unless the dense check can certify with it."""
    from ..errors import ModelError
    from ..validate import check_resolution as check

    try:
        check(resolution)
    except ModelError as exc:
        raise UsageError(f"--resolution {resolution:g}: {str(exc).split(': ', 1)[1]}") from None


# =========================================================================== output files


def _usage(exc: OutputError, option: str) -> UsageError:
    hint = "; give --force to overwrite it (nothing was written)" if exc.kind == "exists" else ""
    return UsageError(f"{option} {exc.path}: {exc.reason}{hint}")


def check_output(path, force: bool, option: str, inputs=()):
    """The Path to write for `option` (None when not given); UsageError naming the option when
    it exists (without --force), is an input, is no regular file or its folder is missing."""
    from ..files import check_output_path

    if path is None:
        return None
    try:
        return check_output_path(path, overwrite=force, inputs=inputs)
    except OutputError as exc:
        raise _usage(exc, option) from None


def distinct_outputs(paths, message: str) -> None:
    """UsageError(message) when two of the output paths (None: not given) are the same file."""
    given = [Path(p).resolve() for p in paths if p is not None]
    if len(set(given)) != len(given):
        raise UsageError(message)


def write_output(path, text: str, force: bool, option: str, inputs=()) -> None:
    """Write text to a file checked by `check_output` (atomically, `scopt.files`)."""
    from ..files import write_text

    try:
        write_text(path, text, overwrite=force, inputs=inputs)
    except OutputError as exc:
        raise _usage(exc, option) from None


def write_picture(fig, path, force: bool, option: str, inputs=()) -> None:
    """Save a figure to a file checked by `check_output` (atomically, `scopt.files`)."""
    from ..files import write_figure

    try:
        write_figure(fig, path, overwrite=force, inputs=inputs)
    except OutputError as exc:
        raise _usage(exc, option) from None


# =========================================================================== text


def one_line(text: str) -> str:
    return " ".join(str(text).split())


def fmt(values, digits: int = 4) -> str:
    return "[" + ", ".join(f"{v:.{digits}f}" for v in np.asarray(values, float)) + "]"


def unit(robot, joint: str) -> str:
    return "m" if robot.joint(joint).type == "prismatic" else "rad"


def mm(metres) -> str:
    return "n/a" if metres is None or not np.isfinite(metres) else f"{metres * 1000:.1f} mm"


def clearance_text(distance, pair) -> str:
    """'min clearance 21.4 mm (a - b)', 'deepest penetration 3.0 mm (a - b)' or 'min clearance over 100 mm'."""
    pair = pair or ""
    if pair.startswith("nothing within"):  # the dense check looked no further than its query distance
        return f"min clearance over {mm(distance)} ({pair})"
    if distance is not None and distance <= 0:
        return f"deepest penetration {mm(-distance)}" + (f" ({pair})" if pair else "")
    return f"min clearance {mm(distance)}" + (f" ({pair})" if pair else "")


# =========================================================================== timing


def scaling(text):
    """argparse type: a scaling factor in (0, 1]."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number in (0, 1], got {text!r}") from None
    if not (0 < v <= 1):
        raise argparse.ArgumentTypeError(f"expected a number in (0, 1], got {text!r}")
    return v


def add_timing_arguments(group) -> None:
    """--velocity-scaling, --acceleration-scaling, --jerk, --dt, --path of `scopt.timing.retime`."""
    group.add_argument("--velocity-scaling", type=scaling, default=1.0, metavar="S",
                       help="fraction of the velocity limits to use, (0, 1] (default 1)")
    group.add_argument("--acceleration-scaling", type=scaling, default=1.0, metavar="S",
                       help="fraction of the acceleration limits to use, (0, 1] (default 1)")
    group.add_argument("--jerk", action="store_true",
                       help="limit jerk too (the robot's joint_limits.yaml; stops at the waypoints, ruckig)")
    group.add_argument("--dt", type=positive_float, default=0.01, metavar="S", help="sample period, s (default 0.01)")
    group.add_argument("--path", choices=("auto", "spline", "stops"), default="auto",
                       help="auto (default: spline, stops if its check fails), spline (toppra) or stops")


def retime_arguments(args) -> dict:
    """The keyword arguments of `scopt.timing.retime` from `add_timing_arguments`."""
    if not (1e-4 <= args.dt <= 1.0):
        raise UsageError(f"--dt {args.dt:g}: expected a sample period in [0.0001, 1] s")
    return {"velocity_scaling": args.velocity_scaling, "acceleration_scaling": args.acceleration_scaling,
            "jerk_limits": "robot" if args.jerk else None, "dt": args.dt, "path": args.path}


def check_trajectory_format(path, option: str) -> None:
    """UsageError unless `path` (None: not given) ends in .json, .yaml/.yml or .csv."""
    from ..errors import TimingError
    from ..timing import format_of

    if path is None:
        return
    try:
        format_of(path)
    except TimingError:
        raise UsageError(f"{option} {path}: expected a .json (scopt), .yaml (MoveIt RobotTrajectory) "
                         "or .csv file name") from None


def timing_lines(timed) -> list:
    """Lines about a TimedTrajectory: verdict, duration, path, peak velocity per joint."""
    m = timed.metrics
    verdict = "valid" if timed.success else "INVALID"
    lines = [f"timed ({m['path']}{', jerk-limited' if m.get('jerk_limited') else ''}), {verdict}: "
             f"duration {timed.duration:.3f} s, {m['samples']} samples every {m['dt_s']:g} s; "
             f"{timed.report.summary().split(': ', 1)[1]}"]
    peaks = ", ".join(f"{n} {v:.2f} ({r * 100:.0f} %)" for n, v, r in
                      zip(timed.joint_names, m["peak_velocity"], m["peak_velocity_ratio"]))
    lines.append(f"  peak velocity, rad/s (of the limit): {peaks}")
    if timed.message:
        lines.append(f"  {one_line(timed.message)}")
    return lines
