"""Sweep continuation (springocp.sweep.engine ``continuation``): each point re-solved from its finished grid
neighbours' saved solves, merged like one more start.

The grid: Haddadin case H, one-cycle throw at a 3° preset (the switching-time NLP of
``problems/sweeps/haddadin_2011_figs7_8.sweep.yaml``, ~0.1-0.4 s a solve), zipped as (motor velocity,
start durations): at 20°/s the file's durations [0.15, 0.3] s stay in a local cycle (objective −1.35024),
at 30°/s the durations [0.1, 0.2] s reach −1.76401; the 20°/s point solved from the 30°/s optimum
reaches −1.38029 (the best of the reproduction's 12 starts at 20°/s). References are computed here,
independently of the engine: ``run_problem(problem at the point, saved_solves=neighbour's Result.solves)``.
"""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import pytest

import springocp
from springocp.report import Result
from springocp.sweep import PoolExecutor, SerialExecutor, plan_sweep, read_sweep_file, run_sweep
from springocp.sweep.engine import continuation_tasks
from springocp.sweep.point import CRASH_ENV, solve_point
from springocp.sweep.seal import seal
from springocp.sweep.spec import Plan, Point, SweepSpec, parse_continuation
from springocp.workflows import run_problem

ROOT = Path(__file__).resolve().parents[1]
FIGS = ROOT / "problems" / "sweeps" / "haddadin_2011_figs7_8.sweep.yaml"
CASE_A = ROOT / "problems" / "haddadin_2011_case_a.yaml"


def _spec(continuation: int) -> SweepSpec:
    spec = read_sweep_file(FIGS)
    spec.name, spec.mode, spec.starts, spec.start_count = "continuation_test", "zip", [], 1
    spec.grid = {"joint.sigma": [math.radians(3)] * 2, "motor.velocity_max": [math.radians(20), math.radians(30)],
                 "switching.durations": [[0.15, 0.3], [0.1, 0.2]]}
    spec.metrics, spec.continuation = [], continuation
    return spec


def _record(out: Path, point: Point) -> dict:
    return json.loads((out / "points" / point.folder / "result.json").read_text())


def _run(spec: SweepSpec, out: Path):
    return run_sweep(spec, out, executor=SerialExecutor(), progress=False, figure=False)


@pytest.fixture(scope="module")
def own_starts(tmp_path_factory):
    """The grid solved from its own starts only, each point's saved solves, and a direct reference per link."""
    out = tmp_path_factory.mktemp("continuation") / "own"
    run = _run(_spec(0), out)
    plan = run.plan
    assert run.solves == 2 and [r["state"] for r in run.rows] == ["done", "done"]
    logs = {p.id: Result.read(out / "points" / p.folder).solves for p in plan.points}
    reference = {}
    for p, q in ((plan.points[0], plan.points[1]), (plan.points[1], plan.points[0])):
        problem = springocp.load_problem(plan.problem_path, p.overrides)
        reference[(p.id, q.id)] = run_problem(problem, saved_solves=logs[q.id], verify_result=False)
    return out, plan, reference


def test_continuation_solve_equals_a_direct_warm_start_and_improves_a_local_point(own_starts, tmp_path):
    out0, plan, reference = own_starts
    out = tmp_path / "sweep"
    shutil.copytree(out0, out)
    low, high = plan.points
    before = {p.id: _record(out, p)["objective"] for p in plan.points}
    assert before[low.id] == pytest.approx(-1.35024, abs=1e-5)  # the local cycle of the 20°/s start
    run = _run(_spec(1), out)  # the finished sweep given one continuation pass: only the links solve
    assert run.skipped == 2 and run.solves == 2  # two points, one neighbour each (zip: previous/next)
    assert run.continuation[0]["links"] == 2 and run.continuation[0]["improved"] >= 1
    for p, q in ((low, high), (high, low)):
        record = _record(out, p)["provenance"]["sweep"]
        [entry] = [s for s in record["starts"] if s.get("from")]
        assert entry["from"] == q.id
        assert entry["objective"] == pytest.approx(reference[(p.id, q.id)].objective, rel=1e-9, abs=1e-9)
    data = _record(out, low)
    sweep = data["provenance"]["sweep"]
    assert reference[(low.id, high.id)].objective < before[low.id] - 0.02  # the neighbour's optimum is better
    assert data["objective"] == pytest.approx(reference[(low.id, high.id)].objective, rel=1e-9)
    assert sweep["starts"][sweep["best_start"]]["from"] == high.id
    assert sweep["continuation"]["improved"] and sweep["continuation"]["objective_before"] == before[low.id]
    assert sweep["continuation"]["gain"] == pytest.approx(before[low.id] - data["objective"], rel=1e-12)
    assert data["verification"]["passed"]  # the kept continuation start is verified
    row = run.rows[0]
    assert row["best"] == f"from neighbour {high.folder}" and row["continuation_gain"] > 0.02
    assert row["starts"] == 1 and row["continuation_solves"] == 1
    assert "Improved by continuation (1 points" in (out / "sweep.md").read_text()
    assert "continuation_gain" in (out / "sweep.csv").read_text().splitlines()[0]
    # more passes: only links from points that changed solve; when a pass improves nothing, a re-run solves 0
    more = _run(_spec(3), out)
    assert [(p["links"], p["solves"], p["improved"]) for p in more.continuation] == [(1, 1, 0)]  # improved → high
    assert more.solves == 1
    again = _run(_spec(3), out)
    assert again.solves == 0 and again.continuation == []
    assert [r["objective"] for r in again.rows] == [r["objective"] for r in more.rows]


def test_a_failed_continuation_solve_keeps_the_earlier_best(own_starts, tmp_path):
    out0, plan, _ = own_starts
    out = tmp_path / "sweep"
    shutil.copytree(out0, out)
    before = {p.id: _record(out, p) for p in plan.points}
    for p in plan.points:  # no saved solves to continue from: every continuation solve fails
        (out / "points" / p.folder / "warm_start.npz").unlink()
        seal(out / "points" / p.folder)  # a point without saved solves, not a tampered one
    run = _run(_spec(2), out)
    assert run.solves == 0 and run.continuation[0]["links"] == 2 and run.continuation[0]["improved"] == 0
    assert len(run.continuation) == 1  # nothing improved: no second pass
    for p, row in zip(plan.points, run.rows):
        data = _record(out, p)
        record = data["provenance"]["sweep"]
        [entry] = [s for s in record["starts"] if s.get("from")]
        assert entry["status"] == "error" and "no saved solves" in entry["message"]
        assert data["objective"] == before[p.id]["objective"] and data["success"]
        assert record["best_start"] == 0 and row["best"] == "start 0" and row["state"] == "done"
        assert not (out / "points" / p.folder / "continuation").exists()


def test_retry_failed_solves_failed_links_again_and_replaces_their_entries(own_starts, tmp_path):
    """Links that failed (no saved solves) are not solved by a plain re-run; ``--retry-failed`` solves them
    again once the neighbours' saved solves are back, and their entries are replaced (one per link), equal to
    the direct warm starts."""
    out0, plan, reference = own_starts
    out = tmp_path / "sweep"
    shutil.copytree(out0, out)
    for p in plan.points:
        (out / "points" / p.folder / "warm_start.npz").unlink()
        seal(out / "points" / p.folder)
    assert _run(_spec(1), out).continuation[0]["links"] == 2  # both fail
    for p in plan.points:
        shutil.copy(out0 / "points" / p.folder / "warm_start.npz", out / "points" / p.folder / "warm_start.npz")
        seal(out / "points" / p.folder)
    assert _run(_spec(1), out).solves == 0  # failed links are kept as they are without --retry-failed
    run = run_sweep(_spec(1), out, executor=SerialExecutor(), progress=False, figure=False, retry_failed=True)
    assert run.solves == 2 and run.continuation[0]["links"] == 2
    for p, q in zip(plan.points, reversed(plan.points)):
        [entry] = [s for s in _record(out, p)["provenance"]["sweep"]["starts"] if s.get("from")]
        ref = reference[(p.id, q.id)]
        assert entry["start"] == 1 and entry["status"] == ref.status  # replaced, not appended
        assert entry["objective"] == pytest.approx(ref.objective, rel=1e-9, abs=1e-9)
    # a retry solves again only the links still unsuccessful (here the one the direct warm start fails too)
    unsuccessful = sum(not reference[k].success for k in reference)
    assert run_sweep(_spec(1), out, executor=SerialExecutor(), progress=False, figure=False,
                     retry_failed=True).solves == unsuccessful


def test_an_interrupted_pass_resumes_merging_its_finished_solves(own_starts, tmp_path):
    """A pass interrupted after one of its two solves: the re-run merges that one without solving it again."""
    out0, plan, reference = own_starts
    out = tmp_path / "sweep"
    shutil.copytree(out0, out)
    point_task, solve, link = continuation_tasks(plan_sweep(_spec(1)), out, None)[0]
    assert solve_point(solve)["solves"] == 1  # as a worker would have, before the Ctrl-C
    run = _run(_spec(1), out)
    assert run.solves == 1 and run.continuation[0]["links"] == 2
    for p, q in zip(plan.points, reversed(plan.points)):
        [entry] = [s for s in _record(out, p)["provenance"]["sweep"]["starts"] if s.get("from")]
        assert entry["objective"] == pytest.approx(reference[(p.id, q.id)].objective, rel=1e-9, abs=1e-9)


def test_continuation_on_a_process_pool_survives_a_killed_worker(own_starts, tmp_path, monkeypatch):
    """The same continuation solves on two worker processes, the worker of one of them killed mid-solve
    (springocp.sweep.point's crash hook: only continuation tasks run here, the own starts being finished)."""
    out0, plan, reference = own_starts
    out = tmp_path / "sweep"
    shutil.copytree(out0, out)
    marker = tmp_path / "crashed"
    monkeypatch.setenv(CRASH_ENV, f"{marker}:0")
    run = run_sweep(_spec(1), out, executor=PoolExecutor(2), progress=False, figure=False)
    assert marker.exists() and run.restarts == 1 and run.solves == 2
    for p, q in zip(plan.points, reversed(plan.points)):
        [entry] = [s for s in _record(out, p)["provenance"]["sweep"]["starts"] if s.get("from")]
        assert entry["objective"] == pytest.approx(reference[(p.id, q.id)].objective, rel=1e-9, abs=1e-9)


def test_neighbours_of_a_product_grid_and_a_zip():
    spec = SweepSpec(problem=CASE_A, fixed={"collocation.intervals": 40},
                     grid={"motor.velocity_max": [1.0, 2.0, 3.0], "motor.velocity_min": [-1.0, -2.0]})
    plan: Plan = plan_sweep(spec)
    at = {(p.parameters["motor.velocity_max"], p.parameters["motor.velocity_min"]): p for p in plan.points}
    near = plan.neighbours()
    for (v, w), p in at.items():  # one step in one key, by the grid's own order (independent enumeration)
        expected = {at[(v2, w2)].id for (v2, w2) in at
                    if (v2 == v and abs([-1.0, -2.0].index(w2) - [-1.0, -2.0].index(w)) == 1)
                    or (w2 == w and abs([1.0, 2.0, 3.0].index(v2) - [1.0, 2.0, 3.0].index(v)) == 1)}
        assert {q.id for q in near[p.id]} == expected
    assert sum(len(n) for n in near.values()) == 2 * (2 * 2 + 3 * 1)  # links: 2 per edge of the 3×2 grid
    spec.mode, spec.grid = "zip", {"motor.velocity_max": [1.0, 2.0, 3.0]}
    zipped = plan_sweep(spec)
    assert [[q.index for q in zipped.neighbours()[p.id]] for p in zipped.points] == [[1], [0, 2], [1]]


def test_continuation_key_and_flag():
    assert [parse_continuation(v, "c") for v in (True, False, {"passes": 5}, {}, 2)] == [3, 0, 5, 3, 2]
    for bad in ({"rounds": 2}, -1, "yes"):
        with pytest.raises(springocp.problem.ProblemError):
            parse_continuation(bad, "sweep.continuation")


def test_cli_continuation_end_to_end(tmp_path, capsys):
    """``springocp sweep`` with a sweep file's ``continuation: {passes: 1}`` and with ``--continuation``: Haddadin
    case A (the optimum −8·θ̇_max at every point, ~0.1 s a solve), 3 points in a row: 4 neighbour links."""
    from springocp.cli import main

    sweep_file = tmp_path / "a.sweep.yaml"
    sweep_file.write_text(f"sweep:\n  problem: {CASE_A}\n  set: {{collocation.intervals: 40}}\n"
                          "  grid: {motor.velocity_max: '1,2,3'}\n  continuation: {passes: 1}\n")
    out = tmp_path / "file"
    assert main(["sweep", str(sweep_file), "--serial", "--quiet", "--no-figure", "--out", str(out)]) == 0
    assert "continuation pass 1: 4 solves of 4 neighbour links, 0 points improved" in capsys.readouterr().out
    rows = (out / "sweep.csv").read_text().splitlines()
    header = rows[0].split(",")
    solves = [int(line.split(",")[header.index("continuation_solves")]) for line in rows[1:]]
    assert solves == [1, 2, 1]
    for line in rows[1:]:
        cells = dict(zip(header, line.split(",")))
        assert cells["best"] == "start 0" and float(cells["continuation_gain"]) == 0.0
        assert float(cells["objective"]) == pytest.approx(-8 * float(cells["motor.velocity_max"]), rel=1e-6)
    assert main(["sweep", str(sweep_file), "--serial", "--quiet", "--no-figure", "--continuation",
                 "--out", str(out)]) == 0  # 3 passes allowed now, but every link is solved: nothing runs
    assert "0 solved now (0 solves)" in capsys.readouterr().out
    assert main(["sweep", str(CASE_A), "--grid", "motor.velocity_max=1", "--continuation", "-2",
                 "--out", str(tmp_path / "bad")]) == 2
    assert "--continuation" in capsys.readouterr().err
    sweep_file.write_text(sweep_file.read_text().replace("{passes: 1}", "maybe"))
    assert main(["sweep", str(sweep_file), "--out", str(tmp_path / "bad")]) == 2
    assert "sweep.continuation" in capsys.readouterr().err
