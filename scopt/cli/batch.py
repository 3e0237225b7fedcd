"""`scopt batch INPUTS... --out DIR`: plan many problems into trajectory files, resumably,
over worker processes or a Ray cluster; DIR/summary.csv and DIR/summary.json say how it went."""

from __future__ import annotations

import argparse
import sys
import time

from ..errors import UsageError
from .common import add_package_path_argument, add_set_argument, export_package_path, positive_int, set_options

HELP = "plan many problems into DIR (resumable; processes or a Ray cluster)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("inputs", nargs="+", metavar="INPUT",
                        help="native scene files, folders of them, folders of MoveIt sceneNNNN/requestNNNN pairs")
    parser.add_argument("--out", required=True, metavar="DIR", help="output folder: DIR/<scenario>/<name>.json")
    parser.add_argument("--workers", type=positive_int, default=None, metavar="N",
                        help="problems planned at once (default: every CPU of this machine, or of the cluster)")
    parser.add_argument("--executor", choices=("process", "ray"), default="process",
                        help="process (this machine, default) or ray (pip install 'scopt[ray]')")
    parser.add_argument("--ray-address", metavar="ADDR", help="a Ray cluster (default RAY_ADDRESS, else local)")
    parser.add_argument("--solver", help="QP solver of scp (default clarabel)")
    parser.add_argument("--optimizer", default="scp", help="scp (default) or chomp")
    parser.add_argument("--urdf", metavar="U.urdf", help="robot URDF for every MoveIt problem")
    parser.add_argument("--srdf", metavar="S.srdf", help="robot SRDF for every MoveIt problem")
    add_package_path_argument(parser)
    add_set_argument(parser)
    parser.add_argument("--force", action="store_true", help="plan again problems whose output already exists")
    parser.add_argument("--quiet", "-q", action="store_true", help="no progress output")


class Progress:
    """A bar with rate and ETA, redrawn in place on a terminal; one line per problem otherwise."""

    def __init__(self, stream=None):
        self.stream = stream if stream is not None else sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.t0 = time.perf_counter()
        self.planned = 0
        self.failed = 0

    def __call__(self, done: int, total: int, row: dict) -> None:
        self.planned += 1
        self.failed += not row["success"]
        elapsed = time.perf_counter() - self.t0
        rate = self.planned / elapsed if elapsed > 0 else 0.0
        eta = (total - done) / rate if rate > 0 else float("inf")
        if self.tty:
            filled = int(30 * done / max(total, 1))
            text = (f"[{'#' * filled}{'.' * (30 - filled)}] {done}/{total}  {rate:.2f}/s  ETA {eta:5.0f} s  "
                    f"{self.failed} failed  {row['problem']}")
            self.stream.write("\r" + text[:130].ljust(130) + ("\n" if done == total else ""))
        else:
            verdict = "ok" if row["success"] else f"FAILED ({row['status']}: {row['reason'][:120]})"
            self.stream.write(f"[{done}/{total}] {row['problem']}: {verdict}  {row['planning_time_s'] or 0:.2f} s\n")
        self.stream.flush()


class _RayPhases:
    """Prints the Ray executor's start-up and shut-down times on stderr while a batch runs, so
    the seconds before the first result (Ray starting, its workers importing) are explained."""

    def __init__(self):
        import logging

        self.logger = logging.getLogger("scopt.batch")
        self.handler = logging.StreamHandler(sys.stderr)
        self.handler.setFormatter(logging.Formatter("batch: %(message)s"))
        self.level = self.logger.level
        self.logger.addHandler(self.handler)
        self.logger.setLevel(logging.INFO)

    def close(self) -> None:
        self.logger.removeHandler(self.handler)
        self.logger.setLevel(self.level)


def run(args) -> int:
    export_package_path(args)
    from .. import batch

    options = set_options(args)
    if args.solver:
        options["solver"] = args.solver
    from ..optimizers import optimizer_names

    if args.optimizer not in optimizer_names():
        raise UsageError(f"--optimizer {args.optimizer}: expected one of {', '.join(optimizer_names())}")
    progress = None if args.quiet else Progress()
    phases = _RayPhases() if args.executor == "ray" and not args.quiet else None
    try:
        summary = batch.run_batch(args.inputs, args.out, workers=args.workers, executor=args.executor,
                                  ray_address=args.ray_address, force=args.force, urdf=args.urdf, srdf=args.srdf,
                                  optimizer=args.optimizer, progress=progress, **options)
    except KeyboardInterrupt:
        print(f"\nbatch: interrupted; finished problems are kept in {args.out} (run again to resume)",
              file=sys.stderr)
        return 130
    finally:
        if phases is not None:
            phases.close()
    if not args.quiet:
        rate = summary["problems_per_s"]
        print(f"batch: {summary['succeeded']}/{summary['problems']} succeeded, {summary['failed']} failed "
              f"({summary['bad_input']} bad inputs), {summary['resumed']} resumed; {summary['planned']} planned in "
              f"{summary['wall_time_s']:.1f} s" + (f" ({rate:.2f} problems/s)" if rate else "")
              + f"; summary in {args.out}/summary.csv")
    return batch.exit_status(summary)
