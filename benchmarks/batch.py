"""Throughput of batch planning: the mbm-dev problems with 1 and 2 worker processes and with Ray.

    python benchmarks/batch.py [--data ../shared/data/mbm-dev] [--limit N] [--no-ray]
                               [--ray-address auto] [--ray-cluster] [--rounds K]

Plans the same problems through `scopt.plan_many` in each mode (process x1, process x2, Ray
with 2 CPUs started by the batch itself), prints problems per second and the ratios to one
worker, where the time went (time to the first result, the planning time summed over the
problems, and the rest: start-up, imbalance at the end, shut-down), and checks that every
mode gives bit-identical trajectories.

Ray's start-up is included in the self-started mode: that is what `--executor ray` without an
address costs. The cluster workflow (start-up paid once per cluster, not per batch) is
measured by `--ray-cluster`: after the other modes the benchmark starts its own head node
(`ray start --head --num-cpus 2 --block` on a free port, so it never meets another user's
cluster), lets it settle, times a batch on it, and stops it by its process id.
`--ray-address ADDR` also times a batch on a cluster you started.

`--rounds K` repeats the modes K times, in the same order, and prints the median ratios:
the machine's load changes between modes, so one round's ratios carry that noise.
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from scopt.batch import RAY_SYSTEM_CONFIG, Failure, find_jobs, plan_many  # noqa: E402


class _RayLog(logging.Handler):
    """Collects the Ray executor's phase messages (start-up, first result, shut-down)."""

    def __init__(self):
        super().__init__(logging.INFO)
        self.lines: list = []

    def emit(self, record):
        self.lines.append(record.getMessage())


def _load() -> str:
    one, five, _ = os.getloadavg()
    return f"load {one:.1f} (5 min {five:.1f}) on {os.cpu_count()} cores"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_cluster(cpus: int = 2):
    """A Ray head node of our own, with the settings `plan_many` gives the instance it starts
    (`RAY_SYSTEM_CONFIG`, as `RAY_<name>` variables): (process, address). Stop it with `stop_cluster`."""
    port = _free_port()
    ray = Path(sys.executable).with_name("ray")
    command = [str(ray) if ray.exists() else "ray", "start", "--head", "--block", f"--port={port}", f"--num-cpus={cpus}",
               "--include-dashboard=false", "--disable-usage-stats"]
    env = dict(os.environ, **{f"RAY_{name}": str(value) for name, value in RAY_SYSTEM_CONFIG.items()})
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                               start_new_session=True, env=env)
    for line in process.stdout:
        if "Ray runtime started" in line:
            break
    else:
        raise RuntimeError(f"ray start --head failed (exit code {process.wait()})")
    return process, f"127.0.0.1:{port}"


def stop_cluster(process, address: str) -> None:
    """Stop the head node `start_cluster` started, and only it (`ray start --block` stops the
    processes it started when it is interrupted), and remove its entry in Ray's "latest
    cluster" file, which would otherwise send a later `ray.init()` to a cluster that is gone."""
    if process.poll() is None:
        process.send_signal(signal.SIGINT)
        try:
            process.wait(timeout=60)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait()
    latest = Path(tempfile.gettempdir()) / "ray" / "ray_current_cluster"
    try:
        if latest.read_text().strip().endswith(":" + address.rsplit(":", 1)[1]):
            latest.unlink()
    except OSError:
        pass


def run_mode(label, jobs, kwargs, log: _RayLog) -> dict:
    """One timed `plan_many` run: its outcomes and where the time went."""
    log.lines.clear()
    t0 = time.perf_counter()
    first = None
    out = {}
    for name, outcome in plan_many(jobs, **kwargs):
        first = time.perf_counter() - t0 if first is None else first
        out[name] = outcome
    wall = time.perf_counter() - t0
    planning = sum(r.metrics.get("planning_time_s", 0.0) for r in out.values() if not isinstance(r, Failure))
    workers = kwargs.get("workers", 1)
    return {"label": label, "outcomes": out, "wall": wall, "first": first, "planning": planning,
            "overhead": wall - planning / workers, "ray": list(log.lines), "load": _load(),
            "valid": sum(1 for r in out.values() if not isinstance(r, Failure) and r.success)}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", type=Path, default=REPO.parent / "shared" / "data" / "mbm-dev")
    parser.add_argument("--limit", type=int, default=None, help="first N problems of each scenario")
    parser.add_argument("--no-ray", action="store_true")
    parser.add_argument("--ray-address", default=None, help="also time a batch on this running Ray cluster")
    parser.add_argument("--ray-cluster", action="store_true",
                        help="also time a batch on a head node this benchmark starts (and stops)")
    parser.add_argument("--rounds", type=int, default=1)
    args = parser.parse_args(argv)
    if not args.data.is_dir():
        print(f"no MotionBenchMaker data at {args.data} (give --data)", file=sys.stderr)
        return 2
    jobs = find_jobs([args.data])
    if args.limit:
        seen: dict = {}
        jobs = [j for j in jobs if seen.setdefault(j.scenario, []).append(j) or len(seen[j.scenario]) <= args.limit]
    jobs = [j.with_settings("scp", {}) for j in jobs]
    log = _RayLog()
    logging.getLogger("scopt.batch").addHandler(log)
    logging.getLogger("scopt.batch").setLevel(logging.INFO)
    modes = [("process x1", dict(workers=1)), ("process x2", dict(workers=2))]
    if not args.no_ray:
        modes.append(("ray x2", dict(workers=2, executor="ray")))
        if args.ray_address:
            modes.append(("ray x2 on " + args.ray_address, dict(workers=2, executor="ray",
                                                                ray_address=args.ray_address)))
        if args.ray_cluster:
            modes.append(("ray x2 cluster", None))
    print(f"{len(jobs)} problems; {_load()} at the start", flush=True)
    reference, identical, ratios = None, True, {}
    for round_ in range(args.rounds):
        rates = {}
        for label, kwargs in modes:
            cluster = None
            if kwargs is None:  # our own running cluster: its start-up is not part of the batch
                cluster, address = start_cluster(2)
                time.sleep(5.0)  # let its daemons finish starting, as on a cluster that is already up
                kwargs = dict(workers=2, executor="ray", ray_address=address)
            try:
                run = run_mode(label, jobs, kwargs, log)
            finally:
                if cluster is not None:
                    stop_cluster(cluster, address)
            rates[label] = len(jobs) / run["wall"]
            ratio = rates[label] / rates["process x1"]
            ratios.setdefault(label, []).append(ratio)
            print(f"{label:16s} {len(jobs)} problems, {run['valid']} valid, {run['wall']:7.1f} s, "
                  f"{rates[label]:.3f} problems/s, {ratio:.2f}x | first result {run['first']:5.1f} s, "
                  f"planning {run['planning']:6.1f} s summed, overhead {run['overhead']:5.1f} s | {run['load']}",
                  flush=True)
            for line in run["ray"]:
                print(f"{'':18s}{line}")
            if reference is None:
                reference = run["outcomes"]
            identical = identical and all(
                not isinstance(reference[n], Failure) and not isinstance(run["outcomes"][n], Failure)
                and np.array_equal(reference[n].positions, run["outcomes"][n].positions) for n in reference)
    if args.rounds > 1:
        print("median ratios to process x1 over", args.rounds, "rounds:",
              ", ".join(f"{label} {statistics.median(r):.2f}x" for label, r in ratios.items()))
    print(f"trajectories bit-identical across all runs: {identical}")
    return 0 if identical else 1


if __name__ == "__main__":
    sys.exit(main())
