"""DC motor + transmission (van der Spaa et al. 2019, Table I, eqs. 6–7): hand-worked numbers, NumPy and
CasADi alike, and the energy bookkeeping of one operating point."""

import casadi as ca
import numpy as np
import pytest

from springocp.model.drives import DCMotor, Transmission, reflected_inertia, smooth_sign

# Table I: k_t = 71.1 mN m/A, R = 0.343 Ω, I0 = 0.538 A, J_m = 306 kg mm², n_s = 157 rad/m,
# η_p = 0.89, η'_p = 0.87, J_s = 519 kg mm².
MOTOR = DCMotor(torque_constant=71.1e-3, resistance=0.343, no_load_current=0.538, rotor_inertia=306e-6)
SPINDLE = Transmission(ratio=157.0, eta_forward=0.89, eta_backward=0.87, inertia=519e-6)


def test_holding_the_loaded_arm_hand_worked():
    """F = 1.85 kg · 9.81 m/s² = 18.1485 N through the spindle, worked by hand:
    motoring (lifting): C n = 0.89 · 157 = 139.73, T_m = 18.1485 / 139.73 = 0.1298826 N m,
        I = 0.538 + 0.129883 / 0.0711 = 0.538 + 1.826760 = 2.364760 A, U(1 m/s) = 2.364760 · 0.343
        + 0.0711 · 157 = 0.811113 + 11.1627 = 11.973813 V;
    generating (lowering): T_m = 18.1485 · 0.87 / 157 = 0.1005681 N m, I = 0.538 + 1.414460 = 1.952460 A."""
    f = 18.1485
    assert SPINDLE.efficiency_factor(f, 1.0) == pytest.approx(0.89, rel=1e-12)
    assert SPINDLE.efficiency_factor(f, -1.0) == pytest.approx(1 / 0.87, rel=1e-12)
    up = SPINDLE.motor_torque(f, 1.0)
    down = SPINDLE.motor_torque(f, -1.0)
    assert up == pytest.approx(0.1298826, rel=1e-6)
    assert down == pytest.approx(0.1005681, rel=1e-6)
    i_up = MOTOR.current(up, sign_scale=157.0)
    assert i_up == pytest.approx(2.364760, rel=1e-6)
    assert MOTOR.current(down, sign_scale=157.0) == pytest.approx(1.952460, rel=1e-6)
    assert MOTOR.voltage(i_up, SPINDLE.motor_speed(1.0)) == pytest.approx(11.973813, rel=1e-6)
    # Joule heat 2.364760² · 0.343 = 5.592090 · 0.343 = 1.918087 W
    assert MOTOR.joule_power(i_up) == pytest.approx(1.918087, rel=1e-6)


def test_reflected_inertia_of_a_gearbox_and_of_the_spindle():
    # a revolute gearbox: (J_m + J_t) n² = (1e-4 + 2e-5) · 100² = 1.2 kg m²
    assert reflected_inertia(DCMotor(0.1, 1.0, 0.0, 1e-4), Transmission(100.0, inertia=2e-5)) == pytest.approx(1.2)
    # the spindle: 825e-6 kg m² · 157² (= 24649) rad²/m² = 20.335425 kg
    assert reflected_inertia(MOTOR, SPINDLE) == pytest.approx(20.335425, rel=1e-12)


def test_power_balance_of_an_operating_point():
    """U I = I²R + k_t ω_m I, and the mechanical output F q̇ = C ω_m T_m: the shaft power k_t I ω_m
    minus the no-load part k_t I0 ω_m covers the transmission loss and the output."""
    for f, v in ((12.0, 0.7), (12.0, -0.7), (-5.0, 0.4), (-5.0, -1.3)):
        torque = SPINDLE.motor_torque(f, np.sign(v))
        i = MOTOR.current(torque, sign_scale=SPINDLE.ratio)
        w = SPINDLE.motor_speed(v)
        p_el = MOTOR.electrical_power(i, w)
        assert p_el == pytest.approx(0.343 * i**2 + 71.1e-3 * w * i, rel=1e-12)
        shaft = 71.1e-3 * w * i - MOTOR.no_load_emf_power(torque, w, sign_scale=SPINDLE.ratio)  # = T_m ω_m
        assert shaft == pytest.approx(torque * w, rel=1e-12)
        loss = SPINDLE.loss_power(f, v)
        assert loss >= 0
        assert shaft == pytest.approx(f * v + loss, rel=1e-12)
        motoring = f * v > 0
        assert loss == pytest.approx(abs(f * v) * ((1 / 0.89 - 1) if motoring else (1 - 0.87)), rel=1e-12)


def test_split_form_is_eq6():
    """σ(q̇)F = p − q with p q = 0: T_m = σ(q̇)(p/η − q η')/n equals F/(C n)."""
    for f, d in ((6.0, 1.0), (-6.0, 1.0), (6.0, -1.0), (-6.0, -1.0)):
        p, q = max(d * f, 0.0), max(-d * f, 0.0)
        assert SPINDLE.split_motor_torque(p, q, d) == pytest.approx(SPINDLE.motor_torque(f, d), rel=1e-14)
        assert SPINDLE.split_torque_magnitude(p, q) == pytest.approx(abs(SPINDLE.motor_torque(f, d)), rel=1e-14)


def test_numpy_and_casadi_agree_and_smoothing_converges():
    f, d = ca.SX.sym("f"), ca.SX.sym("d")
    tq = SPINDLE.motor_torque(f, d)
    fn = ca.Function("fn", [f, d], [tq, MOTOR.current(tq, sign_scale=157.0)])
    forces = np.array([-9.0, -0.2, 0.0, 0.3, 14.0])
    for direction in (-1.0, 1.0):
        t_np = SPINDLE.motor_torque(forces, direction)
        i_np = MOTOR.current(t_np, sign_scale=157.0)
        for k, fk in enumerate(forces):
            t_ca, i_ca = (float(v) for v in fn(fk, direction))
            assert t_ca == pytest.approx(t_np[k], abs=1e-15) and i_ca == pytest.approx(i_np[k], abs=1e-15)
        smooth = SPINDLE.efficiency_factor(forces[[0, 1, 3, 4]], direction, smoothing=1e-9)
        np.testing.assert_allclose(smooth, SPINDLE.efficiency_factor(forces[[0, 1, 3, 4]], direction), rtol=1e-9)
    assert MOTOR.current(0.0, sign_scale=157.0) == 0.0  # motor off: no no-load current
    assert smooth_sign(np.array([-1e-10, 1e-10, 2.0])).tolist() == [0.0, 0.0, 1.0]
