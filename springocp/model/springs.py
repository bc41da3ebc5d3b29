"""Spring torque characteristics linear in their parameters: w(q) = Ψ(q)ᵀ p.

The common currency of every spring in the toolkit (DESIGN: "Spring parameterizations"). Because w is
linear in p, the cost ½∫‖u₀ − w‖² stays quadratic in p, which is what the reduced transcription needs:
K = ∫ΨΨᵀ, Z = ∫Ψu₀ (Schmit & Okada 2013, eqs. 40–41), the curvature Gram matrix (eqs. 47–49) and the
stiffness rows Θ (eq. 65).

Kinds
- ``linear``      w = p₀ + p₁ ξ                      (ξ = (q − c)/r maps [lo, hi] to [−1, 1])
- ``polynomial``  w = Σ_k p_k P_k(ξ), k = 0..order     (Legendre polynomials: the monomial space, well
                  conditioned up to order 20, which the van der Spaa comparison needs)
- ``hermite``     cubic Hermite on N uniform intervals (Schmit & Okada eqs. 15–29), p = [f_j, s_j Δq]
- ``nodal``       piecewise linear through N + 1 uniform node values (the "unparameterized" spring)
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from springocp.numerics.hermite import gauss_legendre, hermite_basis

SPRING_KINDS = ("linear", "polynomial", "hermite", "nodal")


def _is_symbolic(q) -> bool:
    return isinstance(q, (ca.SX, ca.MX))


def _stack(columns: list, symbolic: bool):
    return ca.vertcat(*columns) if symbolic else np.stack([np.broadcast_to(c, columns[0].shape)
                                                           for c in columns], axis=-1)


def legendre_columns(xi, order: int, derivative: int = 0) -> list:
    """[P_k^{(d)}(ξ)] for k = 0..order by the three-term recurrence (works on NumPy and CasADi)."""
    one = xi * 0 + 1
    P = [one, xi]
    dP = [xi * 0, one]
    ddP = [xi * 0, xi * 0]
    for n in range(1, order):
        P.append(((2 * n + 1) * xi * P[n] - n * P[n - 1]) / (n + 1))
        dP.append(dP[n - 1] + (2 * n + 1) * P[n])
        ddP.append(ddP[n - 1] + (2 * n + 1) * dP[n])
    return [P, dP, ddP][derivative][: order + 1]


@dataclass(frozen=True)
class SpringBasis:
    """A spring characteristic basis on the position range ``[lo, hi]``."""

    kind: str
    lo: float
    hi: float
    intervals: int = 1  # hermite, nodal
    order: int = 1  # polynomial (linear: 1)

    @property
    def n_params(self) -> int:
        if self.kind in ("linear", "polynomial"):
            return self.order + 1
        if self.kind == "hermite":
            return 2 * (self.intervals + 1)
        return self.intervals + 1

    @property
    def bandwidth(self) -> int:
        """Entries of ∫ΨΨᵀ and of the curvature Gram matrix vanish beyond this distance from the diagonal
        (a Hermite interval couples 4 parameters, a nodal one 2, second differences 3)."""
        if self.kind == "hermite":
            return 3
        if self.kind == "nodal":
            return 2
        return self.n_params - 1

    @property
    def nodes(self) -> np.ndarray:
        """Node positions (hermite, nodal); empty for polynomials."""
        if self.kind in ("hermite", "nodal"):
            return np.linspace(self.lo, self.hi, self.intervals + 1)
        return np.zeros(0)

    def evaluate(self, q, derivative: int = 0):
        """Ψ(q) (or d^kΨ/dq^k): CasADi column for a symbol, (n, n_params) array for n samples."""
        symbolic = _is_symbolic(q)
        if self.kind == "hermite":
            return hermite_basis(q, self.lo, self.hi, self.intervals, derivative)
        if self.kind in ("linear", "polynomial"):
            c, r = (self.hi + self.lo) / 2, (self.hi - self.lo) / 2
            xi = (q - c) / r if symbolic else (np.atleast_1d(np.asarray(q, float)) - c) / r
            cols = [col / r**derivative for col in legendre_columns(xi, self.order, derivative)]
            out = _stack(cols, symbolic)
            return out if symbolic or np.ndim(q) else out[0]
        return self._nodal(q, derivative, symbolic)

    def _nodal(self, q, derivative: int, symbolic: bool):
        n, h = self.intervals, (self.hi - self.lo) / self.intervals
        u = (q - self.lo) / h if symbolic else (np.atleast_1d(np.asarray(q, float)) - self.lo) / h
        floor, clip = (ca.floor, lambda v, a, b: ca.fmin(ca.fmax(v, a), b)) if symbolic else (np.floor, np.clip)
        j = clip(floor(u), 0, n - 1)
        rho = u - j
        if derivative >= 2:
            cols = [u * 0 for _ in range(n + 1)]
        else:
            left_w = (1 - rho) if derivative == 0 else (u * 0 - 1 / h)  # node j (left end)
            right_w = rho if derivative == 0 else (u * 0 + 1 / h)  # node j+1
            if symbolic:
                cols = [ca.if_else(j == k, left_w, 0) + ca.if_else(j == k - 1, right_w, 0) for k in range(n + 1)]
            else:
                cols = [np.where(j == k, left_w, 0.0) + np.where(j == k - 1, right_w, 0.0) for k in range(n + 1)]
        out = _stack(cols, symbolic)
        return out if symbolic or np.ndim(q) else out[0]

    def values(self, params, q, derivative: int = 0):
        """w(q) = Ψ(q)ᵀ p (NumPy: vectorized over q)."""
        psi = self.evaluate(q, derivative)
        if _is_symbolic(psi):
            return ca.dot(psi, params)
        return psi @ np.asarray(params, float)

    def integral(self, q):
        """I(q) = ∫_lo^q Ψ(s) ds, so that the spring's potential is E(q) = −I(q)ᵀp + const (w = −dE/dq).

        Exact antiderivative of each kind: Hermite, the integrated polynomials of eqs. 17–20 on the
        interval of q plus the full intervals below it (∫₀¹ of α, β, γ, δ = ½, ½, −1/12, 1/12, times h);
        nodal, the integrated hat functions; Legendre, ∫P_k = (P_{k+1} − P_{k−1})/(2k + 1). Outside the
        range the end pieces are continued, as :meth:`evaluate` does. CasADi column for a symbol, an
        (n, n_params) array for n samples (a vector for a scalar).
        """
        symbolic = _is_symbolic(q)
        if self.kind in ("linear", "polynomial"):
            c, r = (self.hi + self.lo) / 2, (self.hi - self.lo) / 2
            xi = (q - c) / r if symbolic else (np.atleast_1d(np.asarray(q, float)) - c) / r
            P = legendre_columns(xi, self.order + 1)
            cols = [r * (xi + 1)] + [r * (P[k + 1] - P[k - 1]) / (2 * k + 1) for k in range(1, self.order + 1)]
            out = _stack(cols, symbolic)
            return out if symbolic or np.ndim(q) else out[0]
        n, h = self.intervals, (self.hi - self.lo) / self.intervals
        u = (q - self.lo) / h if symbolic else (np.atleast_1d(np.asarray(q, float)) - self.lo) / h
        floor, clip = (ca.floor, lambda v, a, b: ca.fmin(ca.fmax(v, a), b)) if symbolic else (np.floor, np.clip)
        j = clip(floor(u), 0, n - 1)
        rho = u - j
        if self.kind == "hermite":  # (left node: β value, δ slope; right node: α value, γ slope)
            left = (rho**4 / 2 - rho**3 + rho, rho**4 / 4 - 2 * rho**3 / 3 + rho**2 / 2)
            right = (rho**3 - rho**4 / 2, rho**4 / 4 - rho**3 / 3)
            full_left, full_right = (0.5, 1.0 / 12.0), (0.5, -1.0 / 12.0)
            per_node = 2
        else:  # nodal hats: left 1 − ρ, right ρ
            left, right = (rho - rho**2 / 2,), (rho**2 / 2,)
            full_left, full_right = (0.5,), (0.5,)
            per_node = 1
        if symbolic:
            def piece(m, partial, full):  # interval m's share: full below j, partial in j, none above
                return ca.if_else(j > m, full, ca.if_else(j == m, partial, 0))
        else:
            def piece(m, partial, full):
                return np.where(j > m, full, np.where(j == m, partial, 0.0))
        cols = []
        for k in range(n + 1):
            for d in range(per_node):
                term = u * 0
                if k >= 1:  # node k is the right end of interval k − 1
                    term = term + piece(k - 1, right[d], full_right[d])
                if k <= n - 1:  # and the left end of interval k
                    term = term + piece(k, left[d], full_left[d])
                cols.append(h * term)
        out = _stack(cols, symbolic)
        return out if symbolic or np.ndim(q) else out[0]

    def potential(self, params, q):
        """E(q) = −∫_lo^q w(s) ds = −I(q)ᵀp: the spring's elastic energy relative to q = lo (the potential of
        the torque w it applies to the joint, w = −dE/dq; NumPy: vectorized over q)."""
        I = self.integral(q)
        if _is_symbolic(I):
            return -ca.dot(I, params)
        return -(I @ np.asarray(params, float))

    def hull_matrix(self) -> np.ndarray:
        """H (m × n_params) with min(Hp) ≤ w(q) ≤ max(Hp) for every q in [lo, hi]: Bernstein coefficients.

        Hermite: per interval the cubic's control points f_j, f_j + (s_jh)/3, f_{j+1} − (s_{j+1}h)/3,
        f_{j+1} (the node values once, then the inner points); nodal: the node values (exact); Legendre
        polynomials: the Bernstein coefficients of degree ``order`` on the range. Convex-hull property of the
        Bernstein form: bounds on Hp bound w on the whole range (sufficient; exact at the nodes).
        """
        n = self.n_params
        if self.kind == "nodal":
            return np.eye(n)
        if self.kind == "hermite":
            N = self.intervals
            rows = [np.eye(n)[2 * k] for k in range(N + 1)]
            for k in range(N):
                a, b = np.zeros(n), np.zeros(n)
                a[2 * k], a[2 * k + 1] = 1.0, 1.0 / 3.0
                b[2 * k + 2], b[2 * k + 3] = 1.0, -1.0 / 3.0
                rows += [a, b]
            return np.array(rows)
        from math import comb

        deg = self.order
        s = np.linspace(0.0, 1.0, deg + 1)  # Bernstein basis of degree deg at deg + 1 points: invertible
        B = np.array([[comb(deg, k) * si**k * (1 - si) ** (deg - k) for k in range(deg + 1)] for si in s])
        return np.linalg.solve(B, self.evaluate(self.lo + (self.hi - self.lo) * s))

    def curvature_gram(self) -> np.ndarray:
        """Γ = 1/(q_max − q_min) ∫ Ψ''Ψ''ᵀ dq, so that ½ λ pᵀΓp is the curvature penalty of eq. 47–49.

        (Schmit & Okada 2013, eq. 49 with 1/(NΔq) = 1/(q_max − q_min).) For ``nodal`` springs Ψ'' is a
        sum of Dirac impulses; the discrete analogue ΣΔ²p/Δq³ (second differences) is used instead.
        """
        length = self.hi - self.lo
        if self.kind == "nodal":
            n = self.intervals
            h = length / n
            D = np.zeros((max(n - 1, 0), n + 1))
            for k in range(n - 1):
                D[k, k : k + 3] = (1.0, -2.0, 1.0)
            return D.T @ D / h**3 / length
        if self.kind == "hermite":
            x01, w01 = gauss_legendre(2)  # Ψ'' is linear on each interval: 2 points are exact
            h = length / self.intervals
            edges = self.nodes
            xs = (edges[:-1, None] + h * x01[None, :]).ravel()
            ws = np.tile(w01 * h, self.intervals)
        else:
            xs01, w01 = gauss_legendre(self.order + 2)
            xs, ws = self.lo + length * xs01, w01 * length
        B = self.evaluate(xs, derivative=2)
        return (B.T * ws) @ B / length


def make_spring_basis(kind: str, lo: float, hi: float, intervals: int | None = None,
                      order: int | None = None) -> SpringBasis:
    """A :class:`SpringBasis`; ``intervals`` for hermite/nodal, ``order`` for polynomial."""
    if kind not in SPRING_KINDS:
        raise ValueError(f"unknown spring kind {kind!r}; one of {', '.join(SPRING_KINDS)}")
    if not hi > lo:
        raise ValueError("spring range must have hi > lo")
    if kind == "linear":
        return SpringBasis("linear", float(lo), float(hi), order=1)
    if kind == "polynomial":
        if order is None or order < 0:
            raise ValueError("polynomial springs need order >= 0")
        return SpringBasis("polynomial", float(lo), float(hi), order=int(order))
    if intervals is None or intervals < 1:
        raise ValueError(f"{kind} springs need intervals >= 1")
    return SpringBasis(kind, float(lo), float(hi), intervals=int(intervals))
