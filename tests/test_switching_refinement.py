"""Switching-time limits between the RK4 nodes (issue 11, item 2): ``switching.refine_limits``.

The transcription enforces path constraints at the RK4 nodes only. Case A's velocity-source throw with a
deflection limit |φ| ≤ 0.25 rad (its free optimum deflects to ~0.5) presses the limit inside steps; the
result's controls are re-integrated by SciPy's DOP853 (``springocp.analysis.verification``, which shares
only the model with the transcription) and the deflection is read on its fine grid. Without the
refinement the overshoot is above the refinement tolerance; with it, below. The eq. 47 arc law held
over a step is checked against a SciPy integration of that step.
"""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from springocp import load_problem, solve_problem
from springocp.cli import main

ROOT = Path(__file__).resolve().parents[1]
CASE_A = ROOT / "problems" / "haddadin_2011_case_a.yaml"
LIMIT = 0.25
SMALL = ["formulation=switching_times", f"joint.deflection_max={LIMIT}", "switching.steps_per_arc=20"]


def _overshoot(result) -> float:
    """max(|φ| − φ_max, 0) [rad] on the verification's DOP853 re-simulation (20 points per RK4 step)."""
    return result.verification["checks"]["path_deflection_limit"]["value"] * LIMIT


@pytest.fixture(scope="module")
def solved():
    plain = solve_problem(load_problem(CASE_A, [*SMALL, "switching.refine_limits=false"]))
    refined = solve_problem(load_problem(CASE_A, SMALL))
    return plain, refined


def test_refinement_keeps_the_limit_between_nodes(solved):
    plain, refined = solved
    assert plain.success and refined.success
    tolerance = 1e-4  # switching.refine_tolerance (relative to max(|bound|, 1) = 1: rad)
    # nodes only: 7.7e-4 rad past the limit between nodes (measured), at every node within it
    assert _overshoot(plain) > 3 * tolerance
    assert np.abs(plain.arrays["deflection"]).max() <= LIMIT + 1e-7
    info = refined.metrics["limit_refinement"]
    assert info["converged"] and info["rounds"] >= 1 and info["check_points"] >= 1
    assert info["max_violation_between_nodes"] <= tolerance
    assert _overshoot(refined) <= tolerance
    assert refined.verification["passed"], refined.verification["failed"]
    # the limit costs speed: the refined throw is slower, by less than 1 % (measured 0.23 %)
    assert -plain.objective * 0.99 < -refined.objective < -plain.objective


def test_stopped_short_is_reported():
    result = solve_problem(load_problem(CASE_A, [*SMALL, "switching.refine_rounds=0"]))
    info = result.metrics["limit_refinement"]
    assert result.success and not info["converged"] and info["rounds"] == 0
    assert info["max_violation_between_nodes"] > info["tolerance"]
    assert "limit refinement stopped short" in result.message
    assert "limit refinement stopped short" in result.summary()


@pytest.mark.parametrize("item, key", [("switching.refine_tolerance=-1", "refine_tolerance"),
                                       ("switching.refine_rounds=50", "refine_rounds"),
                                       ("switching.refine_substeps=1", "refine_substeps")])
def test_bad_refinement_keys_are_one_keyed_line(capsys, item, key):
    assert main(["check", str(CASE_A), "--set", item]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"springocp: switching.{key}")


def _peak_deflection(system, x0: np.ndarray, u: np.ndarray, h: float) -> float:
    """max |φ| over [0, h] from x0 with u held, by DOP853 (rtol 1e-10) on 200 points."""
    sol = solve_ivp(lambda _t, y: np.asarray(system.ode(y, u)).ravel(), (0, h), x0, method="DOP853",
                    rtol=1e-10, atol=1e-12, dense_output=True)
    return max(abs(float(system.deflection_expr(ca.DM(y)))) for y in sol.sol(np.linspace(0, h, 201)).T)


def test_eq47_held_over_a_step_keeps_the_limit():
    """σ_k of eq. 47 held over one RK4 step (the refinement's law) against SciPy's integration of the
    step with σ_k held: |φ| ≤ σ_k on the whole step, while the plain σ = clip(|φ(t_k)|) is exceeded."""
    from springocp.workflows import elastic_joint as ej
    from springocp.workflows import system as sw

    problem = ej.expanded(load_problem(ROOT / "problems" / "haddadin_2011_case_h.yaml",
                                       ["formulation=switching_times"]))
    system = sw.build_system(problem)
    spring = system.actuation[0].series
    law = sw.eq47_held_sigma(system, system.actuation[0].joint, spring.sigma_min, spring.sigma_max)
    h = 0.16 / 60  # the shipped step of the eq. 47 arc
    names = system.state_names
    u_max = system.control_bounds[1][0]
    for phi0, rate in ((0.06, 4.0), (0.10, -3.0), (0.045, 5.0)):  # rising past σ_min, falling, rising
        x = np.zeros(system.nx)
        x[names.index("theta")], x[names.index("theta_d")] = phi0, phi0
        x[names.index("q_dot")] = -rate
        sigma = float(law(x, np.array([u_max, spring.sigma_max]), h))
        plain = float(np.clip(abs(phi0), spring.sigma_min, spring.sigma_max))
        held_peak = _peak_deflection(system, x, np.array([u_max, sigma]), h)
        plain_peak = _peak_deflection(system, x, np.array([u_max, plain]), h)
        assert sigma >= plain - 1e-12
        if rate > 0:  # measured past σ: held 1.2e-4 and 3.5e-5 rad (O(h³)), plain 1.0e-2 and 5.8e-3 (≈ |φ̇|h)
            assert plain_peak - plain > 5e-3
            assert held_peak - sigma < min(2e-4, (plain_peak - plain) / 40)
        else:
            assert sigma == pytest.approx(plain, abs=1e-12)  # falling: the law of eq. 47 itself
