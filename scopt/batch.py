"""Planning many problems: one execution layer over worker processes or a Ray cluster.

    for name, outcome in scopt.plan_many(["scenes/", "mbm-dev/"], workers=2):
        print(name, outcome.success)

`plan_many` takes problems (`Problem` objects, or paths: native scene files, folders of them,
folders of MoveIt `sceneNNNN.yaml`/`requestNNNN.yaml` pairs at any depth) and yields
`(name, Result)` as each finishes, or `(name, Failure)` when a problem could not be planned
at all: its input is malformed, it raised, its worker crashed, or it ran past its hard
time limit. One failure never stops the others. Planning is deterministic (seeded, with a
work budget), so the results are the same whatever the number of workers or the executor.

Executors:
- "process" (default): `workers` processes of this machine. Each worker runs one problem at
  a time; a worker that dies (a segfault in a native library) is replaced and only its
  problem is marked failed. Problem objects reach the workers by fork (Linux), paths as paths.
- "ray": a Ray cluster (`pip install 'scopt[ray]'`): an existing one at `ray_address` (or
  `RAY_ADDRESS`, "auto" for the local node's cluster), else a new local instance with
  `workers` CPUs. Problems are shipped as file paths, not pickled `Problem`s: a `Problem` holds FCL
  objects, which do not pickle, and a path is a few bytes, so every node must see the input
  files at the same path (a shared filesystem, as Ray expects for data). Each problem is one
  Ray task (a `Job` of paths and options out, a `Result` of about 9 kB back); Ray reuses its
  worker processes, and each keeps its robot models (the URDF cache of `scopt.urdf`), so a
  robot is loaded once per worker, not once per problem.

Where a Ray batch's time goes (measured on a 2-core machine shared with other jobs, with
`benchmarks/batch_cpu.py`, which counts CPU seconds per process from /proc, and
`benchmarks/batch.py`; the phases are logged on the "scopt.batch" logger). A problem costs the
same CPU in a Ray worker as in a forked process worker (planning-thread CPU 0-8 % more over
the 70 mbm-dev problems, the same within noise one problem at a time); the worker's other
threads add 0.6 s and Ray's daemons (raylet, GCS, log monitor, autoscaler monitor) 3 CPU s
per 70 problems (80 s). Per batch: each worker's start (a new Python importing Ray, then
scopt and its dependencies at its first task: 3.3-4.0 CPU s for the two workers, which
forked process workers do not pay), and, when the batch starts Ray itself, Ray's own start-up:
9-10 CPU s (its GCS and raylet, and six Python processes of about 1.3-1.9 CPU s each: the
dashboard head, which `include_dashboard=False` does not remove, the dashboard and runtime-env
agents, the log monitor, the autoscaler monitor, the prestarted workers), 11-17 s of wall time
before `ray.init` returns on this machine under load, and 1.5 s to shut down. So a
self-started Ray instance pays off only for long batches; for repeated batches start a
cluster once (`ray start --head`) and pass its address. Ray runs its workers at nice 15 (its
`worker_niceness`); the instance started here runs them at 0, as process workers are
(`RAY_SYSTEM_CONFIG`), and `RAY_worker_niceness=0 ray start ...` does the same for a cluster.
"""

from __future__ import annotations

import logging
import os
import re
import time
from dataclasses import dataclass, field
from pathlib import Path

from .errors import ScoptError, SceneError

#: executors `plan_many` knows
EXECUTORS = ("process", "ray")

_MOVEIT_SCENE = re.compile(r"^scene(\d+)\.ya?ml$")

#: a problem still running this long past its own wall-time limit is stopped (s)
HARD_LIMIT_GRACE = 30.0

#: Ray tasks kept in flight per CPU of the cluster (the running one and the next, queued at the
#: driver, so no CPU waits for the driver's next submission between problems)
RAY_TASKS_PER_CPU = 2

#: Ray settings of the local instance `plan_many` starts (`ray.init(_system_config=...)`; the same
#: names as environment variables `RAY_<name>` for `ray start`). Ray runs its workers at nice 15
#: by default (`worker_niceness`), below its own daemons and the driver; the workers do all of a
#: batch's work, so here they run at the priority of process workers (0). On a 2-core machine
#: shared with other jobs the workers' wall time per CPU second went from 3.8-4.5 to 2.2-2.4 on
#: 21 problems, and from 2.37-2.45 to 2.15-2.36 on 70 (it depends on the other jobs).
RAY_SYSTEM_CONFIG = {"worker_niceness": 0}

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class Job:
    """One problem to plan: a native scene, or a MoveIt scene + request pair, with its options.

    name: unique label (`scenario/stem` for MoveIt pairs); scenario: the output subfolder
    ("" for none); options: planner options as sorted (name, value) pairs.
    """

    name: str
    scenario: str
    scene: str
    request: str | None = None
    urdf: str | None = None
    srdf: str | None = None
    optimizer: str = "scp"
    options: tuple = ()

    def load(self):
        """The `Problem` (robots are cached per process by `scopt.urdf`)."""
        from .scenes import load_scene

        return load_scene(self.scene, self.request, urdf=self.urdf, srdf=self.srdf)

    def with_settings(self, optimizer: str, options: dict, name: str | None = None) -> "Job":
        return Job(name or self.name, self.scenario, self.scene, self.request, self.urdf, self.srdf, optimizer,
                   tuple(sorted(options.items())))


@dataclass
class Failure:
    """A problem that produced no Result: kind is "bad_input", "error", "crash" or "timeout"."""

    name: str
    kind: str
    reason: str
    planning_time_s: float = 0.0
    success: bool = field(default=False, init=False)


# =========================================================================== inputs


def find_jobs(inputs, urdf=None, srdf=None) -> list:
    """Jobs for native scene files, folders of them and folders holding MoveIt pairs (at any depth).

    A folder contributes its native scenes (*.yaml that are not sceneNNNN/requestNNNN) and
    every sceneNNNN.yaml with a requestNNNN.yaml beside it below it; the scenario of a MoveIt
    pair is its folder relative to the given one (MotionBenchMaker's scenario folders). Raises
    SceneError for a path that does not exist or a folder with no problems.
    """
    jobs = []
    for path in map(Path, inputs):
        if path.is_file():
            jobs.append(Job(path.stem, "", str(path), None, urdf, srdf))
        elif path.is_dir():
            found = [Job(f.stem, "", str(f), None, urdf, srdf) for f in sorted(path.glob("*.yaml"))
                     if f.is_file() and not _MOVEIT_SCENE.match(f.name) and not f.name.startswith("request")]
            for scene in sorted(path.rglob("scene*.y*ml")):
                m = _MOVEIT_SCENE.match(scene.name)
                if not m:
                    continue
                request = next((r for r in (scene.with_name(f"request{m.group(1)}{e}") for e in (".yaml", ".yml"))
                                if r.is_file()), None)
                if request is None:
                    continue
                rel = scene.parent.relative_to(path).as_posix()
                scenario = "" if rel == "." else rel
                name = f"{scenario}/{scene.stem}" if scenario else scene.stem
                found.append(Job(name, scenario, str(scene), str(request), urdf, srdf))
            if not found:
                raise SceneError("folder holds no scenes (*.yaml) and no sceneNNNN/requestNNNN pairs", path=str(path))
            jobs += found
        else:
            raise SceneError("scene file or folder not found", path=str(path))
    seen: dict = {}
    for i, job in enumerate(jobs):  # unique names: two folders may hold files of the same name
        if job.name in seen:
            stem = str(Path(job.scene).with_suffix(""))
            jobs[i] = Job(stem, job.scenario, job.scene, job.request, job.urdf, job.srdf)
        seen[jobs[i].name] = i
    return jobs


# =========================================================================== one job


def run_job(job) -> object:
    """Plan one job (a `Job`) in this process: its Result, or a Failure (never raises)."""
    t0 = time.perf_counter()
    try:
        problem = job.load()
    except ScoptError as exc:
        return Failure(job.name, "bad_input", _one_line(exc), time.perf_counter() - t0)
    except Exception as exc:  # noqa: BLE001 - a broken file must not end a batch
        return Failure(job.name, "bad_input", f"{type(exc).__name__}: {_one_line(exc)}", time.perf_counter() - t0)
    return _plan(problem, job.name, job.optimizer, dict(job.options), t0)


def _plan(problem, name, optimizer, options, t0=None):
    import scopt

    t0 = time.perf_counter() if t0 is None else t0
    try:
        return scopt.plan(problem, optimizer=optimizer, **options)
    except ScoptError as exc:
        return Failure(name, "bad_input", _one_line(exc), time.perf_counter() - t0)
    except Exception as exc:  # noqa: BLE001
        return Failure(name, "error", f"{type(exc).__name__}: {_one_line(exc)}", time.perf_counter() - t0)


def _one_line(exc) -> str:
    return " ".join(str(exc).split())


# =========================================================================== plan_many


def plan_many(problems_or_paths, workers: int | None = None, executor: str = "process", ray_address=None,
              optimizer: str = "scp", runner=None, **options):
    """Plan every problem; yield (name, Result or Failure) as each finishes.

    problems_or_paths: `Problem` objects, paths (see `find_jobs`), or `Job`s (each with its own
    optimizer and options, which the arguments here do not change); workers: how
    many run at once (default: the CPUs of this machine); executor: "process" or "ray";
    ray_address: a Ray cluster's address (default `RAY_ADDRESS`, else a local instance);
    optimizer, options: as for `scopt.plan`, for every problem. runner: a module-level
    function job -> Result|Failure run in the workers instead of `run_job` (for tests and
    custom pipelines). Bad options raise here, before anything runs.
    """
    from .optimizers import get_optimizer
    from .options import resolve_options

    if executor not in EXECUTORS:
        from .errors import OptionError

        raise OptionError("executor", executor, "one of " + ", ".join(EXECUTORS))
    get_optimizer(optimizer)
    resolve_options({}, options)  # every option checked once, up front
    items = list(problems_or_paths) if not isinstance(problems_or_paths, (str, Path)) else [problems_or_paths]
    jobs, objects = [], []
    paths = [p for p in items if isinstance(p, (str, Path))]
    for item in items:
        if isinstance(item, Job):
            jobs.append(item)  # a Job carries its own optimizer and options
        elif not isinstance(item, (str, Path)):
            objects.append(item)
    jobs += [j.with_settings(optimizer, options) for j in find_jobs(paths)] if paths else []
    if objects:
        names = [getattr(p, "name", "") or f"problem{i:04d}" for i, p in enumerate(objects)]
        jobs += [_ObjectJob(i, names[i], optimizer, tuple(sorted(options.items()))) for i in range(len(objects))]
    workers = max(1, int(workers or os.cpu_count() or 1))
    if executor == "ray":
        if objects:
            raise ScoptError("the Ray executor takes problems as scene paths (a Problem holds FCL objects, which "
                             "do not pickle); pass the scene files or folders")
        yield from _ray_map(jobs, workers, ray_address, runner or run_job)
    else:
        yield from _process_map(jobs, objects, workers, runner or run_job)


@dataclass(frozen=True)
class _ObjectJob:
    """A Problem object given in code, planned in a forked worker by its index."""

    index: int
    name: str
    optimizer: str
    options: tuple
    scenario: str = ""


_OBJECTS: list = []  # the Problem objects of the current plan_many call, inherited by forked workers


def _run_object(job: _ObjectJob):
    return _plan(_OBJECTS[job.index], job.name, job.optimizer, dict(job.options))


def _hard_limit(job) -> float:
    """Seconds after which a job's worker is stopped: its planner's own safety limit plus a grace."""
    from .options import option_default

    limit = dict(job.options).get("time_limit") or option_default("time_limit")
    return float(limit) + HARD_LIMIT_GRACE


# --------------------------------------------------------------------------- processes


def _worker_loop(conn, runner, parent: int):
    """A worker process: receive jobs, send back (index, outcome) until told to stop (None) or
    the parent process is gone (a killed batch must not leave its workers behind: a forked
    worker holds copies of the pipes, so it would never see end-of-file)."""
    import warnings

    warnings.simplefilter("ignore")
    while True:
        try:
            while not conn.poll(1.0):
                if os.getppid() != parent:
                    return
            message = conn.recv()
        except (EOFError, OSError, KeyboardInterrupt):
            return
        if message is None:
            return
        index, job = message
        try:
            outcome = _run_object(job) if isinstance(job, _ObjectJob) else runner(job)
        except BaseException as exc:  # noqa: BLE001 - report, never die silently
            outcome = Failure(job.name, "error", f"{type(exc).__name__}: {_one_line(exc)}")
        try:
            conn.send((index, outcome))
        except (BrokenPipeError, OSError):  # the parent is gone
            return


class _Worker:
    def __init__(self, context, runner):
        self.conn, child = context.Pipe()
        self.process = context.Process(target=_worker_loop, args=(child, runner, os.getpid()), daemon=True)
        self.process.start()
        child.close()
        self.job = None  # (index, job, started)

    def stop(self, kill: bool = False):
        if kill and self.process.is_alive():
            self.process.kill()
        else:
            try:
                self.conn.send(None)
            except (BrokenPipeError, OSError):
                pass
        self.process.join(timeout=5)
        if self.process.is_alive():
            self.process.kill()
            self.process.join()
        self.conn.close()


def _process_map(jobs, objects, workers, runner):
    import multiprocessing
    from multiprocessing.connection import wait

    global _OBJECTS
    if objects and "fork" not in multiprocessing.get_all_start_methods():
        raise ScoptError("Problem objects need the fork start method (Linux); pass scene paths instead")
    _OBJECTS = list(objects)
    context = multiprocessing.get_context("fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn")
    pending = list(enumerate(jobs))[::-1]
    pool = [_Worker(context, runner) for _ in range(min(workers, len(jobs)))]
    try:
        while pending or any(w.job for w in pool):
            for w in pool:
                if w.job is None and pending:
                    index, job = pending.pop()
                    w.job = (index, job, time.perf_counter())
                    w.conn.send((index, job))
            busy = [w for w in pool if w.job]
            ready = wait([w.conn for w in busy] + [w.process.sentinel for w in busy], timeout=1.0)
            now = time.perf_counter()
            for i, w in enumerate(pool):
                if w.job is None:
                    continue
                index, job, started = w.job
                outcome = None
                if w.conn in ready:
                    try:
                        _, outcome = w.conn.recv()
                    except (EOFError, OSError):
                        outcome = None
                if outcome is None and (w.process.sentinel in ready or not w.process.is_alive()):
                    w.process.join(timeout=2.0)
                    code = w.process.exitcode
                    outcome = Failure(job.name, "crash", f"the worker process died (exit code {code}) while "
                                      "planning this problem", now - started)
                if outcome is None and now - started > _hard_limit(job):
                    outcome = Failure(job.name, "timeout", f"still running {now - started:.0f} s after it started, "
                                      f"past its wall-time limit plus {HARD_LIMIT_GRACE:g} s; stopped", now - started)
                if outcome is None:
                    continue
                if isinstance(outcome, Failure) and outcome.kind in ("crash", "timeout"):
                    w.stop(kill=True)
                    pool[i] = _Worker(context, runner)
                else:
                    w.job = None
                yield job.name, outcome
    finally:
        for w in pool:
            w.stop(kill=w.job is not None)
        _OBJECTS = []


# --------------------------------------------------------------------------- ray


def _ray_map(jobs, workers, address, runner):
    try:
        import ray
    except ImportError:
        from .errors import SolverNotFound

        raise SolverNotFound("the Ray executor needs Ray: pip install 'scopt[ray]'") from None
    address = address or os.environ.get("RAY_ADDRESS")
    started_here = not ray.is_initialized()
    t0 = time.perf_counter()
    if started_here:
        kwargs = dict(include_dashboard=False, log_to_driver=False, configure_logging=False)
        if address:
            ray.init(address=address, **kwargs)
        else:  # "local": a new instance, even when another cluster runs on this machine (address=None
            # would join the one /tmp/ray/ray_current_cluster names, and refuse num_cpus)
            ray.init(address="local", num_cpus=workers, _system_config=RAY_SYSTEM_CONFIG, **kwargs)
    cpus = max(1, int(ray.cluster_resources().get("CPU", workers)))
    if started_here:
        logger.info("Ray: %s with %d CPUs in %.1f s", f"connected to {address}" if address else "started a local "
                    "instance", cpus, time.perf_counter() - t0)
    remote = ray.remote(num_cpus=1, max_retries=0)(_ray_task)
    window = RAY_TASKS_PER_CPU * cpus
    queue = list(jobs)[::-1]
    futures: dict = {}
    first = None
    try:
        while futures or queue:
            while queue and len(futures) < window:
                job = queue.pop()
                futures[remote.remote(job, runner)] = (job, time.perf_counter())
            done, _ = ray.wait(list(futures), num_returns=1, timeout=1.0)
            now = time.perf_counter()
            for ref in done:
                job, started = futures.pop(ref)
                try:
                    outcome = ray.get(ref)
                except Exception as exc:  # noqa: BLE001 - a crashed worker is a failed problem
                    kind = "crash" if "Worker" in type(exc).__name__ or "died" in str(exc) else "error"
                    outcome = Failure(job.name, kind, f"{type(exc).__name__}: {_one_line(exc)[:300]}", now - started)
                if first is None:
                    first = now
                    logger.info("Ray: first result %.1f s after the start", now - t0)
                yield job.name, outcome
            for ref, (job, started) in list(futures.items()):
                if now - started > _hard_limit(job):
                    ray.cancel(ref, force=True)
                    futures.pop(ref)
                    yield job.name, Failure(job.name, "timeout", "past its wall-time limit plus "
                                            f"{HARD_LIMIT_GRACE:g} s; stopped", now - started)
    finally:
        for ref in futures:
            ray.cancel(ref, force=True)
        if started_here:
            t1 = time.perf_counter()
            ray.shutdown()
            logger.info("Ray: shut down in %.1f s", time.perf_counter() - t1)


def _ray_task(job, runner):
    import warnings

    warnings.simplefilter("ignore")
    return runner(job)


# =========================================================================== batch runs with files

#: summary.csv columns
SUMMARY_FIELDS = ("problem", "scenario", "success", "status", "planning_time_s", "iterations", "qp_solves",
                  "min_distance_m", "initialization", "resumed", "reason")


def output_path(out_dir, job) -> Path:
    """Where a job's trajectory JSON goes: OUT/<scenario>/<scene stem>.json."""
    return Path(out_dir) / job.scenario / f"{Path(job.scene).stem}.json"


def completed_output(path) -> dict | None:
    """The trajectory JSON at `path` when it exists and is complete (every key a trajectory file has), else None."""
    import json

    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError, RecursionError):
        return None
    keys = ("joint_names", "positions", "success", "status", "metrics")
    return data if isinstance(data, dict) and all(k in data for k in keys) else None


def _row(job, outcome=None, data=None) -> dict:
    """One summary row from a Result, a Failure, or a finished output's JSON (resumed)."""
    row = {"problem": job.name, "scenario": job.scenario, "resumed": data is not None}
    if isinstance(outcome, Failure):
        row.update(success=False, status=outcome.kind, planning_time_s=outcome.planning_time_s, iterations=None,
                   qp_solves=None, min_distance_m=None, initialization=None, reason=outcome.reason)
        return row
    if outcome is not None:
        success, status, message, metrics = outcome.success, outcome.status, outcome.message, outcome.metrics
    else:
        success, status, message, metrics = data["success"], data["status"], data.get("message", ""), data["metrics"]
    row.update(success=bool(success), status=status, planning_time_s=metrics.get("planning_time_s"),
               iterations=metrics.get("iterations"), qp_solves=metrics.get("qp_solves_all_attempts"),
               min_distance_m=metrics.get("min_distance_m"), initialization=metrics.get("initialization"),
               reason="" if success else " ".join(str(message).split()))
    return row


def run_batch(inputs, out_dir, workers=None, executor="process", ray_address=None, force: bool = False,
              urdf=None, srdf=None, optimizer: str = "scp", progress=None, **options) -> dict:
    """Plan every problem of `inputs` into `out_dir`; returns the summary (also written as files).

    Each problem's trajectory JSON is written atomically to `output_path` as it finishes;
    problems whose output exists and is complete are skipped (resumed) unless `force`.
    `summary.csv` (`SUMMARY_FIELDS`) and `summary.json` (totals and rows) are written at the
    end, and also when the run is interrupted (KeyboardInterrupt propagates afterwards).
    progress(done, total, row) is called after each problem.
    """
    from .files import write_text

    out_dir = Path(out_dir)
    jobs = find_jobs(inputs, urdf, srdf)
    out_dir.mkdir(parents=True, exist_ok=True)
    rows: dict = {}
    todo = []
    for job in jobs:
        data = None if force else completed_output(output_path(out_dir, job))
        if data is not None:
            rows[job.name] = _row(job, data=data)
        else:
            todo.append(job.with_settings(optimizer, options))
    by_name = {job.name: job for job in jobs}
    t0 = time.perf_counter()
    done = len(rows)
    interrupted = False
    try:
        for name, outcome in plan_many(todo, workers=workers, executor=executor, ray_address=ray_address,
                                       optimizer=optimizer, **options):
            job = by_name[name]
            if not isinstance(outcome, Failure):
                path = output_path(out_dir, job)
                path.parent.mkdir(parents=True, exist_ok=True)
                write_text(path, outcome.to_json() + "\n", overwrite=True)
            rows[name] = _row(job, outcome)
            done += 1
            if progress is not None:
                progress(done, len(jobs), rows[name])
    except KeyboardInterrupt:
        interrupted = True
        raise
    finally:
        summary = _summary([rows[j.name] for j in jobs if j.name in rows], len(jobs), time.perf_counter() - t0,
                           interrupted, settings={"optimizer": optimizer, "options": options, "executor": executor,
                                                  "workers": workers})
        _write_summary(out_dir, summary, write_text)
    return summary


def _summary(rows, total, wall, interrupted, settings) -> dict:
    planned = [r for r in rows if not r["resumed"]]
    return {
        "problems": total, "finished": len(rows), "succeeded": sum(1 for r in rows if r["success"]),
        "failed": sum(1 for r in rows if not r["success"]),
        "bad_input": sum(1 for r in rows if r["status"] == "bad_input"),
        "resumed": len(rows) - len(planned), "planned": len(planned), "interrupted": interrupted,
        "wall_time_s": wall, "problems_per_s": len(planned) / wall if wall > 0 else None,
        "settings": settings, "rows": rows,
    }


def _write_summary(out_dir: Path, summary: dict, write_text) -> None:
    import csv
    import io
    import json

    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=SUMMARY_FIELDS, lineterminator="\n")
    writer.writeheader()
    for row in summary["rows"]:
        writer.writerow({k: ("" if row.get(k) is None else row.get(k)) for k in SUMMARY_FIELDS})
    write_text(out_dir / "summary.csv", buffer.getvalue(), overwrite=True)
    write_text(out_dir / "summary.json", json.dumps(summary, indent=2, default=str) + "\n", overwrite=True)


def exit_status(summary: dict) -> int:
    """0 every problem succeeded, 1 some planning failed, 2 some inputs were bad."""
    if summary["bad_input"]:
        return 2
    return 0 if summary["succeeded"] == summary["problems"] else 1
