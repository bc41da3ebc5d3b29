"""Haddadin et al. 2011 cases B, C (analytic switching functions, eqs. 11–13) and D, by collocation,
and the switching-time (reduced) transcription against collocation for the bang-bang cases."""

from pathlib import Path

import numpy as np
import pytest

from springocp.analysis import bang_bang as bb
from springocp.problem import load_problem
from springocp.workflows.elastic_joint import build_joint, run, solve_collocation

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"


def _problem(case, *overrides):
    return load_problem(PROBLEMS / f"haddadin_2011_case_{case}.yaml", list(overrides))


@pytest.mark.parametrize("case", ["b", "c"])
def test_switching_times_match_analytic_zero_crossings(case):
    problem = _problem(case)
    result = run(problem)
    assert result.success
    m = result.metrics
    h = m["final_time"] / problem.collocation.intervals
    assert len(m["switching_times"]) == len(m["analytic_switching_times"]) == 3
    assert m["switching_time_max_error"] <= h
    # the lag moves the switches away from case A's (t_f - j pi/omega): the check is not vacuous
    case_a = bb.case_a_switching_times(m["final_time"], 10.0)
    assert np.max(np.abs(np.array(m["switching_times"]) - case_a)) > 2 * h


def test_eq11_is_the_adjoint_of_table_2():
    """Case B: eq. 11 equals the switching function of the numerically integrated adjoint."""
    problem = _problem("b")
    joint = build_joint(problem)
    col, sol = solve_collocation(problem, joint)
    t, X, U = col.node_times(sol), col.states(sol), col.controls(sol)
    lam = bb.adjoint_along(joint.ode, t, X, U, np.eye(4)[3])
    exact = bb.case_b_switching_function(t, t[-1], 100.0, 1.0, 2.0, 0.1)
    np.testing.assert_allclose(lam[1], exact, atol=1e-8 * np.max(np.abs(exact)) + 1e-9)


def test_case_c_closed_form_against_adjoint_and_printed_eq12():
    problem = _problem("c")
    joint = build_joint(problem)
    col, sol = solve_collocation(problem, joint)
    t, X, U = col.node_times(sol), col.states(sol), col.controls(sol)
    lam = bb.adjoint_along(joint.ode, t, X, U, np.eye(5)[4])
    numeric = lam[0] + 2.8 / 0.1 * lam[2]
    derived = bb.case_c_switching_function(t, t[-1], 100.0, 1.0, 40.0, 2.8, 0.1)
    np.testing.assert_allclose(derived, numeric, atol=1e-7 * np.max(np.abs(numeric)))
    # the costates read from the NLP multipliers give the same switching function
    sf = bb.switching_functions(joint.ode, (X[:, :-1] + X[:, 1:]) / 2, U, col.costates(sol)[:, 1:])[0]
    mid = col.costate_times(sol)[1:]
    np.testing.assert_allclose(sf, np.interp(mid, t, numeric) * 1.0, atol=2e-3 * np.max(np.abs(numeric)))
    # eq. 12 as printed is close but not equal (documented in docs/haddadin_2011.md)
    printed = bb.case_c_switching_function_printed(t, t[-1], 100.0, 1.0, 40.0, 2.8, 0.1)
    dz = np.abs(bb.zero_crossings(t, printed) - bb.zero_crossings(t, derived))
    assert 1e-4 < dz.max() < 5e-3


def test_case_d_switching_function_from_multipliers():
    """Case D (no closed form): controls are bang-bang where the costate switching function says."""
    result = run(_problem("d"))
    assert result.success
    assert result.metrics["switching_function_agreement"]["u"] >= 0.99
    assert len(result.metrics["switching_times"]) == 3


@pytest.mark.parametrize("case", ["a", "b", "c", "d", "f"])
def test_switching_times_agree_with_collocation(case):
    joint_solution = run(_problem(case))
    reduced = run(_problem(case, "formulation=switching_times"))
    assert reduced.success and joint_solution.success
    assert reduced.metrics["link_velocity_final"] == pytest.approx(
        joint_solution.metrics["link_velocity_final"], rel=1e-3)
    h = joint_solution.metrics["final_time"] / 400
    np.testing.assert_allclose(reduced.metrics["switching_times"], joint_solution.metrics["switching_times"],
                               atol=h)


def test_case_e_boundary_arc_beats_pure_bang_bang():
    """Case E: the PT2 motor can ride the deflection limit (θ̇ overshoots θ̇_d transiently), so the
    collocation optimum has a boundary arc and lies above every pure bang-bang command."""
    joint_solution = run(_problem("e"))
    reduced = run(_problem("e", "formulation=switching_times"))
    assert joint_solution.success and reduced.success
    q_joint, q_reduced = (r.metrics["link_velocity_final"] for r in (joint_solution, reduced))
    assert 0.98 * q_joint < q_reduced < q_joint
    assert joint_solution.metrics["deflection_max_reached"] == pytest.approx(0.3, rel=2e-3)
