"""Command line: `scopt <command> ...` (also `python -m scopt`).

    scopt inspect scenes/panda_shelf.yaml
    scopt inspect --moveit-scene scene0001.yaml --moveit-request request0001.yaml [--urdf U --srdf S]
    scopt plan scenes/panda_shelf.yaml --out traj.json [--plot traj.png]
    scopt plan scenes/panda_shelf.yaml --retime --velocity-scaling 0.5 --out timed.yaml
    scopt retime scenes/panda_shelf.yaml traj.json --out timed.csv
    scopt check scenes/panda_shelf.yaml traj.json
    scopt show scenes/panda_shelf.yaml traj.json --out traj.png      # or --out plan.html (3D, interactive)
    scopt bench scenes/ --solvers osqp,clarabel --csv runs.csv
    scopt batch scenes/ mbm-dev/ --out runs/ --workers 2 [--executor ray --ray-address auto]
    scopt acm robot.urdf [--srdf robot.srdf] [--samples 2000 --seed 0] --out robot_acm.srdf

Exit status: 0 success (`inspect`: start and goal are valid; `plan`: a valid trajectory;
`check`: the trajectory is valid; `bench`: every run succeeded), 1 the command ran but the
answer is negative, 2 bad input (the error is one line on stderr).

One module per subcommand (`inspect`, `plan`, `retime`, `check`, `show`, `bench`, `batch`, `acm`), each with `HELP`,
`add_arguments(parser)` and `run(args) -> int`; `common` holds what they share. Adding a
subcommand: write its module and register it in `SUBCOMMANDS`. The CLI only parses arguments
and prints; the work is done by the library.
"""

from __future__ import annotations

import sys

from ..errors import ScoptError, UsageError
from . import acm, batch, bench, check, inspect, plan, retime, show
from .common import EXIT_BAD_INPUT, EXIT_INVALID, EXIT_OK, Parser, one_line

__all__ = ["EXIT_BAD_INPUT", "EXIT_INVALID", "EXIT_OK", "SUBCOMMANDS", "build_parser", "main"]

#: subcommand -> (help, add_arguments(parser), handler(args) -> exit status).
SUBCOMMANDS = {module.__name__.rsplit(".", 1)[1]: (module.HELP, module.add_arguments, module.run)
               for module in (inspect, plan, retime, check, show, bench, batch, acm)}


def build_parser() -> Parser:
    from .. import __version__

    parser = Parser(prog="scopt", description="Smooth, collision-free robot arm trajectories "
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
        print(f"scopt: error: {one_line(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if args.command is None:
        parser.print_help(sys.stderr)
        return EXIT_BAD_INPUT
    handler = SUBCOMMANDS[args.command][2]
    try:
        return int(handler(args))
    except ScoptError as exc:  # UsageError included
        print(f"scopt: error: {one_line(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except BrokenPipeError:  # e.g. `scopt inspect ... | head`
        return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
