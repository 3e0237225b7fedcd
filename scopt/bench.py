"""Benchmark runner: plan a set of scenes with several solvers / optimizers and summarize.

    from scopt.bench import find_cases, plan_configurations, run_benchmark, summarize, format_table

    cases = find_cases(["scenes/panda_shelf.yaml", "scenes/"], moveit_dirs=["path/to/mbm-dev"])
    configs, skipped = plan_configurations(["osqp", "clarabel"], ["scp", "chomp"])
    rows = run_benchmark(cases, configs, repeats=3, workers=1, time_limit=10.0)
    print(format_table(summarize(rows)))

`scopt bench` is the command-line face of this module. Each run is one `scopt.plan` call; its
row (`ROW_FIELDS`) records the scene, the configuration, the outcome and the metrics. The
planner is deterministic for a given seed, so repeats re-run the same problem: they measure
the spread of the planning time, not of the outcome (vary `seed` with `options` for that).
With several workers the runs share the machine's cores, and times include that contention.
"""

from __future__ import annotations

import csv
import io
import json
import math
import re
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from .errors import PlanningError, SceneError
from .files import write_text

#: CSV columns, one row per run
ROW_FIELDS = ("scene", "optimizer", "solver", "repeat", "success", "status", "planning_time_s", "qp_solve_s",
              "iterations", "qp_solves", "smoothness_cost", "min_distance_m", "initialization")

#: the solver column of optimizers that use no QP solver
NO_SOLVER = "-"

_MOVEIT_SCENE = re.compile(r"^scene(\d+)\.ya?ml$")


@dataclass(frozen=True)
class Case:
    """One planning problem of a benchmark: a native scene file, or a MoveIt scene + request pair."""

    name: str
    scene: str
    request: str | None = None
    urdf: str | None = None
    srdf: str | None = None

    def load(self):
        from .scenes import load_scene

        return load_scene(self.scene, self.request, urdf=self.urdf, srdf=self.srdf)


# =========================================================================== inputs


def find_cases(paths=(), moveit_dirs=(), urdf=None, srdf=None) -> list:
    """Cases from native scene files, folders of them (every *.yaml directly inside), and
    MoveIt folders (every sceneNNNN.yaml with a requestNNNN.yaml beside it, at any depth).

    Raises SceneError for a path that does not exist or a folder without scenes.
    """
    cases = []
    for p in map(Path, paths):
        if p.is_dir():
            files = sorted(f for f in p.glob("*.yaml") if f.is_file() and not _MOVEIT_SCENE.match(f.name)
                           and not f.name.startswith("request"))
            if not files:
                hint = (" (it holds MoveIt sceneNNNN/requestNNNN pairs: give it with --moveit)"
                        if any(_MOVEIT_SCENE.match(f.name) for f in p.glob("scene*.y*ml")) else "")
                raise SceneError("folder holds no scene files (*.yaml)" + hint, path=str(p))
            cases += [Case(f.stem, str(f), None, urdf, srdf) for f in files]
        elif p.is_file():
            cases.append(Case(p.stem, str(p), None, urdf, srdf))
        else:
            raise SceneError("scene file or folder not found", path=str(p))
    for d in map(Path, moveit_dirs):
        if not d.is_dir():
            raise SceneError("MoveIt folder not found", path=str(d))
        found = []
        for scene in sorted(d.rglob("scene*.y*ml")):
            m = _MOVEIT_SCENE.match(scene.name)
            if not m:
                continue
            request = next((r for r in (scene.with_name(f"request{m.group(1)}{ext}") for ext in (".yaml", ".yml"))
                            if r.is_file()), None)
            if request is None:
                continue
            rel = scene.parent.relative_to(d)
            folder = scene.parent.name if str(rel) == "." else rel.as_posix()
            found.append(Case(f"{folder}/{scene.stem}", str(scene), str(request), urdf, srdf))
        if not found:
            raise SceneError("no sceneNNNN.yaml / requestNNNN.yaml pairs below this folder", path=str(d))
        cases += found
    names = {}
    for i, c in enumerate(cases):  # keep names unique (two folders may hold files of the same name)
        if c.name in names:
            cases[i] = Case(str(Path(c.scene).with_suffix("")), c.scene, c.request, c.urdf, c.srdf)
        names[cases[i].name] = i
    return cases


def plan_configurations(solvers, optimizers) -> tuple:
    """([(optimizer, solver), ...] to run, [(solver, reason), ...] skipped because not installed).

    Optimizers that use no QP solver (CHOMP) run once per case with solver `NO_SOLVER`. An
    unknown solver or optimizer name raises PlanningError (a typo should not pass as "not
    installed").
    """
    from .optimizers import get_optimizer, optimizer_names
    from .qp import SOLVER_PACKAGES, available_solvers

    optimizers = list(dict.fromkeys(optimizers))
    solvers = list(dict.fromkeys(solvers))
    for o in optimizers:
        if o not in optimizer_names():
            raise PlanningError(f"unknown optimizer {o!r}; choose from {', '.join(optimizer_names())}")
    for s in solvers:
        if s not in SOLVER_PACKAGES:
            raise PlanningError(f"unknown QP solver {s!r}; choose from {', '.join(SOLVER_PACKAGES)}")
    installed = set(available_solvers())
    skipped = []
    if any(get_optimizer(o).uses_qp_solver for o in optimizers):
        skipped = [(s, f"not installed (pip install {SOLVER_PACKAGES[s]})") for s in solvers if s not in installed]
    configs = []
    for o in optimizers:
        if get_optimizer(o).uses_qp_solver:
            configs += [(o, s) for s in solvers if s in installed]
        else:
            configs.append((o, NO_SOLVER))
    return configs, skipped


# =========================================================================== running

_PROBLEMS: dict = {}  # per process: Case -> Problem


def _problem(case: Case):
    if case not in _PROBLEMS:
        if len(_PROBLEMS) > 64:
            _PROBLEMS.clear()
        _PROBLEMS[case] = case.load()
    return _PROBLEMS[case]


def run_case(case: Case, optimizer: str, solver: str, repeat: int = 0, time_limit=None, options=None) -> dict:
    """Plan `case` once in this process; the row of `ROW_FIELDS` (plus message and timings).
    Never raises on a planning failure: an unexpected exception becomes a row with status "error"."""
    from .batch import _plan

    job = _job(case, optimizer, solver, repeat, time_limit, options)
    t0 = time.perf_counter()
    try:
        problem = _problem(case)
    except Exception as exc:  # noqa: BLE001 - a bad scene must not end a long benchmark
        from .batch import Failure, _one_line

        return _row(case, optimizer, solver, repeat, Failure(job.name, "bad_input", _one_line(exc),
                                                             time.perf_counter() - t0))
    return _row(case, optimizer, solver, repeat, _plan(problem, job.name, optimizer, dict(job.options), t0))


def _job(case: Case, optimizer, solver, repeat, time_limit, options):
    """The batch Job of one benchmark run (a unique name per case, configuration and repeat)."""
    from .batch import Job

    opts = dict(options or {})
    if time_limit is not None:
        opts["time_limit"] = float(time_limit)
    if solver != NO_SOLVER:
        opts["solver"] = solver
    opts["verbose"] = False
    job = Job(f"{case.name}|{optimizer}|{solver}|{repeat}", "", case.scene, case.request, case.urdf, case.srdf)
    return job.with_settings(optimizer, opts)


def _row(case: Case, optimizer, solver, repeat, outcome) -> dict:
    """The row of `ROW_FIELDS` (plus message and timings) of a Result, or of a Failure (status "error")."""
    from .batch import Failure

    row = {"scene": case.name, "optimizer": optimizer, "solver": solver, "repeat": int(repeat)}
    if isinstance(outcome, Failure):
        row.update(success=False, status="error", planning_time_s=outcome.planning_time_s, qp_solve_s=0.0,
                   iterations=0, qp_solves=0, smoothness_cost=None, min_distance_m=None, initialization=None,
                   message=outcome.reason, timings={})
        return row
    m = outcome.metrics
    timings = m.get("timings") or {}
    row.update(
        success=bool(outcome.success), status=outcome.status, planning_time_s=float(m.get("planning_time_s", 0.0)),
        qp_solve_s=float(timings.get("qp_solve_s", 0.0)), iterations=int(m.get("iterations", 0) or 0),
        qp_solves=int(m.get("qp_solves", 0) or 0), smoothness_cost=_num(m.get("smoothness_cost")),
        min_distance_m=_num(m.get("min_distance_m")), initialization=m.get("initialization"),
        message=outcome.message, timings={k: float(v) for k, v in timings.items()},
    )
    return row


def _num(v):
    return None if v is None or not np.isfinite(v) else float(v)


def run_benchmark(cases, configs, repeats: int = 1, workers: int = 1, time_limit=None, options=None,
                  progress=None) -> list:
    """Every case x configuration x repeat; rows in that order (whatever order they finished in).

    The runs go through `scopt.batch.plan_many` (the one execution layer of scopt batch and
    bench): workers > 1 runs that many processes. progress(done, total, row) is called after
    each run.
    """
    from .batch import plan_many

    if repeats < 1:
        raise PlanningError(f"repeats must be at least 1, got {repeats}")
    if workers < 1:
        raise PlanningError(f"workers must be at least 1, got {workers}")
    tasks = [(case, opt, solver, r) for case in cases for (opt, solver) in configs for r in range(repeats)]
    if workers == 1 or len(tasks) <= 1:
        rows = []
        for i, task in enumerate(tasks):
            rows.append(run_case(*task, time_limit=time_limit, options=options))
            if progress is not None:
                progress(i + 1, len(tasks), rows[-1])
        return rows
    jobs = [_job(*task, time_limit, options) for task in tasks]
    index = {job.name: i for i, job in enumerate(jobs)}
    rows = [None] * len(tasks)
    for done, (name, outcome) in enumerate(plan_many(jobs, workers=min(workers, len(jobs))), start=1):
        i = index[name]
        rows[i] = _row(*tasks[i], outcome)
        if progress is not None:
            progress(done, len(tasks), rows[i])
    return rows


# =========================================================================== summaries


def _median(values):
    values = [v for v in values if v is not None]
    return float(np.median(values)) if values else float("nan")


def summarize(rows) -> list:
    """One summary per (optimizer, solver), in the order first seen.

    runs, success (count), success_rate, median_time_s, p95_time_s, qp_share (QP solve time /
    planning time, summed over runs), median_iterations, median_cost (smoothness cost of the
    successful runs), min_clearance_m (over the successful runs), errors (runs that raised).
    """
    groups: dict = {}
    for row in rows:
        groups.setdefault((row["optimizer"], row["solver"]), []).append(row)
    out = []
    for (opt, solver), rs in groups.items():
        t = np.array([r["planning_time_s"] for r in rs], float)
        qp = np.array([r["qp_solve_s"] for r in rs], float)
        ok = [r for r in rs if r["success"]]
        clearance = [r["min_distance_m"] for r in ok if r["min_distance_m"] is not None]
        out.append({
            "optimizer": opt, "solver": solver, "runs": len(rs), "success": len(ok),
            "success_rate": len(ok) / len(rs), "median_time_s": float(np.median(t)),
            "p95_time_s": float(np.percentile(t, 95)), "qp_share": float(qp.sum() / max(t.sum(), 1e-12)),
            "median_iterations": _median([r["iterations"] for r in rs]),
            "median_cost": _median([r["smoothness_cost"] for r in ok]),
            "min_clearance_m": float(min(clearance)) if clearance else float("nan"),
            "errors": sum(r["status"] == "error" for r in rs),
        })
    return out


def format_table(summary) -> str:
    """The summary as a text table, one row per (optimizer, solver)."""
    head = ("optimizer", "solver", "runs", "success", "median s", "p95 s", "QP share", "med iters",
            "med cost", "min clear mm")
    lines = []
    for s in summary:
        lines.append((s["optimizer"], s["solver"], str(s["runs"]),
                      f"{s['success']}/{s['runs']} ({100 * s['success_rate']:.0f}%)",
                      f"{s['median_time_s']:.3f}", f"{s['p95_time_s']:.3f}", f"{100 * s['qp_share']:.0f}%",
                      _fmt_num(s["median_iterations"], "{:.0f}"), _fmt_num(s["median_cost"], "{:.4g}"),
                      _fmt_num(1000 * s["min_clearance_m"], "{:.1f}")))
    widths = [max(len(h), *(len(r[i]) for r in lines)) if lines else len(h) for i, h in enumerate(head)]
    left = {0, 1}

    def fmt(cells):
        return "  ".join(c.ljust(w) if i in left else c.rjust(w) for i, (c, w) in enumerate(zip(cells, widths)))

    return "\n".join([fmt(head), fmt(["-" * w for w in widths]), *map(fmt, lines)])


def _fmt_num(v, pattern):
    return "-" if v is None or not np.isfinite(v) else pattern.format(v)


# =========================================================================== outputs


def write_csv(rows, path, *, overwrite: bool = False) -> None:
    """One line per run, columns `ROW_FIELDS` (empty cells for missing values).

    Written atomically (`scopt.files`); an existing file is replaced only with `overwrite`.
    """
    out = io.StringIO(newline="")
    w = csv.DictWriter(out, fieldnames=list(ROW_FIELDS), extrasaction="ignore")
    w.writeheader()
    for row in rows:
        w.writerow({k: ("" if row.get(k) is None else row.get(k)) for k in ROW_FIELDS})
    write_text(path, out.getvalue(), overwrite=overwrite)


def write_json(rows, summary, path, skipped=(), cases=(), settings=None, *, overwrite: bool = False) -> None:
    """{"settings", "cases", "skipped", "summary", "runs"}: everything of the benchmark.

    Written atomically (`scopt.files`); an existing file is replaced only with `overwrite`.
    """
    data = {
        "settings": settings or {},
        "cases": [asdict(c) for c in cases],
        "skipped": [{"solver": s, "reason": why} for s, why in skipped],
        "summary": [_plain(s) for s in summary],
        "runs": [_plain(r) for r in rows],
    }
    write_text(path, json.dumps(data, indent=2) + "\n", overwrite=overwrite)


def _plain(d):
    out = {}
    for k, v in d.items():
        if isinstance(v, float) and not math.isfinite(v):
            v = None
        elif isinstance(v, dict):
            v = _plain(v)
        out[k] = v
    return out


class ProgressBar:
    """A one-line text progress bar on a stream (stderr): redrawn in place on a terminal,
    and printed at every tenth of the way otherwise (so logs stay short)."""

    def __init__(self, total: int, stream=None, width: int = 30):
        self.total = max(1, int(total))
        self.stream = stream if stream is not None else sys.stderr
        self.width = width
        self.t0 = time.perf_counter()
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._last_decile = -1
        self.failed = 0

    def __call__(self, done: int, total: int, row: dict | None = None) -> None:
        if row is not None and not row.get("success"):
            self.failed += 1
        frac = done / self.total
        decile = int(10 * frac)
        if not self.tty and decile == self._last_decile and done != self.total:
            return
        self._last_decile = decile
        filled = int(round(self.width * frac))
        bar = "#" * filled + "." * (self.width - filled)
        label = "" if row is None else f"  {row['scene']} {row['optimizer']}/{row['solver']}"
        text = (f"[{bar}] {done}/{self.total}  {time.perf_counter() - self.t0:6.1f} s  "
                f"{self.failed} failed{label}")
        if self.tty:
            self.stream.write("\r" + text[:120].ljust(120))
            if done == self.total:
                self.stream.write("\n")
        else:
            self.stream.write(text + "\n")
        self.stream.flush()
