"""Cubic Hermite bases on uniform nodes, for time trajectories and position-dependent spring profiles.

One implementation serves both (Schmit & Okada 2013, eqs. 15–36 and 64–69). On ``N`` uniform intervals
of ``[lo, hi]`` with width ``h``, a function is parameterized by its values ``f_j`` and *scaled* slopes
``s_j h`` at the ``N + 1`` nodes, ordered ``y = [f_1, s_1 h, ..., f_{N+1}, s_{N+1} h]`` (eq. 25), and

    w(x) = ψ(x)ᵀ y,   ψ = [.., α χ_{j-1} + β χ_j, γ χ_{j-1} + δ χ_j, ..]            (eqs. 22–26)

with ρ = (x − lo)/h mod 1 and ρ(hi) = 1 (eq. 21), the Hermite polynomials

    α = ρ²(3 − 2ρ),  β = 2ρ³ − 3ρ² + 1,  γ = ρ²(ρ − 1),  δ = ρ(ρ − 1)²               (eqs. 17–20)

and their derivatives (eqs. 66–69) divided by h (eq. 65; h² for the second derivative).
Works on NumPy numbers/arrays (each sample a row) and on CasADi SX/MX scalars (a column vector).
"""

from __future__ import annotations

import casadi as ca
import numpy as np


def hermite_polynomials(rho, derivative: int = 0):
    """(α, β, γ, δ) of eqs. 17–20 (``derivative`` 0), 66–69 (1) or their second derivatives (2) in ρ."""
    if derivative == 0:
        return rho**2 * (3 - 2 * rho), 2 * rho**3 - 3 * rho**2 + 1, rho**2 * (rho - 1), rho * (rho - 1) ** 2
    if derivative == 1:
        return 6 * rho * (1 - rho), 6 * rho * (rho - 1), 3 * rho**2 - 2 * rho, 3 * rho**2 - 4 * rho + 1
    if derivative == 2:
        return 6 - 12 * rho, 12 * rho - 6, 6 * rho - 2, 6 * rho - 4
    raise ValueError("derivative must be 0, 1 or 2")


def interval_and_rho(x, lo: float, hi: float, n_intervals: int):
    """Interval index j ∈ {0..N−1} and local coordinate ρ ∈ [0, 1] of x (eq. 21, with ρ(hi) = 1).

    Outside ``[lo, hi]`` the end intervals are extrapolated (ρ < 0 or ρ > 1), so the profile stays C¹.
    """
    h = (hi - lo) / n_intervals
    u = (x - lo) / h
    if isinstance(x, (ca.SX, ca.MX)):
        j = ca.fmin(ca.fmax(ca.floor(u), 0), n_intervals - 1)
    else:
        j = np.clip(np.floor(u), 0, n_intervals - 1)
    return j, u - j


def hermite_basis(x, lo: float, hi: float, n_intervals: int, derivative: int = 0):
    """ψ(x) (or its ``derivative``-th derivative in x) for ``N = n_intervals`` intervals on [lo, hi].

    Returns a length-2(N+1) vector for a scalar (CasADi column for symbols), an (n, 2(N+1)) array for
    a NumPy array of n samples. ``ψ(x)ᵀ y`` is the profile value (eq. 24).
    """
    h = (hi - lo) / n_intervals
    scale = h**-derivative
    j, rho = interval_and_rho(x, lo, hi, n_intervals)
    a, b, c, d = hermite_polynomials(rho, derivative)
    size = 2 * (n_intervals + 1)
    if isinstance(x, (ca.SX, ca.MX)):
        psi = []
        for k in range(n_intervals + 1):
            left = j == k - 1  # x lies in interval k-1: node k is its right end
            right = j == k  # x lies in interval k: node k is its left end
            psi.append(scale * (ca.if_else(left, a, 0) + ca.if_else(right, b, 0)))
            psi.append(scale * (ca.if_else(left, c, 0) + ca.if_else(right, d, 0)))
        return ca.vertcat(*psi)
    xs = np.atleast_1d(np.asarray(x, float))
    j = np.atleast_1d(j).astype(int)
    cols = [np.atleast_1d(v) * scale for v in (b, d, a, c)]
    out = np.zeros((xs.size, size))
    rows = np.arange(xs.size)
    for offset, col in zip(range(4), cols):
        out[rows, 2 * j + offset] = col
    return out[0] if np.ndim(x) == 0 else out


def hermite_values(y, x, lo: float, hi: float, n_intervals: int, derivative: int = 0):
    """Profile value ψ(x)ᵀ y (NumPy: vectorized over x)."""
    psi = hermite_basis(x, lo, hi, n_intervals, derivative)
    if isinstance(psi, (ca.SX, ca.MX)):
        return ca.dot(psi, y)
    return psi @ np.asarray(y, float)


def node_parameters(values, slopes, h: float) -> np.ndarray:
    """Parameter vector y = [f_1, s_1 h, ...] (eq. 25) from node values and slopes."""
    out = np.empty(2 * len(values))
    out[0::2] = values
    out[1::2] = np.asarray(slopes, float) * h
    return out


def gauss_legendre(n_points: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss–Legendre nodes and weights on [0, 1] (exact for polynomials of degree 2n − 1)."""
    x, w = np.polynomial.legendre.leggauss(n_points)
    return (x + 1) / 2, w / 2
