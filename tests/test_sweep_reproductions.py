"""The reproductions on the sweep engine, quick variants: a Haddadin Figs. 7–8 point from two starts, the
Schmit & Okada λ₁ sweep at two λ₁ on the coarse grid (serial executor, so each test is one process), the
sweep tables' per-point start counts, dotted metrics and ``verify: false``.

The full grids are planned (every point and start validated) in tests/test_sweep.py.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from springocp.reproduce import haddadin_2011 as had
from springocp.reproduce import schmit_okada_2013 as so
from springocp.sweep import SerialExecutor, SweepSpec, plan_sweep, run_sweep
from springocp.sweep.tables import _metric, starts_summary

ROOT = Path(__file__).resolve().parents[1]
CASE_A = ROOT / "problems" / "haddadin_2011_case_a.yaml"


def test_haddadin_speed_gain_point_best_of_two_starts(tmp_path):
    sweep = had.speed_gain_sweep(tmp_path / "grid", velocities_deg=[65], sigmas_deg=[9], starts=2,
                                 executor=SerialExecutor())
    assert sweep["velocities_deg"] == [65] and sweep["sigmas_deg"] == [9] and sweep["starts"] == 2
    cell = sweep["cells"][9][0]
    assert cell["status"] == "Solve_Succeeded" and 1 <= cell["starts_at_best"] <= 2
    # gain of one strike-out/throw cycle: between 2 and the velocity-source bound 4 (measured 3.38)
    assert 2.0 < cell["speed_gain"] < 4.0
    assert cell["link_velocity_final"] == pytest.approx(cell["speed_gain"] * math.radians(65), rel=1e-15)
    record = json.loads((tmp_path / "grid" / "points" / cell["point"] / "result.json").read_text())
    starts = record["provenance"]["sweep"]["starts"]
    assert [s["overrides"] for s in starts] == [[], ["switching.durations=[0.1, 0.2]"]]
    best = record["provenance"]["sweep"]["best_start"]
    assert record["objective"] == min(s["objective"] for s in starts if s["success"]) == starts[best]["objective"]
    assert record["verification"] is not None  # the kept start is verified (the others are not)
    assert "(" + f"{cell['starts_at_best']}/2)" in had.speed_gain_markdown(sweep)
    assert "Starts reaching the best objective" in (tmp_path / "grid" / "sweep.md").read_text()
    # a re-run resumes: nothing solved again
    again = had.speed_gain_sweep(tmp_path / "grid", velocities_deg=[65], sigmas_deg=[9], starts=2,
                                 executor=SerialExecutor())
    assert again["run"]["skipped"] == 1 and again["run"]["solves"] == 0


def test_schmit_okada_lambda_sweep_quick(tmp_path):
    sweep = so.lambda_sweep(tmp_path / "lam", quick=True, executor=SerialExecutor(), lambdas=[0.02, 20.0])
    assert [s["lambda"] for s in sweep] == [0.02, 20.0] and all(s["success"] for s in sweep)
    assert sweep[0]["curvature"] > 100 * sweep[1]["curvature"] > 0  # larger λ₁, straighter spring 1 (Fig. 6)
    assert sweep[1]["cost_actuator"] >= sweep[0]["cost_actuator"] * (1 - 1e-3)  # straighter costs a little
    assert len(sweep[0]["q"]) == len(sweep[0]["w"]) > 10
    rows = (tmp_path / "lam" / "sweep.csv").read_text().splitlines()
    assert rows[0].split(",")[-3:] == ["cost_actuator", "details.springs.joint1.curvature", "state"]


def test_dotted_metrics_and_starts_summary():
    data = {"metrics": {"a": 1}, "details": {"springs": {"j": {"curvature": 2}}, "list": [5, 6]}}
    assert _metric(data, "a") == 1.0 and _metric(data, "details.springs.j.curvature") == 2.0
    assert _metric(data, "details.list.1") == 6.0 and _metric(data, "details.nope") is None
    assert _metric(data, "missing") is None
    plan = plan_sweep(SweepSpec(problem=CASE_A, grid={"motor.velocity_max": [1.0, 2.0, 3.0]}, start_count=3))
    table = [{"motor.velocity_max": p.parameters["motor.velocity_max"], "state": "done", "starts_at_best": k}
             for p, k in zip(plan.points, (3, 1, 3))]
    lines = starts_summary(plan, table)
    assert "3 at 2 points, 1 at 1 point" in lines[1]
    assert "motor.velocity_max=2" in lines[2]
    one = plan_sweep(SweepSpec(problem=CASE_A, grid={"motor.velocity_max": [1.0]}))
    assert starts_summary(one, [{"state": "done", "starts_at_best": 1}]) == []


def test_verify_false_skips_the_verification(tmp_path):
    spec = SweepSpec(problem=CASE_A, fixed={"collocation.intervals": 40}, grid={"motor.velocity_max": [1.0]},
                     verify=False)
    run = run_sweep(spec, tmp_path, executor=SerialExecutor(), progress=False, figure=False)
    assert run.success
    data = json.loads(next(tmp_path.glob("points/*/result.json")).read_text())
    assert data["verification"] is None
    assert abs(data["objective"] + 8.0) < 1e-6
    assert json.loads((tmp_path / "sweep.json").read_text())["verify"] is False


def test_haddadin_continuation_from_grid_neighbours(tmp_path):
    sweep = had.speed_gain_sweep(tmp_path / "grid", velocities_deg=[65, 80], sigmas_deg=[9], starts=1,
                                 executor=SerialExecutor())
    before = [c["speed_gain"] if c and c["speed_gain"] is not None else -math.inf for c in sweep["cells"][9]]
    assert max(before) > 2.0
    summary = had.continuation(sweep, tmp_path / "cont", executor=SerialExecutor(), passes=1)
    solved = sum(g > -math.inf for g in before)
    assert summary["passes"][0]["points"] == solved  # each solved point seeds its one neighbour
    after = [c["speed_gain"] for c in sweep["cells"][9]]
    assert all(a >= b for a, b in zip(after, before))  # a cell only ever takes a better optimum
    for cell in sweep["cells"][9]:
        if cell.get("continued_from"):
            assert cell["continued_from"][0] == 9 and (cell["multistart_gain"] or 0) < cell["speed_gain"]
            assert "†" in had.speed_gain_markdown(sweep)
