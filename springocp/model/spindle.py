"""A spindle drive with an electric motor: the plugless pick-and-place arm (van der Spaa et al. 2019, IV-A).

    (m + (J_m + J_s) n_s²) ÿ = −m g + F_s + C n_s T_m − F_f,    F_f = μ_C σ(ẏ) + μ_v ẏ
    C = η_p when σ(T_m) = σ(ẏ) (motoring), 1/η'_p otherwise (generating)                      (eq. 6)
    I = I_noLoad σ(T_m) + T_m/k_t,   U = I R + k_t n_s ẏ
    E = ∫ [T_m n_s + I²R/ẏ] dy + P_oh t_end                                                    (eq. 7)

The combined joint force is F_j = F_s + C n_s T_m, so the force the motor must deliver through the
spindle is F_m = F_j − F_s = (m + J n_s²) ÿ + m g + F_f and T_m = F_m / (C n_s). Since C > 0,
σ(T_m) = σ(F_m) and "motoring" means F_m ẏ > 0.

Units of Table I (the reading under which Table II's own identities and magnitudes hold, see
docs/vanderspaa_2019.md): μ_C in N and μ_v in N s/m acting on the slider ("slider" side). The literal
units (N m, N m s/rad at the motor) give, reflected through n_s = 157 rad/m, 31 N of Coulomb force and
1232 N s/m of damping: 63 J of friction per 2 m cycle, far above Table II's 1.9–4.4 J of mechanical loss;
``friction_side="motor"`` keeps that reading available for comparison.

Sign terms: ``smoothing`` δ > 0 replaces σ(x) by x/√(x² + δ²) (x a force in N) for gradient-based
solvers, driven to small δ by continuation; ``smoothing = 0`` is the exact non-smooth model with
σ(x) = 0 for |x| ≤ ``zero_tol`` (the optimum coasts with the motor off, where the no-load current is 0).
All functions take NumPy arrays or CasADi expressions.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

G = 9.81


def _symbolic(*values) -> bool:
    return any(isinstance(v, (ca.SX, ca.MX, ca.DM)) for v in values)


def smooth_sign(x, smoothing: float = 0.0, zero_tol: float = 1e-9):
    """σ(x): x/√(x²+δ²) for δ = ``smoothing`` > 0, else sign(x) with σ = 0 for |x| ≤ ``zero_tol``."""
    if smoothing > 0:
        return x / (x**2 + smoothing**2) ** 0.5
    if _symbolic(x):
        return ca.if_else(ca.fabs(x) <= zero_tol, 0, ca.sign(x))
    x = np.asarray(x, float)
    return np.where(np.abs(x) <= zero_tol, 0.0, np.sign(x))


@dataclass(frozen=True)
class SpindleDrive:
    """Table I of van der Spaa et al. 2019 (SI units). ``friction_side`` reads μ_C, μ_v as slider
    quantities (N, N s/m: the default) or literally as motor-side (N m, N m s/rad, reflected by n_s)."""

    m_package: float = 1.0
    m_gripper: float = 0.20
    m_slider: float = 0.65
    ratio: float = 157.0  # n_s [rad/m]
    j_spindle: float = 519e-6  # J_s [kg m²]
    j_motor: float = 306e-6  # J_m [kg m²]
    eta_forward: float = 0.89  # η_p
    eta_backward: float = 0.87  # η'_p
    mu_coulomb: float = 0.2
    mu_viscous: float = 0.05
    friction_side: str = "slider"
    no_load_current: float = 0.538  # [A]
    torque_constant: float = 71.1e-3  # k_t [N m/A]
    resistance: float = 0.343  # R [Ω]
    overhead_power: float = 4.0  # P_oh [W]
    g: float = G

    def mass(self, loaded: bool) -> float:
        """m: slider + gripper (+ package when going down, loaded)."""
        return self.m_slider + self.m_gripper + (self.m_package if loaded else 0.0)

    @property
    def reflected_inertia(self) -> float:
        """(J_m + J_s) n_s² [kg]."""
        return (self.j_motor + self.j_spindle) * self.ratio**2

    def effective_mass(self, loaded: bool) -> float:
        """m̃ = m + (J_m + J_s) n_s²."""
        return self.mass(loaded) + self.reflected_inertia

    @property
    def package_energy(self) -> float:
        """Supplied potential energy per 1 m drop, m_package g (9.81 J per cycle)."""
        return self.m_package * self.g

    def friction_force(self, velocity, direction: float | None = None):
        """F_f = μ_C σ(ẏ) + μ_v ẏ. ``direction`` fixes σ(ẏ) inside a phase (ẏ never changes sign)."""
        scale_c, scale_v = (self.ratio, self.ratio**2) if self.friction_side == "motor" else (1.0, 1.0)
        sign = direction if direction is not None else smooth_sign(velocity)
        return self.mu_coulomb * scale_c * sign + self.mu_viscous * scale_v * velocity

    def joint_force(self, acceleration, velocity, loaded: bool, direction: float | None = None):
        """F_j = m̃ ÿ + m g + F_f: the force spring and motor together deliver (section IV-A)."""
        return (self.effective_mass(loaded) * acceleration + self.mass(loaded) * self.g
                + self.friction_force(velocity, direction))

    def transmission_factor(self, motor_force, direction, smoothing: float = 0.0, zero_tol: float = 1e-9):
        """C of eq. (6): η_p when motoring (σ(F_m) = σ(ẏ)), 1/η'_p when generating; smoothed for δ > 0."""
        s = smooth_sign(motor_force * direction, smoothing, zero_tol)
        inv = (1 / self.eta_forward + self.eta_backward) / 2 + (1 / self.eta_forward - self.eta_backward) / 2 * s
        return 1 / inv

    def motor_torque(self, motor_force, direction, smoothing: float = 0.0, zero_tol: float = 1e-9):
        """T_m = F_m / (C n_s) with C from eq. (6)."""
        s = smooth_sign(motor_force * direction, smoothing, zero_tol)
        inv_c = (1 / self.eta_forward + self.eta_backward) / 2 + (1 / self.eta_forward - self.eta_backward) / 2 * s
        return motor_force * inv_c / self.ratio

    def current(self, torque, smoothing: float = 0.0, zero_tol: float = 1e-9):
        """I = I_noLoad σ(T_m) + T_m/k_t (section IV-A); σ is taken on the force n_s T_m [N]."""
        on = smooth_sign(torque * self.ratio, smoothing, zero_tol)
        return self.no_load_current * on + torque / self.torque_constant

    def voltage(self, current, velocity):
        """U = I R + k_t n_s ẏ."""
        return current * self.resistance + self.torque_constant * self.ratio * velocity

    def interval_energy(self, motor_force, speed, direction, dy, smoothing: float = 0.0,
                        zero_tol: float = 1e-9) -> dict:
        """Energy terms of eq. (7) over a stretch of length ``dy`` travelled at ``speed`` in ``direction``.

        Returns motor work T_m n_s dy (signed along the motion), I²R dy/|ẏ|, time dy/|ẏ| and the no-load
        EMF work k_t n_s I_nl σ(T_m) dy, which U·I contains but eq. (7) does not count.
        """
        torque = self.motor_torque(motor_force, direction, smoothing, zero_tol)
        current = self.current(torque, smoothing, zero_tol)
        dt = dy / speed
        return {
            "motor_work": direction * self.ratio * torque * dy,
            "joule": self.resistance * current**2 * dt,
            "time": dt,
            "no_load_emf": self.torque_constant * self.ratio * self.no_load_current
            * smooth_sign(torque * self.ratio, smoothing, zero_tol) * direction * dy,
            "torque": torque,
            "current": current,
        }

    def transmission_loss(self, motor_force, direction, dy, smoothing: float = 0.0, zero_tol: float = 1e-9):
        """(1 − C) n_s T_m ẏ dt ≥ 0: the power the efficiency C dissipates, over ``dy``."""
        torque = self.motor_torque(motor_force, direction, smoothing, zero_tol)
        return direction * self.ratio * torque * dy - direction * motor_force * dy

    def split_interval_energy(self, motoring, generating, speed, direction, dy, smoothing: float) -> dict:
        """Eq. (7) terms with the motor force split as σ(ẏ) F_m = p − q, p, q ≥ 0 (a smooth, exact
        reformulation of the efficiency switch of eq. 6: T_m = σ(ẏ)(p/η_p − q η'_p)/n_s).

        Circulating (p, q > 0 together) always costs more (1/η_p > η'_p), so p q = 0 at an optimum.
        The no-load current's on/off factor σ(T_m)² is smoothed as r/(r + δ), r = p + q ≥ 0: exactly 0
        when the motor is off (r = 0) and → 1 for r ≫ δ, so δ → 0 by continuation recovers the exact
        model, and a coasting interval is exact at any δ.
        """
        r = motoring + generating
        torque = direction * (motoring / self.eta_forward - generating * self.eta_backward) / self.ratio
        on = r / (r + smoothing) if smoothing > 0 else smooth_sign(r)
        magnitude = on * self.no_load_current + (motoring / self.eta_forward
                                                 + generating * self.eta_backward) / (self.ratio * self.torque_constant)
        signed_no_load = (motoring - generating) / (r + smoothing) if smoothing > 0 else smooth_sign(
            motoring - generating)
        current = direction * (signed_no_load * self.no_load_current) + torque / self.torque_constant
        dt = dy / speed
        return {
            "motor_work": direction * self.ratio * torque * dy,
            "joule": self.resistance * magnitude**2 * dt,
            "time": dt,
            "torque": torque,
            "current": current,
        }
