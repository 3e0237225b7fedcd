"""Batch planning: inputs found, results identical across workers and executors, failures
recorded without stopping the batch, resumable after a kill."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import scopt
from conftest import REPO, SCENES
from scopt.batch import Failure, find_jobs, plan_many, run_batch, run_job
from scopt.cli import main

FAST = ["lesson_2r.yaml", "lesson_point.yaml", "planar2r_links.yaml"]


def _copy_scenes(folder, names=FAST):
    folder.mkdir(parents=True, exist_ok=True)
    for name in names:
        (folder / name).write_text((SCENES / name).read_text())
    return folder


def _positions(results: dict) -> dict:
    return {name: np.asarray(r.positions) for name, r in results.items()}


def test_inputs_native_folders_and_nested_moveit_pairs(tmp_path):
    _copy_scenes(tmp_path / "native", ["lesson_2r.yaml"])
    pairs = tmp_path / "mbm" / "shelf_panda"
    pairs.mkdir(parents=True)
    for i in (1, 2):
        (pairs / f"scene000{i}.yaml").write_text("{}")
        (pairs / f"request000{i}.yaml").write_text("{}")
    (pairs / "scene0003.yaml").write_text("{}")  # no request beside it: not a problem
    jobs = find_jobs([tmp_path / "native", tmp_path / "mbm", SCENES / "lesson_point.yaml"])
    assert [j.name for j in jobs] == ["lesson_2r", "shelf_panda/scene0001", "shelf_panda/scene0002", "lesson_point"]
    assert jobs[1].scenario == "shelf_panda" and jobs[1].request.endswith("request0001.yaml")
    with pytest.raises(scopt.SceneError, match="not found"):
        find_jobs([tmp_path / "nowhere"])


def test_results_are_identical_whatever_the_worker_count(tmp_path):
    paths = [SCENES / n for n in FAST]
    one = dict(plan_many(paths, workers=1))
    two = dict(plan_many(paths, workers=2))
    assert set(one) == set(two) == {"lesson_2r", "lesson_point", "planar2r_links"}
    assert all(r.success for r in one.values())
    for name in one:
        assert np.array_equal(one[name].positions, two[name].positions), name
    # Problem objects given in code reach forked workers too, with the same answers
    problems = [scopt.load_scene(p) for p in paths]
    for p, name in zip(problems, ("a", "b", "c")):
        p.name = name
    objects = dict(plan_many(problems, workers=2))
    assert np.array_equal(objects["c"].positions, one["planar2r_links"].positions)


def _crash_on_point(job):
    if "lesson_point" in job.name:
        os._exit(3)  # a native library's segfault, as far as the parent can tell
    return run_job(job)


def test_a_crash_or_a_bad_file_fails_one_problem_and_the_batch_goes_on(tmp_path):
    folder = _copy_scenes(tmp_path / "in")
    (folder / "broken.yaml").write_text("robot: panda\nstart: [0, 0\n")
    outcomes = dict(plan_many([folder], workers=2, runner=_crash_on_point))
    assert isinstance(outcomes["lesson_point"], Failure) and outcomes["lesson_point"].kind == "crash"
    assert "exit code 3" in outcomes["lesson_point"].reason
    assert isinstance(outcomes["broken"], Failure) and outcomes["broken"].kind == "bad_input"
    assert "broken.yaml" in outcomes["broken"].reason
    assert outcomes["lesson_2r"].success and outcomes["planar2r_links"].success


def test_batch_writes_outputs_and_summary_and_resumes(tmp_path, capsys):
    folder = _copy_scenes(tmp_path / "in")
    (folder / "broken.yaml").write_text("robot: [\n")
    out = tmp_path / "out"
    assert main(["batch", str(folder), "--out", str(out), "--workers", "2"]) == 2  # a bad input
    rows = {r["problem"]: r for r in csv.DictReader((out / "summary.csv").open())}
    assert rows["broken"]["success"] == "False" and rows["broken"]["status"] == "bad_input"
    assert "broken.yaml" in rows["broken"]["reason"] and "\n" not in rows["broken"]["reason"]
    assert all(rows[n]["success"] == "True" for n in ("lesson_2r", "lesson_point", "planar2r_links"))
    data = json.loads((out / "lesson_point.json").read_text())
    assert data["success"] and len(data["positions"]) == data["metrics"]["waypoints"]
    (folder / "broken.yaml").unlink()
    stamp = (out / "lesson_2r.json").stat().st_mtime_ns
    (out / "lesson_point.json").write_text('{"joint_names": ["x"]')  # a half-written file is not complete
    capsys.readouterr()
    assert main(["batch", str(folder), "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["resumed"] == 2 and summary["planned"] == 1 and summary["succeeded"] == 3
    assert (out / "lesson_2r.json").stat().st_mtime_ns == stamp  # not redone
    assert json.loads((out / "lesson_point.json").read_text())["success"]
    assert main(["batch", str(folder), "--out", str(out), "--force", "-q"]) == 0
    assert json.loads((out / "summary.json").read_text())["planned"] == 3


def test_killing_a_batch_midway_and_rerunning_completes_the_rest(tmp_path):
    folder = _copy_scenes(tmp_path / "in", FAST + ["panda_shelf.yaml", "panda_tabletop.yaml"])
    out = tmp_path / "out"
    command = [sys.executable, "-m", "scopt", "batch", str(folder), "--out", str(out), "--workers", "1", "-q"]
    env = dict(os.environ, PYTHONPATH=str(REPO))
    proc = subprocess.Popen(command, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while time.time() < deadline and len(list(out.glob("*.json"))) < 2:
        time.sleep(0.05)
    workers = subprocess.run(["pgrep", "-P", str(proc.pid)], capture_output=True, text=True).stdout.split()
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    for pid in map(int, workers):  # the killed batch's workers end by themselves
        for _ in range(100):
            try:
                os.kill(pid, 0)
            except ProcessLookupError:
                break
            time.sleep(0.1)
        else:
            pytest.fail(f"worker {pid} outlived its killed batch")
    finished = {p.name: p.stat().st_mtime_ns for p in out.glob("*.json") if p.name != "summary.json"}
    assert 1 <= len(finished) < 5
    assert subprocess.run(command, env=env, timeout=600).returncode == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["succeeded"] == 5 and summary["resumed"] == len(finished)
    for name, stamp in finished.items():
        assert (out / name).stat().st_mtime_ns == stamp, name


def test_bad_options_and_executors_fail_before_anything_runs(tmp_path):
    with pytest.raises(scopt.OptionError, match="waypoints"):
        list(plan_many([SCENES / "lesson_2r.yaml"], waypoints=1))
    with pytest.raises(scopt.OptionError, match="executor"):
        list(plan_many([SCENES / "lesson_2r.yaml"], executor="slurm"))
    assert main(["batch", str(SCENES / "lesson_2r.yaml"), "--out", str(tmp_path / "o"), "--set", "seed=-1"]) == 2


def _crash_on_point_and_report_cache(job):
    """run_job that crashes its worker on lesson_point and reports, for the others, which worker
    planned them and how many robot models that worker had parsed before and after."""
    from scopt import urdf

    before = len(urdf._ROBOT_CACHE)
    outcome = _crash_on_point(job)
    outcome.metrics["test_worker"] = (os.getpid(), before, len(urdf._ROBOT_CACHE))
    return outcome


def test_ray_executor_same_trajectories_robot_once_per_worker_crash_recorded(tmp_path, monkeypatch):
    pytest.importorskip("ray", reason="the Ray executor needs pip install 'scopt[ray]'")
    # the runner below must be importable in the Ray workers, which inherit this environment
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(filter(None, [str(REPO / "tests"), str(REPO),
                                                                  os.environ.get("PYTHONPATH")])))
    folder = _copy_scenes(tmp_path / "in", ["lesson_point.yaml", "planar2r_links.yaml"])
    for copy in ("a", "b", "c", "d"):  # more problems of one robot than there are workers
        (folder / f"{copy}.yaml").write_text((SCENES / "lesson_2r.yaml").read_text())
    local = dict(plan_many([folder], workers=1))
    remote = dict(plan_many([folder], workers=2, executor="ray", runner=_crash_on_point_and_report_cache))
    assert set(local) == set(remote)
    assert isinstance(remote["lesson_point"], Failure) and remote["lesson_point"].kind == "crash", remote["lesson_point"].reason
    parses, planned = {}, {}
    for name in set(local) - {"lesson_point"}:
        assert remote[name].success and np.array_equal(local[name].positions, remote[name].positions), name
        pid, before, after = remote[name].metrics["test_worker"]
        parses[pid] = parses.get(pid, 0) + (after > before)
        planned[pid] = planned.get(pid, 0) + 1
    # planar2r parsed once per worker process, which plans several problems (5 on 2 CPUs)
    assert max(planned.values()) >= 2 and all(n == 1 for n in parses.values()), (planned, parses)
    summary = run_batch([folder], tmp_path / "out", workers=2, executor="ray")
    assert summary["succeeded"] == 6 and (tmp_path / "out" / "planar2r_links.json").is_file()
