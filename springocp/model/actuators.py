"""Actuators: what drives a joint, as CasADi expressions (Haddadin et al. 2011, Table 2; eqs. 37–38).

Each actuator has its own states (``states``), the motor position θ and velocity θ̇ they imply, the
torque it produces and the right-hand side of its states given the command u and the joint torque τ_J
it feels through a series element (:mod:`springocp.model.elements`).

* :class:`TorqueSource`: τ = u, no states; drives a rigid joint directly (u is the joint torque).
* :class:`VelocitySource`: θ̇ = u (case A, F, G).
* :class:`PT1Motor`: B θ̈ = K_P (u − θ̇) (case B).
* :class:`PT2Motor`: PD position control with optional joint-torque feedback and torque bound (C, D, E, H).

Velocity sources, PT1 and PT2 motors need a series element between them and the link (a stiff
kinematic constraint otherwise); a torque source drives a rigid joint.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca


@dataclass(frozen=True)
class TorqueSource:
    """Ideal torque source: the command u is the torque on the joint (rigid joints, no states)."""

    states = ()

    def theta(self, x):
        raise ValueError("a torque source has no motor position; it drives a rigid joint")

    def theta_dot(self, x, u):
        raise ValueError("a torque source has no motor velocity; it drives a rigid joint")

    def rhs(self, x, u, tau_j):
        return []

    def motor_torque(self, x, u):
        return u


@dataclass(frozen=True)
class VelocitySource:
    """Ideal velocity source θ̇ = u (Haddadin et al. 2011, Table 2 case A)."""

    states = ("theta",)

    def theta(self, x):
        return x[0]

    def theta_dot(self, x, u):
        return u

    def rhs(self, x, u, tau_j):
        return [u]

    def motor_torque(self, x, u):
        return ca.DM(0)


@dataclass(frozen=True)
class PT1Motor:
    """Velocity-controlled motor with first-order lag, B θ̈ = K_P (u − θ̇) (Table 2 case B)."""

    inertia: float
    kp: float
    states = ("theta", "theta_dot")

    def theta(self, x):
        return x[0]

    def theta_dot(self, x, u):
        return x[1]

    def motor_torque(self, x, u):
        return self.kp * (u - x[1])

    def rhs(self, x, u, tau_j):
        return [x[1], self.motor_torque(x, u) / self.inertia]


@dataclass(frozen=True)
class PT2Motor:
    """PD position-controlled motor (Table 2 cases C, D; eqs. 37–38).

    States (θ_d, θ, θ̇), command u = θ̇_d. Desired torque τ_m,d = K_D(u − θ̇) + K_P(θ_d − θ), saturated
    to [−τ_max, τ_max] when ``torque_max`` is set (eq. 38); B θ̈ = τ̃_m − τ_J with joint-torque
    feedback (case D, eq. 37), B θ̈ = τ̃_m without it (case C).

    ``torque_smoothing`` ε > 0 rounds the two corners of the clip, max(a, 0) ≈ (a + √(a² + ε²))/2
    (error ≤ ε/2 N m): IPOPT stalls on the kinks of the exact clip (measured: 3000 iterations on case
    H), and converges in tens of iterations with ε = 1e-3 τ_max.
    """

    inertia: float
    kp: float
    kd: float
    torque_feedback: bool = False
    torque_max: float | None = None
    torque_smoothing: float = 0.0
    states = ("theta_d", "theta", "theta_dot")

    def theta(self, x):
        return x[1]

    def theta_dot(self, x, u):
        return x[2]

    def desired_torque(self, x, u):
        return self.kd * (u - x[2]) + self.kp * (x[0] - x[1])

    def motor_torque(self, x, u):
        """τ̃_m of eq. 38 (the PD torque clipped to the motor's torque bound)."""
        tau = self.desired_torque(x, u)
        if self.torque_max is None:
            return tau
        if self.torque_smoothing <= 0:
            return ca.fmin(ca.fmax(tau, -self.torque_max), self.torque_max)
        eps = self.torque_smoothing

        def relu(a):
            return (a + ca.sqrt(a**2 + eps**2)) / 2

        return tau - relu(tau - self.torque_max) + relu(-self.torque_max - tau)

    def rhs(self, x, u, tau_j):
        feedback = tau_j if self.torque_feedback else 0
        return [u, x[2], (self.motor_torque(x, u) - feedback) / self.inertia]
