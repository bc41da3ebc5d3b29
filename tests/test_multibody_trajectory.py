"""Minimum-torque Hermite trajectories: a closed-form optimum, grid refinement, the solve command."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from springocp import solve_problem
from springocp.problem import load_problem, validate_problem

ROOT = Path(__file__).resolve().parents[1]
ARM = ROOT / "problems" / "arm_3dof_waypoints.yaml"


def slider_problem(mass=2.0, distance=0.3, horizon=1.5, intervals=6, **extra) -> dict:
    """A 1-DOF vertical slider moved rest to rest by ``distance`` against gravity."""
    data = {
        "kind": "multibody_trajectory",
        "name": "slider",
        "robot": {"gravity": [0, 0, -9.81], "chain": {"joints": [
            {"name": "z", "type": "prismatic", "axis": [0, 0, 1], "body": {"mass": mass}}]}},
        "horizon": horizon,
        "trajectory": {"intervals": intervals, "quadrature_points": 3},
        "constraints": {"initial_state": {"q": [0.0], "qd": [0.0]}, "final_state": {"q": [distance], "qd": [0.0]}},
    }
    data.update(extra)
    return data


def test_one_dof_closed_form():
    """min ½∫(m q̈ + m g)² dt, rest to rest over D in T: Euler–Lagrange gives q'''' = 0, so the cubic
    q = D(3s² − 2s³) is optimal (and exactly representable by the Hermite spline) with
    C* = ½ m² ∫q̈² dt + ½ m² g² T = 6 m² D² / T³ + ½ m² g² T  (∫q̈ dt = 0 rest to rest)."""
    m, D, T, g = 2.0, 0.3, 1.5, 9.81
    result = solve_problem(validate_problem(slider_problem(m, D, T)))
    assert result.success
    expected = 6 * m**2 * D**2 / T**3 + 0.5 * m**2 * g**2 * T
    assert abs(result.objective - expected) / expected < 1e-9
    t, q = result.arrays["t"], result.arrays["q"][:, 0]
    s = t / T
    np.testing.assert_allclose(q, D * (3 * s**2 - 2 * s**3), atol=1e-7)


def test_arm_optimum_converges_under_grid_refinement():
    costs = []
    for n in (24, 48, 96):
        problem = load_problem(ARM, [f"trajectory.intervals={n}"])
        result = solve_problem(problem)
        assert result.success, result.status
        costs.append(result.objective)
    # finer Hermite splines contain coarser ones: the optimum does not rise (the problem is non-convex,
    # so a coarse grid may sit in a worse local optimum), and from 48 to 96 intervals it has converged
    assert costs[1] <= costs[0] * (1 + 1e-6) and costs[2] <= costs[1] * (1 + 1e-6)
    assert abs(costs[2] - costs[1]) / costs[2] < 5e-3


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "springocp.cli", *args], capture_output=True, text=True)


def test_solve_command_writes_documented_files(tmp_path):
    out = tmp_path / "arm"
    run = _cli("solve", str(ARM), "--out", str(out))
    assert run.returncode == 0, run.stderr
    result = json.loads((out / "result.json").read_text())
    for key in ("problem", "status", "success", "objective", "formulation", "iterations", "build_time_s",
                "solve_time_s", "nlp", "metrics", "arrays", "figures"):
        assert key in result
    assert result["success"] is True and result["status"] == "Solve_Succeeded"
    assert result["nlp"]["variables"] > 0 and result["nlp"]["jacobian_nonzeros"] > 0
    arrays = np.load(out / result["arrays"]["file"])
    assert arrays["q"].shape[1] == 3 and arrays["u"].shape == arrays["q"].shape
    # the end effector is at the waypoints during the stops
    stops = yaml.safe_load(ARM.read_text())["constraints"]["frame_stops"]
    for stop in stops:
        inside = (arrays["t"] >= stop["window"][0]) & (arrays["t"] <= stop["window"][1])
        np.testing.assert_allclose(arrays["frame_path"][inside], np.tile(stop["position"], (inside.sum(), 1)),
                                   atol=1e-6)
    # periodic
    np.testing.assert_allclose(arrays["q"][0], arrays["q"][-1], atol=1e-8)
    for name in result["figures"]:
        assert (out / name).stat().st_size > 1000


def test_failed_solve_reports_status_and_exits_1(tmp_path):
    out = tmp_path / "fail"
    out.mkdir()
    (out / "result.json").write_text('{"success": true}')  # a stale result must not survive
    run = _cli("solve", str(ARM), "--out", str(out), "--set", "solver.max_iter=2", "--no-figures")
    assert run.returncode == 1
    assert "Maximum_Iterations_Exceeded" in run.stderr
    result = json.loads((out / "result.json").read_text())
    assert result["success"] is False and result["status"] == "Maximum_Iterations_Exceeded"


@pytest.mark.parametrize("formulation", ["joint", "reduced"])
def test_urdf_robot_problem(tmp_path, formulation):
    """A URDF robot (UR5) through the same pipeline: short rest-to-rest motion with a spring on one joint."""
    data = {
        "kind": "multibody_trajectory",
        "name": "ur5_rest_to_rest",
        "robot": {"urdf": str(ROOT / "tests" / "data" / "urdf" / "ur5_robot.urdf")},
        "horizon": 1.0,
        "trajectory": {"intervals": 5, "quadrature_points": 2},
        "springs": [{"joint": "shoulder_lift_joint", "type": "linear", "range": [-2.0, 0.5]}],
        "constraints": {"initial_state": {"q": [0, -1.2, 1.0, 0, 0, 0], "qd": [0] * 6},
                        "final_state": {"q": [0.5, -0.8, 0.6, 0, 0, 0], "qd": [0] * 6}},
        "formulation": formulation,
    }
    result = solve_problem(validate_problem(data))
    assert result.success
    assert result.metrics["cost_actuator"] < result.metrics["cost_no_spring"]
