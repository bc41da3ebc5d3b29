"""Schmit & Okada 2013: joint vs reduced optima, the closed-form spring, stiffness constraints, Table 2."""

import json
import subprocess
import sys

import numpy as np
import pytest

from springocp.model.springs import make_spring_basis
from springocp.reproduce import schmit_okada_2013 as so
from springocp.transcription.spring_elimination import spring_qp_active_set
from springocp.workflows import multibody_trajectory as mt

QUICK = True  # 20 time intervals, 4 spring intervals, 3 Gauss points: the same problem, coarser


def _problem(*overrides, formulation="joint"):
    return so.load(list(overrides) + [f"formulation={formulation}"], QUICK)


def _stiffness_overrides(min_stiffness=0.5):
    angles = so.stop_joint_angles(_problem())
    cons = ",".join(f"{{position: {a:.6f}, min_stiffness: {min_stiffness}}}" for a in angles)
    return [f"springs[0].stiffness_constraints=[{cons}]"]


def _profile_gap(a, b, name):
    sa, sb = a.details["springs"][name], b.details["springs"][name]
    wa, wb = a.arrays[f"spring_{name}_w"], b.arrays[f"spring_{name}_w"]
    span = max(np.ptp(wa), 1e-12)
    assert sa["range"] == sb["range"]
    return np.abs(wa - wb).max() / span


CASES = {
    "lambda=0": ["springs[0].curvature_weight=0", "springs[1].curvature_weight=0", "springs[2].curvature_weight=0"],
    "lambda>0": [],
    "stiffness": None,  # filled lazily (needs the IK angles)
}


@pytest.mark.parametrize("case", list(CASES))
def test_joint_and_reduced_reach_the_same_optimum(case):
    overrides = CASES[case] if CASES[case] is not None else _stiffness_overrides()
    joint = mt.run(_problem(*overrides, formulation="joint"))
    reduced = mt.run(_problem(*overrides, formulation="reduced"))
    # Both start from the same trajectory (the joint springs initialised with the closed form Y*(X0)).
    # They are different non-convex NLPs with the same minimizers, so they may stop in different local
    # optima (at λ = 0 here they do: the benchmark counts how often); the minimizers are checked by the
    # cross-check.
    assert joint.success and reduced.success
    # cross-check: each warm-started (point and multipliers) at the other's optimum stays there
    reduced_at_joint = mt.run(_problem(*overrides, formulation="reduced"), warm_start=joint)
    joint_at_reduced = mt.run(_problem(*overrides, formulation="joint"), warm_start=reduced)
    for a, b in ((reduced_at_joint, joint), (joint_at_reduced, reduced)):
        assert a.success
        assert abs(a.objective - b.objective) <= 1e-6 * abs(b.objective)
        for name in ("joint1", "joint2", "joint3"):
            assert _profile_gap(a, b, name) <= 1e-4
    if case == "stiffness":
        for r in (joint, reduced):
            cons = r.details["springs"]["joint1"]["stiffness_constraints"]
            assert all(c["satisfied"] for c in cons)
            assert any(c["active"] for c in cons)  # the demand binds: the KKT closed form was exercised
        assert [c["active"] for c in joint.details["springs"]["joint1"]["stiffness_constraints"]] == [
            c["active"] for c in reduced.details["springs"]["joint1"]["stiffness_constraints"]]


def _fitted_fixed_problem():
    """The initial trajectory with λ = 0, no ridge, spring ranges fitted to the motion (K nonsingular)."""
    base = _problem()
    robot = mt.build_robot(base)
    grid = mt.HermiteTimeGrid(base.horizon, base.trajectory.intervals, base.trajectory.quadrature_points)
    lo, hi = mt.position_bounds(base, robot, mt.build_springs(base, robot))
    x0, v0 = mt.initial_trajectory(base, robot, grid, lo, hi)
    Q = mt.motion_samples(robot, grid, x0, v0)[2]
    overrides = ["trajectory.fixed=true"]
    for i in range(3):
        overrides += [f"springs[{i}].curvature_weight=0", f"springs[{i}].regularization=0",
                      f"springs[{i}].range=[{Q[i].min() - 1e-3:.12f}, {Q[i].max() + 1e-3:.12f}]"]
    return _problem(*overrides, formulation="reduced"), robot, grid


def test_closed_form_spring_equals_dense_least_squares():
    problem, robot, grid = _fitted_fixed_problem()
    result = mt.run(problem)
    x, v = (np.asarray(result.details[k]) for k in ("node_positions", "node_scaled_velocities"))
    _, w, Q, _, U0 = mt.motion_samples(robot, grid, x, v)
    assert result.status == "closed_form" and not result.details["warnings"]
    for i, name in enumerate(("joint1", "joint2", "joint3")):
        spring = result.details["springs"][name]
        basis = make_spring_basis("hermite", *spring["range"], intervals=len(spring["nodes"]) - 1)
        Psi = basis.evaluate(Q[i])
        K = (Psi.T * w) @ Psi
        assert np.allclose(K, K.T) and np.linalg.eigvalsh(K).min() > 0  # SPD where the motion covers the nodes
        sw = np.sqrt(w)
        y_lstsq = np.linalg.lstsq(Psi * sw[:, None], U0[i] * sw, rcond=None)[0]
        np.testing.assert_allclose(spring["parameters"], y_lstsq, rtol=1e-8, atol=1e-8 * np.abs(y_lstsq).max())


def test_unvisited_interval_warns_and_stays_defined():
    problem = _problem("trajectory.fixed=true", "springs[0].range=[-3.0, 3.0]", "springs[0].curvature_weight=0",
                       "trajectory.initial_guess.candidates=1",  # the start from the middle of the limits
                       formulation="reduced")
    result = mt.run(problem)
    assert result.success
    assert any("never visits" in w for w in result.details["warnings"])
    assert np.all(np.isfinite(result.details["springs"]["joint1"]["parameters"]))
    # the regularized spring still fits the torque where the motion goes: far better than no spring
    assert result.metrics["cost_actuator"] < 0.5 * result.metrics["cost_no_spring"]


def test_active_set_enumeration_matches_qp_solver():
    rng = np.random.default_rng(5)
    for _ in range(5):
        n, m = 10, 6
        M = rng.normal(size=(n, n))
        A = M @ M.T + np.eye(n)
        Z = rng.normal(size=n) * 3
        Theta = rng.normal(size=(n, m))
        D = rng.uniform(0.1, 1.0, m)
        y1, eta1, act1 = spring_qp_active_set(A, Z, Theta, D, max_enumerated=12)
        y2, eta2, act2 = spring_qp_active_set(A, Z, Theta, D, max_enumerated=0)  # qrqp route
        np.testing.assert_allclose(y1, y2, atol=1e-7)
        assert np.all(Theta.T @ y1 + D <= 1e-9) and np.all(eta1 >= 0)
        assert np.array_equal(act1, act2)


@pytest.mark.parametrize("kind", ["linear", "polynomial"])  # nodal: kinks in w(q) make the cost non-smooth in X
def test_other_spring_kinds_agree_between_formulations(kind):
    overrides = [f"springs[{i}].type={kind}" for i in range(3)] + [f"springs[{i}].order=3" for i in range(3)]
    joint = mt.run(_problem(*overrides, formulation="joint"))
    reduced = mt.run(_problem(*overrides, formulation="reduced"), warm_start=joint)
    assert joint.success and reduced.success
    assert abs(joint.objective - reduced.objective) <= 1e-6 * joint.objective
    assert joint.metrics["cost_actuator"] < joint.metrics["cost_no_spring"]


@pytest.mark.slow
def test_reproduction_holds_the_papers_structure(tmp_path):
    summary = so.reproduce(tmp_path, quick=True)
    assert summary["success"]
    table = json.loads((tmp_path / "table2.json").read_text())
    assert all(table["checks"].values())
    sweep = json.loads((tmp_path / "lambda_sweep.json").read_text())["sweep"]
    curv = [s["curvature"] for s in sweep]
    assert all(a > b for a, b in zip(curv, curv[1:]))  # larger λ₁, straighter spring (Fig. 6)
    stiff = json.loads((tmp_path / "stiffness_constraints.json").read_text())
    for run in stiff.values():
        assert all(c["satisfied"] for c in run["constraints"])
    for fig in ("fig3_joint_trajectories.png", "fig5_springs_and_torques.png", "fig7_stiffness_constraints.png"):
        assert (tmp_path / fig).stat().st_size > 1000


@pytest.mark.slow
@pytest.mark.parametrize("formulation", ["joint", "reduced"])
def test_paper_problem_solves_from_the_cli(tmp_path, formulation):
    path = str(so.problem_path("schmit_okada_2013_3dof"))
    run = subprocess.run([sys.executable, "-m", "springocp.cli", "solve", path,
                          "--out", str(tmp_path), "--set", f"formulation={formulation}", "--no-figures"],
                         capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    result = json.loads((tmp_path / "result.json").read_text())
    assert result["success"] and result["formulation"] == formulation
