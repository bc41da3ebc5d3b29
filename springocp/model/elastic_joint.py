"""Elastic and variable-stiffness joints: a link driven through an elastic element by a motor.

Reusable elements (Haddadin et al. 2011, Table 2 and eqs. 21–25, 36–38, 44):

* the **link**: a Pinocchio body of inertia ``M`` on a revolute joint, built with
  :meth:`springocp.model.Robot.from_chain`; its forward dynamics ``q̈ = M⁻¹ τ_J`` come from the
  CasADi RNEA over that ``pinocchio.Model`` (Pinocchio is the source of the link inertia);
* **motor models**: :class:`VelocitySource` (θ̇ = u), :class:`PT1Motor` (B θ̈ = K_P (u − θ̇)),
  :class:`PT2Motor` (PD position control, B θ̈ = τ̃_m − [τ_J], optional joint-torque feedback and the
  motor torque bound of eq. 38);
* **elastic torques**: :class:`LinearSpring` (τ_J = K_J φ), :class:`VariableLinearSpring`
  (τ_J = K_J(t) φ with K_J a control in [K_min, K_max], eq. 22), :class:`QASpring`
  (τ_J = a(e^{b(φ−σ)} − e^{b(−φ−σ)}), eq. 36, σ a control with |φ| ≤ σ, σ ∈ [σ_min, σ_max], eq. 44);
* the **deflection limit** |φ| ≤ φ_max (eq. 14) as a path constraint.

:class:`ElasticJoint` assembles them into a state-space ODE ẋ = f(x, u) (eq. 1) as CasADi functions,
with named states and controls, their bounds, path constraints and output signals.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np

from springocp.model.robot import ChainBody, ChainJoint, Robot

# --------------------------------------------------------------------------------------------------
# Link


def link_robot(inertia: float, name: str = "link") -> Robot:
    """One revolute joint about z carrying a body of rotational inertia ``inertia`` about the axis.

    Gravity is zero: the paper's joint moves in a horizontal plane (no gravity term in Table 2).
    """
    body = ChainBody(mass=1.0, com=(0.0, 0.0, 0.0), inertia=np.diag([inertia, inertia, inertia]))
    joint = ChainJoint(name="link_joint", type="revolute", axis=(0.0, 0.0, 1.0), body=body)
    return Robot.from_chain([joint], gravity=(0.0, 0.0, 0.0), name=name)


# --------------------------------------------------------------------------------------------------
# Motor models: each adds its states, the motor position θ and velocity θ̇ they imply, and the
# right-hand side of its own states given the command u and the joint torque τ_J.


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


# --------------------------------------------------------------------------------------------------
# Elastic elements: τ_J(φ, w) with w the stiffness control (if any).


@dataclass(frozen=True)
class LinearSpring:
    """τ_J = K_J φ with constant K_J (series elastic actuator, Table 2)."""

    stiffness: float
    controls = ()

    def torque(self, phi, w):
        return self.stiffness * phi

    def stiffness_at(self, phi, w):
        return self.stiffness + 0 * phi


@dataclass(frozen=True)
class VariableLinearSpring:
    """τ_J = K_J(t) φ with K_J ∈ [K_min, K_max] a control (Haddadin et al. 2011, eqs. 22, 25)."""

    stiffness_min: float
    stiffness_max: float
    controls = ("stiffness",)

    def torque(self, phi, w):
        return w[0] * phi

    def stiffness_at(self, phi, w):
        return w[0]

    @property
    def control_bounds(self):
        return [self.stiffness_min], [self.stiffness_max]


@dataclass(frozen=True)
class QASpring:
    """DLR QA-joint: τ_J = a (e^{b(φ−σ)} − e^{b(−φ−σ)}) (Haddadin et al. 2011, eq. 36).

    ``sigma`` fixed (a preset) or, if ``None``, a control in [σ_min, σ_max] with the deflection limit
    |φ| ≤ σ of eq. 44 (the paper writes σ ≥ φ; the joint is symmetric, so both signs are bounded).
    """

    amplitude: float = 40.0
    rate: float = 15.0
    sigma_min: float = np.deg2rad(3.0)
    sigma_max: float = np.deg2rad(15.0)
    sigma: float | None = None

    @property
    def controls(self):
        return () if self.sigma is not None else ("sigma",)

    def _sigma(self, w):
        return self.sigma if self.sigma is not None else w[0]

    def torque(self, phi, w):
        s = self._sigma(w)
        return self.amplitude * (ca.exp(self.rate * (phi - s)) - ca.exp(self.rate * (-phi - s)))

    def stiffness_at(self, phi, w):
        """∂τ_J/∂φ."""
        s = self._sigma(w)
        return self.amplitude * self.rate * (ca.exp(self.rate * (phi - s)) + ca.exp(self.rate * (-phi - s)))

    @property
    def control_bounds(self):
        return [self.sigma_min], [self.sigma_max]


def qa_torque(phi, sigma, amplitude: float = 40.0, rate: float = 15.0):
    """NumPy τ_J of the QA-joint (Haddadin et al. 2011, eq. 36)."""
    return amplitude * (np.exp(rate * (phi - sigma)) - np.exp(rate * (-phi - sigma)))


def qa_stiffness(phi, sigma, amplitude: float = 40.0, rate: float = 15.0):
    """NumPy ∂τ_J/∂φ of the QA-joint (from eq. 36); at φ = 0 it is 2ab e^{−bσ}."""
    return amplitude * rate * (np.exp(rate * (phi - sigma)) + np.exp(rate * (-phi - sigma)))


# --------------------------------------------------------------------------------------------------
# The assembled joint


@dataclass(frozen=True)
class PathConstraint:
    """lb ≤ g(x, u) ≤ ub, enforced by a transcription at its nodes."""

    name: str
    function: ca.Function
    lb: np.ndarray
    ub: np.ndarray


class ElasticJoint:
    """Motor → elastic element → link, as ẋ = f(x, u) with x = [motor states, q, q̇] (Table 2 row 3).

    Controls are ``u`` (the motor command, θ̇_d or θ̇) followed by the spring's controls (``stiffness``
    or ``sigma``). The link's acceleration is Pinocchio's forward dynamics of the link body under τ_J.
    """

    def __init__(self, link_inertia: float, motor, spring, velocity_min: float, velocity_max: float,
                 deflection_max: float | None = None):
        self.link = link_robot(link_inertia)
        self.motor = motor
        self.spring = spring
        self.velocity_bounds = (float(velocity_min), float(velocity_max))
        self.deflection_max = deflection_max

    # --- names and sizes ----------------------------------------------------------------------------
    @property
    def state_names(self) -> list[str]:
        return list(self.motor.states) + ["q", "q_dot"]

    @property
    def control_names(self) -> list[str]:
        return ["u"] + list(self.spring.controls)

    @property
    def nx(self) -> int:
        return len(self.state_names)

    @property
    def nu(self) -> int:
        return len(self.control_names)

    @property
    def link_inertia(self) -> float:
        """M read back from the Pinocchio model (mass matrix of the one-joint link)."""
        return float(self.link.mass_matrix(ca.DM.zeros(1)))

    def index(self, state: str) -> int:
        return self.state_names.index(state)

    @property
    def control_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        lo, hi = [self.velocity_bounds[0]], [self.velocity_bounds[1]]
        if self.spring.controls:
            slo, shi = self.spring.control_bounds
            lo, hi = lo + list(slo), hi + list(shi)
        return np.array(lo, float), np.array(hi, float)

    @property
    def initial_state(self) -> np.ndarray:
        """x(0) = 0: joint at rest and undeflected (Table 2 row 6)."""
        return np.zeros(self.nx)

    # --- symbolic pieces ----------------------------------------------------------------------------
    def _split(self, x, u):
        nm = len(self.motor.states)
        return x[:nm], x[nm], x[nm + 1], u[0], u[1:]

    def deflection_expr(self, x):
        """φ = θ − q."""
        xm, q, _, _, _ = self._split(x, ca.SX.zeros(self.nu))
        return self.motor.theta(xm) - q

    @cached_property
    def _sym(self):
        return ca.SX.sym("x", self.nx), ca.SX.sym("u", self.nu)

    @cached_property
    def ode(self) -> ca.Function:
        """ẋ = f(x, u) (Haddadin et al. 2011, eq. 1; Table 2 row 3; eqs. 23–25; eq. 37)."""
        x, u = self._sym
        xm, q, qd, cmd, w = self._split(x, u)
        phi = self.deflection_expr(x)
        tau_j = self.spring.torque(phi, w)
        qdd = self.link.forward_dynamics(ca.vertcat(q), ca.vertcat(qd), ca.vertcat(tau_j))
        xdot = ca.vertcat(*self.motor.rhs(xm, cmd, tau_j), qd, qdd)
        return ca.Function("elastic_joint_ode", [x, u], [xdot], ["x", "u"], ["xdot"])

    @cached_property
    def outputs(self) -> ca.Function:
        """(x, u) -> [φ, τ_J, τ_m, θ̇, K_J]: deflection, joint torque, motor torque, motor speed, stiffness."""
        x, u = self._sym
        xm, q, qd, cmd, w = self._split(x, u)
        phi = self.deflection_expr(x)
        tau_j = self.spring.torque(phi, w)
        stiffness = self.spring.stiffness_at(phi, w)
        out = ca.vertcat(phi, tau_j, self.motor.motor_torque(xm, cmd), self.motor.theta_dot(xm, cmd), stiffness)
        return ca.Function("elastic_joint_outputs", [x, u], [out], ["x", "u"], ["y"])

    output_names = ("deflection", "joint_torque", "motor_torque", "motor_velocity", "stiffness")

    @cached_property
    def path_constraints(self) -> list[PathConstraint]:
        """|φ| ≤ φ_max (eq. 14) and, for the QA-joint with σ a control, σ ∓ φ ≥ 0 (eq. 44)."""
        x, u = self._sym
        phi = self.deflection_expr(x)
        out = []
        if self.deflection_max is not None:
            out.append(PathConstraint("deflection_limit", ca.Function("phi", [x, u], [phi]),
                                      np.array([-self.deflection_max]), np.array([self.deflection_max])))
        if isinstance(self.spring, QASpring) and self.spring.sigma is None:
            sigma = u[1]
            g = ca.vertcat(sigma - phi, sigma + phi)
            out.append(PathConstraint("qa_deflection_limit", ca.Function("qa_lim", [x, u], [g]),
                                      np.zeros(2), np.full(2, np.inf)))
        return out

    def eigenfrequency(self, stiffness: float | None = None) -> float:
        """ω = √(K_J / M) (Haddadin et al. 2011, below Table 2), for a linear spring."""
        k = stiffness if stiffness is not None else getattr(self.spring, "stiffness", None)
        if k is None:
            raise ValueError("eigenfrequency needs a stiffness for this spring")
        return float(np.sqrt(k / self.link_inertia))
