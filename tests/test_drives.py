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


# --- the smoothed and thresholded switches, written out (docs/testing.md, drives survivors) -----------------
# σ_δ(x) = x/√(x² + δ²) for δ > 0; for δ = 0, σ(x) = sign(x) and 0 for |x| ≤ zero_tol.
def _sigma(x, delta=0.0, zero_tol=1e-9):
    x = np.asarray(x, float)
    if delta > 0:
        return x / np.sqrt(x * x + delta * delta)
    return np.array([0.0 if abs(v) <= zero_tol else (1.0 if v > 0 else -1.0) for v in x.ravel()]).reshape(x.shape)


def _sx(fun, *values):
    """Evaluate ``fun`` on CasADi SX symbols at ``values`` (the symbolic twin of a NumPy call)."""
    syms = [ca.SX.sym(f"x{k}") for k in range(len(values))]
    out = fun(*syms)
    return float(ca.Function("f", syms, [out])(*values))


X = np.array([-3.0, -0.6, -0.5, -1e-10, 0.0, 0.3, 0.5, 0.51, 2.0])


@pytest.mark.parametrize("delta, zero_tol", [(0.0, 1e-9), (0.0, 0.5), (0.5, 1e-9), (2.0, 1e-9)])
def test_smooth_sign_is_the_written_out_switch(delta, zero_tol):
    expected = _sigma(X, delta, zero_tol)
    np.testing.assert_allclose(smooth_sign(X, delta, zero_tol), expected, rtol=1e-14, atol=0)
    for x, e in zip(X, expected):
        assert _sx(lambda s: smooth_sign(s, delta, zero_tol), x) == pytest.approx(e, rel=1e-14, abs=0)
    assert smooth_sign(0.0, delta, zero_tol) == 0.0


ETA, ETA_B, N = 0.89, 0.87, 157.0


@pytest.mark.parametrize("delta, zero_tol", [(0.0, 1e-9), (0.0, 0.5), (0.7, 1e-9)])
def test_efficiency_switch_and_losses_with_smoothing(delta, zero_tol):
    """1/C = (1/η + η')/2 + (1/η − η')/2 · σ(F d) (eq. 6, smoothed), T_m = F (1/C)/n,
    I = I₀ σ(s T_m) + T_m/k_t, the no-load EMF power k_t ω I₀ σ(s T_m), the loss (n T_m − F) q̇ with
    d = sign(q̇): each written out here, NumPy and CasADi."""
    kt, i0, s = 71.1e-3, 0.538, 157.0
    for F in (-4.0, -0.4, 0.0, 0.3, 0.45, 6.0):
        for v in (-0.8, 0.5):
            d = np.sign(v)
            inv_c = (1 / ETA + ETA_B) / 2 + (1 / ETA - ETA_B) / 2 * _sigma(F * d, delta, zero_tol)
            tm = F * inv_c / N
            assert SPINDLE.inverse_efficiency_factor(F, d, delta, zero_tol) == pytest.approx(inv_c, rel=1e-14)
            assert SPINDLE.efficiency_factor(F, d, delta, zero_tol) == pytest.approx(1 / inv_c, rel=1e-14)
            assert SPINDLE.motor_torque(F, d, delta, zero_tol) == pytest.approx(tm, rel=1e-14, abs=1e-300)
            assert _sx(lambda f, e: SPINDLE.motor_torque(f, e, delta, zero_tol), F, d) == pytest.approx(
                tm, rel=1e-14, abs=1e-300)
            current = i0 * _sigma(s * tm, delta, zero_tol) + tm / kt
            assert MOTOR.current(tm, delta, zero_tol, s) == pytest.approx(current, rel=1e-13, abs=1e-300)
            w = N * v
            emf = kt * w * i0 * _sigma(s * tm, delta, zero_tol)
            assert MOTOR.no_load_emf_power(tm, w, delta, zero_tol, s) == pytest.approx(emf, rel=1e-13, abs=1e-300)
            loss = (N * tm - F) * v
            assert SPINDLE.loss_power(F, v, delta, zero_tol) == pytest.approx(loss, rel=1e-12, abs=1e-14)
            assert _sx(lambda f, q: SPINDLE.loss_power(f, q, delta, zero_tol), F, v) == pytest.approx(
                loss, rel=1e-12, abs=1e-14)


def test_smoothed_drive_is_the_written_out_model():
    """Drive with δ_P = 0.3 W and δ_v = 0.05 m/s: T_m = τ/n · [(1/η + η')/2 + (1/η − η')/2 σ_δP(τ q̇)],
    I = T_m/k_t + I₀ σ_δv(q̇), P_el = (I R + k_t n q̇) I, P_J = I² R (eqs. 6–7, section IV-A)."""
    from springocp.model.drives import Drive

    drive = Drive(MOTOR, SPINDLE, power_smoothing=0.3, velocity_smoothing=0.05)
    kt, R, i0 = 71.1e-3, 0.343, 0.538
    for tau, v in ((10.0, 0.02), (-10.0, 0.02), (0.5, -0.3), (3.0, 0.0), (-2.0, -1.5)):
        tm = tau / N * ((1 / ETA + ETA_B) / 2 + (1 / ETA - ETA_B) / 2 * _sigma(tau * v, 0.3))
        current = tm / kt + i0 * _sigma(v, 0.05)
        power = (current * R + kt * N * v) * current
        assert drive.motor_torque(tau, v) == pytest.approx(tm, rel=1e-13)
        assert drive.current(tau, v) == pytest.approx(current, rel=1e-13)
        assert drive.electrical_power(tau, v) == pytest.approx(power, rel=1e-12)
        assert drive.joule_power(tau, v) == pytest.approx(current**2 * R, rel=1e-12)
        assert _sx(drive.electrical_power, tau, v) == pytest.approx(power, rel=1e-12)


def test_defaults_are_an_ideal_lossless_drive():
    """DCMotor(k_t, R): I₀ = 0 and J_m = 0; Transmission(n): η = η' = 1, J_t = 0; voltage with ratio 1 is
    I R + k_t ω; the split torque forms of eq. 6 written out with p, q both nonzero."""
    motor, gear = DCMotor(0.2, 1.5), Transmission(10.0)
    assert motor.current(-0.4) == pytest.approx(-2.0, rel=1e-15)  # T/k_t, no no-load current
    assert motor.current_with_sign(0.4, -1.0) == pytest.approx(2.0, rel=1e-15)
    assert motor.voltage(2.0, 30.0) == pytest.approx(2.0 * 1.5 + 0.2 * 30.0, rel=1e-15)
    assert motor.voltage(2.0, 3.0, ratio=10.0) == pytest.approx(2.0 * 1.5 + 0.2 * 30.0, rel=1e-15)
    assert motor.electrical_power(2.0, 30.0) == pytest.approx((3.0 + 6.0) * 2.0, rel=1e-15)
    assert reflected_inertia(motor, gear) == 0.0
    for F, v in ((5.0, 1.0), (5.0, -1.0), (-5.0, 2.0)):
        assert gear.motor_torque(F, v) == pytest.approx(F / 10.0, rel=1e-15)
        assert gear.loss_power(F, v) == pytest.approx(0.0, abs=1e-14)
    # σ(q̇)(p/η − q η')/n and (p/η + q η')/n with p = 3, q = 2, σ = −1
    assert SPINDLE.split_motor_torque(3.0, 2.0, -1.0) == pytest.approx(-(3.0 / ETA - 2.0 * ETA_B) / N, rel=1e-14)
    assert SPINDLE.split_torque_magnitude(3.0, 2.0) == pytest.approx((3.0 / ETA + 2.0 * ETA_B) / N, rel=1e-14)
    assert SPINDLE.motor_speed(-0.5) == pytest.approx(-78.5, rel=1e-15)


def test_default_switches_are_exact():
    """The defaults are the exact switches (δ = 0, zero_tol = 1e-9, σ on T_m itself): a drive with
    |T_m| = 1e-3 N m draws the full no-load current, one with 0.75e-9 N m (≤ zero_tol) none; the
    efficiency factor of F d = 0.5 is 1/η exactly."""
    kt, i0 = 71.1e-3, 0.538
    assert MOTOR.current(1e-3) == pytest.approx(i0 + 1e-3 / kt, rel=1e-14)
    assert MOTOR.current(0.75e-9) == pytest.approx(0.75e-9 / kt, rel=1e-14)
    assert MOTOR.no_load_emf_power(1e-3, 100.0) == pytest.approx(kt * 100.0 * i0, rel=1e-14)
    assert MOTOR.no_load_emf_power(0.75e-9, 100.0) == 0.0
    assert SPINDLE.inverse_efficiency_factor(0.5, 1.0) == pytest.approx(1 / ETA, rel=1e-14)
    assert SPINDLE.inverse_efficiency_factor(-0.5, 1.0) == pytest.approx(ETA_B, rel=1e-14)
