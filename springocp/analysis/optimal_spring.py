"""The unparameterized optimal spring (van der Spaa et al. 2019, eqs. 2–5 and 8) and its loss measures.

A cyclic motion is split into phases in which the position is monotonic (eq. 2). Writing the electric
loss ½c∫(T_j − T_s)² dt as an integral over position gives, at every position φ,

    T_s*(φ) = Σ_i (−1)^i T_{j,i} φ̇_i⁻¹ / Σ_i (−1)^i φ̇_i⁻¹ = Σ_i T_{j,i}/|φ̇_i| / Σ_i 1/|φ̇_i|     (eq. 5)

where the sum runs over the phases that pass φ (a phase contributes nothing where it does not go) and
φ̇ is floored at ε in magnitude (the reversal points, where 1/φ̇ is singular). With a transmission
efficiency and a no-load current the stationary point is eq. 8, valid only inside a region of constant
motor-torque signs; :func:`spring_force_candidates` checks the regions and the kinks (section IV-B).

Everything here works on NumPy arrays; :func:`eq8_spring_force` and :func:`best_candidate` also take
CasADi expressions so the reduced transcription can eliminate the spring symbolically.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np


def floored_velocity(velocity, eps: float, direction=None):
    """φ̇ with magnitude floored at ε: sign(φ̇)·max(|φ̇|, ε) (van der Spaa et al. 2019, section II).

    ``direction`` (±1) gives the sign where φ̇ is exactly zero (a reversal point belongs to a phase).
    """
    v = np.asarray(velocity, float)
    sign = np.sign(v) if direction is None else np.where(v == 0, direction, np.sign(v))
    sign = np.where(sign == 0, 1.0, sign)
    return sign * np.maximum(np.abs(v), eps)


def optimal_spring_torque(torques, velocities, eps: float = 0.0) -> np.ndarray:
    """Eq. (5) of van der Spaa et al. 2019, position by position.

    ``torques`` and ``velocities`` are (n_phases, n_positions) arrays holding each phase's joint torque
    and velocity at the positions; NaN marks positions a phase does not visit (it then contributes
    nothing). Odd and even phases move in opposite directions, so (−1)^i/φ̇_i = 1/|φ̇_i|: the result is
    the inverse-speed-weighted average of the torques. Positions no phase visits return NaN.
    """
    tau = np.atleast_2d(np.asarray(torques, float))
    speed = np.abs(np.atleast_2d(np.asarray(velocities, float)))
    visited = np.isfinite(tau) & np.isfinite(speed)
    floor = np.maximum(np.where(visited, speed, 1.0), eps)
    if np.any(floor == 0):
        raise ValueError("zero velocity with eps = 0: eq. (5) is singular at a reversal; pass eps > 0")
    weight = np.where(visited, 1.0 / np.where(floor == 0, 1.0, floor), 0.0)
    total = weight.sum(axis=0)
    numerator = (weight * np.where(visited, tau, 0.0)).sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(total > 0, numerator / np.where(total > 0, total, 1.0), np.nan)


@dataclass
class Phase:
    """A part of a cycle in which the position is monotonic (van der Spaa et al. 2019, eq. 2).

    Samples are ordered in time: ``t``, position ``q``, velocity ``qd`` and joint torque ``tau``.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray
    knots: np.ndarray | None = None  # mask of the samples an ``angle`` spline passes through

    @property
    def direction(self) -> float:
        return 1.0 if self.q[-1] >= self.q[0] else -1.0

    @property
    def q_range(self) -> tuple[float, float]:
        return float(min(self.q[0], self.q[-1])), float(max(self.q[0], self.q[-1]))

    def at_positions(self, positions: np.ndarray, interpolation: str = "time") -> tuple[np.ndarray, np.ndarray]:
        """Torque and velocity of this phase at ``positions`` (NaN outside the phase's range).

        ``time``: invert the finely sampled time trajectory q(t) linearly (the samples are dense);
        ``angle``: a cubic spline of τ and φ̇ over the phase's ``knots`` (e.g. the data samples and the
        turning points) as functions of the angle, as the paper describes ("interpolated by a cubic
        spline ... at specific angles"); phases with fewer than 4 knots are interpolated linearly.
        """
        use = self.knots if (interpolation == "angle" and self.knots is not None) else np.ones(self.q.size, bool)
        q_all, qd_all, tau_all = self.q[use], self.qd[use], self.tau[use]
        order = np.argsort(q_all)
        q, qd, tau = q_all[order], qd_all[order], tau_all[order]
        q, keep = np.unique(q, return_index=True)
        qd, tau = qd[keep], tau[keep]
        positions = np.asarray(positions, float)
        inside = (positions >= q[0]) & (positions <= q[-1])
        if interpolation == "angle" and q.size >= 4:
            from scipy.interpolate import CubicSpline

            tau_at = CubicSpline(q, tau)(positions)
            qd_at = CubicSpline(q, qd)(positions)
            qd_at = np.where(np.sign(qd_at) == self.direction, qd_at, 0.0)  # spline overshoot past 0
        else:
            tau_at, qd_at = np.interp(positions, q, tau), np.interp(positions, q, qd)
        return np.where(inside, tau_at, np.nan), np.where(inside, qd_at, np.nan)


def split_phases(t: np.ndarray, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> list[Phase]:
    """Split a sampled cycle into phases of monotonic position at the sign changes of q̇ (eq. 2).

    The cycle is treated as periodic: the last phase wraps into the first if both move the same way.
    Each sample belongs to the phase of its velocity sign (the turning points lie between samples).
    """
    sign = np.sign(qd)
    for k in range(sign.size):  # zero-velocity samples take the sign of the previous sample
        if sign[k] == 0:
            sign[k] = sign[k - 1] if k > 0 else (sign[sign != 0][-1] if np.any(sign != 0) else 1.0)
    changes = np.flatnonzero(sign[1:] != sign[:-1]) + 1
    if changes.size == 0:
        return [Phase(t, q, qd, tau)]
    period = t[-1] - t[0] + (t[1] - t[0])
    bounds = list(changes) + [changes[0] + sign.size]
    phases = []
    n = sign.size
    for a, b in zip(bounds[:-1], bounds[1:]):
        idx = np.arange(a, b)
        wrapped = idx % n
        tt = t[wrapped] + period * (idx // n)
        phases.append(Phase(tt, q[wrapped], qd[wrapped], tau[wrapped]))
    return phases


def analytic_spring(phases: Sequence[Phase], positions: np.ndarray, eps: float,
                    interpolation: str = "time") -> np.ndarray:
    """The optimal spring torque (eq. 5) at ``positions`` from the phases that pass each of them."""
    rows = [ph.at_positions(positions, interpolation) for ph in phases]
    tau = np.array([r[0] for r in rows])
    qd = np.array([r[1] for r in rows])
    directions = np.array([ph.direction for ph in phases])[:, None]
    qd = np.where(np.isfinite(qd), floored_velocity(np.nan_to_num(qd), eps, directions), np.nan)
    return optimal_spring_torque(tau, qd, eps)


def position_domain_loss_fraction(phases: Sequence[Phase], lo: float, hi: float, eps: float,
                                  interpolation: str = "time", points: int = 20001) -> float:
    """Loss fraction of the analytic spring evaluated as eq. (3), in position, on the phases' own
    interpolants: Σ_i ∫ (T_j,i − T_s*)²/|φ̇_i| dφ over Σ_i ∫ T_j,i²/|φ̇_i| dφ, |φ̇| floored at ε,
    on ``points`` uniform angles (rectangle rule). Equals the time-domain fraction as ε → 0 and the
    interpolants → the trajectory; with coarse angle splines it depends on ε (van der Spaa 2019, II)."""
    grid = np.linspace(lo, hi, points)
    rows = [ph.at_positions(grid, interpolation) for ph in phases]
    tau = np.array([r[0] for r in rows])
    directions = np.array([ph.direction for ph in phases])[:, None]
    qd = np.array([r[1] for r in rows])
    vel = np.where(np.isfinite(qd), floored_velocity(np.nan_to_num(qd), eps, directions), np.nan)
    spring = optimal_spring_torque(tau, vel, eps)
    weight = np.where(np.isfinite(tau), 1.0 / np.abs(np.nan_to_num(vel, nan=1.0)), 0.0)
    with_spring = np.sum(weight * np.nan_to_num(tau - spring) ** 2)
    without = np.sum(weight * np.nan_to_num(tau) ** 2)
    return float(with_spring / without)


def time_weights(t: np.ndarray, period: float) -> np.ndarray:
    """Trapezoid weights of uniformly spaced periodic samples (each sample owns one time step)."""
    return np.full(t.size, period / t.size)


def motor_loss(tau: np.ndarray, spring_torque: np.ndarray, weights: np.ndarray) -> float:
    """∫(T_j − T_s)² dt, the electric loss of eq. (3) without the constant ½c (van der Spaa 2019)."""
    return float(np.sum(weights * (tau - spring_torque) ** 2))


def loss_fraction(tau: np.ndarray, spring_torque: np.ndarray, weights: np.ndarray) -> float:
    """Loss with a spring as a fraction of the loss without one (Fig. 4 of van der Spaa et al. 2019)."""
    return motor_loss(tau, spring_torque, weights) / motor_loss(tau, np.zeros_like(tau), weights)


def least_squares_spring(q: np.ndarray, tau: np.ndarray, weights: np.ndarray, basis_matrix: Callable
                         ) -> np.ndarray:
    """Coefficients p of a linear-in-parameters spring Ψ(q)p minimizing ∫(T_j − Ψ(q)p)² dt.

    The cost is quadratic in p (van der Spaa et al. 2019, section III), so the optimum is a weighted
    linear least-squares solve; ``basis_matrix(q)`` returns the (n, n_params) matrix Ψ.
    """
    psi = np.asarray(basis_matrix(q), float)
    gram = (psi.T * weights) @ psi
    rhs = (psi.T * weights) @ tau
    scale = np.sqrt(np.where(np.diag(gram) > 0, np.diag(gram), 1.0))
    scaled = gram / np.outer(scale, scale)
    if np.linalg.cond(scaled) < 1e10:  # normal equations: fast on tall matrices, accurate when well posed
        return np.linalg.solve(scaled, rhs / scale) / scale
    root = np.sqrt(weights)  # ill-conditioned or rank deficient (an empty piece): least squares
    coeffs, *_ = np.linalg.lstsq(psi * root[:, None], tau * root, rcond=None)
    return coeffs


def piecewise_constant_spring(q: np.ndarray, tau: np.ndarray, weights: np.ndarray, n_bins: int
                              ) -> tuple[np.ndarray, np.ndarray]:
    """The least-squares piecewise-constant spring on ``n_bins`` equal angle bins: in each bin the
    conditional time-average of the torque. Returns (bin edges, bin values); empty bins get 0."""
    edges = np.linspace(q.min(), q.max(), n_bins + 1)
    which = np.clip(np.searchsorted(edges, q, side="right") - 1, 0, n_bins - 1)
    time_in = np.bincount(which, weights, n_bins)
    torque_time = np.bincount(which, weights * tau, n_bins)
    values = np.divide(torque_time, time_in, out=np.zeros(n_bins), where=time_in > 0)
    return edges, values


def piecewise_constant_values(edges: np.ndarray, values: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Evaluate a piecewise-constant characteristic from :func:`piecewise_constant_spring`."""
    which = np.clip(np.searchsorted(edges, q, side="right") - 1, 0, values.size - 1)
    return values[which]


def moving_average(values: np.ndarray, window: int) -> np.ndarray:
    """Centred moving average over ``window`` samples (edges use the available samples): the smoothing
    applied to the cam characteristic in van der Spaa et al. 2019, section III-B."""
    if window <= 1:
        return np.asarray(values, float).copy()
    kernel = np.ones(window)
    total = np.convolve(values, kernel, mode="same")
    count = np.convolve(np.ones_like(values), kernel, mode="same")
    return total / count


# --------------------------------------------------------------------------------------------------
# Eq. (8): transmission efficiency C and no-load current


def eq8_spring_force(f_joint: Sequence, speed: Sequence, direction: Sequence, efficiency: Sequence,
                     motor_sign: Sequence, resistance: float, torque_constant: float, ratio: float,
                     no_load_current: float):
    """Stationary spring force of eq. (8) of van der Spaa et al. 2019 for assumed signs.

    Per phase i at one position: joint force F_{j,i}, speed |ẏ_i|, direction σ(ẏ_i) = (−1)^i,
    transmission factor C_i and motor-torque sign σ(T_{m,i}) (fixed inside a region between kinks).
    With α = −2R/(k_t² n_s²) and β = k_t n_s,

        F_s = Σ (−1)^i (F_j/(C²ẏ) + β I_nl σ(T_m)/(Cẏ) − 1/(αC)) / Σ (−1)^i (C²ẏ)⁻¹,

    where (−1)^i/ẏ_i = 1/|ẏ_i|. Elements may be NumPy floats or CasADi expressions.
    """
    alpha = -2.0 * resistance / (torque_constant**2 * ratio**2)
    beta = torque_constant * ratio
    num, den = 0.0, 0.0
    for fj, s, d, c, sg in zip(f_joint, speed, direction, efficiency, motor_sign):
        num = num + fj / (c**2 * s) + beta * no_load_current * sg / (c * s) - d / (alpha * c)
        den = den + 1.0 / (c**2 * s)
    return num / den


def best_candidate(candidates: Sequence, costs: Sequence, valid: Sequence | None = None):
    """The candidate of least cost (NumPy or CasADi: a chain of ``if_else``); invalid ones are skipped.

    Used for the candidate check of van der Spaa et al. 2019, section IV-B.
    """
    import casadi as ca

    symbolic = any(isinstance(c, (ca.SX, ca.MX)) for c in list(candidates) + list(costs))
    valid = [True] * len(candidates) if valid is None else list(valid)
    big = 1e30
    if not symbolic:
        costs_a = np.array([np.where(ok, c, np.inf) for c, ok in zip(np.broadcast_arrays(*costs),
                                                                     np.broadcast_arrays(*valid))])
        pick = np.argmin(costs_a, axis=0)
        cand_a = np.array(np.broadcast_arrays(*candidates))
        return np.take_along_axis(cand_a, pick[None, ...], axis=0)[0]
    best, best_cost = candidates[0], ca.if_else(valid[0], costs[0], big)
    for cand, cost, ok in zip(candidates[1:], costs[1:], valid[1:]):
        cost = ca.if_else(ok, cost, big)
        better = cost < best_cost
        best = ca.if_else(better, cand, best)
        best_cost = ca.if_else(better, cost, best_cost)
    return best
