"""Multi-start for every problem, warm starts from a saved result, the progress line (issue 10, items 1, 5).

References: each start re-solved alone from the overrides it records (a separate load and solve, in this
process, not the pool); case A's closed form 2kθ̇_max reached from random collocation starts; the saved
solution re-solved to the same objective within two iterations.
"""

from __future__ import annotations

import io
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

import springocp
from springocp.cli import main
from springocp.report import Result
from springocp.workflows.multistart import BEST_RTOL, at_best, start_changes

ROOT = Path(__file__).resolve().parents[1]
ARM = str(ROOT / "problems" / "arm_3dof_waypoints.yaml")
CASE_A = str(ROOT / "problems" / "haddadin_2011_case_a.yaml")


@pytest.fixture(scope="module")
def arm_starts():
    problem = springocp.load_problem(ARM, ["multistart.starts=4", "multistart.workers=2"])
    return springocp.solve_problem(problem)


def test_multistart_reports_every_start_and_keeps_the_best(arm_starts):
    ms = arm_starts.details["multistart"]
    objectives = [s["objective"] for s in ms["starts"]]
    assert [s["start"] for s in ms["starts"]] == [0, 1, 2, 3]
    assert all(s["success"] for s in ms["starts"])
    assert arm_starts.objective == pytest.approx(min(objectives), rel=1e-9)
    assert ms["starts_at_best"] == sum(abs(o - min(objectives)) <= BEST_RTOL * max(1, abs(min(objectives)))
                                       for o in objectives)
    # the landscape has (at least) two basins, and the default start (the cheapest IK chain by the start
    # trajectory's rigid effort) is in the better one
    assert max(objectives) > 1.5 * min(objectives)
    assert objectives[0] <= min(objectives) * (1 + 1e-6)
    assert arm_starts.verification["passed"]
    assert arm_starts.metrics["starts"] == 4


def test_each_start_reruns_alone_from_its_overrides(arm_starts):
    for record in arm_starts.details["multistart"]["starts"][1:3]:
        again = springocp.solve_problem(springocp.load_problem(ARM, record["overrides"]))
        assert again.objective == pytest.approx(record["objective"], rel=1e-8)


def test_best_start_comes_back_from_its_worker(arm_starts):
    """The best start's result, as its pool worker returned it, equals a separate solve of that start alone
    (objective, node positions, iterations), and keeps the worker's solves for a later warm start."""
    ms = arm_starts.details["multistart"]
    best = ms["starts"][ms["best_start"]]
    alone = springocp.solve_problem(springocp.load_problem(ARM, best["overrides"]))
    assert arm_starts.objective == pytest.approx(alone.objective, rel=1e-9)
    np.testing.assert_allclose(arm_starts.arrays["q_nodes"], alone.arrays["q_nodes"], atol=1e-8)
    assert arm_starts.iterations == alone.iterations == best["iterations"]
    warm = springocp.solve_problem(springocp.load_problem(ARM), saved_solves=arm_starts.solves)
    assert warm.iterations <= 2 and warm.objective == pytest.approx(alone.objective, rel=1e-9)


def test_starts_are_deterministic_and_independent_of_the_workers():
    problem = springocp.load_problem(ARM, ["multistart.starts=3", "multistart.seed=5"])
    assert start_changes(problem, 1) == start_changes(problem, 1)
    assert start_changes(problem, 1) != start_changes(problem, 2)
    assert start_changes(problem, 0) == {}
    other = springocp.load_problem(ARM, ["multistart.starts=3", "multistart.seed=6"])
    assert start_changes(problem, 1) != start_changes(other, 1)


def test_collocation_random_starts_reach_the_closed_form():
    """Case A from random piecewise-linear controls: every start reaches 2kθ̇_max (Haddadin 2011, eq. 11)."""
    problem = springocp.load_problem(CASE_A, ["collocation.intervals=80", "multistart.starts=3",
                                              "multistart.workers=1"])
    result = springocp.solve_problem(problem)
    ms = result.details["multistart"]
    assert ms["starts"][1]["overrides"][0].startswith("collocation.initial_guess=")
    analytic = result.metrics["analytic_link_velocity"]
    for start in ms["starts"]:
        assert start["success"]
        assert -start["objective"] == pytest.approx(analytic, rel=2e-3)


def test_warm_start_from_a_saved_result(tmp_path):
    first = springocp.solve_problem(springocp.load_problem(ARM))
    first.write(tmp_path / "a", figures=False)
    saved = Result.read(tmp_path / "a")
    assert saved.solves is not None and saved.solves.entries
    again = springocp.solve_problem(springocp.load_problem(ARM), saved_solves=saved.solves)
    assert again.iterations <= 2
    assert again.objective == pytest.approx(first.objective, rel=1e-9)
    assert again.details["warm_start"]["matched"] >= 1


def test_warm_start_cli_and_its_errors(tmp_path, capsys):
    out = tmp_path / "a"
    assert main(["solve", CASE_A, "--set", "collocation.intervals=60", "--out", str(out), "--no-figures",
                 "--quiet"]) == 0
    assert main(["solve", CASE_A, "--set", "collocation.intervals=60", "--out", str(tmp_path / "b"),
                 "--no-figures", "--quiet", "--warm-start", str(out)]) == 0
    first = json.loads((out / "result.json").read_text())
    second = json.loads((tmp_path / "b" / "result.json").read_text())
    assert second["objective"] == pytest.approx(first["objective"], rel=1e-9)
    assert second["iterations"] <= 2 < first["iterations"]
    assert second["provenance"]["warm_start"] == str(out.resolve())
    capsys.readouterr()
    (out / "warm_start.npz").unlink()
    assert main(["solve", CASE_A, "--out", str(tmp_path / "c"), "--warm-start", str(out)]) == 2
    assert "--warm-start" in capsys.readouterr().err
    assert main(["solve", CASE_A, "--out", str(tmp_path / "c"), "--starts", "0"]) == 2
    assert "--starts: must be ≥ 1" in capsys.readouterr().err


def test_progress_line_does_not_change_the_solve(monkeypatch):
    from springocp.solve.progress import reporting

    problem = springocp.load_problem(CASE_A, ["collocation.intervals=60"])
    quiet = springocp.solve_problem(problem)
    stream = io.StringIO()
    monkeypatch.setattr(sys, "stderr", stream)
    with reporting(True):
        loud = springocp.solve_problem(problem)
    text = stream.getvalue()
    assert "objective" in text and "violation" in text
    assert loud.objective == quiet.objective and loud.iterations == quiet.iterations


def test_at_best_is_relative_above_one():
    assert at_best(100.0 * (1 + 0.5e-6), 100.0)
    assert not at_best(100.0 * (1 + 2e-6), 100.0)
    assert not at_best(math.nan, 1.0)
