"""Elastic elements between a motor and a link: series characteristics τ_J = f(φ, w).

φ = θ − q is the deflection (motor minus link position), w the element's own controls (none, the
stiffness K_J(t), or the QA-joint's preset σ(t)). Haddadin et al. 2011, Table 2 and eqs. 22, 36, 44.

``energy(φ, w)`` is the stored elastic energy E = ∫₀^φ τ_J dφ' (E(0) = 0, ∂E/∂φ = τ_J). Where w changes,
E changes at fixed φ: a stiffness adjuster does the work ∂E/∂w · ẇ (for K(t): ½ φ² K̇; a jump ΔK at
fixed φ moves E by ½ ΔK φ²). The power balance of a chain is then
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
class VariableLinearSpring:
    """τ_J = K_J(t) φ with K_J ∈ [K_min, K_max] a control (Haddadin et al. 2011, eqs. 22, 25)."""

    stiffness_min: float
    stiffness_max: float
    controls = ("stiffness",)

    def torque(self, phi, w):
        return w[0] * phi

    def stiffness_at(self, phi, w):
        return w[0]

    def energy(self, phi, w):
        """½ K_J(t) φ²: a change ΔK at fixed φ moves it by ½ ΔK φ² (the stiffness adjuster's work)."""
        return 0.5 * w[0] * phi**2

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
