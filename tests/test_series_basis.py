"""A series characteristic designed with the motion (τ_J = Ψ(φ)ᵀp, collocation), against closed forms.

Haddadin et al. 2011's velocity source with a deflection limit: q̇(t_f) ≤ θ̇_max + ω φ_max for a linear
spring; with any characteristic of stiffness ≤ K_max the spring returns at most ½K_max φ_max² to the link
relative to the motor, so the same bound holds with ω = √(K_max/M). A basis pinned to one stiffness is
the linear spring.
"""

from pathlib import Path

import numpy as np
import pytest

from springocp import load_problem, solve_problem
from springocp.problem import ProblemError

CASE_A = Path(__file__).resolve().parents[1] / "problems" / "haddadin_2011_case_a.yaml"
SETUP = ["horizon.half_periods=null", "horizon.final_time=1.2", "joint.deflection_max=0.2",
         "collocation.intervals=200"]


@pytest.fixture(scope="module")
def linear():
    return solve_problem(load_problem(CASE_A, SETUP))


def test_basis_pinned_to_one_stiffness_is_the_linear_spring(linear):
    pinned = solve_problem(load_problem(CASE_A, SETUP + ["joint.model=basis", "joint.stiffness_min=100",
                                                         "joint.stiffness_max=100"]))
    assert pinned.success and linear.success
    assert pinned.objective == pytest.approx(linear.objective, rel=1e-8)
    np.testing.assert_allclose(pinned.arrays["series_link_joint_torque"], 100 * pinned.arrays["series_link_joint_phi"],
                               atol=1e-6)


def test_designed_shape_respects_its_bounds_and_the_energy_bound(linear):
    free = solve_problem(load_problem(CASE_A, SETUP + ["joint.model=basis", "joint.stiffness_min=20",
                                                       "joint.stiffness_max=100", "joint.stiffness=60"]))
    assert free.success
    k = free.arrays["series_link_joint_stiffness"]
    assert k.min() >= 20 - 1e-6 and k.max() <= 100 + 1e-6
    assert abs(np.interp(0.0, free.arrays["series_link_joint_phi"], free.arrays["series_link_joint_torque"])) < 1e-8
    bound = 1.0 + np.sqrt(100 / 1.0) * 0.2  # θ̇_max + √(K_max/M) φ_max
    speed = free.metrics["link_velocity_final"]
    # as good as the best linear spring, not above the energy bound (+ the nodes-only deflection limit)
    assert speed >= linear.metrics["link_velocity_final"] - 1e-6
    assert speed <= bound * (1 + 1e-3)
    # the independent re-simulation reads q, q̇ where the System puts them (before the design parameters)
    assert free.verification["passed"], free.verification
    assert free.verification["checks"]["link_state_deviation"]["state"] in ("q", "q_dot")


def test_switching_times_refuse_a_designed_characteristic():
    with pytest.raises(ProblemError, match=r"^joint\.model: a designed"):
        load_problem(CASE_A, SETUP + ["joint.model=basis", "joint.stiffness_min=20", "joint.stiffness_max=100",
                                      "joint.stiffness=60", "formulation=switching_times"])
