"""Eq. (5) and eq. (8) of van der Spaa et al. 2019 against generic solvers."""

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from springocp.analysis.optimal_spring import (
    eq8_spring_force,
    optimal_spring_torque,
    split_phases,
)
from springocp.model.spindle import SpindleDrive
from springocp.transcription.position import optimal_interval_force, pointwise_cost


def _random_phases(rng, n_phases=5, n_grid=60):
    """Phases covering random sub-ranges of one grid, alternating direction, NaN where not visited."""
    tau = np.full((n_phases, n_grid), np.nan)
    vel = np.full((n_phases, n_grid), np.nan)
    for i in range(n_phases):
        a, b = sorted(rng.choice(n_grid, 2, replace=False))
        sign = 1.0 if i % 2 == 0 else -1.0
        tau[i, a:b + 1] = rng.normal(0, 2, b + 1 - a)
        vel[i, a:b + 1] = sign * rng.uniform(0.05, 3.0, b + 1 - a)
    return tau, vel


@pytest.mark.parametrize("seed", range(5))
def test_eq5_is_the_minimizer_of_the_discretized_loss(seed):
    rng = np.random.default_rng(seed)
    tau, vel = _random_phases(rng)
    n_grid = tau.shape[1]
    quad = rng.uniform(0.5, 1.5, n_grid) * 0.01  # quadrature weights of the positions
    visited = np.isfinite(tau)
    # Generic solver: dense weighted least squares over all nodal spring values at once.
    rows, rhs = [], []
    for i, k in zip(*np.nonzero(visited)):
        w = np.sqrt(quad[k] / abs(vel[i, k]))
        e = np.zeros(n_grid)
        e[k] = w
        rows.append(e)
        rhs.append(w * tau[i, k])
    A, y = np.array(rows), np.array(rhs)
    covered = visited.any(axis=0)
    sol, *_ = np.linalg.lstsq(A[:, covered], y, rcond=None)
    ours = optimal_spring_torque(tau, vel)
    assert np.all(np.isnan(ours[~covered]))
    np.testing.assert_allclose(ours[covered], sol, rtol=0, atol=1e-8)


def test_eq5_reduces_to_inverse_dynamics_when_phases_agree():
    rng = np.random.default_rng(3)
    common = rng.normal(size=40)
    tau = np.vstack([common, common, common])
    vel = np.vstack([rng.uniform(0.1, 2, 40), -rng.uniform(0.1, 2, 40), rng.uniform(0.1, 2, 40)])
    np.testing.assert_allclose(optimal_spring_torque(tau, vel), common, atol=1e-12)


def test_eps_floor_weights_the_reversing_phase():
    tau = np.array([[1.0], [3.0]])
    vel = np.array([[0.0], [-1.0]])
    with pytest.raises(ValueError):
        optimal_spring_torque(tau, vel, eps=0.0)
    near = optimal_spring_torque(tau, vel, eps=1e-6)[0]
    assert abs(near - 1.0) < 1e-5  # the phase at rest dominates


def test_split_phases_of_a_sine_cycle():
    t = np.linspace(0, 1, 400, endpoint=False)
    q = np.sin(2 * np.pi * t)
    phases = split_phases(t, q, 2 * np.pi * np.cos(2 * np.pi * t), q)
    assert len(phases) == 2
    assert {p.direction for p in phases} == {1.0, -1.0}
    for p in phases:
        assert np.all(np.diff(p.q) * p.direction >= -1e-12)


@pytest.mark.parametrize("seed", range(6))
def test_eq8_candidate_check_is_the_global_pointwise_minimum(seed):
    """The candidate check (eq. 8 in each region + the kinks) against a dense scan + bounded search."""
    rng = np.random.default_rng(seed)
    drive = SpindleDrive()
    fj = [rng.uniform(-20, 40), rng.uniform(-20, 40)]
    vbar = [rng.uniform(0.05, 2.0), rng.uniform(0.05, 2.0)]
    dirs, dy = [-1.0, 1.0], 0.01
    best = optimal_interval_force(drive, [np.array(f) for f in fj], [np.array(v) for v in vbar], dirs, dy)
    cost = lambda f: float(pointwise_cost(drive, f, fj, vbar, dirs, dy))  # noqa: E731
    scan = np.linspace(-60, 80, 20001)
    dense = min(cost(f) for f in scan)
    regional = []
    edges = [-60, min(fj), max(fj), 80]
    for a, b in zip(edges[:-1], edges[1:]):
        regional.append(minimize_scalar(cost, bounds=(a + 1e-9, b - 1e-9), method="bounded",
                                        options={"xatol": 1e-10}).fun)
    assert cost(float(best)) <= min(dense, *regional, cost(fj[0]), cost(fj[1])) + 1e-12


def test_eq8_reduces_to_eq5_without_losses():
    """With C = 1 and no no-load current, eq. (8) is the inverse-speed-weighted average of eq. (5)."""
    fj, speed = [3.0, 7.0], [0.5, 2.0]
    f = eq8_spring_force(fj, speed, [-1.0, 1.0], [1.0, 1.0], [1.0, -1.0], 0.3, 0.07, 157.0, 0.0)
    assert f == pytest.approx(optimal_spring_torque(np.array([[3.0], [7.0]]), np.array([[-0.5], [2.0]]))[0])
