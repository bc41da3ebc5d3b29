"""A spindle drive with an electric motor: the plugless pick-and-place arm (van der Spaa et al. 2019, IV-A).

    (m + (J_m + J_s) n_s²) ÿ = −m g + F_s + C n_s T_m − F_f,    F_f = μ_C σ(ẏ) + μ_v ẏ
    C = η_p when σ(T_m) = σ(ẏ) (motoring), 1/η'_p otherwise (generating)                      (eq. 6)
    I = I_noLoad σ(T_m) + T_m/k_t,   U = I R + k_t n_s ẏ
    E = ∫ [T_m n_s + I²R/ẏ] dy + P_oh t_end                                                    (eq. 7)

The arm is a ``pinocchio.Model`` with one vertical prismatic joint (slider + gripper, plus the package
as a payload when loaded; gravity (0, 0, −g)); the motor and spindle are a
:class:`~springocp.model.drives.DCMotor` behind a :class:`~springocp.model.drives.Transmission` of
ratio n_s [rad/m]. The combined joint force is F_j = F_s + C n_s T_m, so the force the motor must
deliver through the spindle is

    F_m = F_j − F_s,   F_j = ID(y, ẏ, ÿ) + (J_m + J_s) n_s² ÿ + F_f = (m + J n_s²) ÿ + m g + F_f

with ID the Robot's CasADi inverse dynamics (RNEA on the Pinocchio model), the reflected inertia the
joint's armature, and T_m = F_m / (C n_s). Since C > 0, σ(T_m) = σ(F_m) and "motoring" means F_m ẏ > 0.

Units of Table I (the reading under which Table II's own identities and magnitudes hold, see
docs/vanderspaa_2019.md): μ_C in N and μ_v in N s/m acting on the slider ("slider" side). The literal
units (N m, N m s/rad at the motor) give, reflected through n_s = 157 rad/m, 31 N of Coulomb force and
1232 N s/m of damping: 63 J of friction per 2 m cycle, far above Table II's 1.9–4.4 J of mechanical loss;
``friction_side="motor"`` keeps that reading available for comparison.

Sign terms: see :mod:`springocp.model.drives` (``smoothing`` δ, exact σ(x) = 0 for |x| ≤ ``zero_tol``,
x a force in N). All functions take NumPy arrays or CasADi expressions.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np

from springocp.model.drives import DCMotor, Transmission, is_symbolic, smooth_sign
from springocp.model.robot import ChainBody, ChainFrame, ChainJoint, Robot

__all__ = ["G", "SpindleDrive", "arm_robot", "smooth_sign"]

G = 9.81


def arm_robot(m_carriage: float, m_payload: float = 0.0, g: float = G, armature: float = 0.0) -> Robot:
    """The plugless arm as a ``Robot``: one prismatic joint ``slider`` along the vertical z axis carrying
    the slider + gripper (``m_carriage``), a ``gripper`` frame with a point payload (the package,
    :meth:`Robot.with_payload`), and the reflected rotor + spindle inertia as the joint's armature
    (:meth:`Robot.with_armature`: ``pinocchio.rnea`` and the CasADi inverse dynamics both count it)."""
    joint = ChainJoint(name="slider", type="prismatic", axis=(0.0, 0.0, 1.0), body=ChainBody(mass=m_carriage))
    robot = Robot.from_chain([joint], [ChainFrame(name="gripper", parent="slider")], gravity=(0.0, 0.0, -g),
                             name="plugless_arm")
    if m_payload:
        robot = robot.with_payload("gripper", m_payload)
    return robot.with_armature([armature])


def _call_elementwise(fn: ca.Function, *args):
    """Evaluate a scalar CasADi function elementwise on NumPy arrays (any broadcastable shapes) or on
    CasADi scalars / vectors (CasADi maps a 1×1 function over the columns of a row argument)."""
    if is_symbolic(*args):
        sym = [a if isinstance(a, (ca.SX, ca.MX, ca.DM)) else ca.DM(np.asarray(a, float)) for a in args]
        column = any(a.shape[1] == 1 and a.shape[0] > 1 for a in sym)
        out = fn(*[a.T if a.shape[1] == 1 and a.shape[0] > 1 else a for a in sym])
        return out.T if column else out
    arrays = np.broadcast_arrays(*[np.asarray(a, float) for a in args])
    shape = arrays[0].shape
    if arrays[0].size == 0:
        return np.zeros(shape)
    out = np.asarray(fn(*[a.reshape(1, -1) for a in arrays])).reshape(shape)
    return float(out) if shape == () else out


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

    # --- the parts -----------------------------------------------------------------------------
    @property
    def motor(self) -> DCMotor:
        """The DC motor of Table I (k_t, R, I_noLoad, J_m)."""
        return DCMotor(self.torque_constant, self.resistance, self.no_load_current, self.j_motor)

    @property
    def spindle(self) -> Transmission:
        """The spindle of Table I: n_s [rad/m], η_p, η'_p, J_s."""
        return Transmission(self.ratio, self.eta_forward, self.eta_backward, self.j_spindle)

    @cached_property
    def robots(self) -> dict[bool, Robot]:
        """The arm's Pinocchio models, unloaded (``False``) and carrying the package (``True``)."""
        carriage = self.m_slider + self.m_gripper
        return {loaded: arm_robot(carriage, self.m_package if loaded else 0.0, self.g, self.reflected_inertia)
                for loaded in (False, True)}

    def robot(self, loaded: bool) -> Robot:
        return self.robots[bool(loaded)]

    @cached_property
    def _joint_force_functions(self) -> dict[bool, ca.Function]:
        """(y, ẏ, ÿ) -> ID(y, ẏ, ÿ) = (m + J n_s²) ÿ + m g per load case (scalar CasADi functions).

        ID (the Robot's inverse dynamics, armature included) is affine in ÿ; it is evaluated as
        M ÿ + h with M = ∂ID/∂ÿ and h = ID(y, ẏ, 0), the form in which the armature adds to the mass.
        """
        out = {}
        for loaded, robot in self.robots.items():
            y, v, a = (ca.SX.sym(s) for s in ("y", "v", "a"))
            tau = robot.inverse_dynamics(y, v, a)
            force = ca.jacobian(tau, a) * a + robot.inverse_dynamics(y, v, 0)
            out[loaded] = ca.Function(f"rigid_force_{'loaded' if loaded else 'empty'}", [y, v, a], [force])
        return out

    # --- Table I derived quantities -------------------------------------------------------------
    def mass(self, loaded: bool) -> float:
        """m: slider + gripper (+ package when going down, loaded), the mass of the Pinocchio model."""
        model = self.robot(loaded).model
        return sum(float(model.inertias[i].mass) for i in range(1, model.njoints))

    @property
    def reflected_inertia(self) -> float:
        """(J_m + J_s) n_s² [kg] (the joint's armature)."""
        return self.spindle.reflected_inertia(self.j_motor)

    def effective_mass(self, loaded: bool) -> float:
        """m̃ = m + (J_m + J_s) n_s²: the joint-space inertia of the model plus armature."""
        return self.mass(loaded) + self.reflected_inertia

    @property
    def package_energy(self) -> float:
        """Supplied potential energy per 1 m drop, m_package g (9.81 J per cycle)."""
        return self.m_package * self.g

    # --- forces ---------------------------------------------------------------------------------
    def friction_force(self, velocity, direction: float | None = None):
        """F_f = μ_C σ(ẏ) + μ_v ẏ. ``direction`` fixes σ(ẏ) inside a phase (ẏ never changes sign)."""
        scale_c, scale_v = (self.ratio, self.ratio**2) if self.friction_side == "motor" else (1.0, 1.0)
        sign = direction if direction is not None else smooth_sign(velocity)
        return self.mu_coulomb * scale_c * sign + self.mu_viscous * scale_v * velocity

    def rigid_body_force(self, acceleration, velocity, loaded: bool, position=0.0):
        """ID(y, ẏ, ÿ) + (J_m + J_s) n_s² ÿ = m̃ ÿ + m g from the Pinocchio model's inverse dynamics."""
        return _call_elementwise(self._joint_force_functions[bool(loaded)], position, velocity, acceleration)

    def joint_force(self, acceleration, velocity, loaded: bool, direction: float | None = None, position=0.0):
        """F_j = ID + armature · ÿ + F_f = m̃ ÿ + m g + F_f: the force spring and motor together deliver
        (section IV-A). ``position`` y does not change it (a vertical prismatic joint)."""
        return (self.rigid_body_force(acceleration, velocity, loaded, position)
                + self.friction_force(velocity, direction))

    # --- motor and transmission (one implementation each: springocp.model.drives) ----------------
    def transmission_factor(self, motor_force, direction, smoothing: float = 0.0, zero_tol: float = 1e-9):
        """C of eq. (6): η_p when motoring (σ(F_m) = σ(ẏ)), 1/η'_p when generating; smoothed for δ > 0."""
        return self.spindle.efficiency_factor(motor_force, direction, smoothing, zero_tol)

    def motor_torque(self, motor_force, direction, smoothing: float = 0.0, zero_tol: float = 1e-9):
        """T_m = F_m / (C n_s) with C from eq. (6)."""
        return self.spindle.motor_torque(motor_force, direction, smoothing, zero_tol)

    def current(self, torque, smoothing: float = 0.0, zero_tol: float = 1e-9):
        """I = I_noLoad σ(T_m) + T_m/k_t (section IV-A); σ is taken on the force n_s T_m [N]."""
        return self.motor.current(torque, smoothing, zero_tol, sign_scale=self.ratio)

    def voltage(self, current, velocity):
        """U = I R + k_t n_s ẏ."""
        return self.motor.voltage(current, velocity, self.ratio)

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
            "joule": self.motor.joule_power(current) * dt,
            "time": dt,
            "no_load_emf": self.motor.no_load_emf_power(torque, self.spindle.motor_speed(direction), smoothing,
                                                        zero_tol, self.ratio) * dy,
            "torque": torque,
            "current": current,
        }

    def transmission_loss(self, motor_force, direction, dy, smoothing: float = 0.0, zero_tol: float = 1e-9):
        """(1 − C) n_s T_m ẏ dt ≥ 0: the power the efficiency C dissipates, over ``dy``."""
        return self.spindle.loss_power(motor_force, direction, smoothing, zero_tol) * dy

    def split_interval_energy(self, motoring, generating, speed, direction, dy, smoothing: float) -> dict:
        """Eq. (7) terms with the motor force split as σ(ẏ) F_m = p − q, p, q ≥ 0 (a smooth, exact
        reformulation of the efficiency switch of eq. 6: T_m = σ(ẏ)(p/η_p − q η'_p)/n_s).

        Circulating (p, q > 0 together) always costs more (1/η_p > η'_p), so p q = 0 at an optimum.
        The no-load current's on/off factor σ(T_m)² is smoothed as r/(r + δ), r = p + q ≥ 0: exactly 0
        when the motor is off (r = 0) and → 1 for r ≫ δ, so δ → 0 by continuation recovers the exact
        model, and a coasting interval is exact at any δ.
        """
        r = motoring + generating
        torque = self.spindle.split_motor_torque(motoring, generating, direction)
        on = r / (r + smoothing) if smoothing > 0 else smooth_sign(r)
        magnitude = self.motor.current_with_sign(self.spindle.split_torque_magnitude(motoring, generating), on)
        signed_no_load = (motoring - generating) / (r + smoothing) if smoothing > 0 else smooth_sign(
            motoring - generating)
        current = self.motor.current_with_sign(torque, direction * signed_no_load)
        dt = dy / speed
        return {
            "motor_work": direction * self.ratio * torque * dy,
            "joule": self.motor.joule_power(magnitude) * dt,
            "time": dt,
            "torque": torque,
            "current": current,
        }
