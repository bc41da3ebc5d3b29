"""The spindle drive of the plugless arm (van der Spaa et al. 2019, section IV-A, Table I)."""

import casadi as ca
import numpy as np
import pytest

from springocp.model.spindle import SpindleDrive, smooth_sign


def test_table1_derived_values():
    d = SpindleDrive()
    assert d.reflected_inertia == pytest.approx((306e-6 + 519e-6) * 157**2)
    assert d.effective_mass(True) == pytest.approx(1.85 + d.reflected_inertia)
    assert d.effective_mass(False) == pytest.approx(0.85 + d.reflected_inertia)
    assert d.package_energy == pytest.approx(9.81)


def test_efficiency_switches_on_the_sign_of_motor_power():
    d = SpindleDrive()
    # motoring: motor force along the motion -> C = eta_p; generating -> C = 1/eta'_p
    assert d.transmission_factor(5.0, 1.0) == pytest.approx(0.89)
    assert d.transmission_factor(-5.0, -1.0) == pytest.approx(0.89)
    assert d.transmission_factor(5.0, -1.0) == pytest.approx(1 / 0.87)
    assert d.motor_torque(5.0, 1.0) == pytest.approx(5.0 / (0.89 * 157))
    assert d.motor_torque(5.0, -1.0) == pytest.approx(5.0 * 0.87 / 157)


def test_exact_sign_is_zero_at_zero_and_smoothing_converges():
    assert smooth_sign(0.0) == 0.0 and smooth_sign(1e-12) == 0.0 and smooth_sign(-2.0) == -1.0
    x = ca.SX.sym("x")
    f = ca.Function("f", [x], [smooth_sign(x)])
    assert float(f(0.0)) == 0.0 and float(f(3.0)) == 1.0
    d = SpindleDrive()
    for fm in (-7.0, -0.3, 0.4, 9.0):
        exact = d.interval_energy(fm, 0.8, -1.0, 0.01)["joule"]
        smooth = d.interval_energy(fm, 0.8, -1.0, 0.01, smoothing=1e-6)["joule"]
        assert smooth == pytest.approx(exact, rel=1e-6)
    # motor off: no current, no Joule heat
    assert d.interval_energy(0.0, 0.8, 1.0, 0.01)["joule"] == 0.0


@pytest.mark.parametrize("fm,direction", [(6.0, 1.0), (-6.0, 1.0), (6.0, -1.0), (-6.0, -1.0), (0.0, 1.0)])
def test_split_reformulation_equals_the_exact_model(fm, direction):
    """σ(ẏ)F_m = p − q with p q = 0 reproduces eq. (6)/(7) exactly (smoothing → 0)."""
    d = SpindleDrive()
    p, q = max(direction * fm, 0.0), max(-direction * fm, 0.0)
    split = d.split_interval_energy(p, q, 0.7, direction, 0.02, smoothing=1e-12)
    exact = d.interval_energy(fm, 0.7, direction, 0.02)
    for key in ("motor_work", "joule", "time", "torque", "current"):
        assert float(split[key]) == pytest.approx(float(exact[key]), rel=1e-9, abs=1e-12)


def test_circulating_motor_force_costs_more():
    d = SpindleDrive()
    base = d.split_interval_energy(3.0, 0.0, 0.5, 1.0, 0.01, 1e-9)
    both = d.split_interval_energy(4.0, 1.0, 0.5, 1.0, 0.01, 1e-9)
    cost = lambda t: float(t["motor_work"] + t["joule"])  # noqa: E731
    assert cost(both) > cost(base)


def test_transmission_loss_is_nonnegative():
    d = SpindleDrive()
    fm = np.linspace(-30, 30, 61)
    for direction in (-1.0, 1.0):
        assert np.all(d.transmission_loss(fm, direction, 0.01) >= -1e-15)
