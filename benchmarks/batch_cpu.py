"""Where the CPU goes in a batch: per-problem CPU time in the workers, and every process's CPU seconds.

    python benchmarks/batch_cpu.py [--data ../shared/data/mbm-dev] [--limit N] [--modes process,ray]
                                   [--repeat R]

For each mode it plans the problems through `scopt.plan_many` with 2 workers and reports:
- per problem, inside the worker: wall time, the planning thread's CPU time (`time.thread_time`)
  and the whole worker process's (`time.process_time`, which adds the worker's other threads:
  Ray's core-worker threads in a Ray worker), and the involuntary context switches (the
  planning thread preempted: another process wanted its core);
- over the batch, the CPU seconds of every process on the machine (from /proc), grouped as the
  workers, each Ray daemon, this driver and everything else (other users' jobs), against the
  machine's capacity (wall time x cores).

Ray is started here (`ray.init` with the same settings as `plan_many`, or Ray's defaults for
"ray-default") before the batch and stopped after it, so its start-up is measured apart from
the batch. Wall-time ratios are
noisy on a shared machine; the CPU seconds are not, which is what this script is for.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from scopt.batch import RAY_SYSTEM_CONFIG, Failure, find_jobs, plan_many, run_job  # noqa: E402

_TICK = os.sysconf("SC_CLK_TCK")


def measured_job(job):
    """`run_job` with the worker's own accounting in `metrics["cpu"]`: wall, thread and process CPU (s)."""
    def switches():
        with open("/proc/thread-self/status") as f:
            return int(next(line for line in f if line.startswith("nonvoluntary_ctxt_switches")).split()[1])

    w0, t0, p0, s0 = time.perf_counter(), time.thread_time(), time.process_time(), switches()
    outcome = run_job(job)
    cpu = {"wall": time.perf_counter() - w0, "thread": time.thread_time() - t0,
           "process": time.process_time() - p0, "preempted": switches() - s0, "pid": os.getpid(), "nice": os.nice(0),
           "threads": len(os.listdir("/proc/self/task")), "env": {k: os.environ.get(k) for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}}
    if not isinstance(outcome, Failure):
        outcome.metrics["cpu"] = cpu
    return outcome


def processes() -> dict:
    """{pid: (name, CPU seconds user+system)} of every process on the machine."""
    out = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as f:
                stat = f.read()
            with open(f"/proc/{entry}/cmdline", "rb") as f:
                cmd = f.read().replace(b"\0", b" ").decode(errors="replace").strip()
        except OSError:
            continue
        comm = stat[stat.index("(") + 1:stat.rindex(")")]
        fields = stat[stat.rindex(")") + 2:].split()
        out[int(entry)] = (_name(comm, cmd), (int(fields[11]) + int(fields[12])) / _TICK)
    return out


def _name(comm: str, cmd: str) -> str:
    for key, label in (("gcs_server", "ray gcs_server"), ("raylet", "ray raylet"),
                       ("DashboardAgent", "ray dashboard agent"), ("RuntimeEnvAgent", "ray runtime_env agent"),
                       ("log_monitor", "ray log_monitor"), ("monitor.py", "ray monitor"),
                       ("dashboard.py", "ray dashboard head"), ("default_worker.py", "ray worker"),
                       ("ray::", "ray worker"), ("ray::IDLE", "ray worker")):
        if key in cmd or key in comm:
            return label
    return comm


def busy_seconds() -> float:
    """CPU seconds the machine has spent busy since boot (all cores, /proc/stat)."""
    with open("/proc/stat") as f:
        fields = [int(v) for v in f.readline().split()[1:]]
    return (sum(fields) - fields[3] - fields[4]) / _TICK  # all but idle and iowait


def account(before: dict, after: dict, workers: set) -> dict:
    """CPU seconds per group between two `processes()` snapshots (processes that exited in between are lost)."""
    groups: dict = {}
    me = os.getpid()
    for pid, (name, cpu) in after.items():
        delta = cpu - (before[pid][1] if pid in before and before[pid][0] == name else 0.0)
        label = "workers" if pid in workers else "driver" if pid == me else name if name.startswith("ray") else "other: " + name
        groups[label] = groups.get(label, 0.0) + delta
    return groups


def run(label, jobs, kwargs, settle: float = 0.0, init_options=None) -> dict:
    import ray

    init = None
    init_options = init_options or {}
    if kwargs.get("executor") == "ray":
        snap, t0, me = processes(), time.perf_counter(), os.getpid()
        ray.init(address="local", num_cpus=kwargs["workers"], include_dashboard=False, log_to_driver=False,
                 configure_logging=False, **init_options)
        wall, new = time.perf_counter() - t0, processes()
        started: dict = {"driver": new[me][1] - snap[me][1]}
        for pid, (name, cpu) in new.items():
            if pid not in snap:
                started[name] = started.get(name, 0.0) + cpu
        init = (wall, sum(started.values()), started)
        time.sleep(settle)
    snap0, busy0, t0 = processes(), busy_seconds(), time.perf_counter()
    outcomes = dict(plan_many(jobs, **kwargs, runner=measured_job))
    wall, busy = time.perf_counter() - t0, busy_seconds() - busy0
    cpus = [r.metrics["cpu"] for r in outcomes.values() if not isinstance(r, Failure)]
    workers = {c["pid"] for c in cpus}
    groups = account(snap0, processes(), workers)
    if init is not None:
        ray.shutdown()
    if kwargs.get("executor") != "ray":  # forked workers have exited: their CPU is what they reported
        groups["workers"] = sum(c["process"] for c in cpus)
        groups["other (exited)"] = busy - sum(groups.values())
    return {"label": label, "wall": wall, "busy": busy, "cpus": cpus, "groups": groups, "init": init,
            "outcomes": outcomes}


def report(r) -> None:
    cpus = r["cpus"]
    wall = sum(c["wall"] for c in cpus)
    thread = sum(c["thread"] for c in cpus)
    process = sum(c["process"] for c in cpus)
    ratio = [c["wall"] / c["thread"] for c in cpus if c["thread"] > 0]
    print(f"== {r['label']}: {len(cpus)} problems in {r['wall']:.1f} s wall, machine busy {r['busy']:.1f} of "
          f"{r['wall'] * os.cpu_count():.1f} CPU s")
    if r["init"]:
        print(f"   ray.init {r['init'][0]:.1f} s wall, {r['init'][1]:.1f} CPU s (the driver and the processes it "
              "started: " + ", ".join(f"{k} {v:.1f}" for k, v in sorted(r["init"][2].items(), key=lambda kv: -kv[1])
                                       if v >= 0.05) + ")")
    print(f"   per problem summed: wall {wall:.1f} s, planning thread CPU {thread:.1f} s, worker process CPU "
          f"{process:.1f} s (other threads {process - thread:.1f} s); wall/thread CPU median "
          f"{statistics.median(ratio):.2f}; preempted {sum(c['preempted'] for c in cpus)} times; "
          f"threads per worker {max(c['threads'] for c in cpus)}; nice {cpus[0]['nice']}; {cpus[0]['env']}")
    for name, cpu in sorted(r["groups"].items(), key=lambda kv: -kv[1]):
        if cpu >= 0.2:
            print(f"   {name:24s} {cpu:7.1f} CPU s")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", type=Path, default=REPO.parent / "shared" / "data" / "mbm-dev")
    parser.add_argument("--limit", type=int, default=None, help="first N problems of each scenario")
    parser.add_argument("--modes", default="process,ray",
                        help="of process, process1, ray, ray1 (the settings of plan_many's own instance), "
                             "ray-default (Ray's defaults); MODE:NAME=VALUE;... sets environment variables for Ray")
    parser.add_argument("--repeat", type=int, default=1)
    parser.add_argument("--settle", type=float, default=5.0, help="seconds between ray.init and the batch")
    args = parser.parse_args(argv)
    jobs = find_jobs([args.data])
    if args.limit:
        seen: dict = {}
        jobs = [j for j in jobs if seen.setdefault(j.scenario, []).append(j) or len(seen[j.scenario]) <= args.limit]
    jobs = [j.with_settings("scp", {}) for j in jobs]
    os.environ["PYTHONPATH"] = os.pathsep.join(filter(None, [str(REPO / "benchmarks"), str(REPO),
                                                             os.environ.get("PYTHONPATH")]))
    modes = {"process": dict(workers=2), "process1": dict(workers=1), "ray": dict(workers=2, executor="ray"),
             "ray1": dict(workers=1, executor="ray"), "ray-default": dict(workers=2, executor="ray")}
    threads: dict = {}
    for _ in range(args.repeat):
        for mode in args.modes.split(","):
            base, _, env = mode.partition(":")  # "ray:NAME=VALUE;NAME=VALUE": Ray started with these variables
            env = dict(item.split("=", 1) for item in env.split(";") if item)
            saved = {k: os.environ.get(k) for k in env}
            os.environ.update(env)
            try:
                r = run(mode, jobs, modes[base], args.settle,
                        {} if base == "ray-default" else {"_system_config": RAY_SYSTEM_CONFIG})
            finally:
                for k, v in saved.items():
                    os.environ.pop(k) if v is None else os.environ.__setitem__(k, v)
            report(r)
            for c, name in ((r["outcomes"][n].metrics.get("cpu"), n) for n in r["outcomes"]):
                if c:
                    threads.setdefault(mode, {}).setdefault(name, []).append(c["thread"])
            sys.stdout.flush()
    first = args.modes.split(",")[0]
    for mode in threads:
        paired = [statistics.median(threads[mode][n]) / statistics.median(threads[first][n])
                  for n in threads[mode] if n in threads[first]]
        print(f"planning thread CPU per problem, {mode} / {first}: median {statistics.median(paired):.3f} over "
              f"{len(paired)} problems")
    return 0


if __name__ == "__main__":
    sys.exit(main())
