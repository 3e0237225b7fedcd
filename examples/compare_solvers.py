"""Plan one scene with every installed QP solver and print a small table.

    python examples/compare_solvers.py [SCENE.yaml] [OUT.csv]
        (default scene: scenes/panda_shelf.yaml; the CSV, one row per solver, only when OUT.csv is given)

The SCP optimizer solves a sequence of sparse QPs; the solver behind them is a parameter
(`scopt.plan(problem, solver=...)`). Solvers that are not installed are listed and
skipped. The same runs at scale, with repeats, workers and a box plot: `scopt bench`.
"""

import sys
from pathlib import Path

from scopt.bench import Case, format_table, plan_configurations, run_benchmark, summarize, write_csv
from scopt.qp import SOLVER_PACKAGES

SCENES = Path(__file__).resolve().parents[1] / "scenes"


def main(scene: str = str(SCENES / "panda_shelf.yaml"), out: str | None = None) -> int:
    configs, skipped = plan_configurations(list(SOLVER_PACKAGES), ["scp"])
    for solver, why in skipped:
        print(f"{solver}: {why}")
    case = Case(Path(scene).stem, scene)
    rows = run_benchmark([case], configs, time_limit=20.0)
    print(format_table(summarize(rows)))
    if out is not None:
        write_csv(rows, out, overwrite=True)  # the file named on the command line
        print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:3]))
