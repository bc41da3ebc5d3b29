"""The re-sampling check of tests/limits_resampling.py bites, and continuous limits satisfy it (issue 10, item 2).

The arm's elbow crosses its position limit between quadrature points when limits hold only at the
samples (``continuous_limits: false``, the former default): the independent re-sampling must see it
(1.5e-2 relative, the size the solver's own warning reports), and with the default Bernstein hulls and
refinement loop it must not (every shipped record is re-sampled the same way in tests/test_records.py).
"""

from pathlib import Path

import pytest
from limits_resampling import resampled_violations

import springocp

ARM = Path(__file__).resolve().parents[1] / "problems" / "arm_3dof_waypoints.yaml"


#: the middle of the joint limits: the start (and basin) in which the elbow crosses its limit between samples
MID_SEED = "trajectory.initial_guess.seed=[0.0, 0.0, 1.5]"


def _solve(*overrides: str):
    problem = springocp.load_problem(ARM, [MID_SEED, *overrides])
    return problem, springocp.solve_problem(problem)


def test_sample_point_limits_are_caught_between_samples():
    problem, result = _solve("constraints.continuous_limits=false")
    assert resampled_violations(problem, result)["position"] == pytest.approx(0.015, rel=0.1)


def test_continuous_limits_hold_between_samples():
    problem, result = _solve()
    assert max(resampled_violations(problem, result).values()) <= 1e-6


def test_velocity_limit_is_caught_and_then_kept():
    loose = _solve("constraints.continuous_limits=false", "constraints.velocity_limit=[0.7, 3.5, 4.5]")
    tight = _solve("constraints.velocity_limit=[0.7, 3.5, 4.5]")
    assert loose[1].success and tight[1].success
    assert resampled_violations(*loose)["velocity"] > 1e-3
    assert resampled_violations(*tight)["velocity"] <= 1e-6
    assert tight[1].details["limits"]["refinement_rounds"] >= 1
