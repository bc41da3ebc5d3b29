"""Springs in the NLP: the quadratic cost in their parameters and its closed-form minimizer.

For joint i with basis ψ_i and actuator-only torque u₀ at quadrature points (t_k, ω_k):

    C(X, y) = C₀(X) − Σ_i Z_iᵀ y_i + ½ Σ_i y_iᵀ (K_i + G_i + εI) y_i                 (eqs. 38–41, 48)
    K_i = Σ_k ω_k c_i ψ_i(q_ik) ψ_i(q_ik)ᵀ,   Z_i = Σ_k ω_k c_i ψ_i(q_ik) u₀_ik

(c_i the cost weight of joint i). Unconstrained: y_i* = (K_i + G_i + εI)⁻¹ Z_i (eq. 44, by a linear
solve). With stiffness constraints Θ_iᵀ y_i + D_i ≤ 0 (eq. 70) and an active set, the KKT closed form
(eqs. 80–88). ε is the ridge that defines y on position intervals the motion never visits.
"""

from __future__ import annotations

import itertools

import casadi as ca
import numpy as np


def spring_normal_equations(Psi, u0, weights, gram):
    """A = K + G (G: curvature and ridge) and Z of one joint (eqs. 40, 41, 49), from the basis at the
    quadrature points ``Psi`` (n_params × n_points), u₀ there and the weights ω_k c_i.

    NumPy arrays (``u0`` a vector) or CasADi expressions (``u0`` a column); returns (A, Z, K).
    """
    if isinstance(Psi, np.ndarray):
        weighted = Psi * np.asarray(weights)[None, :]
        K = weighted @ Psi.T
        return K + gram, weighted @ u0, K
    weighted = Psi * ca.repmat(ca.DM(np.asarray(weights)).T, Psi.shape[0], 1)
    K = weighted @ Psi.T
    return K + ca.DM(gram), weighted @ u0, K


def banded_ldl_solve(A, B, bandwidth: int):
    """Solve A X = B for a symmetric positive definite A whose entries vanish beyond ``bandwidth``.

    LDLᵀ without pivoting, touching only the band: O(n·b²) operations. As a CasADi SX expression this
    stays small (a Hermite spring's K + G is banded with b = 3), where a generic symbolic solve grows as
    n³ and made the reduced NLP take minutes to build. Works on SX/DM matrices and NumPy arrays.
    """
    n = A.shape[0]
    numeric = isinstance(A, np.ndarray)
    b = min(bandwidth, n - 1)
    L = [[None] * n for _ in range(n)]
    D = [None] * n
    for j in range(n):
        D[j] = A[j, j] - sum(L[j][k] ** 2 * D[k] for k in range(max(0, j - b), j))
        for i in range(j + 1, min(n, j + b + 1)):
            acc = A[i, j] - sum(L[i][k] * L[j][k] * D[k] for k in range(max(0, i - b), j))
            L[i][j] = acc / D[j]
    cols = []
    for c in range(B.shape[1]):
        z = [None] * n
        for i in range(n):  # L z = b
            z[i] = B[i, c] - sum(L[i][k] * z[k] for k in range(max(0, i - b), i))
        x = [None] * n
        for i in reversed(range(n)):  # D Lᵀ x = z
            x[i] = z[i] / D[i] - sum(L[k][i] * x[k] for k in range(i + 1, min(n, i + b + 1)))
        cols.append(x)
    if numeric:
        return np.array(cols, float).T
    return ca.horzcat(*[ca.vertcat(*col) for col in cols])


def closed_form_spring(A, Z, Theta=None, D=None, active: np.ndarray | None = None, bandwidth: int | None = None):
    """y* for a given active set (eqs. 44 and 84–85); returns (y*, η_act).

    With no active constraints y* = A⁻¹Z; otherwise 𝒦 = Θ_actᵀ A⁻¹ Θ_act, 𝒵 = Θ_actᵀ A⁻¹ Z + D_act,
    η_act = 𝒦⁻¹ 𝒵 and y* = A⁻¹ (Z − Θ_act η_act). Works on CasADi expressions and NumPy arrays.
    """
    numeric = isinstance(A, np.ndarray)
    band = A.shape[0] - 1 if bandwidth is None else bandwidth

    def solve(M, rhs):
        if numeric:
            return np.linalg.solve(M, rhs)
        rhs = ca.DM(rhs) if isinstance(rhs, np.ndarray) else rhs
        return banded_ldl_solve(M, rhs, band) if M is A else ca.solve(M, rhs)
    y_free = solve(A, Z)
    if Theta is None or active is None or not np.any(active):
        return y_free, (np.zeros(0) if numeric else ca.DM.zeros(0))
    idx = np.flatnonzero(active)
    Th = Theta[:, idx] if numeric else ca.DM(Theta[:, idx])
    Dact = D[idx] if numeric else ca.DM(D[idx])
    AinvTh = solve(A, Th)
    calK = Th.T @ AinvTh
    calZ = Th.T @ y_free + Dact
    eta = solve(calK, calZ)
    return y_free - AinvTh @ eta, eta


class InfeasibleStiffnessConstraints(ValueError):
    """The stiffness constraints Θᵀy + D ≤ 0 admit no spring parameters. A workflow turns it into the
    keyed problem error of the file's ``springs[i].stiffness_constraints``."""


def spring_qp_active_set(A: np.ndarray, Z: np.ndarray, Theta: np.ndarray, D: np.ndarray,
                         max_enumerated: int = 12, tol: float = 1e-9):
    """Solve min ½yᵀAy − Zᵀy s.t. Θᵀy + D ≤ 0 (A positive definite); returns (y, η, active mask).

    Up to ``max_enumerated`` constraints: every combination of active constraints is solved with the
    closed form and checked against the KKT conditions (eqs. 80–83), keeping the feasible one of least
    cost, as Schmit & Okada do. Beyond that (2^m too many) the same convex QP is solved by CasADi's
    active-set QP solver ``qrqp``; a strictly convex QP has one solution, so both routes agree. qrqp can
    stop at its iteration limit at a point that is not optimal (seen on 3 of 300 random QPs,
    tests/test_properties.py): its answer is checked against the KKT conditions and, if it fails them,
    the QP is re-solved by SciPy's SLSQP and the closed form on the constraints SLSQP finds active.
    Constraints that admit no spring raise :class:`InfeasibleStiffnessConstraints` (a ``ValueError``).
    """
    m = Theta.shape[1]
    cost = lambda y: 0.5 * y @ A @ y - Z @ y  # noqa: E731
    if m == 0:
        y = np.linalg.solve(A, Z)
        return y, np.zeros(0), np.zeros(0, bool)
    scale = max(1.0, np.abs(D).max())
    if m <= max_enumerated:
        best = None
        for r in range(m + 1):
            for combo in itertools.combinations(range(m), r):
                active = np.zeros(m, bool)
                active[list(combo)] = True
                try:
                    y, eta = closed_form_spring(A, Z, Theta, D, active)
                except np.linalg.LinAlgError:
                    continue
                slack = Theta.T @ y + D
                if np.any(slack > tol * scale) or np.any(eta < -tol * scale):
                    continue
                c = cost(y)
                if best is None or c < best[0] - 1e-14 * abs(c):
                    full = np.zeros(m)
                    full[active] = eta
                    best = (c, y, full, active)
        if best is not None:
            return best[1], best[2], best[3]
    qp = ca.conic("spring_qp", "qrqp", {"h": ca.Sparsity.dense(A.shape[0], A.shape[0]),
                                         "a": ca.Sparsity.dense(m, A.shape[0])},
                  {"print_iter": False, "print_header": False, "error_on_fail": False})
    sol = qp(h=A, g=-Z, a=Theta.T, lba=-np.inf, uba=-D)
    y = np.asarray(sol["x"]).ravel()
    eta = np.maximum(np.asarray(sol["lam_a"]).ravel(), 0.0)
    if _satisfies_kkt(A, Z, Theta, D, y, eta, 1e-7 * (1 + np.abs(Z).max() + scale)):
        return y, eta, eta > tol * scale
    return _slsqp_spring_qp(A, Z, Theta, D, y, tol * scale)


def _satisfies_kkt(A, Z, Theta, D, y, eta, tol: float) -> bool:
    """Stationarity, primal and dual feasibility and complementarity of min ½yᵀAy − Zᵀy, Θᵀy + D ≤ 0."""
    slack = Theta.T @ y + D
    return bool(np.abs(A @ y - Z + Theta @ eta).max() <= tol and slack.max() <= tol and eta.min() >= -tol
                and np.abs(eta * slack).max() <= tol * max(1.0, np.abs(eta).max()))


def _slsqp_spring_qp(A, Z, Theta, D, start, tol: float):
    """The convex spring QP by SLSQP, then the closed form on its active constraints (exact y and η)."""
    from scipy.optimize import minimize

    res = minimize(lambda y: 0.5 * y @ A @ y - Z @ y, start, jac=lambda y: A @ y - Z, method="SLSQP",
                   constraints=[{"type": "ineq", "fun": lambda y: -(Theta.T @ y + D), "jac": lambda y: -Theta.T}],
                   options={"ftol": 1e-14, "maxiter": 1000})
    slack = Theta.T @ res.x + D
    if slack.max() > 1e-6 * max(1.0, np.abs(D).max()):
        raise InfeasibleStiffnessConstraints(f"the stiffness constraints admit no spring (SLSQP: {res.message}; "
                                             f"worst violation {slack.max():.3g})")
    active = slack > -1e-7 * max(1.0, np.abs(D).max())
    y, eta_active = closed_form_spring(A, Z, Theta, D, active)
    eta = np.zeros(Theta.shape[1])
    eta[active] = eta_active
    return y, eta, eta > tol
