"""Haddadin et al. 2011, stiffness adjustment: case F (eq. 31), case G, case H (QA-joint, eq. 47)."""

import functools
import json
import math
from pathlib import Path

import numpy as np
import pytest

from springocp.analysis import bang_bang as bb
from springocp.problem import load_problem
from springocp.reproduce.haddadin_2011 import one_cycle_eq47, one_cycle_fixed_preset
from springocp.workflows.elastic_joint import build_joint, run, solve_collocation

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"


@functools.cache
def _one_cycle(law: str, velocity_deg: float, sigma_deg: float):
    """The one-cycle case H throw at a fixed preset (``fixed``) or with eq. 47's σ law (``eq47``); cached:
    three tests of this file read the same two throws."""
    make = {"fixed": one_cycle_fixed_preset, "eq47": one_cycle_eq47}[law]
    return make(math.radians(velocity_deg), math.radians(sigma_deg))


def _problem(case, *overrides):
    return load_problem(PROBLEMS / f"haddadin_2011_case_{case}.yaml", list(overrides))


def test_case_f_stiffness_is_bang_bang_as_eq31():
    problem = _problem("f")
    joint = build_joint(problem)
    col, sol = solve_collocation(problem, joint)
    assert sol.success
    K = col.controls(sol)[1]
    at_bound = np.minimum(np.abs(K - 50.0), np.abs(K - 150.0)) < 0.1
    assert at_bound.mean() > 0.97
    # eq. 31 with lambda_3 from the defect multipliers and phi = x1 - x2 at the interval midpoints
    X = col.states(sol)
    mid = (X[:, :-1] + X[:, 1:]) / 2
    lam = col.costates(sol)[:, 1:]
    law = bb.stiffness_switching_law(lam[2], mid[0] - mid[1], 1.0, 50.0, 150.0)
    assert np.mean(np.abs(law - K) < 0.1) > 0.97
    # and the stiffness actually switches (more than once): not a constant-stiffness solution
    assert len(run(problem).metrics["stiffness_switching_times"]) >= 2


def test_case_f_beats_both_constant_stiffnesses():
    variable = run(_problem("f")).metrics["link_velocity_final"]
    for k in (50.0, 150.0):
        fixed = run(_problem("f", "joint.model=linear", f"joint.stiffness={k}", "joint.stiffness_min=null",
                             "joint.stiffness_max=null"))
        assert variable > fixed.metrics["link_velocity_final"] * 1.01


def test_case_g_reaches_the_deflection_limited_bound():
    result = run(_problem("g"))
    assert result.success
    bound = bb.deflection_limited_bound(1.0, math.sqrt(150.0), 0.2)
    assert result.metrics["deflection_limited_bound"] == pytest.approx(bound)
    assert result.metrics["link_velocity_final"] == pytest.approx(bound, rel=1e-3)


def test_case_h_eq47_law_beats_fixed_preset():
    fixed = _one_cycle("fixed", 65, 9)
    adjusted = _one_cycle("eq47", 65, 9)
    assert fixed is not None and adjusted is not None
    # the deflection limit sigma >= |phi| (eq. 44) holds along both (RK4 nodes)
    assert fixed.metrics["deflection_max_reached"] <= math.radians(9) + 1e-6
    phi, sigma = adjusted.arrays["deflection"], adjusted.arrays["controls"][1]
    assert np.all(np.abs(phi) <= sigma + 1e-6)
    gain = adjusted.metrics["link_velocity_final"] / fixed.metrics["link_velocity_final"] - 1
    assert 0.05 < gain < 0.4  # measured +12 % with the limit refinement (+15 % nodes only); the paper: about 20 %
    # after the deflection maximum sigma follows phi down to 3 deg (eq. 47), held over each RK4 step (the
    # limit refinement): never below clip(|phi|) at the step's start, equal to it where |phi| keeps falling
    t_b = adjusted.metrics["arc_boundaries"][-1]  # start of the eq. 47 arc
    k = np.flatnonzero(adjusted.arrays["t"][:-2] > t_b)
    law = np.clip(np.abs(phi[k]), math.radians(3), math.radians(9))
    assert np.all(sigma[k] >= law - 1e-9)
    a = np.abs(phi)
    falling = (a[k - 1] > a[k]) & (a[k] > a[k + 1]) & (a[k + 1] > a[k + 2])
    assert falling.sum() > 10
    np.testing.assert_allclose(sigma[k][falling], law[falling], atol=1e-9)


@pytest.mark.slow
def test_case_h_collocation_sigma_beats_fixed_preset():
    """The shipped 300 intervals, verified outside the transcription (on 80 its objective is off by
    4.5e-3 and the verification fails); the free preset beats the fixed one."""
    from springocp import solve_problem

    free = solve_problem(_problem("h"))
    fixed = run(_problem("h", f"joint.sigma={math.radians(9)}"))
    assert free.success and fixed.success
    assert free.verification["passed"], free.verification["failed"]
    assert "path_qa_deflection_limit" in free.verification["checks"]
    assert free.metrics["link_velocity_final"] > 1.02 * fixed.metrics["link_velocity_final"]
    sigma, phi = free.arrays["controls"][1], free.arrays["deflection"]
    assert np.all(sigma >= np.abs(phi) - 1e-6)


@pytest.mark.slow
def test_reproduce_quick(tmp_path):
    from springocp.cli import main

    assert main(["reproduce", "haddadin_2011", "--out", str(tmp_path), "--quick"]) == 0
    table = json.loads((tmp_path / "table_haddadin_2011.json").read_text())
    assert all(row["pass"] is not False for row in table["rows"])
    assert (tmp_path / "table_haddadin_2011.md").exists() and (tmp_path / "fig8_speed_gain.png").exists()


def test_case_h_free_final_time_collocation_at_fixed_preset():
    """Free t_f (collocation) at σ = 9°: at least as fast as the one-cycle switching-time throw."""
    free_launch = ["horizon.final_time=null", "horizon.final_time_min=0.1", "horizon.final_time_max=0.5"]
    col = run(_problem("h", *free_launch, f"joint.sigma={math.radians(9)}"))
    assert col.success
    assert 0.1 <= col.metrics["final_time"] <= 0.5 * (1 + 1e-6)  # IPOPT may sit 1e-8 past a bound
    assert col.metrics["deflection_max_reached"] <= math.radians(9) * (1 + 1e-6)
    one_cycle = _one_cycle("fixed", 65, 9)
    assert col.metrics["link_velocity_final"] >= one_cycle.metrics["link_velocity_final"] * (1 - 1e-3)


def test_collocation_started_from_switching_times():
    plain = run(_problem("c"))
    warm = run(_problem("c", "collocation.initial_guess=switching_times"))
    assert warm.success
    assert warm.metrics["link_velocity_final"] == pytest.approx(plain.metrics["link_velocity_final"], rel=1e-6)
    assert warm.iterations <= plain.iterations


def test_eq45_factor_matches_generic_switching_function():
    """dH/dσ = λ* ∂τ_J/∂σ with λ* = λ₅/M − λ₃/B (eq. 45), on the eq. 47 throw's open-loop adjoint."""
    from springocp.model.elements import qa_torque

    adjusted = _one_cycle("eq47", 65, 9)
    joint = build_joint(_problem("h"))
    t, x, u = adjusted.arrays["t"], adjusted.arrays["states"], adjusted.arrays["controls"]
    lam = bb.adjoint_along(joint.ode, t, x, u[:, :-1], np.eye(5)[4])
    dh_dsigma = bb.switching_functions(joint.ode, x[:, :-1], u[:, :-1], lam[:, :-1])[1]
    phi, sigma = x[1, :-1] - x[3, :-1], u[1, :-1]
    d = 1e-7
    dtau = (qa_torque(phi, sigma + d) - qa_torque(phi, sigma - d)) / (2 * d)
    lam_star = bb.qa_adjustment_switching_function(lam[:, :-1], 1.2, 0.05)
    np.testing.assert_allclose(dh_dsigma, lam_star * dtau, rtol=1e-5, atol=1e-6 * np.max(np.abs(dh_dsigma)))
