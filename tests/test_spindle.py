"""The spindle drive of the plugless arm (van der Spaa et al. 2019, section IV-A, Table I)."""

import casadi as ca
import numpy as np
import pytest

from springocp.model.spindle import SpindleDrive, smooth_sign


def test_table1_derived_values_hand_worked():
    """Table I by hand: reflected inertia (J_m + J_s) n_s² = (306 + 519) kg mm² · 157² rad²/m²
    = 825e-6 · 24649 = 20.335425 kg; moving masses 0.65 + 0.20 (+ 1.0) = 0.85 (1.85) kg; the package's
    1 m of potential energy 1.0 · 9.81 = 9.81 J; k_t n_s = 0.0711 · 157 = 11.1627 N/A (= V s/m)."""
    d = SpindleDrive()
    assert d.reflected_inertia == pytest.approx(20.335425, rel=1e-12)
    assert d.mass(True) == pytest.approx(1.85, rel=1e-12) and d.mass(False) == pytest.approx(0.85, rel=1e-12)
    assert d.effective_mass(True) == pytest.approx(22.185425, rel=1e-12)
    assert d.effective_mass(False) == pytest.approx(21.185425, rel=1e-12)
    assert d.package_energy == pytest.approx(9.81, rel=1e-12)
    # back EMF at 1 m/s with no current: 11.1627 V; the arm model is one vertical prismatic joint
    assert d.voltage(0.0, 1.0) == pytest.approx(11.1627, rel=1e-12)
    for loaded in (False, True):
        model = d.robot(loaded).model
        assert model.nq == 1 and model.joints[1].shortname() == "JointModelPZ"
        assert np.allclose(model.gravity.linear, [0, 0, -9.81]) and model.armature[0] == pytest.approx(20.335425)


def _hand_joint_force(acc, vel, loaded, direction):
    """F_j = (m + (J_m + J_s) n_s²) ÿ + m g + μ_C σ(ẏ) + μ_v ẏ with Table I's numbers written out."""
    m = 1.85 if loaded else 0.85
    return (m + 20.335425) * acc + m * 9.81 + 0.2 * direction + 0.05 * vel


@pytest.mark.parametrize("loaded", [True, False])
def test_pinocchio_joint_force_equals_the_hand_formula_on_random_states(loaded):
    """The joint force from the Robot's CasADi inverse dynamics + armature + friction (NumPy, SX) and from
    pinocchio.rnea against the hand formula at random states."""
    import pinocchio as pin

    rng = np.random.default_rng(7 + loaded)
    d = SpindleDrive()
    y, acc = rng.uniform(-1, 2, 40), rng.uniform(-60, 60, 40)
    direction = -1.0 if loaded else 1.0
    vel = direction * rng.uniform(0, 15, 40)
    hand = _hand_joint_force(acc, vel, loaded, direction)
    np.testing.assert_allclose(d.joint_force(acc, vel, loaded, direction, position=y), hand, rtol=1e-13, atol=1e-12)
    a_sym, v_sym = ca.SX.sym("a", 40), ca.SX.sym("v", 40)
    fn = ca.Function("fj", [a_sym, v_sym], [d.joint_force(a_sym, v_sym, loaded, direction)])
    np.testing.assert_allclose(np.asarray(fn(acc, vel)).ravel(), hand, rtol=1e-13, atol=1e-12)
    model = d.robot(loaded).model
    data = model.createData()
    for k in range(5):
        tau = pin.rnea(model, data, np.array([y[k]]), np.array([vel[k]]), np.array([acc[k]]))[0]
        assert tau + d.friction_force(vel[k], direction) == pytest.approx(hand[k], rel=1e-13, abs=1e-12)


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
