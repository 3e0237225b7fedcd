"""Command line: `scopt <command> ...` (also `python -m scopt`).

    scopt inspect scenes/panda_shelf.yaml
    scopt inspect --moveit-scene scene0001.yaml --moveit-request request0001.yaml [--urdf U --srdf S]

Exit status: 0 success (for `inspect`: start and goal are valid), 1 the command ran but
the answer is negative (start or goal invalid), 2 bad input (the error is one line on stderr).

Adding a subcommand: write `_add_<name>_arguments(parser)` and `_cmd_<name>(args) -> int`, and
register them in `SUBCOMMANDS`. Scene-taking commands call `_add_scene_arguments(parser)` and
`_load_problem(args)`. The CLI only parses arguments and prints; the work is done by the library.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from .errors import ScoptError

EXIT_OK, EXIT_INVALID, EXIT_BAD_INPUT = 0, 1, 2


class UsageError(Exception):
    """Bad command-line arguments (exit status 2, one line on stderr)."""


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors are one line ("scopt: error: ...", exit status 2), like scene errors."""

    def error(self, message):
        raise UsageError(f"{message} (see: {self.prog} --help)")


# =========================================================================== shared helpers


def _add_scene_arguments(parser: argparse.ArgumentParser) -> None:
    """The scene to load: a native SCENE file, or a MoveIt scene + request pair."""
    parser.add_argument("scene", nargs="?", metavar="SCENE", help="scopt scene file (YAML)")
    moveit = parser.add_argument_group("MoveIt input (instead of SCENE)")
    moveit.add_argument("--moveit-scene", metavar="S.yaml", help="moveit_msgs/PlanningScene YAML")
    moveit.add_argument("--moveit-request", metavar="R.yaml", help="moveit_msgs/MotionPlanRequest YAML")
    robot = parser.add_argument_group("robot description (instead of the one the scene names)")
    robot.add_argument("--urdf", metavar="U.urdf", help="robot URDF")
    robot.add_argument("--srdf", metavar="S.srdf", help="robot SRDF (planning groups, disabled collisions, states)")


def _load_problem(args):
    """The Problem named by the arguments of `_add_scene_arguments`."""
    from .scene import load_scene

    moveit = args.moveit_scene is not None or args.moveit_request is not None
    if args.scene is not None and moveit:
        raise UsageError("give either SCENE or --moveit-scene/--moveit-request, not both")
    if moveit:
        if args.moveit_scene is None or args.moveit_request is None:
            raise UsageError("--moveit-scene and --moveit-request go together; give both")
        return load_scene(args.moveit_scene, args.moveit_request, urdf=args.urdf, srdf=args.srdf)
    if args.scene is None:
        raise UsageError("no scene given; expected SCENE or --moveit-scene S.yaml --moveit-request R.yaml")
    return load_scene(args.scene, urdf=args.urdf, srdf=args.srdf)


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def _fmt(values, digits: int = 4) -> str:
    return "[" + ", ".join(f"{v:.{digits}f}" for v in np.asarray(values, float)) + "]"


def _unit(robot, joint: str) -> str:
    return "m" if robot.joint(joint).type == "prismatic" else "rad"


# =========================================================================== inspect


def _add_inspect_arguments(parser: argparse.ArgumentParser) -> None:
    _add_scene_arguments(parser)
    parser.add_argument("--pairs", type=int, default=3, metavar="K", help="closest pairs to list per state (default 3)")


def _shape_text(shape) -> tuple:
    from .geometry import Box, Capsule, ConvexMesh, Cylinder, Sphere

    if isinstance(shape, Box):
        return "box", "size " + " x ".join(f"{s:g}" for s in shape.size)
    if isinstance(shape, Sphere):
        return "sphere", f"radius {shape.radius:g}"
    if isinstance(shape, Cylinder):
        return "cylinder", f"radius {shape.radius:g}, length {shape.length:g}"
    if isinstance(shape, Capsule):
        return "capsule", f"radius {shape.radius:g}, length {shape.length:g}"
    if isinstance(shape, ConvexMesh):
        lo, hi = shape.local_bounds()
        return "mesh", f"{len(shape.vertices)} hull vertices, extent " + " x ".join(f"{e:.3g}" for e in hi - lo)
    return type(shape).__name__.lower(), ""


def _state_report(problem, label: str, q, pairs: int) -> tuple:
    """Lines describing one configuration, and whether it is valid."""
    robot, world = problem.robot, problem.world
    inside = bool(robot.within_limits(q))
    contacts = world.distances(q, query_distance=np.inf)
    order = np.argsort(contacts.distance, kind="stable")
    closest, seen = [], set()
    for i in order:
        name = world.describe_pair(contacts, int(i))
        if name not in seen:
            seen.add(name)
            closest.append((name, float(contacts.distance[i])))
        if len(closest) >= pairs:
            break
    free = not len(contacts) or bool(contacts.distance.min() > 0)
    valid = inside and free
    why = []
    if not inside:
        out = [f"{n} = {v:.4f} outside [{lo:.4f}, {hi:.4f}]"
               for n, v, lo, hi in zip(robot.joint_names, q, robot.lower, robot.upper) if not lo <= v <= hi]
        why.append("outside joint limits: " + "; ".join(out))
    if not free:
        why.append("in collision")
    lines = [f"{label}: {_fmt(q)}", f"  {'valid' if valid else 'INVALID'}"
             + ("" if valid else " (" + "; ".join(why) + ")")]
    if closest:
        lines.append(f"  clearance: {closest[0][1] * 1000:.1f} mm; closest pairs:")
        lines += [f"    {d * 1000:9.1f} mm  {name}" for name, d in closest]
    else:
        lines.append("  clearance: no collision pairs are checked")
    return lines, valid


def _cmd_inspect(args) -> int:
    problem = _load_problem(args)
    robot, world = problem.robot, problem.world
    out = [f"problem: {problem.name}", f"source: {problem.source}", f"robot: {robot.name} ({robot.source})"]
    out.append(f"planning group: {robot.dof} joints")
    width = max(len(n) for n in ["joint", *robot.joint_names])
    out.append(f"  {'joint':<{width}}  {'type':<10}  {'lower':>9}  {'upper':>9}      {'velocity':>9}")
    for i, name in enumerate(robot.joint_names):
        u = _unit(robot, name)
        out.append(f"  {name:<{width}}  {robot.joint(name).type:<10}  {robot.lower[i]:9.4f}  {robot.upper[i]:9.4f} {u:<4} "
                   f"{robot.velocity_limits[i]:9.4f} {u}/s")
    held = [(j.name, robot.fixed_positions.get(j.name, 0.0)) for j in robot.joints
            if j.movable and j.name not in robot.joint_names and j.mimic is None]
    out.append("fixed joints: " + (", ".join(f"{n} = {v:g}" for n, v in held) if held else "(none)"))
    out.append(f"collision links ({len(world.links)}): " + (", ".join(world.links) or "(none)"))
    out.append(f"self-collision pairs checked: {len(world.self_pairs)}")
    out.append(f"obstacles ({len(world.obstacles)}):")
    if world.obstacles:
        w = max(4, *(len(o.name) for o in world.obstacles))
        out.append(f"  {'name':<{w}}  {'type':<8}  {'dimensions (m)':<32}  position (m)")
        for o in world.obstacles:
            kind, dims = _shape_text(o.shape)
            out.append(f"  {o.name:<{w}}  {kind:<8}  {dims:<32}  {_fmt(o.pose[:3, 3], 3)}")
    if problem.options:
        out.append("planner options: " + ", ".join(f"{k}={v}" for k, v in problem.options.items()))
    ok = True
    for label, q in (("start", problem.start), ("goal", problem.goal)):
        lines, valid = _state_report(problem, label, q, max(1, args.pairs))
        out += lines
        ok = ok and valid
    out.append("start and goal are valid" if ok else "start or goal is INVALID")
    print("\n".join(out))
    return EXIT_OK if ok else EXIT_INVALID


# =========================================================================== dispatch

#: subcommand -> (help, add_arguments(parser), handler(args) -> exit status).
#: plan, check, bench and show slot in here.
SUBCOMMANDS = {
    "inspect": ("print a scene: robot, joints, obstacles, and whether start and goal are valid",
                _add_inspect_arguments, _cmd_inspect),
}


def build_parser() -> argparse.ArgumentParser:
    from . import __version__

    parser = _Parser(prog="scopt", description="Smooth, collision-free robot arm trajectories "
                                                              "by sequential convex optimization.")
    parser.add_argument("--version", action="version", version=f"scopt {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (help_text, add_arguments, _) in SUBCOMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        add_arguments(p)
    return parser


def main(argv=None) -> int:
    """Run the command line; returns the exit status (0 ok, 1 invalid result, 2 bad input)."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version
        return exc.code if isinstance(exc.code, int) else EXIT_BAD_INPUT
    except UsageError as exc:
        print(f"scopt: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if args.command is None:
        parser.print_help(sys.stderr)
        return EXIT_BAD_INPUT
    handler = SUBCOMMANDS[args.command][2]
    try:
        return int(handler(args))
    except (ScoptError, UsageError) as exc:
        print(f"scopt: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except BrokenPipeError:  # e.g. `scopt inspect ... | head`
        return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
