"""benchmarks/peers.py without the peers: the independent re-evaluation, the motions, the stages. No timings."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from benchmarks import peers  # noqa: E402


@pytest.fixture(scope="module")
def reach():
    return peers.make_task("reach", 20)


def test_hermite_coefficients_are_the_verification_hermite(reach):
    from springocp.analysis.verification import HermiteSpec, hermite_evaluate

    rng = np.random.default_rng(0)
    X, V = rng.normal(size=(3, 21)), rng.normal(size=(3, 21))
    spec = HermiteSpec(horizon=reach.problem.horizon, node_positions=X, node_scaled_velocities=V)
    t = np.sort(rng.uniform(0, reach.problem.horizon, 50))
    k = np.clip(np.floor(t / reach.dt).astype(int), 0, 19)
    ours = peers.motion_at(peers.hermite_coefficients(X, V, reach.dt), k, t - k * reach.dt)
    for a, b in zip(ours, hermite_evaluate(spec, t, k)):
        np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-9)


def test_quadratic_pieces_are_continuous_with_constant_acceleration():
    rng = np.random.default_rng(1)
    dt, a = 0.1, rng.normal(size=(2, 5))
    q, qd = np.zeros((2, 6)), np.zeros((2, 6))
    for k in range(5):  # the exact double integrator, as rockit's RK4 / collocation give it
        qd[:, k + 1] = qd[:, k] + a[:, k] * dt
        q[:, k + 1] = q[:, k] + qd[:, k] * dt + 0.5 * a[:, k] * dt**2
    coef = peers.quadratic_coefficients(q, qd, a)
    qe, ve, ae = peers.motion_at(coef, np.arange(5), np.full(5, dt))
    np.testing.assert_allclose(qe, q[:, 1:], atol=1e-14)
    np.testing.assert_allclose(ve, qd[:, 1:], atol=1e-14)
    np.testing.assert_allclose(ae, a, atol=1e-14)


def test_reevaluated_objective_of_a_springocp_result_is_its_own(reach):
    """The independent routine (NumPy RNEA, 12 Gauss points) meets springocp's objective (4 points) to the
    quadrature error, and finds its stop and initial state exact."""
    r = peers.run_springocp(reach)
    ev = peers.evaluate(reach, coef=r["coef"], y=r["y"])
    assert r["status"] == "Solve_Succeeded"
    assert abs(ev["objective"] - r["own_objective"]) <= 1e-4 * abs(r["own_objective"])
    assert ev["stop_error_m"] < 1e-8 and ev["stop_speed"] < 1e-6 and ev["initial_error"] < 1e-10


def test_resimulated_gravity_torques_hold_the_arm(reach):
    from springocp.analysis.verification import rnea_samples

    model = reach.ctx["robot"].model
    q = np.asarray(peers.REACH_Q0, float)[:, None]
    tau = np.repeat(rnea_samples(model, q, 0 * q, 0 * q), reach.intervals, axis=1)
    states = peers.resimulate(reach, tau, np.concatenate([q[:, 0], np.zeros(3)]), substeps=2)
    assert np.max(np.abs(states[:3] - q)) < 1e-9
    ev = peers.evaluate(reach, torques=tau, states=states)
    assert ev["effort"] == pytest.approx(0.5 * np.sum(tau**2) * reach.dt)


def test_schmit_stages_alternate_holds_and_moves():
    task = peers.make_task("schmit", 20)
    stages = peers._phases(task)
    assert [s["kind"] for s in stages] == ["hold", "move"] * 4
    assert stages[0]["t0"] == 0 and stages[-1]["t1"] == task.problem.horizon
    assert all(a["k1"] == b["k0"] for a, b in zip(stages[:-1], stages[1:]))


def test_a_missing_peer_is_a_row():
    results = {"mode": "quick", "repeats": 3, "tasks": {"reach": [
        {"tool": "crocoddyl FDDP (RK4)", "intervals": 20, "error": "unavailable: no venv"}]}}
    assert "unavailable: no venv" in peers.render(results)
