"""Robot limits under collocation and switching times (issue 23 item 4): the robot's velocity and effort
limits (chain ``limits``, a URDF's ``<limit>``) are path constraints of every state-space transcription,
kept between nodes by the refinement loops, as under Hermite time.

Independent references: Haddadin et al. 2011's case A (velocity source θ̇ = u, M q̈ = K(θ − q)) with an
effort limit |τ_J| ≤ e is a deflection limit |φ| ≤ e/K, whose bound θ̇_max + ω e/K the docs derive
(``deflection_limited_bound``); a velocity limit is checked on our own re-integration (scipy DOP853,
dense output) of the optimized controls.
"""

from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.integrate import solve_ivp

from springocp import load_problem
from springocp.problem import ProblemError, validate_problem
from springocp.workflows import system as sw

ROOT = Path(__file__).resolve().parents[1]
CASE_A = ROOT / "problems" / "haddadin_2011_case_a.yaml"
M, K, VMAX = 1.0, 100.0, 1.0


def _case_a(limits: dict | None, method: str = "collocation", half_periods: int = 8, intervals: int = 160,
            constraints: dict | None = None) -> dict:
    """Case A as a kind: system file with the chain's ``limits`` and a ``constraints`` block (default ``{}``:
    every limit field at its default, on)."""
    constraints = {} if constraints is None else constraints
    data = load_problem(CASE_A).expand()
    if limits:
        data["robot"]["chain"]["joints"][0]["limits"] = limits
    data["phases"][0]["duration"] = {"half_periods": half_periods}
    data["transcription"]["method"] = method
    data["transcription"]["collocation"]["intervals"] = intervals
    data["constraints"] = constraints
    return data


def _solve(data):
    problem = validate_problem(data, source=CASE_A)
    system = sw.build_system(problem)
    solved = sw.solve(problem, system)
    assert solved.solution.success, solved.solution.status
    return system, solved


def _max_link_speed(system, traj) -> float:
    """max |q̇| of our own re-integration of case A from the optimized controls, held on each interval."""
    x = np.array([traj.x[system.index(n), 0] for n in ("theta", "q", "q_dot")])
    peak = 0.0
    for k in range(traj.t.size - 1):
        u = traj.u[0, k]
        sol = solve_ivp(lambda t, z, u=u: [u, z[2], K / M * (z[0] - z[1])], (traj.t[k], traj.t[k + 1]), x,
                        method="DOP853", rtol=1e-11, atol=1e-12, dense_output=True)
        s = np.linspace(traj.t[k], traj.t[k + 1], 21)
        peak = max(peak, float(np.abs(sol.sol(s)[2]).max()))
        x = sol.y[:, -1]
    return peak


def test_effort_limit_is_the_deflection_limited_bound():
    """|τ_J| ≤ 20 N m on K = 100 N m/rad is |φ| ≤ 0.2 rad: q̇(t_f) = θ̇_max + ω·0.2 = 3.0 after 8 half
    periods (docs/haddadin_2011.md), the same as ``deflection_max: 0.2``; without the limit 2kθ̇_max = 16."""
    _, limited = _solve(_case_a({"effort": 20.0}))
    bound = VMAX + np.sqrt(K / M) * 20.0 / K
    assert -limited.solution.objective == pytest.approx(bound, rel=1e-3)
    data = _case_a(None)
    data["actuation"][0]["series"]["deflection_max"] = 0.2
    _, deflection = _solve(data)
    assert limited.solution.objective == pytest.approx(deflection.solution.objective, rel=1e-6)
    _, free = _solve(_case_a({"effort": 20.0}, constraints={"use_robot_limits": False}))
    assert -free.solution.objective == pytest.approx(16.0, rel=1e-3)


@pytest.mark.parametrize("method", ["collocation", "switching_times"])
def test_velocity_limit_holds_between_nodes(method):
    """A chain velocity limit of 2.5 rad/s (case A reaches 2kθ̇_max = 8 rad/s in k = 4 half periods without it): the
    optimized controls, re-integrated here, keep |q̇| ≤ 2.5 between the nodes to 1e-3 relative."""
    data = _case_a({"velocity": 2.5}, method=method, half_periods=4, intervals=100)
    system, solved = _solve(data)
    assert -solved.solution.objective <= 2.5 * (1 + 1e-6)
    assert -solved.solution.objective > 2.0
    assert _max_link_speed(system, solved.trajectory) <= 2.5 * (1 + 1e-3)
    free = _case_a({"velocity": 2.5}, method=method, half_periods=4, intervals=100,
                   constraints={"use_robot_limits": False})
    _, unlimited = _solve(free)
    assert -unlimited.solution.objective == pytest.approx(8.0, rel=2e-3)


def test_state_space_constraints_take_limits_only():
    """Collocation takes the limit and motion fields of ``constraints`` (tests/test_motion_under_collocation.py);
    the others stay keyed refusals; without a
    ``constraints:`` block the robot's limits apply all the same (issue 23 item 4: collocation used to drop
    them silently), and a file that opts out (the shipped throw) is told so in details."""
    data = _case_a(None, constraints={"continuous_limits": False})  # a Hermite-time-only field
    with pytest.raises(ProblemError) as err:
        validate_problem(data, source=CASE_A)
    assert err.value.path == "constraints.continuous_limits"
    data = _case_a(None, constraints={"velocity_limit": [2.0], "use_robot_limits": True})
    system = sw.build_system(validate_problem(data, source=CASE_A))
    assert [c.name for c in system.path_constraints] == ["velocity_limit_link_joint"]
    throw = ROOT / "problems" / "two_link_sea_throw.yaml"
    problem = load_problem(throw)
    system = sw.build_system(problem)
    assert [c.name for c in system.path_constraints] == ["deflection_limit_shoulder", "deflection_limit_elbow"]
    report = sw.robot_limit_report(problem, system)
    assert not report["applied"] and "opts out" in report["note"] and "use_robot_limits" in report["note"]
    data = yaml.safe_load(throw.read_text())
    del data["constraints"]  # no block: the URDF's 10 rad/s, 60 / 30 N m and position limits hold
    problem = validate_problem(data, source=throw)
    system = sw.build_system(problem)
    np.testing.assert_array_equal(system.velocity_limits, [10.0, 10.0])
    np.testing.assert_array_equal(system.effort_limits, [60.0, 30.0])
    np.testing.assert_allclose(system.position_limits[1], [3.14159, 2.6])
    report = sw.robot_limit_report(problem, system)
    assert report["applied"] and report["use_robot_limits"] and "note" not in report


def test_two_link_throw_keeps_the_urdf_velocity_limit():
    """The two-link SEA throw with the URDF's limits (10 rad/s on both joints; the shipped file opts out
    of them for its closed-form checks):
    the elbow, 21.9 rad/s at release without them, stays within 10 rad/s between the nodes on our own
    re-integration (PT2 law written out, B θ̈ = τ_PD without torque feedback, links by ``pinocchio.aba``);
    the hand still beats twice the rigid arm's bound (l1 + 2 l2)·3 = 3.9 m/s and stays below the
    unlimited throw (9.684 m/s, tests/records)."""
    import pinocchio as pin

    throw = ROOT / "problems" / "two_link_sea_throw.yaml"
    problem = load_problem(throw, ["constraints={}", "transcription.collocation.intervals=60"])
    system = sw.build_system(problem)
    solved = sw.solve(problem, system)
    assert solved.solution.success and solved.metrics["limit_refinement"]["converged"]
    traj, model = solved.trajectory, system.robot.model
    data = model.createData()
    joints, stiffness = ("shoulder", "elbow"), (100.0, 10.0)
    ia = [[system.index(f"{j}.{s}") for s in ("theta_d", "theta", "theta_dot")] for j in joints]
    iq = [system.index(f"{j}.q") for j in joints]
    iv = [system.index(f"{j}.q_dot") for j in joints]
    iu = [system.control_names.index(f"{j}.u") for j in joints]
    order = [system.joint_index(j) for j in joints]

    def rhs(t, x, u):
        dx = np.zeros_like(x)
        tau = np.zeros(2)
        for k in range(2):
            thd, th, thdot = x[ia[k]]
            dx[ia[k]] = [u[iu[k]], thdot, (2.8 * (u[iu[k]] - thdot) + 40.0 * (thd - th)) / 0.1]
            tau[order[k]] = stiffness[k] * (th - x[iq[k]])
        q, v = np.zeros(2), np.zeros(2)
        q[order], v[order] = x[iq], x[iv]
        dx[iq], dx[iv] = x[iv], pin.aba(model, data, q, v, tau)[order]
        return dx

    x, peak = traj.x[:, 0], np.zeros(2)
    for k in range(traj.t.size - 1):
        sol = solve_ivp(rhs, (traj.t[k], traj.t[k + 1]), x, method="DOP853", rtol=1e-10, atol=1e-12,
                        dense_output=True, args=(traj.u[:, k],))
        s = sol.sol(np.linspace(traj.t[k], traj.t[k + 1], 21))
        peak = np.maximum(peak, np.abs(s[iv]).max(axis=1))
        x = sol.y[:, -1]
    assert peak.max() <= 10.0 * (1 + 1e-3)
    assert peak[1] > 9.9  # the elbow rides its limit
    hand = -solved.solution.objective
    assert 2 * 3.9 < hand < 9.684
