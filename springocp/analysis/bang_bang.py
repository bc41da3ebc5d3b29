"""Analytic checks of the bang-bang solutions of Haddadin et al. 2011 (Table 2, eqs. 9–13, 30–33, 47).

Conventions: Pontryagin's maximum principle with H = λᵀ f (eq. 5), λ(t_f) = ∂q̇(t_f)/∂x (eq. 6),
λ̇ = −∂H/∂x (eq. 8); the optimal control maximizes H, so each control sits at its upper bound where
its switching function ∂H/∂u is positive and at its lower bound where it is negative.

Sign note. Integrating Table 2 (case A) from λ(t_f) = [0, 0, 1] gives λ₃ = cos(ω(t − t_f)) and
λ₁ = −ω sin(ω(t − t_f)); the paper prints eq. (9) as λ₁ = +ω sin(ω(t − t_f)). The switching *instants*
are the same; the sign printed would command θ̇_min on the last half period and give q̇(t_f) = −2kθ̇_max,
so :func:`case_a_switching_function` uses the sign that maximizes q̇(t_f), and the collocation
costates (from NLP multipliers) agree with it.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

# --------------------------------------------------------------------------------------------------
# Case A: velocity source + linear spring


def case_a_costates(t: np.ndarray, final_time: float, omega: float) -> np.ndarray:
    """λ(t) of case A (Table 2 rows 5–6; eq. 9 up to its sign, see module docstring): rows λ₁, λ₂, λ₃."""
    s = np.asarray(t, float) - final_time
    return np.vstack([-omega * np.sin(omega * s), omega * np.sin(omega * s), np.cos(omega * s)])


def case_a_switching_function(t: np.ndarray, final_time: float, omega: float) -> np.ndarray:
    """∂H/∂u = λ₁ for case A (Table 2 row 7; eq. 9)."""
    return case_a_costates(t, final_time, omega)[0]


def case_a_control(t: np.ndarray, final_time: float, omega: float, velocity_max: float) -> np.ndarray:
    """θ̇_d* = θ̇_max sgn(sin(ω(t_f − t))) (eq. 10, switching where sgn(sin(ω(t − t_f))) does)."""
    return velocity_max * np.sign(np.sin(omega * (final_time - np.asarray(t, float))))


def case_a_optimum(half_periods: int, velocity_max: float, velocity_min: float | None = None) -> float | None:
    """q̇(t_f) at t_f = kπ/ω: 2kθ̇_max for symmetric bounds (Haddadin et al. 2011, Sec. 3, Fig. 3).

    On an arc with θ̇ = u constant the point (q̇ − u, φ̇) turns on a circle about the origin (ω t), so
    its radius is kept; a switch by Δu = θ̇_max − θ̇_min at the right phase adds Δu to the radius.
    From rest the first arc starts with radius |u₁|, and the link leaves the last arc (u = θ̇_max) at
    q̇ = θ̇_max + radius. The k arcs alternate and end at the maximum, so u₁ = θ̇_min for k even and
    θ̇_max for k odd:

        k even:  q̇(t_f) = k (θ̇_max − θ̇_min),     k odd:  q̇(t_f) = 2θ̇_max + (k − 1)(θ̇_max − θ̇_min),

    both 2kθ̇_max when θ̇_min = −θ̇_max (``velocity_min`` None). For k odd with |θ̇_min| > θ̇_max a
    start at the minimum may do better with unequal arcs; not derived here, so ``None`` (no claim), as
    for bounds that do not straddle zero.
    """
    vmin = -velocity_max if velocity_min is None else float(velocity_min)
    if not vmin < 0 < velocity_max:
        return None
    span = velocity_max - vmin
    if half_periods % 2 == 0:
        return half_periods * span
    if -vmin > velocity_max:
        return None
    return 2.0 * velocity_max + (half_periods - 1) * span


def case_a_switching_times(final_time: float, omega: float) -> np.ndarray:
    """Zeros of sin(ω(t − t_f)) inside (0, t_f): t_f − jπ/ω (eq. 10)."""
    j = np.arange(1, int(np.floor(final_time * omega / np.pi + 1e-9)) + 1)
    times = final_time - j * np.pi / omega
    return np.sort(times[times > 1e-12])


def deflection_limited_bound(velocity_max: float, omega: float, deflection_max: float) -> float:
    """Upper bound q̇(t_f) ≤ θ̇_max + ω φ_max for a velocity source with |θ̇| ≤ θ̇_max and |φ| ≤ φ_max.

    Derivation (link M q̈ = K_J φ, ω² = K_J/M, φ = θ − q, θ̇ = u, |u| ≤ θ̇_max =: v, eq. 14):
    suppose q̇(t_f) > v and let t₀ be the last instant with q̇(t₀) = v (q̇(0) = 0 < v). On (t₀, t_f],
    w := q̇ − v > 0, so φ̇ = u − q̇ ≤ −w < 0 (φ strictly decreases) and ẇ = ω² φ. Take
    G = w² + ω² φ²: Ġ = 2ω² φ (w + φ̇) ≤ 0 wherever φ ≥ 0, because w + φ̇ ≤ 0. While φ ≥ 0 therefore
    G ≤ G(t₀) = ω² φ(t₀)² ≤ ω² φ_max², i.e. w ≤ ω φ_max; once φ < 0 it stays negative (φ decreases)
    and w decreases (ẇ = ω² φ < 0). Hence q̇(t_f) = v + w(t_f) ≤ v + ω φ_max. Equality needs
    φ(t₀) = φ_max with u = v after t₀: reach the deflection limit with the link at motor speed, then a
    quarter period at θ̇_max (reachable by resonant pumping when the horizon is long enough).
    With a variable stiffness K_J ≤ K_max the same argument with G = w² + ω_max² φ² gives
    θ̇_max + ω_max φ_max (case G).
    """
    return float(velocity_max + omega * deflection_max)


# --------------------------------------------------------------------------------------------------
# Cases B and C: PT1 and PT2 motors (closed forms printed in the paper)


def case_b_switching_function(t: np.ndarray, final_time: float, stiffness: float, link_inertia: float,
                              kp: float, motor_inertia: float) -> np.ndarray:
    """λ₂(t) of case B (Haddadin et al. 2011, eq. 11); the command is θ̇_max where λ₂ > 0."""
    s = np.asarray(t, float) - final_time
    KJ, M, KP, B = stiffness, link_inertia, kp, motor_inertia
    omega = np.sqrt(KJ / M)
    num = B**2 * KJ * np.exp(KP * s / B) - B**2 * KJ * np.cos(omega * s) - B * KP * np.sin(omega * s) * np.sqrt(KJ * M)
    return num / (KP**2 * M + KJ * B**2)


def case_c_switching_function(t: np.ndarray, final_time: float, stiffness: float, link_inertia: float,
                              kp: float, kd: float, motor_inertia: float) -> np.ndarray:
    """λ₁ + (K_D/B) λ₃ of case C in closed form, derived here from Table 2 (the role of eq. 12).

    With a = K_P/B, d = K_D/B, s = t − t_f and λ(t_f) = e₅: λ₅ = cos ωs, and λ₃ solves
    λ₃'' − d λ₃' + a λ₃ = ω² cos ωs, λ₃(0) = λ₃'(0) = 0 (Table 2 row 5 has λ̇₃ = −λ₂ + (K_P/B) λ₃; the
    Hamiltonian of row 4 gives −λ₂ + (K_D/B) λ₃, used here). So λ₃ = P cos ωs + Q sin ωs + c₁e^{r₁s} +
    c₂e^{r₂s} with r₁,₂ = (d ± √(d² − 4a))/2, and λ₁ = −a ∫₀ˢ λ₃. Checked against the adjoint integrated
    numerically and against the NLP multipliers; eq. 12 as printed (:func:`case_c_switching_function_printed`)
    places the zeros up to ~1 ms (one to three collocation intervals) off on our case C.
    """
    s = np.asarray(t, float) - final_time
    a, d = kp / motor_inertia, kd / motor_inertia
    omega = np.sqrt(stiffness / link_inertia)
    den = (a - omega**2) ** 2 + (d * omega) ** 2
    P, Q = omega**2 * (a - omega**2) / den, -d * omega**3 / den
    root = np.emath.sqrt(d**2 - 4 * a)
    r1, r2 = (d + root) / 2, (d - root) / 2
    # λ₃(0) = 0 and λ₃'(0) = 0 fix c₁, c₂
    c2 = (Q * omega - r1 * P) / (r1 - r2)
    c1 = -P - c2
    lam3 = P * np.cos(omega * s) + Q * np.sin(omega * s) + c1 * np.exp(r1 * s) + c2 * np.exp(r2 * s)
    integral = (P * np.sin(omega * s) / omega - Q * (np.cos(omega * s) - 1) / omega
                + c1 * (np.exp(r1 * s) - 1) / r1 + c2 * (np.exp(r2 * s) - 1) / r2)
    return np.real(-a * integral + d * lam3)


def case_c_switching_function_printed(t: np.ndarray, final_time: float, stiffness: float,
                                      link_inertia: float, kp: float, kd: float, motor_inertia: float
                                      ) -> np.ndarray:
    """λ₁ + (K_D/B) λ₃ of case C exactly as printed (Haddadin et al. 2011, eqs. 12–13).

    X₂ = √(K_D² − 4K_P B) is imaginary for an underdamped motor; the expression is then evaluated in
    complex arithmetic and is real (the two exponential terms are conjugates).
    """
    s = np.asarray(t, float) - final_time
    KJ, M, KP, KD, B = stiffness, link_inertia, kp, kd, motor_inertia
    omega = np.sqrt(KJ / M)
    X1 = KJ * KD**2 * M + KJ**2 * B**2 - 2 * KJ * B * KP * M + KP**2 * M**2
    X2 = np.emath.sqrt(KD**2 - 4 * KP * B)
    X3 = 0.5 * KJ * B * (-2 * KJ * B * KP + 2 * KP**2 * M + KJ * KD * X2 + KJ * KD**2)
    X4 = 0.5 * KJ * B * (2 * KJ * B * KP - 2 * KP**2 * M + KJ * KD * X2 - KJ * KD**2)
    value = (-KD * KJ**2 * B / X1 * np.cos(omega * s)
             + (KJ * B * KP - KJ * KD**2 - KP**2 * M) * np.sqrt(KJ * M) / X1 * np.sin(omega * s)
             + X4 / (X1 * X2) * np.exp(s * (X2 + KD) / (2 * B))
             + X3 / (X1 * X2) * np.exp(s * (-X2 + KD) / (2 * B)))
    return np.real(value)


# --------------------------------------------------------------------------------------------------
# Generic: adjoints and switching functions of any ẋ = f(x, u)


def switching_functions(ode: ca.Function, states: np.ndarray, controls: np.ndarray, costates: np.ndarray
                        ) -> np.ndarray:
    """∂H/∂u = (∂f/∂u)ᵀ λ at each sample (H = λᵀ f, eq. 5): one row per control.

    For case A this is λ₁ (Table 2 row 7), for case C λ₁ + (K_D/B) λ₃, for the variable stiffness of
    case F λ₃ (x₁ − x₂)/M (eq. 31), for the QA-joint's σ λ* ∂τ_J/∂σ (eq. 45).
    """
    x, u = ca.SX.sym("x", ode.size1_in(0)), ca.SX.sym("u", ode.size1_in(1))
    lam = ca.SX.sym("lam", ode.size1_in(0))
    dhdu = ca.Function("dHdu", [x, u, lam], [ca.jtimes(ode(x, u), u, lam, True)])
    n = states.shape[1]
    return np.asarray(dhdu.map(n)(states, controls, costates))


def adjoint_along(ode: ca.Function, times: np.ndarray, states: np.ndarray, controls: np.ndarray,
                  final_costate: np.ndarray, substeps: int = 4) -> np.ndarray:
    """λ at ``times`` from λ̇ = −(∂f/∂x)ᵀ λ, λ(t_f) given (eq. 8, Appendix A), integrated backward.

    States at the N+1 nodes and piecewise-constant controls (nu × N); the state inside an interval is
    interpolated linearly, the adjoint stepped with RK4 (``substeps`` per interval).
    """
    x, u, lam = ca.SX.sym("x", ode.size1_in(0)), ca.SX.sym("u", ode.size1_in(1)), ca.SX.sym("l", ode.size1_in(0))
    rhs = ca.Function("adjoint_rhs", [x, u, lam], [-ca.jtimes(ode(x, u), x, lam, True)])
    out = np.zeros_like(states, dtype=float)
    out[:, -1] = final_costate
    lam_k = np.asarray(final_costate, float)
    for k in range(len(times) - 2, -1, -1):
        xa, xb, uk = states[:, k], states[:, k + 1], controls[:, k]
        h = (times[k + 1] - times[k]) / substeps
        for j in range(substeps):
            # integrate backward in time from the interval's end: local fraction runs 1 -> 0
            s0 = 1 - j / substeps
            xs = [xa + (xb - xa) * (s0 - f / substeps) for f in (0, 0.5, 1)]
            k1 = np.asarray(rhs(xs[0], uk, lam_k)).ravel()
            k2 = np.asarray(rhs(xs[1], uk, lam_k - h / 2 * k1)).ravel()
            k3 = np.asarray(rhs(xs[1], uk, lam_k - h / 2 * k2)).ravel()
            k4 = np.asarray(rhs(xs[2], uk, lam_k - h * k3)).ravel()
            lam_k = lam_k - h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        out[:, k] = lam_k
    return out


def zero_crossings(t: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Times where a sampled function changes sign (linear interpolation between samples)."""
    t, v = np.asarray(t, float), np.asarray(values, float)
    idx = np.nonzero(np.sign(v[:-1]) * np.sign(v[1:]) < 0)[0]
    return t[idx] - v[idx] * (t[idx + 1] - t[idx]) / (v[idx + 1] - v[idx])


def bang_bang_agreement(switching: np.ndarray, control: np.ndarray, lower: float, upper: float,
                        tol: float = 1e-3) -> float:
    """Fraction of intervals where the control sits at the bound the switching function selects.

    Intervals with ∂H/∂u = 0 (singular) count as agreeing; a switch costs one interval.
    """
    span = upper - lower
    at_upper = control >= upper - tol * span
    at_lower = control <= lower + tol * span
    ok = np.where(switching > 0, at_upper, np.where(switching < 0, at_lower, True))
    return float(np.mean(ok))


# --------------------------------------------------------------------------------------------------
# Stiffness adjustment


def stiffness_switching_law(costate_qdot: np.ndarray, deflection: np.ndarray, link_inertia: float,
                            stiffness_min: float, stiffness_max: float) -> np.ndarray:
    """K_J* = K_max where λ₃ (x₁ − x₂)/M > 0, K_min where < 0 (Haddadin et al. 2011, eq. 31)."""
    s = np.asarray(costate_qdot) * np.asarray(deflection) / link_inertia
    return np.where(s > 0, stiffness_max, stiffness_min)


def eq47_sigma(deflection, sigma_min: float, sigma_max: float):
    """σ* = σ_min for φ ≤ σ_min, σ* = φ for σ_min < φ < σ_max (Haddadin et al. 2011, eq. 47).

    The stiffest preset that the constraint σ ≥ |φ| (eq. 44) admits: it maximizes τ_J during the
    relaxation phase t_b ≤ t ≤ t_f. Works on NumPy values and CasADi expressions.
    """
    if isinstance(deflection, (ca.SX, ca.MX, ca.DM)):
        return ca.fmin(ca.fmax(ca.fabs(deflection), sigma_min), sigma_max)
    return np.clip(np.abs(deflection), sigma_min, sigma_max)


def qa_adjustment_switching_function(costates: np.ndarray, link_inertia: float, motor_inertia: float
                                     ) -> np.ndarray:
    """λ* = λ₅/M − λ₃/B, the factor of τ_J(σ) in the Hamiltonian (Haddadin et al. 2011, eq. 45).

    Where λ* > 0, H is maximized by the largest τ_J, i.e. the smallest admissible σ — the law of eq. 47;
    the paper's Appendix A finds λ* ≥ 0 on [t_b, t_f] for its joint. ``costates`` rows follow the PT2
    state order (θ_d, θ, θ̇, q, q̇).
    """
    return np.asarray(costates)[4] / link_inertia - np.asarray(costates)[2] / motor_inertia
