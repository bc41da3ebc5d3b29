"""Springs that fit the motion: ``range: auto``, the singular-direction ridge, the split of the objective.

Independent references: the motion re-sampled from the cubic Hermite formulas (tests/test_robot_limits.py),
the curvature ½λ(1/(q_hi − q_lo))∫w''²dq integrated from the exported spring profile by finite
differences, the effort from ``pinocchio.rnea`` on a fine grid, and the eigen-decomposition of a
normal matrix built here.
"""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yaml

from springocp import load_problem, solve_problem
from springocp.model.springs import make_spring_basis
from springocp.problem import validate_problem
from springocp.workflows import multibody_trajectory as mt

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_robot_limits import hermite_motion  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SO = ROOT / "problems" / "schmit_okada_2013_3dof.yaml"
UR5 = ROOT / "problems" / "ur5_springs_electrical.yaml"
QUICK = ["trajectory.intervals=20", "formulation=joint"]
AUTO = [f"springs[{i}].range=auto" for i in range(3)]


def planar_arm(range_="auto", curvature=0.0, continuous=False, **spring) -> dict:
    """A 2-DOF arm in the vertical xz plane (the issue's planar arm), stopped in its plane."""
    return {
        "kind": "multibody_trajectory", "name": "planar2",
        "robot": {"gravity": [0, 0, -9.81], "chain": {"joints": [
            {"name": "shoulder", "axis": [0, 1, 0], "limits": {"position": [-3.0, 3.0]},
             "body": {"mass": 1.0, "com": [0.25, 0, 0], "inertia": [0.001, 0.02, 0.02]}},
            {"name": "elbow", "axis": [0, 1, 0], "placement": {"xyz": [0.5, 0, 0]}, "limits": {"position": [-2.8, 2.8]},
             "body": {"mass": 0.6, "com": [0.2, 0, 0], "inertia": [0.001, 0.01, 0.01]}}],
            "frames": [{"name": "tip", "parent": "elbow", "placement": {"xyz": [0.4, 0, 0]}}]}},
        "horizon": 2.0, "trajectory": {"intervals": 20},
        "springs": [{"joint": j, "range": range_, "curvature_weight": curvature, **spring}
                    for j in ("shoulder", "elbow")],
        "constraints": {"periodic": True, "continuous_limits": continuous, "frame_stops": [
            {"frame": "tip", "position": [0.6, -0.3], "axes": ["x", "z"], "window": [0.0, 0.3]},
            {"frame": "tip", "position": [0.3, 0.5], "axes": ["x", "z"], "window": [1.0, 1.3]}]},
    }


# --- range: auto -----------------------------------------------------------------------------------------
def test_auto_range_is_the_motion_plus_its_margin():
    """On a fixed (initial) trajectory no refit happens: each range is [min q − m, max q + m] of the motion
    re-sampled here, m = max(0.1 (max q − min q), 0.01), clipped to the joint limits."""
    problem = load_problem(SO, QUICK + AUTO + ["trajectory.fixed=true", "formulation=reduced"])
    result = solve_problem(problem)
    assert result.success
    _, q, _, _ = hermite_motion(np.asarray(result.details["node_positions"]),
                                np.asarray(result.details["node_scaled_velocities"]), problem.horizon, 200)
    for i, joint in enumerate(problem.robot.chain.joints):
        spring = result.details["springs"][joint.name]
        a, b = q[i].min(), q[i].max()
        pad = max(0.1 * (b - a), 0.01)
        expected = [max(a - pad, joint.limits.position[0]), min(b + pad, joint.limits.position[1])]
        assert spring["range_auto"]
        np.testing.assert_allclose(spring["range"], expected, atol=1e-9)


def test_auto_range_follows_the_optimum_and_fits_the_spring_to_the_torque():
    """The issue's planar arm: with ``range: limits`` most Hermite intervals are never visited and the
    spring grows bumps several times the largest torque there; with the default (auto) every interval is
    visited and the spring stays of the torque's size. The optimum is inside the refitted ranges."""
    limits = solve_problem(validate_problem(planar_arm("limits", 1e-3, ridge="singular")))
    auto = solve_problem(validate_problem(planar_arm(curvature=1e-3, continuous=True, ridge="singular")))
    assert limits.success and auto.success
    assert any("never visits" in w for w in limits.details["warnings"])
    assert not any("never visits" in w for w in auto.details["warnings"])
    assert auto.details["spring_range_refit"]["refitted"]  # the optimum left the initial trajectory's range
    for j, name in enumerate(("shoulder", "elbow")):
        peak_u0 = np.abs(auto.arrays["u0"][:, j]).max()
        assert np.abs(auto.arrays[f"spring_{name}_w"]).max() <= 1.5 * peak_u0
        lo, hi = auto.details["springs"][name]["range"]
        assert lo - 1e-7 <= auto.arrays["q"][:, j].min() and auto.arrays["q"][:, j].max() <= hi + 1e-7
    bumps = np.abs(limits.arrays["spring_shoulder_w"]).max() / np.abs(limits.arrays["u0"][:, 0]).max()
    assert bumps > 3


def test_springs_that_exploit_the_quadrature_are_reported():
    """At λ = 0 a spring can vary between the positions the quadrature points visit: the NLP's effort
    then understates the effort of the motion. The result says so, with both numbers; the 16-point
    figure is what ``pinocchio.rnea`` on a fine grid gives."""
    problem = validate_problem(planar_arm("limits", 0.0))
    result = solve_problem(problem)
    assert result.success
    assert any("quadrature points only" in w for w in result.details["warnings"])
    m = result.metrics
    assert m["cost_actuator_fine"] > 1.05 * m["cost_actuator"]
    robot = mt.build_robot(problem)
    model, data = robot.model, robot.model.createData()
    t, q, qd, qdd = hermite_motion(np.asarray(result.details["node_positions"]),
                                   np.asarray(result.details["node_scaled_velocities"]), problem.horizon, 400)
    u = np.column_stack([pin.rnea(model, data, q[:, k], qd[:, k], qdd[:, k]) for k in range(t.size)])
    for j, name in enumerate(("shoulder", "elbow")):
        s = result.details["springs"][name]
        u[j] -= make_spring_basis("hermite", *s["range"], intervals=len(s["nodes"]) - 1).values(s["parameters"], q[j])
    fine = 0.5 * np.trapezoid((u**2).sum(axis=0), t)
    assert fine == pytest.approx(m["cost_actuator_fine"], rel=2e-2)


# --- the ridge -------------------------------------------------------------------------------------------
def test_ridge_acts_only_on_the_singular_directions():
    """R = εκ(diag P + 10⁻⁴I): zero (up to the floor) on parameters the motion determines, εκ on the
    ones it does not; K + R positive definite."""
    basis = make_spring_basis("hermite", 0.0, 1.0, intervals=4)
    q = np.linspace(0.02, 0.45, 40)  # the motion visits intervals 0 and 1 only
    Psi = basis.evaluate(q)
    K = Psi.T @ Psi * 0.01
    R = mt.spring_ridge(K, np.zeros_like(K), 1e-8)
    kappa = np.diag(K).max()
    d = np.diag(R) / (1e-8 * kappa)
    assert np.count_nonzero(R - np.diag(np.diag(R))) == 0  # diagonal: the reduced closed form stays banded
    np.testing.assert_allclose(d[:6], 1e-4, rtol=1e-6)  # nodes 0-2 (value, slope): the visited intervals fix them
    np.testing.assert_allclose(d[6:], 1 + 1e-4, rtol=1e-6)  # nodes 3, 4: only the ridge defines them
    assert np.linalg.eigvalsh(K + R).min() > 0 and np.linalg.eigvalsh(K).min() < 1e-14 * kappa
    assert np.all(mt.spring_ridge(K, np.zeros_like(K), 0.0) == 0)
    # with a curvature term K + λΓ is regular: only the floor is left
    G = 0.1 * basis.curvature_gram()
    assert np.allclose(np.diag(mt.spring_ridge(K, G, 1e-8)), 1e-12 * np.diag(K + G).max())


RIDGE_CASES = {
    "schmit_okada": (SO, QUICK, [f"springs[{i}]" for i in range(3)]),
    "ur5_effort": (UR5, ["transcription.hermite_time.intervals=15", "cost=[{term: effort}]"],
                   [f"actuation[{i}].parallel" for i in (1, 2)]),
    "ur5_electrical": (UR5, ["transcription.hermite_time.intervals=15"], [f"actuation[{i}].parallel" for i in (1, 2)]),
}


@pytest.mark.slow
@pytest.mark.parametrize("case", list(RIDGE_CASES))
def test_halving_the_ridge_leaves_every_shipped_optimum(case):
    """Every shipped spring problem (coarse grids) with ``ridge: singular``: halving ε moves the optimum
    by < 1e-6 relative (measured 3e-9, 5e-10, 2e-9); the former uniform ridge εTI moves the Schmit &
    Okada optimum by 7e-6."""
    path, base, keys = RIDGE_CASES[case]

    def solve(eps, kind="singular", warm=None):
        sets = [f"{k}.ridge={kind}" for k in keys] + [f"{k}.regularization={eps}" for k in keys]
        r = solve_problem(load_problem(path, base + sets), saved_solves=warm)
        assert r.success, r.status
        return r

    # the halved ridge from the full ridge's optimum (the same NLP structure): how far the optimum moves,
    # not which of two nearby local optima a cold start reaches (the UR5 electrical problem has two within
    # 5e-5, reached by the two derivative paths)
    full = solve(1e-8)
    half = solve(5e-9, warm=full.solves)
    assert abs(full.objective - half.objective) <= 1e-6 * abs(full.objective)
    terms = full.metrics["objective_terms"]
    assert terms["ridge"] <= 1e-7 * abs(full.objective)
    if case == "schmit_okada":
        uniform = abs(solve(1e-8, "uniform").objective - solve(5e-9, "uniform").objective) / full.objective
        assert uniform > 1e-6


def test_unvisited_intervals_at_zero_curvature_stay_defined_and_the_ridge_small():
    """λ = 0 and a range the motion covers in part (the case of tests/test_schmit_okada.py): the singular
    ridge defines the spring on the unvisited intervals, is a negligible part of the objective, and
    halving it does not move the optimum."""
    base = ["trajectory.fixed=true", "formulation=reduced", "springs[0].range=[-3.0, 3.0]",
            "trajectory.initial_guess.candidates=1",  # the start from the middle of the limits
            "springs[0].curvature_weight=0"] + [f"springs[{i}].ridge=singular" for i in range(3)]
    full = solve_problem(load_problem(SO, QUICK + base))
    half = solve_problem(load_problem(SO, QUICK + base + [f"springs[{i}].regularization=5e-9" for i in range(3)]))
    assert any("never visits" in w for w in full.details["warnings"])
    y = np.asarray(full.details["springs"]["joint1"]["parameters"])
    assert np.all(np.isfinite(y)) and np.all(y[:8] == 0)  # nodes 0-3 (intervals 0-3 unvisited): pulled to zero
    assert abs(full.objective - half.objective) <= 1e-9 * full.objective
    assert full.metrics["objective_terms"]["ridge"] <= 1e-9 * full.objective


# --- the objective's terms -------------------------------------------------------------------------------
def test_objective_terms_add_up_and_match_independent_integrals():
    result = solve_problem(load_problem(SO, QUICK))
    assert result.success
    terms = result.metrics["objective_terms"]
    assert set(terms) == {"effort", "curvature", "ridge", "others"}
    assert sum(terms.values()) == pytest.approx(result.objective, rel=1e-12)
    assert abs(terms["others"]) <= 1e-10 * result.objective
    assert terms["effort"] == pytest.approx(result.metrics["cost_actuator"], rel=1e-12)
    lam = yaml.safe_load(SO.read_text())["springs"][0]["curvature_weight"]
    curvature = 0.0
    for name, spring in result.details["springs"].items():
        qs, w = result.arrays[f"spring_{name}_q"], result.arrays[f"spring_{name}_w"]
        fine_q = np.linspace(qs[0], qs[-1], 40001)
        fine_w = make_spring_basis("hermite", *spring["range"], intervals=len(spring["nodes"]) - 1).values(
            spring["parameters"], fine_q)
        np.testing.assert_allclose(np.interp(qs, fine_q, fine_w), w, atol=1e-9 * np.abs(w).max())
        d2 = np.gradient(np.gradient(fine_w, fine_q), fine_q)
        curvature += 0.5 * lam * np.trapezoid(d2[2:-2] ** 2, fine_q[2:-2]) / (qs[-1] - qs[0])
        ridge = np.asarray(spring["ridge"])
        assert ridge.shape == (len(spring["parameters"]),)
    assert terms["curvature"] == pytest.approx(curvature, rel=1e-3)
    ridge = sum(0.5 * np.dot(s["ridge"], np.square(s["parameters"])) for s in result.details["springs"].values())
    assert terms["ridge"] == pytest.approx(ridge, rel=1e-9)


def test_solve_command_writes_the_terms_and_the_ranges(tmp_path):
    path = tmp_path / "planar.yaml"
    path.write_text(yaml.safe_dump(planar_arm(curvature=1e-3)))
    run = subprocess.run([sys.executable, "-m", "springocp.cli", "solve", str(path), "--out", str(tmp_path / "out"),
                          "--no-figures"], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    result = json.loads((tmp_path / "out" / "result.json").read_text())
    terms = result["metrics"]["objective_terms"]
    assert sum(terms.values()) == pytest.approx(result["objective"], rel=1e-9)
    for name in ("shoulder", "elbow"):
        spring = result["details"]["springs"][name]
        assert spring["range_auto"] and spring["range"][0] > -3.0 and spring["range"][1] < 3.0
