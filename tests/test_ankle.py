"""Ankle prosthesis (van der Spaa et al. 2019, section III, Fig. 4) on Winter's normal-gait data."""

import numpy as np
import pytest

from springocp.analysis import optimal_spring as osp
from springocp.problem import load_problem
from springocp.workflows.gait_spring import analyse

FILE = "problems/vanderspaa_2019_ankle.yaml"


@pytest.fixture(scope="module")
def ankle():
    problem = load_problem(FILE, ["springs.piecewise_breakpoints=[0.0235, 0.1267]",
                                  "springs.check_bins=[25, 100, 400, 1000, 2000]"])
    return analyse(problem)


def test_analytic_spring_is_the_lower_bound(ankle):
    """No spring scores lower: fine piecewise-constant LS springs (conditional time averages of the
    torque per angle bin) approach the analytic loss from above as the bins shrink."""
    analytic = ankle["analytic_loss_fraction"]
    bins = ankle["piecewise_constant_loss_fraction"]
    assert all(frac >= analytic for frac in bins.values())
    fracs = [bins[n] for n in sorted(bins)]
    assert all(b <= a + 1e-12 for a, b in zip(fracs, fracs[1:]))  # nested bins: non-increasing
    assert bins[2000] == pytest.approx(analytic, rel=2e-3)
    assert all(frac >= analytic for frac in ankle["polynomial_loss_fraction"].values())
    assert ankle["piecewise"]["loss_fraction"] >= analytic


def test_polynomial_losses_decrease_with_order_toward_the_bound(ankle):
    orders = sorted(ankle["polynomial_loss_fraction"])
    fracs = [ankle["polynomial_loss_fraction"][k] for k in orders]
    assert all(b <= a + 1e-12 for a, b in zip(fracs, fracs[1:]))  # nested spaces
    assert fracs[0] > 2 * ankle["analytic_loss_fraction"]  # a linear spring is far from it
    assert fracs[-1] - ankle["analytic_loss_fraction"] < 0.1 * ankle["analytic_loss_fraction"]


def test_smoothed_characteristic_loses_more(ankle):
    assert ankle["smoothed_loss_fraction"] > ankle["analytic_loss_fraction"]


def test_piecewise_beats_a_polynomial_with_as_many_parameters(ankle):
    """Two affine parts and a quadratic middle (7 parameters) against the 6th-order polynomial."""
    assert ankle["piecewise"]["loss_fraction"] < ankle["polynomial_loss_fraction"][6]


def test_reported_beside_the_paper(ankle):
    """Winter's normal cadence gives ~9.7 %, not the paper's 20.0 % (its data or processing differed)."""
    assert 0.09 < ankle["analytic_loss_fraction"] < 0.11
    assert len(ankle["phases"]) == 6  # Winter's table has a 0.45° reversal at 84-90 %: not 4 phases


def test_eq5_on_the_cycle_equals_pointwise_minimum_over_phases(ankle):
    """At any angle the analytic torque minimizes Σ_i (τ_i − T)²/|φ̇_i| over the phases passing it."""
    angles = np.linspace(ankle["grid"][1], ankle["grid"][-2], 7)
    for phi in angles:
        rows = [ph.at_positions(np.array([phi])) for ph in ankle["phases"]]
        tau = np.array([r[0][0] for r in rows])
        vel = np.array([r[1][0] for r in rows])
        ok = np.isfinite(tau)
        ts = osp.analytic_spring(ankle["phases"], np.array([phi]), 0.01)[0]
        w = 1 / np.maximum(np.abs(vel[ok]), 0.01)
        costs = [np.sum(w * (tau[ok] - T) ** 2) for T in (ts, ts + 1e-4, ts - 1e-4)]
        assert costs[0] <= min(costs[1:])


def test_position_domain_loss_matches_the_time_domain_one(ankle):
    """Eq. (3) integrated over position on the dense phases agrees with the time integral (ε small)."""
    lo, hi = float(ankle["cycle"].q.min()), float(ankle["cycle"].q.max())
    frac = osp.position_domain_loss_fraction(ankle["phases"], lo, hi, 0.01)
    assert frac == pytest.approx(ankle["analytic_loss_fraction"], rel=0.01)


def test_angle_splines_through_the_samples_move_the_figure():
    """Splines in angle through the 2 % samples (the paper's wording) are not the trajectory near the
    reversals (τ(φ) has a square-root shape there): the same eq. (5) then loses far more in time."""
    problem = load_problem(FILE, ["processing.phase_interpolation=angle", "processing.samples=50000",
                                  "springs.polynomial_orders=[1]", "springs.piecewise_breakpoints=[0.0235, 0.1267]"])
    a = analyse(problem)
    assert all(p.knots is not None and p.knots.sum() >= 3 for p in a["phases"])
    assert a["analytic_loss_fraction"] > 0.2
