"""Haddadin et al. 2011, case A and the deflection-limited bound, by direct collocation."""

from pathlib import Path

import numpy as np
import pytest

from springocp.analysis import bang_bang as bb
from springocp.problem import load_problem
from springocp.workflows.elastic_joint import build_joint, run, solve_collocation

CASE_A = Path(__file__).resolve().parents[1] / "problems" / "haddadin_2011_case_a.yaml"


@pytest.mark.parametrize("k", [1, 2, 3, 4])
def test_case_a_optimum_is_2k_theta_dot_max(k):
    problem = load_problem(CASE_A, [f"horizon.half_periods={k}"])
    result = run(problem)
    assert result.success
    v = problem.motor.velocity_max
    assert result.metrics["link_velocity_final"] == pytest.approx(2 * k * v, rel=1e-3)
    # switches where sgn(sin(w(t - t_f))) does, within one collocation interval
    h = result.metrics["final_time"] / problem.collocation.intervals
    analytic = bb.case_a_switching_times(result.metrics["final_time"], 10.0)
    found = np.array(result.metrics["switching_times"])
    assert found.size == analytic.size == k - 1
    assert np.all(np.abs(found - analytic) <= h)
    # and the control equals eq. 10 on every interval not containing a switch
    t, u = result.arrays["t"][:-1], result.arrays["controls"][0, :-1]
    mid = t + h / 2
    law = bb.case_a_control(mid, result.metrics["final_time"], 10.0, v)
    away = np.min(np.abs(mid[:, None] - analytic[None, :]), axis=1) > h if k > 1 else np.ones(mid.size, bool)
    # (IPOPT's interior point leaves u within ~3e-5 of the bound where |lambda_1| is tiny, near t = 0)
    np.testing.assert_allclose(u[away], law[away], atol=1e-3 * v)


def test_case_a_costates_from_multipliers_match_eq9():
    problem = load_problem(CASE_A, ["horizon.half_periods=3"])
    joint = build_joint(problem)
    col, sol = solve_collocation(problem, joint)
    tf = col.final_time(sol)
    lam = col.costates(sol)
    exact = bb.case_a_costates(col.costate_times(sol), tf, joint.eigenfrequency())
    omega = joint.eigenfrequency()
    assert np.max(np.abs(lam[0] - exact[0])) / omega < 1e-3
    assert np.max(np.abs(lam[2] - exact[2])) < 1e-3


def test_case_a_radau_agrees():
    problem = load_problem(CASE_A, ["horizon.half_periods=2", "collocation.method=radau",
                                    "collocation.intervals=100"])
    result = run(problem)
    assert result.metrics["link_velocity_final"] == pytest.approx(4.0, rel=1e-3)
    assert result.metrics["switching_function_agreement"]["u"] > 0.97


@pytest.mark.parametrize("phi_max", [0.15, 0.3])
def test_deflection_limited_bound(phi_max):
    """With |phi| <= phi_max and several periods, q_dot(t_f) = theta_dot_max + omega phi_max."""
    problem = load_problem(CASE_A, ["horizon.half_periods=8", f"joint.deflection_max={phi_max}",
                                    "collocation.intervals=800"])
    result = run(problem)
    assert result.success
    bound = 1.0 + 10.0 * phi_max
    assert result.metrics["deflection_limited_bound"] == pytest.approx(bound)
    assert result.metrics["link_velocity_final"] == pytest.approx(bound, rel=1e-3)
    # far below what the unlimited joint reaches in the same time (16 theta_dot_max)
    assert result.metrics["link_velocity_final"] < 16.0 / 2


def test_bound_is_an_upper_bound_for_any_bang_bang_command():
    """Random admissible commands never beat theta_dot_max + omega phi_max while |phi| <= phi_max."""
    from scipy.linalg import expm

    problem = load_problem(CASE_A, ["joint.deflection_max=0.2"])
    joint = build_joint(problem)
    # exact zero-order-hold discretization of the linear case-A ODE (x = [theta, q, q_dot])
    A = np.asarray(joint.ode.jacobian()(np.zeros(3), 0, 0)[0])
    b = np.asarray(joint.ode(np.zeros(3), 1.0)).ravel()
    dt = 0.005
    E = expm(np.block([[A, b[:, None]], [np.zeros((1, 4))]]) * dt)
    Ad, bd = E[:3, :3], E[:3, 3]
    rng = np.random.default_rng(0)
    t = np.arange(401) * dt
    best = 0.0
    for _ in range(200):
        u = np.sign(np.sin(10 * t[:-1] + rng.uniform(0, 6))) * rng.uniform(0.5, 1, size=400)
        x = np.zeros((3, 401))
        for k in range(400):
            x[:, k + 1] = Ad @ x[:, k] + bd * u[k]
        phi = x[0] - x[1]
        inside = np.nonzero(np.abs(phi) > 0.2)[0]
        stop = inside[0] if inside.size else t.size
        if stop > 1:
            best = max(best, x[2, :stop].max())
    assert best <= bb.deflection_limited_bound(1.0, 10.0, 0.2) + 1e-9


def test_deflection_contact_point_costate_jump_eq19():
    """One contact point with |φ| = φ_max a quarter period before t_f, where λ_θ jumps by +μ₀ and λ_q by
    −μ₀ (Haddadin et al. 2011, eqs. 17–19), with μ₀ the multiplier of the deflection constraint."""
    problem = load_problem(CASE_A, ["horizon.half_periods=8", "joint.deflection_max=0.2",
                                    "collocation.intervals=800"])
    joint = build_joint(problem)
    col, sol = solve_collocation(problem, joint)
    mu = sol.multipliers["path_deflection_limit"]
    active = np.nonzero(np.abs(mu) > 1e-3 * np.abs(mu).max())[0]
    assert active.size == 1  # a contact point, not a boundary arc (Sec. 4: order 2, one contact point)
    k = int(active[0])
    t = col.node_times(sol)
    h = t[1] - t[0]
    assert abs(t[k] - (t[-1] - np.pi / (2 * joint.eigenfrequency()))) <= h
    lam = col.costates(sol)  # column k: interval k-1 (before node k), column k+1: interval k (after)
    jump = lam[:, k + 1] - lam[:, k]
    mu0 = mu[k]
    assert mu0 > 0
    np.testing.assert_allclose(jump[:2], [mu0, -mu0], rtol=1e-3)
    assert abs(jump[2]) < 0.01 * mu0  # λ_q̇ is continuous (∂S/∂q̇ = 0)


@pytest.mark.parametrize("k, vmin, expected", [(3, -0.5, 5.0), (4, -0.5, 6.0), (2, -2.0, 6.0)])
def test_case_a_with_asymmetric_command_bounds(k, vmin, expected):
    """θ̇ ∈ [θ̇_min, θ̇_max] not symmetric: the reported reference is the general closed form
    (k even: k(θ̇_max − θ̇_min); k odd: 2θ̇_max + (k−1)(θ̇_max − θ̇_min)), the values written out here,
    and collocation reaches it."""
    result = run(load_problem(CASE_A, [f"horizon.half_periods={k}", f"motor.velocity_min={vmin}"]))
    assert result.success
    assert result.metrics["analytic_link_velocity"] == pytest.approx(expected, rel=1e-12)
    assert result.metrics["link_velocity_final"] == pytest.approx(expected, rel=1e-3)
    assert result.metrics["relative_error"] < 1e-3


def test_case_a_reference_is_withheld_where_not_derived():
    assert bb.case_a_optimum(3, 1.0, -2.0) is None  # k odd, |θ̇_min| > θ̇_max
    assert bb.case_a_optimum(2, 1.0, 0.5) is None  # bounds not straddling zero


def test_piecewise_constant_simulation_is_the_exact_flow():
    """``simulate_piecewise_constant`` (the collocation's initial guess, RK4 by ``mapaccum``) on case A's
    linear joint M q̈ = K(θ − q), θ̇ = u against the matrix exponential of the augmented system, on random
    piecewise-constant commands and uneven intervals (RK4's error at 4 sub-steps: O(h⁴), here < 1e-7)."""
    import casadi as ca
    from scipy.linalg import expm

    from springocp.transcription.switching_times import simulate_piecewise_constant

    K, M = 100.0, 1.0
    x, u = ca.SX.sym("x", 3), ca.SX.sym("u", 1)  # (q, q̇, θ)
    ode = ca.Function("ode", [x, u], [ca.vertcat(x[1], K / M * (x[2] - x[0]), u)])
    rng = np.random.default_rng(3)
    times = np.concatenate([[0.0], np.cumsum(rng.uniform(0.005, 0.02, 40))])
    controls = rng.uniform(-1.0, 1.0, (1, 40))
    a = np.zeros((4, 4))
    a[0, 1], a[1, 0], a[1, 2], a[2, 3] = 1.0, -K / M, K / M, 1.0
    exact = [np.array([0.1, 0.0, 0.0])]
    for k in range(40):
        z = expm(a * (times[k + 1] - times[k])) @ np.append(exact[-1], controls[0, k])
        exact.append(z[:3])
    states = simulate_piecewise_constant(ode, exact[0], controls, times)
    assert states.shape == (3, 41)
    np.testing.assert_allclose(states, np.array(exact).T, atol=1e-7)
