"""`scopt bench` and scopt.bench: runs, CSV/JSON/plot outputs, skipped solvers, inputs."""

from __future__ import annotations

import csv
import json

import pytest

import scopt
from conftest import SCENES, shared_data
from scopt.bench import ROW_FIELDS, Case, find_cases, plan_configurations, run_benchmark, summarize
from scopt.cli import main
from scopt.errors import SceneError
from test_cli_plan import needs_panda, one_error_line, run


def read_csv(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def table_rows(stdout):
    return [l.split() for l in stdout.splitlines() if l.startswith(("scp ", "chomp "))]


def test_bench_two_shipped_scenes_two_solvers_writes_one_csv_row_per_run(tmp_path):
    needs_panda()
    out = tmp_path / "runs.csv"
    code, stdout, err = run("bench", SCENES / "panda_shelf.yaml", SCENES / "lesson_2r.yaml",
                            "--solvers", "osqp,clarabel", "--repeats", "2", "--csv", out)
    assert code == 0, err
    rows = read_csv(out)
    assert len(rows) == 2 * 2 * 2
    assert tuple(rows[0]) == ROW_FIELDS
    assert {(r["scene"], r["solver"]) for r in rows} == {(s, v) for s in ("panda_shelf", "lesson_2r")
                                                         for v in ("osqp", "clarabel")}
    assert sorted(r["repeat"] for r in rows) == ["0", "0", "0", "0", "1", "1", "1", "1"]
    for r in rows:
        assert r["optimizer"] == "scp" and r["success"] == "True" and r["status"] == "converged"
        assert float(r["planning_time_s"]) > 0 and 0 <= float(r["qp_solve_s"]) <= float(r["planning_time_s"])
        assert int(r["qp_solves"]) >= 1 and float(r["smoothness_cost"]) >= 0 and float(r["min_distance_m"]) > 0
        assert r["initialization"]
    table = table_rows(stdout)
    assert [t[1] for t in table] == ["osqp", "clarabel"]
    assert all(t[2] == "4" and t[3] == "4/4" for t in table)
    assert "[" in err and "8/8" in err  # the progress bar, on stderr


def test_bench_reports_a_solver_that_is_not_installed_and_skips_it(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(scopt.qp, "available_solvers", lambda: ["osqp", "clarabel"])
    out = tmp_path / "runs.csv"
    assert main(["bench", str(SCENES / "lesson_2r.yaml"), "--solvers", "osqp,highs", "--csv", str(out), "-q"]) == 0
    stdout = capsys.readouterr().out
    assert "highs: not installed (pip install highspy)" in stdout
    assert [r["solver"] for r in read_csv(out)] == ["osqp"]
    # nothing left to run: bad input, not a crash
    assert main(["bench", str(SCENES / "lesson_2r.yaml"), "--solvers", "highs,piqp", "-q"]) == 2
    captured = capsys.readouterr()
    assert "highs: not installed" in captured.out and "piqp: not installed (pip install piqp)" in captured.out
    line = one_error_line(captured.err)
    assert "none of the requested solvers (highs, piqp)" in line and "pip install" in line


def test_bench_json_plot_chomp_and_workers(tmp_path):
    pytest.importorskip("matplotlib", reason="--plot needs matplotlib (pip install 'scopt[plot]')")
    js, png = tmp_path / "b.json", tmp_path / "b.png"
    code, stdout, err = run("bench", SCENES / "lesson_point.yaml", SCENES / "lesson_2r.yaml",
                            "--optimizers", "scp,chomp", "--workers", "2", "--time-limit", "20",
                            "--set", "waypoints=21", "--json", js, "--plot", png)
    assert code == 0, err
    data = json.loads(js.read_text())
    assert len(data["runs"]) == 4
    assert {(r["optimizer"], r["solver"]) for r in data["runs"]} == {("scp", "clarabel"), ("chomp", "-")}
    assert [r["scene"] for r in data["runs"]] == ["lesson_point", "lesson_point", "lesson_2r", "lesson_2r"]
    assert data["settings"]["options"] == {"waypoints": 21} and data["settings"]["workers"] == 2
    assert {s["optimizer"] for s in data["summary"]} == {"scp", "chomp"}
    assert [t[0] for t in table_rows(stdout)] == ["scp", "chomp"]
    assert png.stat().st_size > 10_000


def test_bench_folder_of_scenes(tmp_path, capsys):
    folder = tmp_path / "scenes"
    folder.mkdir()
    for name in ("lesson_2r.yaml", "lesson_point.yaml"):
        (folder / name).write_text((SCENES / name).read_text())
    out = tmp_path / "runs.csv"
    assert main(["bench", str(folder), "--csv", str(out), "-q"]) == 0
    assert [r["scene"] for r in read_csv(out)] == ["lesson_2r", "lesson_point"]


def test_bench_exit_1_when_a_run_fails(tmp_path, capsys):
    out = tmp_path / "runs.csv"
    assert main(["bench", str(SCENES / "planar2r_links.yaml"), "--set", "max_iterations=1", "--set", "restarts=0",
                 "--csv", str(out), "-q"]) == 1
    rows = read_csv(out)
    assert len(rows) == 1 and rows[0]["success"] == "False"
    assert "0/1" in capsys.readouterr().out


@pytest.mark.parametrize("args, words", [
    ([], ["no scenes"]),
    (["SCENE", "--solvers", "osqp,gurobi"], ["gurobi"]),
    (["SCENE", "--optimizers", "scp,rrt"], ["rrt"]),
    (["SCENE", "--set", "restarts=two"], ["restarts", "integer"]),
    (["SCENE", "--set", "nonsense=1"], ["nonsense"]),
    (["SCENE", "--set", "waypoints=2"], ["waypoints", ">= 3"]),
    (["SCENE", "--plot", "x.png", "--csv", "x.png"], ["different files"]),
    (["SCENE", "--repeats", "0"], ["--repeats"]),
    (["SCENE", "--workers", "x"], ["--workers"]),
    (["missing.yaml"], ["missing.yaml"]),
    (["--moveit", "nowhere"], ["nowhere"]),
])
def test_bench_bad_input_is_a_one_line_error(args, words, capsys):
    args = [str(SCENES / "lesson_2r.yaml") if a == "SCENE" else a for a in args]
    assert main(["bench", *args, "-q"]) == 2
    line = one_error_line(capsys.readouterr().err)
    for w in words:
        assert w in line, line


def test_bench_refuses_to_overwrite_outputs(tmp_path, capsys):
    out = tmp_path / "runs.csv"
    out.write_text("keep")
    assert main(["bench", str(SCENES / "lesson_2r.yaml"), "--csv", str(out), "-q"]) == 2
    assert "--force" in one_error_line(capsys.readouterr().err)
    assert out.read_text() == "keep"


def test_find_cases_pairs_moveit_files(tmp_path):
    for folder, numbers in (("shelf_panda", ("0001", "0002", "0003")), ("deep/box_panda", ("0007",))):
        d = tmp_path / folder
        d.mkdir(parents=True)
        for n in numbers:
            (d / f"scene{n}.yaml").write_text("{}")
            if n != "0003":  # a scene without its request is not a problem
                (d / f"request{n}.yaml").write_text("{}")
    cases = find_cases(moveit_dirs=[tmp_path])
    assert [c.name for c in cases] == ["deep/box_panda/scene0007", "shelf_panda/scene0001", "shelf_panda/scene0002"]
    assert all(c.request.endswith(c.scene.rsplit("scene", 1)[1].replace(".yaml", "") + ".yaml") for c in cases)
    with pytest.raises(SceneError):
        find_cases(moveit_dirs=[tmp_path / "shelf_panda" / "none"])


def test_bench_moveit_folder(tmp_path):
    needs_panda()
    folder = shared_data("mbm-dev", "box_panda")
    sub = tmp_path / "box_panda"
    sub.mkdir()
    for name in ("scene0001.yaml", "request0001.yaml"):
        (sub / name).write_text((folder / name).read_text())
    out = tmp_path / "runs.csv"
    code, stdout, err = run("bench", "--moveit", tmp_path, "--time-limit", "10", "--set", "waypoints=16", "--csv", out)
    assert code in (0, 1), err
    assert [r["scene"] for r in read_csv(out)] == ["box_panda/scene0001"]


def test_run_benchmark_and_summary_in_process():
    configs, skipped = plan_configurations(["osqp"], ["scp", "chomp"])
    assert configs == [("scp", "osqp"), ("chomp", "-")] and skipped == []
    seen = []
    rows = run_benchmark([Case("lesson_2r", str(SCENES / "lesson_2r.yaml"))], configs, repeats=2,
                         progress=lambda done, total, row: seen.append((done, total)))
    assert seen == [(1, 4), (2, 4), (3, 4), (4, 4)]
    summary = summarize(rows)
    assert [(s["optimizer"], s["runs"], s["success"]) for s in summary] == [("scp", 2, 2), ("chomp", 2, 2)]
    for s in summary:
        assert s["p95_time_s"] >= s["median_time_s"] > 0 and 0 <= s["qp_share"] <= 1
    assert summary[1]["qp_share"] == 0  # CHOMP solves no QP
