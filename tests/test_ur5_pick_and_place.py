"""The UR5 pick-and-place a new user writes from the README (issue 10's done-when).

- The file's default multi-start (4 starts) reaches within 1 % of the best of 20 seeded starts
  (tests/references/ur5_pick_and_place_best_of_20.json, made by tests/references/make_references.py:
  an independent, 5× larger search), read from the record the records test re-solves.
- The URDF's limits hold between samples (the records test re-samples the record's solve).
- Both formulations from the same start: the reduced one warm-started at the joint optimum stays there
  (the spring parameters eliminated in closed form give the same cost at the same trajectory).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import springocp

ROOT = Path(__file__).resolve().parents[1]
FILE = ROOT / "problems" / "ur5_pick_and_place.yaml"
RECORD = ROOT / "tests" / "records" / "ur5_pick_and_place__multistart.json"
BEST_OF_20 = ROOT / "tests" / "references" / "ur5_pick_and_place_best_of_20.json"


def test_default_multistart_within_one_percent_of_the_best_of_20():
    record = json.loads(RECORD.read_text())
    reference = json.loads(BEST_OF_20.read_text())
    assert record["success"]
    assert reference["best_objective"] <= record["objective"] * (1 + 1e-6)  # 20 starts include the 4
    assert record["objective"] <= 1.01 * reference["best_objective"]
    # the search is not trivial: the 20 starts do not all agree
    objectives = [s["objective"] for s in reference["starts"] if s["status"] == "Solve_Succeeded"]
    assert max(objectives) > 1.05 * min(objectives)


def test_file_states_upright_tool_and_robot_limits():
    problem = springocp.load_problem(FILE)
    assert problem.multistart.starts == 4
    assert problem.constraints.use_robot_limits and problem.constraints.continuous_limits
    assert all(stop.orientation is not None for stop in problem.constraints.frame_stops)


@pytest.mark.slow
def test_reduced_stays_at_the_joint_optimum():
    """One start (the record's best) in the joint formulation, then the reduced formulation started at its
    trajectory: the same objective (1e-6) within a few iterations."""
    record = json.loads(RECORD.read_text())
    own = [s for s in json.loads(BEST_OF_20.read_text())["starts"] if s["start"] < 4]  # the file's 4 starts
    best = min(own, key=lambda s: s["objective"])["start"]
    joint = springocp.solve_problem(springocp.load_problem(FILE, [f"multistart.only={best}"]))
    assert joint.success
    assert joint.objective == pytest.approx(record["objective"], rel=1e-6)
    reduced_problem = springocp.load_problem(FILE, [f"multistart.only={best}", "formulation=reduced"])
    from springocp.workflows.multibody_trajectory import run

    reduced = run(reduced_problem, warm_start=joint)
    assert reduced.success
    assert reduced.objective == pytest.approx(joint.objective, rel=1e-6)
