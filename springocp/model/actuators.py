"""Actuators: what drives a joint, as CasADi expressions (Haddadin et al. 2011, Table 2; eqs. 37–38).

Each actuator has its own states (``states``), the motor position θ and velocity θ̇ they imply, the
torque τ_m it produces and the right-hand side of its states given the command u and the joint torque τ_J
it feels through a series element (:mod:`springocp.model.elements`).

The motor feels its spring. A motor of inertia B behind a series element obeys

    B θ̈ + τ_J(φ) = τ_m                                    (Haddadin et al. 2011, Table 2 case D row 1, eq. 37)

and the PT1/PT2 laws are controllers that produce τ_m; a drive (:mod:`springocp.model.drives`) prices
τ_m at θ̇. ``torque_feedback`` is the paper's "joint torque feedback" (Table 1, JTF: the joint torque acting
back on the motor inertia):

* ``torque_feedback=True`` (case D, E, H): τ_m = τ̃_m,d, the PD torque (clipped, eq. 38); the spring slows
  the motor, B θ̈ = τ̃_m,d − τ_J.
* ``torque_feedback=False`` (case B, C): the motor follows the PD/P law as if it did not feel the spring —
  what the paper's cases B and C write (footnote 2 neglects τ_J against the PD stiffness). Physically the
  motor still carries τ_J: the controller adds the measured joint torque, τ_m = τ_m,d + τ_J, so
  B θ̈ = τ_m − τ_J = τ_m,d (the paper's motion, unchanged) and the drive pays τ_J as well. With a torque
  bound the clip applies to that total τ_m (what the motor can produce).

* :class:`TorqueSource`: τ = u, no states; drives a rigid joint directly (u is the joint torque).
* :class:`VelocitySource`: θ̇ = u (case A, F, G): an *ideal* kinematic source (no inertia, unbounded
  torque); the torque it would deliver is τ_J, but it has no motor model to price: an energy cost is
  refused for it (``IDEAL`` below, ``springocp.workflows.system.check_energy_models``).
* :class:`PT1Motor`: τ_m,d = K_P (u − θ̇) (case B).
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
    #: what result.json's details call this model (``springocp.workflows.system.actuation_models``)
    label = "torque source: the command is the joint torque"
    ideal = False

    def theta(self, x):
        raise ValueError("a torque source has no motor position; it drives a rigid joint")

    def theta_dot(self, x, u):
        raise ValueError("a torque source has no motor velocity; it drives a rigid joint")

    def rhs(self, x, u, tau_j):
        return []

    def motor_torque(self, x, u, tau_j=0):
        return u


@dataclass(frozen=True)
class VelocitySource:
    """Ideal velocity source θ̇ = u (Haddadin et al. 2011, Table 2 case A)."""

    states = ("theta",)
    label = ("ideal velocity source θ̇ = u (Haddadin et al. 2011 case A): no motor inertia, unbounded torque; "
             "not an energy model")
    ideal = True

    def theta(self, x):
        return x[0]

    def theta_dot(self, x, u):
        return u

    def rhs(self, x, u, tau_j):
        return [u]

    def motor_torque(self, x, u, tau_j=0):
        """The torque an ideal (massless) velocity source holds against its spring, τ_m = τ_J."""
        return tau_j


@dataclass(frozen=True)
class PT1Motor:
    """Velocity-controlled motor with first-order lag (Table 2 case B): the controller's torque
    τ_m,d = K_P (u − θ̇), the motor B θ̈ + τ_J = τ_m (module docstring). Without ``torque_feedback`` (case B)
    τ_m = τ_m,d + τ_J, so B θ̈ = K_P (u − θ̇) as the paper writes; with it τ_m = τ_m,d."""

    inertia: float
    kp: float
    torque_feedback: bool = False
    states = ("theta", "theta_dot")
    ideal = False

    @property
    def label(self) -> str:
        return _controller_label("pt1", self.torque_feedback)

    def theta(self, x):
        return x[0]

    def theta_dot(self, x, u):
        return x[1]

    def desired_torque(self, x, u):
        return self.kp * (u - x[1])

    def motor_torque(self, x, u, tau_j=0):
        """τ_m: the P torque, plus the compensated joint torque without ``torque_feedback``."""
        return self.desired_torque(x, u) + (0 if self.torque_feedback else tau_j)

    def rhs(self, x, u, tau_j):
        # B θ̈ = τ_m − τ_J, written with τ_m − τ_J simplified (the same numbers, the paper's graph)
        net = self.desired_torque(x, u) - (tau_j if self.torque_feedback else 0)
        return [x[1], net / self.inertia]


def _controller_label(name: str, feedback: bool) -> str:
    if feedback:
        return (f"{name}: B θ̈ + τ_J = τ_m with τ_m the controller's torque; the joint torque feeds back onto "
                "the motor (Haddadin et al. 2011 case D, eq. 37)")
    return (f"{name}: B θ̈ + τ_J = τ_m with τ_m = controller torque + τ_J (the controller compensates the "
            "joint torque: the motion of Haddadin et al. 2011 cases B/C, the drive pays τ_J)")


@dataclass(frozen=True)
class PT2Motor:
    """PD position-controlled motor (Table 2 cases C, D; eqs. 37–38).

    States (θ_d, θ, θ̇), command u = θ̇_d. Desired torque τ_m,d = K_D(u − θ̇) + K_P(θ_d − θ); the motor
    B θ̈ + τ_J = τ_m (eq. 37). With joint-torque feedback (case D) τ_m = τ̃_m,d, saturated to
    [−τ_max, τ_max] when ``torque_max`` is set (eq. 38), so B θ̈ = τ̃_m − τ_J; without it (case C)
    τ_m = sat(τ_m,d + τ_J): the controller compensates the joint torque and B θ̈ = τ_m,d while the motor
    torque stays inside its bound (module docstring).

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
    ideal = False

    @property
    def label(self) -> str:
        return _controller_label("pt2", self.torque_feedback)

    def theta(self, x):
        return x[1]

    def theta_dot(self, x, u):
        return x[2]

    def desired_torque(self, x, u):
        return self.kd * (u - x[2]) + self.kp * (x[0] - x[1])

    def motor_torque(self, x, u, tau_j=0):
        """τ_m, the torque the motor produces: τ̃_m of eq. 38 (the PD torque, plus the compensated joint
        torque without ``torque_feedback``, clipped to the motor's torque bound)."""
        tau = self.desired_torque(x, u) + (0 if self.torque_feedback else tau_j)
        return self._clip(tau)

    def _clip(self, tau):
        if self.torque_max is None:
            return tau
        if self.torque_smoothing <= 0:
            return ca.fmin(ca.fmax(tau, -self.torque_max), self.torque_max)
        eps = self.torque_smoothing

        def relu(a):
            return (a + ca.sqrt(a**2 + eps**2)) / 2

        return tau - relu(tau - self.torque_max) + relu(-self.torque_max - tau)

    def rhs(self, x, u, tau_j):
        """θ̇_d = u, θ̇, θ̈ = (τ_m − τ_J)/B (eq. 37); without a torque bound and without feedback τ_m − τ_J is
        written simplified as τ_m,d (the same numbers, the paper's case C graph)."""
        if self.torque_feedback:
            net = self._clip(self.desired_torque(x, u)) - tau_j
        elif self.torque_max is None:
            net = self.desired_torque(x, u)
        else:
            net = self.motor_torque(x, u, tau_j) - tau_j
        return [u, x[2], net / self.inertia]
