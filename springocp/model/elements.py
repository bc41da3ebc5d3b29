"""Elastic elements between a motor and a link: series characteristics τ_J = f(φ, w).

φ = θ − q is the deflection (motor minus link position), w the element's own controls (none, the
stiffness K_J(t), or the QA-joint's preset σ(t)). Haddadin et al. 2011, Table 2 and eqs. 22, 36, 44.

``energy(φ, w)`` is the stored elastic energy E = ∫₀^φ τ_J dφ' (E(0) = 0, ∂E/∂φ = τ_J). Where w changes,
E changes at fixed φ: a stiffness adjuster does the work ∂E/∂w · ẇ (for K(t): ½ φ² K̇; a jump ΔK at
fixed φ moves E by ½ ΔK φ²). A :class:`StiffnessActuator` makes that adjuster a physical part: K a state,
K̇ its control, its shaft torque gain·∂E/∂K priced by a drive. The power balance of a chain is then
τ_m θ̇ = d/dt(½ B θ̇²) + τ_J q̇ + dE/dt − ∂E/∂w · ẇ, and the link side τ_J q̇ = d/dt(kinetic + potential).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np


@dataclass(frozen=True)
class LinearSpring:
    """τ_J = K_J φ with constant K_J (series elastic actuator, Table 2)."""

    stiffness: float
    controls = ()

    def torque(self, phi, w):
        return self.stiffness * phi

    def stiffness_at(self, phi, w):
        return self.stiffness + 0 * phi

    def energy(self, phi, w):
        """½ K_J φ²."""
        return 0.5 * self.stiffness * phi**2


@dataclass(frozen=True)
class StiffnessActuator:
    """The adjuster of a variable-stiffness element, modelled physically (issue 23 item 2).

    Its shaft angle s sets the stiffness, K = K_min + ``gain`` · s (``gain`` in N m/rad per rad of adjuster
    travel), so K is a state and its control K̇ ∈ [−``rate_max``, ``rate_max``] (N m/rad per s). The
    spring's energy E(φ, K) = ½ K φ² (Haddadin et al. 2011, eq. 22) then gives the adjuster's generalized
    force and speed

        τ_s = ∂E/∂s = gain · ∂E/∂K = gain · ½ φ²,      ω_s = ṡ = K̇ / gain,

    and the power it delivers to the spring τ_s ω_s = ∂E/∂K · K̇ (the term −∂E/∂w · ẇ of the chain's power
    balance, module docstring). ``drive``: a :class:`springocp.model.drives.Drive` that delivers τ_s at ω_s
    (van der Spaa et al. 2019, eqs. 6–7: current I = T_m/k_t + I₀ σ(ω_s), P_el = U I), reused unchanged
    with the adjuster shaft as its joint; without one the adjuster is a mechanical source whose input is
    ∫∂E/∂K · K̇ dt. K is velocity-commanded (K̇ held per interval), so the adjuster's rotor inertia is not
    modelled (its kinetic energy would jump at every switch of K̇). ``initial``: K(0) (default K_min, the
    adjuster at the start of its travel, s = 0).
    """

    rate_max: float
    gain: float
    drive: object | None = None
    initial: float | None = None

    def shaft_torque(self, energy_gradient):
        """τ_s = gain · ∂E/∂K."""
        return self.gain * energy_gradient

    def shaft_speed(self, stiffness_rate):
        """ω_s = K̇ / gain."""
        return stiffness_rate / self.gain


@dataclass(frozen=True)
class VariableLinearSpring:
    """τ_J = K_J(t) φ with K_J ∈ [K_min, K_max] (Haddadin et al. 2011, eqs. 22, 25).

    Without ``actuator`` K_J is a free control (an ideal stiffness adjuster, the paper's footnote 7: each
    change moves E by ½ ΔK φ², paid by nobody). With a :class:`StiffnessActuator` K_J is a state of the
    chain (``states``), bounded to [K_min, K_max], and the control is its rate K̇ (``controls``); ``w`` of
    :meth:`torque` and :meth:`energy` is K_J either way."""

    stiffness_min: float
    stiffness_max: float
    actuator: StiffnessActuator | None = None

    @property
    def controls(self):
        return ("stiffness",) if self.actuator is None else ("stiffness_rate",)

    @property
    def states(self):
        """The element's own states: K_J when an actuator moves it (else none)."""
        return () if self.actuator is None else ("stiffness",)

    def torque(self, phi, w):
        return w[0] * phi

    def stiffness_at(self, phi, w):
        return w[0]

    def energy(self, phi, w):
        """½ K_J(t) φ²: a change ΔK at fixed φ moves it by ½ ΔK φ² (the stiffness adjuster's work)."""
        return 0.5 * w[0] * phi**2

    def energy_gradient(self, phi, w):
        """∂E/∂K_J = ½ φ² (of eq. 22's energy ½ K_J φ²)."""
        return 0.5 * phi**2

    @property
    def control_bounds(self):
        if self.actuator is not None:
            return [-self.actuator.rate_max], [self.actuator.rate_max]
        return [self.stiffness_min], [self.stiffness_max]

    @property
    def state_bounds(self):
        """[K_min, K_max] of the stiffness state."""
        return [self.stiffness_min], [self.stiffness_max]

    @property
    def initial_states(self):
        """K_J(0): the actuator's ``initial``, default K_min (the adjuster at s = 0)."""
        if self.actuator is None:
            return []
        return [self.stiffness_min if self.actuator.initial is None else self.actuator.initial]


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

    def energy(self, phi, w):
        """∫₀^φ τ_J of eq. 36: (a/b)(e^{b(φ−σ)} + e^{b(−φ−σ)} − 2e^{−bσ})."""
        s, a, b = self._sigma(w), self.amplitude, self.rate
        return a / b * (ca.exp(b * (phi - s)) + ca.exp(b * (-phi - s)) - 2 * ca.exp(-b * s))

    @property
    def control_bounds(self):
        return [self.sigma_min], [self.sigma_max]


def qa_torque(phi, sigma, amplitude: float = 40.0, rate: float = 15.0):
    """NumPy τ_J of the QA-joint (Haddadin et al. 2011, eq. 36)."""
    return amplitude * (np.exp(rate * (phi - sigma)) - np.exp(rate * (-phi - sigma)))


def qa_stiffness(phi, sigma, amplitude: float = 40.0, rate: float = 15.0):
    """NumPy ∂τ_J/∂φ of the QA-joint (from eq. 36); at φ = 0 it is 2ab e^{−bσ}."""
    return amplitude * rate * (np.exp(rate * (phi - sigma)) + np.exp(rate * (-phi - sigma)))


@dataclass(frozen=True)
class LinearParallelSpring:
    """A given parallel spring on the link, τ_p(q) = −K (q − q_rest): it acts beside the actuator."""

    stiffness: float
    rest: float = 0.0

    def torque(self, q):
        return -self.stiffness * (q - self.rest)


@dataclass(frozen=True, eq=False)
class DesignedParallelSpring:
    """A parallel spring designed with the motion: w(q) = Ψ(q)ᵀp on the link (Schmit & Okada 2013, eq. 37),
    Ψ a :class:`springocp.model.springs.SpringBasis` on [lo, hi] and p design parameters (constant; a
    :class:`springocp.model.system.System` carries them as states after q̇, as a designed series
    characteristic's). The design's penalty is ½ pᵀ ``gram`` p (the curvature weight λΓ of eq. 48 plus the
    ridge R) and its constraints the rows θᵀp + d ≤ 0 (``theta`` n_params × m, ``d``: minimum stiffnesses,
    eqs. 71–72, and |w| ≤ L on the Bernstein hull of w): the spring of Hermite time's ``JointSpring``."""

    basis: object
    gram: np.ndarray
    theta: np.ndarray
    d: np.ndarray
    #: the price of a joule the spring gives to the motion, E(q(0)) − E(q(T)) (a spring is no battery:
    #: ``constraints.spring_energy`` charge; 0 when periodic or free)
    charge_price: float = 0.0

    @property
    def n_design(self) -> int:
        return self.basis.n_params

    def torque(self, q, p):
        return ca.dot(self.basis.evaluate(q), p)

    def initial_parameters(self) -> np.ndarray:
        """p = 0: no spring (the start of the design)."""
        return np.zeros(self.basis.n_params)


@dataclass(frozen=True)
class BasisSeriesSpring:
    """A series characteristic designed with the motion: τ_J = Ψ(φ)ᵀ p, dτ_J/dφ = Ψ'(φ)ᵀ p, with Ψ a
    :class:`springocp.model.springs.SpringBasis` on the deflection range [−φ_max, φ_max] and p design
    parameters (constant over the motion; a :class:`springocp.model.system.System` carries them as
    states with zero derivative and a free initial value).

    Beyond the papers: Haddadin et al. 2011 compare linear, variable-linear and QA characteristics; this
    element lets the optimizer choose the shape, with ``stiffness_min ≤ dτ_J/dφ ≤ stiffness_max`` on
    ``check_points`` deflections and τ_J(0) = 0 (constraints the System states).
    """

    basis: object
    stiffness_guess: float
    stiffness_min: float
    stiffness_max: float
    check_points: int = 41
    controls = ()

    @property
    def n_design(self) -> int:
        return self.basis.n_params

    def torque(self, phi, p):
        return ca.dot(self.basis.evaluate(phi), p)

    def stiffness_at(self, phi, p):
        return ca.dot(self.basis.evaluate(phi, 1), p)

    def energy(self, phi, p, points: int = 16):
        """∫₀^φ Ψ(φ')ᵀp dφ' by a ``points``-point Gauss–Legendre rule on [0, φ] (exact for polynomial
        shapes of degree < 2·points; a piecewise basis to its quadrature error)."""
        s, wts = np.polynomial.legendre.leggauss(points)
        return sum(float(wk) / 2 * phi * self.torque(phi * (float(sk) + 1) / 2, p) for sk, wk in zip(s, wts))

    def initial_parameters(self) -> np.ndarray:
        """p of the linear spring τ = K φ (least squares on the range): the start of the design."""
        phi = np.linspace(self.basis.lo, self.basis.hi, 201)
        return np.linalg.lstsq(self.basis.evaluate(phi), self.stiffness_guess * phi, rcond=None)[0]

    def check_deflections(self) -> np.ndarray:
        return np.linspace(self.basis.lo, self.basis.hi, self.check_points)
