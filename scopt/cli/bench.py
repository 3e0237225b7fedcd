"""`scopt bench SCENES... --solvers osqp,clarabel`: success, times, QP share and clearance per
optimizer and solver; CSV, JSON and a box plot."""

from __future__ import annotations

import argparse
import sys

from ..errors import UsageError
from .common import (EXIT_INVALID, EXIT_OK, add_package_path_argument, add_set_argument, bounded_int, check_output,
                     distinct_outputs, export_package_path, input_files, positive_float, set_options, write_picture)

HELP = "benchmark solvers and optimizers on a set of scenes"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenes", nargs="*", metavar="SCENE", help="scene files or folders of them")
    parser.add_argument("--moveit", action="append", default=[], metavar="DIR",
                        help="every sceneNNNN.yaml + requestNNNN.yaml pair below DIR (repeatable)")
    parser.add_argument("--urdf", metavar="U.urdf", help="robot URDF for every scene")
    parser.add_argument("--srdf", metavar="S.srdf", help="robot SRDF for every scene")
    add_package_path_argument(parser)
    parser.add_argument("--solvers", default="clarabel", metavar="A,B",
                        help="QP solvers of scp, comma-separated (default clarabel)")
    parser.add_argument("--optimizers", default="scp", metavar="A,B",
                        help="scp and/or chomp, comma-separated (default scp)")
    parser.add_argument("--repeats", type=bounded_int(1000), default=1, metavar="K",
                        help="runs of each problem (default 1)")
    parser.add_argument("--workers", type=bounded_int(256), default=1, metavar="W",
                        help="processes (default 1, at most 256)")
    parser.add_argument("--time-limit", type=positive_float, metavar="S", help="wall-time budget per plan, s")
    add_set_argument(parser)
    o = parser.add_argument_group("output")
    o.add_argument("--csv", metavar="OUT.csv", help="one row per run")
    o.add_argument("--json", metavar="OUT.json", help="settings, summary and every run")
    o.add_argument("--plot", metavar="OUT.png", help="box plot of planning time per optimizer/solver")
    o.add_argument("--force", action="store_true", help="overwrite existing output files")
    o.add_argument("--quiet", "-q", action="store_true", help="no progress bar")


def _split(text: str) -> list:
    return [t.strip() for t in text.split(",") if t.strip()]


def _count(count, word):
    return f"{count} {word}{'' if count == 1 else 's'}"


def run(args) -> int:
    export_package_path(args)
    from .. import bench
    from ..options import PlannerOptions

    inputs = input_files(args)
    outputs = {option: check_output(getattr(args, option), args.force, f"--{option}", inputs)
               for option in ("csv", "json", "plot")}
    distinct_outputs(outputs.values(), "--csv, --json and --plot must name different files")
    if outputs["plot"] is not None:
        from ..viz import require_matplotlib

        require_matplotlib()
    if not args.scenes and not args.moveit:
        raise UsageError("no scenes given; expected SCENE files, folders of them, or --moveit DIR")
    solvers, optimizers = _split(args.solvers), _split(args.optimizers)
    if not optimizers:
        raise UsageError("--optimizers: give at least one of scp, chomp")
    if "scp" in optimizers and not solvers:
        raise UsageError("--solvers: give at least one QP solver")
    options = set_options(args)
    cases = bench.find_cases(args.scenes, args.moveit, urdf=args.urdf, srdf=args.srdf)
    configs, skipped = bench.plan_configurations(solvers, optimizers)
    for solver, why in skipped:
        print(f"{solver}: {why}")
    if not configs:
        raise UsageError(f"nothing to run: none of the requested solvers ({', '.join(solvers)}) is installed; "
                         "pip install 'scopt[solvers]' installs them all")
    for case in cases:  # bad input fails now, with its one-line error, not inside a worker
        bench._problem(case)
    PlannerOptions().updated(**options)
    total = len(cases) * len(configs) * args.repeats
    print(f"bench: {_count(len(cases), 'problem')} x {_count(len(configs), 'configuration')} x "
          f"{_count(args.repeats, 'repeat')} = {_count(total, 'run')}, {_count(args.workers, 'worker')}")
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
        bench.write_csv(rows, outputs["csv"], overwrite=args.force)
        print(f"wrote {outputs['csv']}")
    if outputs["json"] is not None:
        bench.write_json(rows, summary, outputs["json"], skipped=skipped, cases=cases, settings=settings,
                         overwrite=args.force)
        print(f"wrote {outputs['json']}")
    if outputs["plot"] is not None:
        from ..viz import plot_bench_times

        write_picture(plot_bench_times(rows), outputs["plot"], args.force, "--plot", inputs)
        print(f"wrote {outputs['plot']}")
    return EXIT_OK if all(r["success"] for r in rows) else EXIT_INVALID
