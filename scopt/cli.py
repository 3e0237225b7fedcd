"""Command line: `scopt <command> ...` (also `python -m scopt`).

    scopt inspect scenes/panda_shelf.yaml
    scopt inspect --moveit-scene scene0001.yaml --moveit-request request0001.yaml [--urdf U --srdf S]
    scopt plan scenes/panda_shelf.yaml --out traj.json [--plot traj.png]
    scopt check scenes/panda_shelf.yaml traj.json
    scopt show scenes/panda_shelf.yaml traj.json --out traj.png
    scopt bench scenes/ --solvers osqp,clarabel --csv runs.csv

Exit status: 0 success (`inspect`: start and goal are valid; `plan`: a valid trajectory;
`check`: the trajectory is valid; `bench`: every run succeeded), 1 the command ran but the
answer is negative, 2 bad input (the error is one line on stderr).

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


# =========================================================================== output files


def _check_output(path, force: bool, option: str):
    """The Path to write for `option`; UsageError when it exists (without --force) or cannot be written."""
    from pathlib import Path

    if path is None:
        return None
    p = Path(path)
    if p.is_dir():
        raise UsageError(f"{option} {p}: is a folder; give a file name")
    if p.exists() and not force:
        raise UsageError(f"{option} {p}: file exists; give --force to overwrite it (nothing was written)")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise UsageError(f"{option} {p}: folder {parent} does not exist")
    return p


def _publish(tmp: str, path) -> None:
    """Give the temporary file the permissions of a normally created one (mkstemp makes it
    private), then rename it into place."""
    import os

    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)
    os.replace(tmp, path)


def _write_text(path, text: str) -> None:
    """Write through a temporary file and rename, so a failed write never leaves half a file."""
    import os
    import tempfile

    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=str(path.parent) if str(path.parent) else ".")
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        _publish(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _save_figure(fig, path) -> None:
    import os
    import tempfile

    suffix = path.suffix.lower().lstrip(".")
    fmt = suffix if suffix in fig.canvas.get_supported_filetypes() else "png"  # .png, .pdf, .svg, ...; else PNG
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=str(path.parent) if str(path.parent) else ".")
    os.close(fd)
    try:
        fig.savefig(tmp, format=fmt, dpi=100)
        _publish(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _scene_and_trajectory(args):
    """`SCENE TRAJ` or `--moveit-scene S --moveit-request R TRAJ`: argparse gives the lone
    positional of the MoveIt form to SCENE; move it to TRAJ."""
    moveit = args.moveit_scene is not None or args.moveit_request is not None
    if moveit and args.trajectory is None and args.scene is not None:
        args.scene, args.trajectory = None, args.scene
    if args.trajectory is None:
        raise UsageError("no trajectory given; expected SCENE TRAJ.json "
                         "(or --moveit-scene S --moveit-request R TRAJ.json)")
    return args.trajectory


def _add_set_argument(parser) -> None:
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="any planner option (scopt.PlannerOptions field), "
                             "e.g. --set max_iterations=100; repeatable")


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


_positive_float = _float_type(lambda v: v > 0, "a positive number")
_nonnegative_float = _float_type(lambda v: v >= 0, "a number >= 0")


def _positive_int(text):
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}")
    return v


def _view(text):
    try:
        elev, azim = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected ELEVATION,AZIMUTH in degrees, e.g. 25,-60; got {text!r}") from None
    return elev, azim


def _mm(metres) -> str:
    return "n/a" if metres is None or not np.isfinite(metres) else f"{metres * 1000:.1f} mm"


def _clearance_text(distance, pair) -> str:
    """'min clearance 21.4 mm (a - b)', 'deepest penetration 3.0 mm (a - b)' or 'min clearance over 100 mm'."""
    pair = pair or ""
    if pair.startswith("nothing within"):  # the dense check looked no further than its query distance
        return f"min clearance over {_mm(distance)} ({pair})"
    if distance is not None and distance <= 0:
        return f"deepest penetration {_mm(-distance)}" + (f" ({pair})" if pair else "")
    return f"min clearance {_mm(distance)}" + (f" ({pair})" if pair else "")


# =========================================================================== plan


def _add_plan_arguments(parser: argparse.ArgumentParser) -> None:
    _add_scene_arguments(parser)
    p = parser.add_argument_group("planner")
    p.add_argument("--optimizer", choices=("scp", "chomp"), default="scp", help="scp (TrajOpt-style, default) or chomp")
    p.add_argument("--solver", help="QP solver of scp: osqp (default), clarabel, proxqp, piqp, highs, scs")
    p.add_argument("--waypoints", type=int, metavar="N", help="waypoints including start and goal")
    p.add_argument("--safety-margin", type=_nonnegative_float, metavar="M", help="clearance to aim for, m")
    p.add_argument("--time-limit", type=_positive_float, metavar="S", help="wall-time budget, s")
    p.add_argument("--seed", type=int, help="seed of the restart sequence")
    _add_set_argument(p)
    o = parser.add_argument_group("output")
    o.add_argument("--out", metavar="TRAJ.json", help="write the Result JSON here (also when planning fails)")
    o.add_argument("--plot", metavar="OUT.png", help="save the picture of `scopt show` here")
    o.add_argument("--force", action="store_true", help="overwrite existing --out / --plot files")
    talk = o.add_mutually_exclusive_group()
    talk.add_argument("--verbose", "-v", action="store_true", help="print the optimizer's iteration table")
    talk.add_argument("--quiet", "-q", action="store_true", help="print nothing; the exit status tells")


def _plan_options(args) -> dict:
    from .bench import parse_option_values

    options = parse_option_values(args.set)
    for key in ("waypoints", "safety_margin", "time_limit", "seed"):
        value = getattr(args, key)
        if value is not None:
            options[key] = value
    if args.verbose:
        options["verbose"] = True
    elif args.quiet:
        options["verbose"] = False
    return options


def plan_summary(result) -> str:
    """One line: status, validity, iterations, QP solves, time, clearance and pair, initialization."""
    m = result.metrics
    verdict = "valid" if result.success else "INVALID"
    iters = m.get("iterations")
    pair = m.get("min_distance_pair") or ""
    clearance = m.get("min_distance_m")
    return (f"{result.status}, {verdict}: {iters if iters is not None else 0} iterations, "
            f"{m.get('qp_solves', 0)} QP solves, {m.get('planning_time_s', 0.0):.2f} s; "
            f"{_clearance_text(clearance, pair)}"
            + f"; initialization: {m.get('initialization')} ({m.get('attempts', 1)} tried)")


def _cmd_plan(args) -> int:
    from .planner import plan

    out = _check_output(args.out, args.force, "--out")
    png = _check_output(args.plot, args.force, "--plot")
    if out is not None and png is not None and out.resolve() == png.resolve():
        raise UsageError("--out and --plot name the same file")
    if png is not None:
        from .viz import require_matplotlib

        require_matplotlib()
    if args.waypoints is not None and args.waypoints < 3:
        raise UsageError(f"--waypoints {args.waypoints}: expected at least 3 (start, one free waypoint, goal)")
    problem = _load_problem(args)
    options = _plan_options(args)
    result = plan(problem, solver=args.solver, optimizer=args.optimizer, **options)
    if out is not None:
        _write_text(out, result.to_json() + "\n")
    if png is not None:
        from .viz import plot_trajectory

        fig = plot_trajectory(problem, result.positions, report=result.validation,
                              safety_margin=result.metrics.get("safety_margin_m"),
                              title=f"{problem.name}: {args.optimizer}" + (f" / {result.metrics['solver']}"
                                                                           if result.metrics.get("solver") else ""))
        _save_figure(fig, png)
    if not args.quiet:
        print(f"{problem.name}: {plan_summary(result)}")
        if not result.success:
            print(f"  {_one_line(result.message)}")
            if result.validation is not None and not result.validation.valid:
                print(f"  dense check: {result.validation.summary()}")
        if out is not None:
            print(f"wrote {out}" + ("" if result.success else " (the best attempt; \"success\": false)"))
        if png is not None:
            print(f"wrote {png}")
    return EXIT_OK if result.success else EXIT_INVALID


# =========================================================================== check


def _add_check_arguments(parser: argparse.ArgumentParser) -> None:
    _add_scene_arguments(parser)
    parser.add_argument("trajectory", nargs="?", metavar="TRAJ.json",
                        help='trajectory JSON: {"joint_names": [...], "positions": [[...], ...]} '
                             '(as plan --out writes)')
    parser.add_argument("--resolution", type=_positive_float, default=0.01, metavar="RAD",
                        help="largest joint step between checked states, rad (default 0.01)")


def _cmd_check(args) -> int:
    from .trajectory_io import load_trajectory
    from .validate import validate

    path = _scene_and_trajectory(args)
    if args.resolution < 1e-4:
        raise UsageError(f"--resolution {args.resolution:g}: expected at least 1e-4 rad")
    problem = _load_problem(args)
    positions = load_trajectory(path, problem.joint_names)
    report = validate(problem, positions, resolution=args.resolution)
    lines = [f"trajectory: {path}: {len(positions)} waypoints x {positions.shape[1]} joints",
             f"dense check: {report.states_checked} states, at most {args.resolution:g} rad apart"]
    if report.valid:
        lines.append(f"VALID: {_clearance_text(report.min_distance, report.min_distance_pair)}")
    else:
        lines.append("INVALID")
        if report.first_collision is not None:
            c = report.first_collision
            k = int(np.floor(c["time"]))
            where = (f"at waypoint {k}" if abs(c["time"] - k) < 1e-9
                     else f"between waypoints {k} and {k + 1} (at {c['time']:.2f})")
            lines.append(f"  first collision: {c['pair']} {where}, penetration {_mm(-c['distance'])}")
            lines.append(f"  {_clearance_text(report.min_distance, report.min_distance_pair)}")
        else:
            lines.append(f"  collision-free; {_clearance_text(report.min_distance, report.min_distance_pair)}")
        if not report.within_limits:
            v = report.limit_violations[0]
            j = problem.joint_names.index(v["joint"])
            lines.append(f"  joint limits: {v['joint']} = {v['value']:.4f} outside [{problem.robot.lower[j]:.4f}, "
                         f"{problem.robot.upper[j]:.4f}] at waypoint {v['time']:.2f}"
                         + (f" (and {len(report.limit_violations) - 1} more states)"
                            if len(report.limit_violations) > 1 else ""))
        if not report.endpoints_match:
            for label, row, want in (("first", positions[0], problem.start), ("last", positions[-1], problem.goal)):
                err = np.abs(row - want)
                if err.max() > 1e-6:
                    j = int(np.argmax(err))
                    which = "start" if label == "first" else "goal"
                    lines.append(f"  endpoints: the {label} waypoint differs from the {which}"
                                 f" by {err[j]:.4g} ({problem.joint_names[j]})")
    print("\n".join(lines))
    return EXIT_OK if report.valid else EXIT_INVALID


# =========================================================================== show


def _add_show_arguments(parser: argparse.ArgumentParser) -> None:
    _add_scene_arguments(parser)
    parser.add_argument("trajectory", nargs="?", metavar="TRAJ.json", help="trajectory JSON (as plan --out writes)")
    parser.add_argument("--out", metavar="OUT.png", help="picture to write (default: TRAJ.png next to the trajectory)")
    parser.add_argument("--force", action="store_true", help="overwrite an existing picture")
    parser.add_argument("--snapshots", type=_positive_int, default=6, metavar="K",
                        help="waypoints the robot is drawn at (default 6)")
    parser.add_argument("--resolution", type=_positive_float, default=0.01, metavar="RAD",
                        help="dense check resolution for the clearance plot, rad (default 0.01)")
    parser.add_argument("--view", type=_view, metavar="ELEV,AZIM", help="3D view angles in degrees (default 22,-58)")
    parser.add_argument("--title", help="figure title (default: the problem's name)")


def _cmd_show(args) -> int:
    from pathlib import Path

    from .trajectory_io import load_trajectory
    from .viz import plot_trajectory, require_matplotlib

    require_matplotlib()
    path = Path(_scene_and_trajectory(args))
    if args.resolution < 1e-4:
        raise UsageError(f"--resolution {args.resolution:g}: expected at least 1e-4 rad")
    png = _check_output(args.out if args.out is not None else path.with_suffix(".png"), args.force, "--out")
    problem = _load_problem(args)
    positions = load_trajectory(path, problem.joint_names)
    fig = plot_trajectory(problem, positions, resolution=args.resolution, snapshots=args.snapshots,
                          view=args.view, title=args.title)
    _save_figure(fig, png)
    print(f"wrote {png}")
    return EXIT_OK


# =========================================================================== bench


def _add_bench_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenes", nargs="*", metavar="SCENE", help="scene files or folders of them")
    parser.add_argument("--moveit", action="append", default=[], metavar="DIR",
                        help="every sceneNNNN.yaml + requestNNNN.yaml pair below DIR (repeatable)")
    parser.add_argument("--urdf", metavar="U.urdf", help="robot URDF for every scene")
    parser.add_argument("--srdf", metavar="S.srdf", help="robot SRDF for every scene")
    parser.add_argument("--solvers", default="osqp", metavar="A,B",
                        help="QP solvers of scp, comma-separated (default osqp)")
    parser.add_argument("--optimizers", default="scp", metavar="A,B",
                        help="scp and/or chomp, comma-separated (default scp)")
    parser.add_argument("--repeats", type=_positive_int, default=1, metavar="K",
                        help="runs of each problem (default 1)")
    parser.add_argument("--workers", type=_positive_int, default=1, metavar="W", help="processes (default 1)")
    parser.add_argument("--time-limit", type=_positive_float, metavar="S", help="wall-time budget per plan, s")
    _add_set_argument(parser)
    o = parser.add_argument_group("output")
    o.add_argument("--csv", metavar="OUT.csv", help="one row per run")
    o.add_argument("--json", metavar="OUT.json", help="settings, summary and every run")
    o.add_argument("--plot", metavar="OUT.png", help="box plot of planning time per optimizer/solver")
    o.add_argument("--force", action="store_true", help="overwrite existing output files")
    o.add_argument("--quiet", "-q", action="store_true", help="no progress bar")


def _split(text: str) -> list:
    return [t.strip() for t in text.split(",") if t.strip()]


def _cmd_bench(args) -> int:
    from . import bench

    outputs = {}
    for option in ("csv", "json", "plot"):
        outputs[option] = _check_output(getattr(args, option), args.force, f"--{option}")
    given = [p.resolve() for p in outputs.values() if p is not None]
    if len(set(given)) != len(given):
        raise UsageError("--csv, --json and --plot must name different files")
    if outputs["plot"] is not None:
        from .viz import require_matplotlib

        require_matplotlib()
    if not args.scenes and not args.moveit:
        raise UsageError("no scenes given; expected SCENE files, folders of them, or --moveit DIR")
    solvers, optimizers = _split(args.solvers), _split(args.optimizers)
    if not optimizers:
        raise UsageError("--optimizers: give at least one of scp, chomp")
    if "scp" in optimizers and not solvers:
        raise UsageError("--solvers: give at least one QP solver")
    options = bench.parse_option_values(args.set)
    cases = bench.find_cases(args.scenes, args.moveit, urdf=args.urdf, srdf=args.srdf)
    configs, skipped = bench.plan_configurations(solvers, optimizers)
    for solver, why in skipped:
        print(f"{solver}: {why}")
    if not configs:
        raise UsageError(f"nothing to run: none of the requested solvers ({', '.join(solvers)}) is installed; "
                         "pip install 'scopt[solvers]' installs them all")
    for case in cases:  # bad input fails now, with its one-line error, not inside a worker
        bench._problem(case)
    from .options import PlannerOptions

    PlannerOptions().updated(**options)
    total = len(cases) * len(configs) * args.repeats
    def n(count, word):
        return f"{count} {word}{'' if count == 1 else 's'}"

    print(f"bench: {n(len(cases), 'problem')} x {n(len(configs), 'configuration')} x {n(args.repeats, 'repeat')} "
          f"= {n(total, 'run')}, {n(args.workers, 'worker')}")
    progress = None if args.quiet else bench.ProgressBar(total, sys.stderr)
    rows = bench.run_benchmark(cases, configs, repeats=args.repeats, workers=args.workers,
                               time_limit=args.time_limit, options=options, progress=progress)
    errors = [r for r in rows if r["status"] == "error"]
    if errors and len(errors) == len(rows) and len({e["message"] for e in errors}) == 1:
        # every run failed the same way before planning: bad options, not a benchmark result
        raise UsageError(f"every run failed: {errors[0]['message']}")
    summary = bench.summarize(rows)
    print(bench.format_table(summary))
    if errors:
        e = errors[0]
        print(f"bench: {len(errors)} runs raised an error; first: {e['scene']} {e['optimizer']}/{e['solver']}: "
              f"{e['message']}", file=sys.stderr)
    settings = {"solvers": solvers, "optimizers": optimizers, "repeats": args.repeats, "workers": args.workers,
                "time_limit": args.time_limit, "options": options}
    if outputs["csv"] is not None:
        bench.write_csv(rows, outputs["csv"])
        print(f"wrote {outputs['csv']}")
    if outputs["json"] is not None:
        bench.write_json(rows, summary, outputs["json"], skipped=skipped, cases=cases, settings=settings)
        print(f"wrote {outputs['json']}")
    if outputs["plot"] is not None:
        from .viz import plot_bench_times

        _save_figure(plot_bench_times(rows), outputs["plot"])
        print(f"wrote {outputs['plot']}")
    return EXIT_OK if all(r["success"] for r in rows) else EXIT_INVALID


# =========================================================================== dispatch

#: subcommand -> (help, add_arguments(parser), handler(args) -> exit status).
SUBCOMMANDS = {
    "inspect": ("print a scene: robot, joints, obstacles, and whether start and goal are valid",
                _add_inspect_arguments, _cmd_inspect),
    "plan": ("plan a trajectory; exit 0 when it is valid, 1 when planning failed", _add_plan_arguments, _cmd_plan),
    "check": ("check a trajectory file against a scene (dense collision check)", _add_check_arguments, _cmd_check),
    "show": ("draw a trajectory in its scene, with joint and clearance plots (PNG)", _add_show_arguments, _cmd_show),
    "bench": ("benchmark solvers and optimizers on a set of scenes", _add_bench_arguments, _cmd_bench),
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
