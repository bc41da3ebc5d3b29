"""Property tests (Hypothesis, issue 11 item 5): laws of the numerical core, each checked against a
computation that shares no code with the implementation.

- Hermite interpolation against ``scipy.interpolate.CubicHermiteSpline`` (values, slopes, C¹ across nodes,
  cubics reproduced exactly);
- spring bases Ψ(q)ᵀp against direct evaluations (SciPy spline, NumPy Legendre series, ``numpy.interp``),
  derivatives against finite differences, the curvature Gram matrix against a dense midpoint quadrature;
- the closed-form spring against dense least squares (``numpy.linalg.lstsq`` on weighted rows, curvature
  and ridge rows), with stiffness constraints against the KKT conditions;
- the CasADi RNEA, mass matrix, bias and forward dynamics of random chains against Pinocchio's
  ``rnea``/``crba``/``nonLinearEffects``/``aba``;
- the ``kind: system`` schema: load → dump → load is the identity on random valid files; random invalid
  files give one ``key.path: message`` line and ``springocp check`` exit status 2.

Budget: every test sets ``max_examples`` and ``deadline=None``; the module runs in well under 30 s.
"""

from __future__ import annotations

import contextlib
import copy
import io
import math
import os
import tempfile
from pathlib import Path

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest
import yaml
from hypothesis import HealthCheck, Phase, assume, given, settings
from hypothesis import strategies as st
from hypothesis.configuration import set_hypothesis_home_dir
from scipy.interpolate import CubicHermiteSpline
from scipy.optimize import linprog

from springocp.model.robot import ChainBody, ChainJoint, Robot
from springocp.model.springs import make_spring_basis
from springocp.numerics.hermite import hermite_polynomials, hermite_values, node_parameters
from springocp.problem import ProblemError, validate_problem
from springocp.transcription.spring_elimination import (
    banded_ldl_solve,
    closed_form_spring,
    spring_normal_equations,
    spring_qp_active_set,
)

# Hypothesis' caches go to the temporary folder, not a .hypothesis/ folder in the work tree
set_hypothesis_home_dir(Path(tempfile.gettempdir()) / "springocp-hypothesis")
# `make mutation` sets SPRINGOCP_HYPOTHESIS=mutation: report the first failing example without shrinking it
# (a mutant only has to fail, and shrinking is what costs time)
settings.register_profile("mutation", phases=[Phase.explicit, Phase.reuse, Phase.generate], print_blob=False)
if os.environ.get("SPRINGOCP_HYPOTHESIS"):
    settings.load_profile(os.environ["SPRINGOCP_HYPOTHESIS"])
# database=None: no .hypothesis/ folder in the work tree; examples are still reproducible (derandomize
# off, but a failure prints the falsifying example)
FAST = settings(max_examples=40, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
SLOWER = settings(max_examples=15, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])

finite = st.floats(min_value=-5.0, max_value=5.0, allow_nan=False, allow_infinity=False)


@st.composite
def ranges(draw):
    lo = draw(st.floats(min_value=-2.0, max_value=2.0))
    width = draw(st.floats(min_value=0.2, max_value=3.0))
    return lo, lo + width


def _interior_points(lo, hi, n_intervals, count, rng):
    """Points strictly inside intervals (away from nodes by 5 % of h), for finite differences."""
    h = (hi - lo) / n_intervals
    j = rng.integers(0, n_intervals, count)
    return lo + h * (j + rng.uniform(0.05, 0.95, count))


# --- Hermite interpolation ---------------------------------------------------------------------------
@FAST
@given(rng_=ranges(), n=st.integers(1, 6), data=st.data())
def test_hermite_matches_scipy_spline_and_is_c1(rng_, n, data):
    lo, hi = rng_
    values = np.array(data.draw(st.lists(finite, min_size=n + 1, max_size=n + 1)))
    slopes = np.array(data.draw(st.lists(finite, min_size=n + 1, max_size=n + 1)))
    h = (hi - lo) / n
    nodes = np.linspace(lo, hi, n + 1)
    y = node_parameters(values, slopes, h)
    ref = CubicHermiteSpline(nodes, values, slopes)
    scale = 1 + np.abs(values).max() + np.abs(slopes).max() * h

    # nodes and slopes reproduced
    np.testing.assert_allclose(hermite_values(y, nodes, lo, hi, n), values, atol=1e-12 * scale)
    np.testing.assert_allclose(hermite_values(y, nodes, lo, hi, n, 1), slopes, atol=1e-9 * scale / h)
    # everywhere: value, slope and curvature of the one cubic per interval
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1)))
    xs = rng.uniform(lo, hi, 50)
    for d in (0, 1, 2):
        np.testing.assert_allclose(hermite_values(y, xs, lo, hi, n, d), ref(xs, d), atol=1e-9 * scale / h**d)
    # C¹ across interior nodes: left and right limits of value and slope agree
    eps = 1e-7 * h
    for x in nodes[1:-1]:
        left, right = hermite_values(y, np.array([x - eps, x + eps]), lo, hi, n)
        dl, dr = hermite_values(y, np.array([x - eps, x + eps]), lo, hi, n, 1)
        assert abs(left - right) <= 1e-5 * scale
        assert abs(dl - dr) <= 1e-4 * scale / h**2 * h + 1e-6 * scale / h
    # derivatives against central finite differences inside the intervals
    xi = _interior_points(lo, hi, n, 20, rng)
    fd = 1e-6 * h
    for d in (1, 2):
        num = (hermite_values(y, xi + fd, lo, hi, n, d - 1) - hermite_values(y, xi - fd, lo, hi, n, d - 1)) / (2 * fd)
        np.testing.assert_allclose(hermite_values(y, xi, lo, hi, n, d), num, atol=1e-5 * scale / h**d)
    # the CasADi path gives the same numbers, at the ends and extrapolated beyond them too
    xsym = ca.SX.sym("x")
    ends = np.array([lo - 0.3 * h, lo, hi, hi + 0.3 * h, *xs[:3]])
    for d in (0, 1, 2):
        f = ca.Function("f", [xsym], [hermite_values(ca.DM(y), xsym, lo, hi, n, d)])
        np.testing.assert_allclose([float(f(x)) for x in ends], ref(ends, d), atol=1e-9 * scale / h**d)


@FAST
@given(rho=st.floats(-0.5, 1.5))
def test_hermite_polynomials_are_the_unit_interval_basis(rho):
    """(α, β, γ, δ) (eqs. 17–20, the default ``derivative=0``) and their derivatives are the cubics with
    unit value at the right/left node or unit slope there, as SciPy builds them on [0, 1]."""
    unit = {"alpha": ([0, 1], [0, 0]), "beta": ([1, 0], [0, 0]), "gamma": ([0, 0], [0, 1]),
            "delta": ([0, 0], [1, 0])}
    refs = [CubicHermiteSpline([0.0, 1.0], *unit[k]) for k in ("alpha", "beta", "gamma", "delta")]
    np.testing.assert_allclose(hermite_polynomials(rho), [r(rho) for r in refs], atol=1e-12)
    for d in (0, 1, 2):
        np.testing.assert_allclose(hermite_polynomials(rho, d), [r(rho, d) for r in refs], atol=1e-12)
    with pytest.raises(ValueError, match=r"^derivative must be 0, 1 or 2$"):
        hermite_polynomials(rho, 3)


@FAST
@given(rng_=ranges(), n=st.integers(1, 6), coeffs=st.lists(finite, min_size=4, max_size=4))
def test_hermite_reproduces_cubics_exactly(rng_, n, coeffs):
    lo, hi = rng_
    cubic = np.polynomial.Polynomial(coeffs)
    h = (hi - lo) / n
    nodes = np.linspace(lo, hi, n + 1)
    y = node_parameters(cubic(nodes), cubic.deriv()(nodes), h)
    xs = np.linspace(lo - 0.3 * h, hi + 0.3 * h, 97)  # the end intervals extrapolate the same cubic
    scale = 1 + np.abs(cubic(xs)).max()
    for d in (0, 1, 2):
        np.testing.assert_allclose(hermite_values(y, xs, lo, hi, n, d), cubic.deriv(d)(xs),
                                   atol=1e-9 * scale / min(h, 1) ** d)


# --- spring bases --------------------------------------------------------------------------------------
@st.composite
def spring_bases(draw, kinds=("hermite", "polynomial", "nodal", "linear")):
    kind = draw(st.sampled_from(kinds))
    lo, hi = draw(ranges())
    if kind in ("hermite", "nodal"):
        return make_spring_basis(kind, lo, hi, intervals=draw(st.integers(1, 6)))
    if kind == "polynomial":
        return make_spring_basis(kind, lo, hi, order=draw(st.integers(0, 7)))
    return make_spring_basis(kind, lo, hi)


def direct_values(basis, p, q, derivative=0):
    """w^{(d)}(q) computed without springocp: SciPy spline, NumPy Legendre series, numpy.interp."""
    p = np.asarray(p, float)
    if basis.kind == "hermite":
        h = (basis.hi - basis.lo) / basis.intervals
        spline = CubicHermiteSpline(basis.nodes, p[0::2], p[1::2] / h)
        return spline(q, derivative)
    if basis.kind in ("polynomial", "linear"):
        c, r = (basis.hi + basis.lo) / 2, (basis.hi - basis.lo) / 2
        coef = np.polynomial.legendre.legder(p, derivative) if derivative else p
        return np.polynomial.legendre.legval((q - c) / r, coef) / r**derivative
    # nodal, inside [lo, hi]
    if derivative == 0:
        return np.interp(q, basis.nodes, p)
    if derivative == 1:
        h = (basis.hi - basis.lo) / basis.intervals
        j = np.clip(np.floor((q - basis.lo) / h), 0, basis.intervals - 1).astype(int)
        return (p[j + 1] - p[j]) / h
    return np.zeros_like(q)


@FAST
@given(basis=spring_bases(), data=st.data())
def test_spring_basis_values_and_derivatives(basis, data):
    p = np.array(data.draw(st.lists(finite, min_size=basis.n_params, max_size=basis.n_params)))
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1)))
    lo, hi = basis.lo, basis.hi
    scale = 1 + np.abs(p).sum()
    L = hi - lo
    q = rng.uniform(lo, hi, 40)
    np.testing.assert_allclose(basis.values(p, q), direct_values(basis, p, q), atol=1e-9 * scale)
    np.testing.assert_allclose(basis.evaluate(q) @ p, basis.values(p, q), atol=1e-12 * scale)
    np.testing.assert_allclose(basis.values(p, float(q[0])), direct_values(basis, p, q[:1])[0], atol=1e-9 * scale)
    # derivatives: against the direct evaluation and against finite differences of the level below
    n_int = basis.intervals if basis.kind in ("hermite", "nodal") else 1
    qi = _interior_points(lo, hi, n_int, 20, rng)
    step = 1e-6 * L / n_int
    top = 1 if basis.kind == "nodal" else 2
    for d in range(1, top + 1):
        tol = 1e-4 * scale * (n_int / L) ** d * (1 + basis.order) ** (2 * d)
        np.testing.assert_allclose(basis.values(p, qi, d), direct_values(basis, p, qi, d), atol=1e-7 * tol)
        fd = (basis.values(p, qi + step, d - 1) - basis.values(p, qi - step, d - 1)) / (2 * step)
        np.testing.assert_allclose(basis.values(p, qi, d), fd, atol=tol)
    # the CasADi path
    qs = ca.SX.sym("q")
    f = ca.Function("w", [qs], [basis.values(ca.DM(p), qs)])
    np.testing.assert_allclose([float(f(x)) for x in q[:4]], basis.values(p, q[:4]), atol=1e-9 * scale)


def dense_curvature_gram(basis, points_per_interval=400):
    """1/L ∫ Ψ''Ψ''ᵀ dq by a composite midpoint rule (Richardson-extrapolated from n and 2n points per
    interval, O(h⁴)), each column of Ψ'' from :func:`direct_values`."""
    coarse = _midpoint_gram(basis, points_per_interval)
    fine = _midpoint_gram(basis, 2 * points_per_interval)
    return (4 * fine - coarse) / 3


def _midpoint_gram(basis, points_per_interval):
    n_int = basis.intervals if basis.kind == "hermite" else 1
    edges = np.linspace(basis.lo, basis.hi, n_int + 1)
    h = (basis.hi - basis.lo) / n_int
    mid = (np.arange(points_per_interval) + 0.5) / points_per_interval
    xs = (edges[:-1, None] + h * mid[None, :]).ravel()
    eye = np.eye(basis.n_params)
    B = np.stack([direct_values(basis, eye[k], xs, 2) for k in range(basis.n_params)], axis=1)
    return B.T @ B * (h / points_per_interval) / (basis.hi - basis.lo)


@FAST
@given(basis=spring_bases(), data=st.data())
def test_curvature_gram_against_dense_quadrature(basis, data):
    G = basis.curvature_gram()
    assert G.shape == (basis.n_params,) * 2
    np.testing.assert_allclose(G, G.T, atol=1e-12 * (1 + np.abs(G).max()))
    p = np.array(data.draw(st.lists(finite, min_size=basis.n_params, max_size=basis.n_params)))
    if basis.kind == "nodal":  # the documented discrete analogue: Σ (Δ²p)² / Δq³ / L
        h = (basis.hi - basis.lo) / basis.intervals
        expected = np.sum(np.diff(p, 2) ** 2) / h**3 / (basis.hi - basis.lo)
        assert p @ G @ p == pytest.approx(expected, rel=1e-9, abs=1e-12)
    else:
        dense = dense_curvature_gram(basis)
        np.testing.assert_allclose(G, dense, rtol=1e-4, atol=1e-4 * np.abs(dense).max() + 1e-12)
    # a straight line has no curvature; the quadratic form is never negative
    line = (basis.evaluate(np.array([basis.lo, basis.hi])))  # noqa: F841 - kinds differ; use the law below
    a, b = data.draw(finite), data.draw(finite)
    if basis.kind == "hermite":
        h = (basis.hi - basis.lo) / basis.intervals
        p_line = node_parameters(a + b * basis.nodes, np.full(basis.intervals + 1, b), h)
    elif basis.kind == "nodal":
        p_line = a + b * basis.nodes
    else:
        p_line = np.zeros(basis.n_params)
        p_line[: min(2, basis.n_params)] = [a, b][: basis.n_params]
    assert abs(p_line @ G @ p_line) <= 1e-9 * (1 + np.abs(G).max()) * (1 + a * a + b * b)
    assert p @ G @ p >= -1e-9 * (1 + np.abs(G).max()) * (1 + p @ p)
    # the declared bandwidth holds
    i, j = np.indices(G.shape)
    assert np.all(G[np.abs(i - j) > basis.bandwidth] == 0)


# --- closed-form spring --------------------------------------------------------------------------------
def _sym_sqrt(M):
    w, V = np.linalg.eigh((M + M.T) / 2)
    return (V * np.sqrt(np.clip(w, 0, None))) @ V.T


@FAST
@given(basis=spring_bases(), data=st.data())
def test_closed_form_spring_equals_dense_least_squares(basis, data):
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1)))
    n_pts = data.draw(st.integers(3, 60))
    lam = data.draw(st.sampled_from([0.0, 1e-3, 0.1, 1.0]))
    eps = data.draw(st.sampled_from([1e-6, 1e-3, 1e-1]))
    # a random trajectory (positions may leave intervals unvisited: the ridge defines y there)
    t = np.sort(rng.uniform(0, 1, n_pts))
    q = basis.lo + (basis.hi - basis.lo) * (0.5 + 0.5 * np.sin(2 * np.pi * rng.uniform(0.3, 2) * t + rng.uniform(0, 6)))
    u0 = rng.normal(size=n_pts) * 10
    w = rng.uniform(0.1, 2.0, n_pts) * rng.uniform(0.1, 3.0)
    Gamma = basis.curvature_gram()
    R = eps * np.diag(rng.uniform(0.5, 2.0, basis.n_params))
    gram = lam * Gamma + R
    Psi = basis.evaluate(q).T
    A, Z, K = spring_normal_equations(Psi, u0, w, gram)
    y, eta = closed_form_spring(A, Z)
    assert eta.size == 0
    # dense least squares: √w Ψᵀ y ≈ √w u₀, √λ Γ^{1/2} y ≈ 0, R^{1/2} y ≈ 0
    rows = np.vstack([np.sqrt(w)[:, None] * direct_values_matrix(basis, q),
                      np.sqrt(lam) * _sym_sqrt(Gamma), np.sqrt(R)])
    rhs = np.concatenate([np.sqrt(w) * u0, np.zeros(2 * basis.n_params)])
    y_ls = np.linalg.lstsq(rows, rhs, rcond=None)[0]
    cond = np.linalg.cond(A)
    assume(cond < 1e10)
    tol = 1e-12 * cond * (1 + np.abs(y_ls).max())
    np.testing.assert_allclose(y, y_ls, atol=max(tol, 1e-8 * (1 + np.abs(y_ls).max())))
    np.testing.assert_allclose(K, (Psi * w) @ Psi.T, atol=1e-12 * (1 + np.abs(K).max()))
    # the banded LDLᵀ and the unconstrained QP route agree
    y_band = banded_ldl_solve(A, Z[:, None], basis.bandwidth)[:, 0]
    np.testing.assert_allclose(y_band, y_ls, atol=max(tol, 1e-8 * (1 + np.abs(y_ls).max())))
    y_qp, _, _ = spring_qp_active_set(A, Z, np.zeros((basis.n_params, 0)), np.zeros(0))
    np.testing.assert_allclose(y_qp, y_ls, atol=max(tol, 1e-8 * (1 + np.abs(y_ls).max())))
    # the CasADi path of the normal equations
    As, Zs, _ = spring_normal_equations(ca.DM(Psi), ca.DM(u0), w, gram)
    np.testing.assert_allclose(np.asarray(As), A, atol=1e-10 * (1 + np.abs(A).max()))
    np.testing.assert_allclose(np.asarray(Zs).ravel(), Z, atol=1e-10 * (1 + np.abs(Z).max()))


def direct_values_matrix(basis, q):
    eye = np.eye(basis.n_params)
    return np.stack([direct_values(basis, eye[k], q) for k in range(basis.n_params)], axis=1)


@FAST
@given(n=st.integers(2, 6), m=st.integers(1, 4), data=st.data())
def test_constrained_spring_satisfies_kkt(n, m, data):
    """min ½yᵀAy − Zᵀy s.t. Θᵀy + D ≤ 0: the enumerated active set and the QP route satisfy the KKT
    conditions, checked directly (stationarity, feasibility, η ≥ 0, complementarity)."""
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1)))
    B = rng.normal(size=(n, n))
    A = B @ B.T + 0.5 * np.eye(n)
    Z = rng.normal(size=n) * 3
    Theta = rng.normal(size=(n, m))
    D = rng.normal(size=m) - 0.5
    # only feasible sets {Θᵀy + D ≤ 0} have a solution (the library raises ValueError otherwise)
    assume(linprog(np.zeros(n), A_ub=Theta.T, b_ub=-D - 1e-6, bounds=[(None, None)] * n).status == 0)
    _assert_kkt(A, Z, Theta, D, *spring_qp_active_set(A, Z, Theta, D, max_enumerated=12)[:2])
    _assert_kkt(A, Z, Theta, D, *spring_qp_active_set(A, Z, Theta, D, max_enumerated=0)[:2])  # the QP route


def _assert_kkt(A, Z, Theta, D, y, eta):
    s = 1 + np.abs(Z).max() + np.abs(D).max()
    np.testing.assert_allclose(A @ y - Z + Theta @ eta, 0, atol=1e-6 * s)
    assert np.all(Theta.T @ y + D <= 1e-6 * s)
    assert np.all(eta >= -1e-9)
    np.testing.assert_allclose(eta * (Theta.T @ y + D), 0, atol=1e-6 * s * s)


def test_constrained_spring_qp_route_satisfies_kkt():
    """Found by the property test above with ``max_enumerated=0`` (the route taken beyond 12 constraints):
    on this 2-parameter, 3-constraint QP qrqp reports 'Maximum number of iterations reached' and its point
    violated Θᵀy + D ≤ 0 by 0.20; the enumeration (and SciPy's SLSQP) find y = (2.2944, 1.9236). Fixed:
    qrqp's answer is KKT-checked and re-solved by SLSQP when it fails."""
    rng = np.random.default_rng(69)
    n, m = rng.integers(2, 7), rng.integers(1, 5)
    B = rng.normal(size=(n, n))
    A, Z = B @ B.T + 0.5 * np.eye(n), rng.normal(size=n) * 3
    Theta, D = rng.normal(size=(n, m)), rng.normal(size=m) - 0.5
    _assert_kkt(A, Z, Theta, D, *spring_qp_active_set(A, Z, Theta, D, max_enumerated=12)[:2])
    _assert_kkt(A, Z, Theta, D, *spring_qp_active_set(A, Z, Theta, D, max_enumerated=0)[:2])
    np.testing.assert_allclose(spring_qp_active_set(A, Z, Theta, D, max_enumerated=0)[0], [2.2944, 1.9236], atol=1e-4)


def test_infeasible_stiffness_constraints_are_refused():
    """Θᵀy + D ≤ 0 with y₀ ≤ −1 and y₀ ≥ 1: no spring; the QP route says so instead of returning a point."""
    A, Z = np.eye(2), np.zeros(2)
    Theta, D = np.array([[1.0, -1.0], [0.0, 0.0]]), np.array([1.0, 1.0])
    with pytest.raises(ValueError, match="admit no spring"):
        spring_qp_active_set(A, Z, Theta, D, max_enumerated=0)


# --- RNEA / CRBA / ABA -------------------------------------------------------------------------------
unit = st.lists(st.floats(-1, 1), min_size=3, max_size=3).filter(lambda v: np.linalg.norm(v) > 0.2)
small = st.lists(st.floats(-0.5, 0.5), min_size=3, max_size=3).map(tuple)
angles = st.lists(st.floats(-math.pi, math.pi), min_size=3, max_size=3).map(tuple)


@st.composite
def chains(draw):
    n = draw(st.integers(1, 4))
    joints = []
    for i in range(n):
        axis = draw(st.one_of(st.sampled_from([(1, 0, 0), (0, 1, 0), (0, 0, 1), (0, 0, -1)]), unit.map(tuple)))
        Lw = np.array(draw(st.lists(st.floats(-0.3, 0.3), min_size=9, max_size=9))).reshape(3, 3)
        inertia = Lw @ Lw.T + draw(st.floats(1e-3, 0.1)) * np.eye(3)
        body = ChainBody(mass=draw(st.floats(0.1, 5.0)), com=draw(small), inertia=inertia)
        parent = None if i == 0 else draw(st.sampled_from([None] + [f"j{k}" for k in range(i)]))
        joints.append(ChainJoint(f"j{i}", draw(st.sampled_from(["revolute", "prismatic"])), axis,
                                 xyz=draw(small), rpy=draw(angles), body=body, parent=parent))
    gravity = tuple(draw(st.lists(st.floats(-10, 10), min_size=3, max_size=3)))
    return joints, gravity


def _depth_first(model) -> bool:
    """Joints numbered depth first: every joint's parent is the previous joint or one of its ancestors."""
    for i in range(2, model.njoints):
        ancestors, k = set(), i - 1
        while k > 0:
            ancestors.add(k)
            k = model.parents[k]
        if model.parents[i] != 0 and model.parents[i] not in ancestors:
            return False
    return True


@SLOWER
@given(chain=chains(), data=st.data())
def test_rnea_crba_aba_against_pinocchio(chain, data):
    joints, gravity = chain
    robot = Robot.from_chain(joints, gravity=gravity)
    model = robot.model
    pdata = model.createData()
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1)))
    nq = robot.nq
    for _ in range(3):
        q, v, a = rng.uniform(-2, 2, nq), rng.uniform(-2, 2, nq), rng.uniform(-3, 3, nq)
        tau = np.asarray(robot.inverse_dynamics(q, v, a)).ravel()
        M = np.asarray(robot.mass_matrix(q))
        h = np.asarray(robot.bias_torque(q, v)).ravel()
        s = 1 + np.abs(tau).max()
        np.testing.assert_allclose(tau, pin.rnea(model, pdata, q, v, a), atol=1e-9 * s)
        # M column by column from pinocchio.rnea (no gravity, no velocity, unit accelerations)
        no_g = model.copy()
        no_g.gravity.linear = np.zeros(3)
        M_cols = np.stack([pin.rnea(no_g, no_g.createData(), q, np.zeros(nq), e) for e in np.eye(nq)], axis=1)
        np.testing.assert_allclose(M, M_cols, atol=1e-9 * (1 + np.abs(M_cols).max()))
        if _depth_first(model):  # crba needs each subtree contiguous in v (a precondition of Pinocchio's)
            M_pin = pin.crba(model, pdata, q)
            M_pin = np.triu(M_pin) + np.triu(M_pin, 1).T
            np.testing.assert_allclose(M, M_pin, atol=1e-9 * (1 + np.abs(M_pin).max()))
        np.testing.assert_allclose(h, pin.nonLinearEffects(model, pdata, q, v), atol=1e-9 * s)
        np.testing.assert_allclose(M @ a + h, tau, atol=1e-9 * s)  # M q̈ + h = τ
        acc = np.asarray(robot.forward_dynamics(q, v, tau)).ravel()
        cond = np.linalg.cond(M)
        np.testing.assert_allclose(acc, a, atol=1e-10 * cond * (1 + np.abs(a).max()))
        np.testing.assert_allclose(acc, pin.aba(model, pdata, q, v, tau), atol=1e-10 * cond * (1 + np.abs(a).max()))


@SLOWER
@given(chain=chains(), data=st.data())
def test_armature_adds_to_the_mass_matrix_diagonal(chain, data):
    joints, gravity = chain
    robot = Robot.from_chain(joints, gravity=gravity)
    arm = np.array(data.draw(st.lists(st.floats(0.0, 2.0), min_size=robot.nq, max_size=robot.nq)))
    heavy = robot.with_armature(arm)
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1)))
    q, v, a = rng.uniform(-2, 2, robot.nq), rng.uniform(-2, 2, robot.nq), rng.uniform(-3, 3, robot.nq)
    tau = np.asarray(heavy.inverse_dynamics(q, v, a)).ravel()
    s = 1 + np.abs(tau).max()
    np.testing.assert_allclose(tau, np.asarray(robot.inverse_dynamics(q, v, a)).ravel() + arm * a, atol=1e-9 * s)
    np.testing.assert_allclose(np.asarray(heavy.mass_matrix(q)), np.asarray(robot.mass_matrix(q)) + np.diag(arm),
                               atol=1e-9 * s)
    np.testing.assert_allclose(tau, pin.rnea(heavy.model, heavy.model.createData(), q, v, a), atol=1e-9 * s)


# --- the kind: system schema -----------------------------------------------------------------------------
URDF = str(Path(__file__).resolve().parents[1] / "problems" / "robots" / "two_link_planar.urdf")
pos = st.floats(min_value=0.01, max_value=100.0, allow_nan=False)


@st.composite
def actuators(draw, rigid: bool):
    if rigid:
        out = {"model": "torque_source"}
        if draw(st.booleans()):
            out["torque_max"] = draw(pos)
        return out
    model = draw(st.sampled_from(["velocity_source", "pt1", "pt2"]))
    out = {"model": model, "velocity_max": draw(pos)}
    if draw(st.booleans()):
        out["velocity_min"] = -draw(pos)
    if model in ("pt1", "pt2"):
        out["inertia"], out["kp"] = draw(pos), draw(pos)
    if model == "pt2":
        out["kd"] = draw(st.floats(0, 10))
        out["torque_feedback"] = draw(st.booleans())
        if draw(st.booleans()):
            out["torque_max"] = draw(pos)
    return out


@st.composite
def series_elements(draw, allow_basis: bool):
    model = draw(st.sampled_from(["linear", "variable_linear", "qa"] + (["basis"] if allow_basis else [])))
    if model == "linear":
        out = {"model": "linear", "stiffness": draw(pos)}
        if draw(st.booleans()):
            out["deflection_max"] = draw(pos)
        return out
    if model == "variable_linear":
        k_min = draw(pos)
        return {"model": model, "stiffness_min": k_min, "stiffness_max": k_min + draw(pos)}
    if model == "qa":
        out = {"model": "qa", "amplitude": draw(pos), "rate": draw(pos)}
        if draw(st.booleans()):
            out["sigma"] = draw(pos)
        return out
    k_min = draw(pos)
    k_max = k_min + draw(pos)
    return {"model": "basis", "shape": draw(st.sampled_from(["hermite", "polynomial", "nodal", "linear"])),
            "intervals": draw(st.integers(1, 10)), "order": draw(st.integers(1, 6)),
            "stiffness_min": k_min, "stiffness_max": k_max, "stiffness": (k_min + k_max) / 2,
            "deflection_max": draw(pos)}


@st.composite
def system_problems(draw):
    """Random valid ``kind: system`` mappings for collocation or switching times on the two-link arm."""
    method = draw(st.sampled_from(["collocation", "switching_times"]))
    joints = draw(st.sampled_from([["shoulder"], ["elbow"], ["shoulder", "elbow"], ["elbow", "shoulder"]]))
    actuation = []
    for j in joints:
        rigid = method == "collocation" and draw(st.booleans())
        entry = {"joint": j, "actuator": draw(actuators(rigid))}
        if not rigid:
            entry["series"] = draw(series_elements(allow_basis=method == "collocation"))
        if draw(st.booleans()):
            entry["parallel"] = {"type": "given", "stiffness": draw(st.floats(0, 50)), "rest": draw(finite)}
        actuation.append(entry)
    first_linear = actuation[0].get("series", {}).get("model") == "linear"
    kinds = ["final_time", "free"] + (["half_periods"] if first_linear else [])
    kind = draw(st.sampled_from(kinds))
    if kind == "final_time":
        duration = {"final_time": draw(pos)}
    elif kind == "half_periods":
        duration = {"half_periods": draw(st.integers(1, 5))}
    else:
        t_min = draw(pos)
        duration = {"final_time_min": t_min, "final_time_max": t_min + draw(pos)}
    phase = {"duration": duration}
    if draw(st.booleans()):
        phase["initial_q"] = {j: draw(finite) for j in joints}
    cost = draw(st.lists(st.sampled_from([
        {"term": "final_joint_speed", "joint": joints[0]},
        {"term": "final_frame_speed", "frame": "hand"},
        {"term": "final_frame_speed", "frame": "hand", "direction": [1.0, 0.0, 0.0]},
        {"term": "effort", "weight": 1e-3},
        {"term": "duration", "weight": 0.5},
    ]), min_size=1, max_size=3))
    cost = [copy.deepcopy(c) for c in cost]  # sampled_from hands out the same dicts: no sharing
    transcription = {"method": method}
    if method == "collocation":
        transcription["collocation"] = {"method": draw(st.sampled_from(["hermite_simpson", "radau"])),
                                        "intervals": draw(st.integers(4, 500)), "degree": draw(st.integers(1, 9)),
                                        "refine_limits": draw(st.booleans())}
    else:
        arcs = draw(st.integers(1, 4))
        motor = (draw(st.lists(st.sampled_from(["max", "min"]), min_size=arcs, max_size=arcs))
                 if draw(st.booleans()) else {"arcs": arcs, "first": draw(st.sampled_from(["max", "min"]))})
        switching = {"motor": motor, "steps_per_arc": draw(st.integers(1, 80))}
        if any(a["series"]["model"] == "variable_linear" or (a["series"]["model"] == "qa" and "sigma" not in
                                                                a["series"]) for a in actuation):
            switching["stiffness"] = draw(st.lists(st.sampled_from(["max", "min"]), min_size=arcs, max_size=arcs))
        if draw(st.booleans()):
            switching["durations"] = draw(st.lists(pos, min_size=arcs, max_size=arcs))
        transcription["switching"] = switching
    return {"kind": "system", "name": draw(st.text("abcxyz_", max_size=8)),
            "robot": {"urdf": URDF, "gravity": [0.0, 0.0, draw(st.floats(-10, 0))]},
            "actuation": actuation, "phases": [phase], "cost": cost, "transcription": transcription}


@FAST
@given(data=system_problems())
def test_system_schema_round_trip(data):
    problem = validate_problem(copy.deepcopy(data))
    dumped = problem.model_dump(mode="json")
    again = validate_problem(copy.deepcopy(dumped))
    assert again == problem
    assert again.model_dump(mode="json") == dumped
    # through YAML text too (what `springocp check --expand` prints)
    assert validate_problem(yaml.safe_load(yaml.safe_dump(dumped))) == problem


def _paths(node, prefix=()):
    """Every (path, value) of a mapping/list tree."""
    yield prefix, node
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _paths(v, prefix + (i,))


def _key(path) -> str:
    out = ""
    for part in path:
        out += f"[{part}]" if isinstance(part, int) else ("." if out else "") + str(part)
    return out


def _set(data, path, value):
    node = data
    for part in path[:-1]:
        node = node[part]
    node[path[-1]] = value


#: fields that must be strictly positive (PositiveFloat / PositiveInt / ge ≥ 1) wherever they appear
POSITIVE = {"velocity_max", "inertia", "kp", "torque_max", "stiffness_min", "stiffness_max", "deflection_max",
            "amplitude", "rate", "sigma", "final_time", "final_time_min", "final_time_max", "half_periods",
            "intervals", "steps_per_arc", "arcs", "degree", "order"}
NUMERIC = POSITIVE | {"kd", "weight", "rest", "velocity_min"}


@st.composite
def invalid_problems(draw):
    """(mapping, expected key path) of a valid problem broken in one place."""
    data = draw(system_problems())
    how = draw(st.sampled_from(["unknown", "negative", "type"]))
    nodes = list(_paths(data))
    if how == "unknown":
        dicts = [p for p, v in nodes if isinstance(v, dict) and not (p and p[-1] in ("initial_q",))]
        path = draw(st.sampled_from(dicts))
        key = "zz_" + draw(st.text("abcdefgh", min_size=1, max_size=6))
        node = data
        for part in path:
            node = node[part]
        node[key] = 1.0
        return data, _key(path + (key,))
    leaves = [p for p, v in nodes if p and isinstance(p[-1], str) and p[-1] in (POSITIVE if how == "negative"
                                                                                 else NUMERIC)
              and isinstance(v, (int, float)) and not isinstance(v, bool)]
    assume(leaves)
    path = draw(st.sampled_from(leaves))
    if how == "negative":
        value = -abs(_get(data, path)) - draw(st.sampled_from([0, 1, 2.5]))
        if isinstance(_get(data, path), int):
            value = int(value)
    else:
        value = draw(st.sampled_from(["fast", [1.0, 2.0], {"a": 1}]))
    _set(data, path, value)
    return data, _key(path)


def _get(data, path):
    node = data
    for part in path:
        node = node[part]
    return node


@FAST
@given(case=invalid_problems())
def test_invalid_system_files_give_one_keyed_line(case):
    data, key = case
    with pytest.raises(ProblemError) as info:
        validate_problem(data)
    text = str(info.value)
    assert "\n" not in text
    assert text.startswith(key + ": "), (text, key)
    assert info.value.path == key


@settings(max_examples=10, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=invalid_problems())
def test_cli_check_exits_2_with_one_line(case):
    from springocp.cli import main

    data, key = case
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bad.yaml"
        path.write_text(yaml.safe_dump(data))
        err, out = io.StringIO(), io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
            code = main(["check", str(path)])
    assert code == 2
    lines = err.getvalue().splitlines()
    assert len(lines) == 1, lines
    assert lines[0].startswith(f"springocp: {key}: "), (lines, key)
    assert out.getvalue() == ""


# --- tests added for surviving mutants (docs/testing.md) ------------------------------------------------
@FAST
@given(n=st.integers(2, 6), m=st.integers(1, 3), data=st.data())
def test_closed_form_with_active_set_is_the_equality_constrained_minimum(n, m, data):
    """y*, η of eqs. 84–85 for a given active set solve the KKT system [[A, Θ_a], [Θ_aᵀ, 0]] [y; η] =
    [Z; −D_a] (a dense solve), on NumPy arrays, CasADi DM and SX (banded and generic solves alike)."""
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1)))
    B = rng.normal(size=(n, n))
    A = B @ B.T + 0.5 * np.eye(n)
    Z, Theta, D = rng.normal(size=n), rng.normal(size=(n, m)), rng.normal(size=m)
    active = np.array(data.draw(st.lists(st.booleans(), min_size=m, max_size=m)))
    assume(active.sum() < n)
    idx = np.flatnonzero(active)
    k = idx.size
    kkt = np.block([[A, Theta[:, idx]], [Theta[:, idx].T, np.zeros((k, k))]])
    sol = np.linalg.solve(kkt, np.concatenate([Z, -D[idx]]))
    y_ref, eta_ref = sol[:n], sol[n:]
    y, eta = closed_form_spring(A, Z, Theta, D, active)
    np.testing.assert_allclose(y, y_ref, atol=1e-8 * (1 + np.abs(y_ref).max()))
    np.testing.assert_allclose(eta, eta_ref, atol=1e-8 * (1 + np.abs(sol).max()))
    As, Zs = ca.SX.sym("A", n, n), ca.SX.sym("Z", n)
    for band in (None, n - 1):
        ys, es = closed_form_spring(As, Zs, Theta, D, active, bandwidth=band)
        f = ca.Function("f", [As, Zs], [ys, es])
        yv, ev = f(A, Z)
        np.testing.assert_allclose(np.asarray(yv).ravel(), y_ref, atol=1e-8 * (1 + np.abs(y_ref).max()))
        np.testing.assert_allclose(np.asarray(ev).ravel(), eta_ref, atol=1e-8 * (1 + np.abs(sol).max()))
    y0, e0 = closed_form_spring(ca.DM(A), ca.DM(Z))
    np.testing.assert_allclose(np.asarray(y0).ravel(), np.linalg.solve(A, Z), atol=1e-8 * (1 + np.abs(y_ref).max()))
    assert e0.shape[0] == 0


def test_make_spring_basis_refuses_bad_input():
    with pytest.raises(ValueError, match=r"^unknown spring kind 'cubic'; one of linear, polynomial, hermite, nodal$"):
        make_spring_basis("cubic", 0, 1)
    with pytest.raises(ValueError, match=r"^spring range must have hi > lo$"):
        make_spring_basis("hermite", 1, 1, intervals=2)
    with pytest.raises(ValueError, match=r"^polynomial springs need order >= 0$"):
        make_spring_basis("polynomial", 0, 1)
    with pytest.raises(ValueError, match=r"^polynomial springs need order >= 0$"):
        make_spring_basis("polynomial", 0, 1, order=-1)
    for kind in ("hermite", "nodal"):
        for bad in (None, 0):
            with pytest.raises(ValueError, match=rf"^{kind} springs need intervals >= 1$"):
                make_spring_basis(kind, 0, 1, intervals=bad)
    b = make_spring_basis("polynomial", 0, 2, order=0)
    assert (b.kind, b.lo, b.hi, b.order, b.n_params) == ("polynomial", 0.0, 2.0, 0, 1)
    b = make_spring_basis("linear", -1, 3, order=7)  # linear ignores order
    assert (b.kind, b.order, b.n_params, b.bandwidth) == ("linear", 1, 2, 1)
    b = make_spring_basis("nodal", 0, 1, intervals=1)
    assert (b.n_params, b.bandwidth, list(b.nodes)) == (2, 2, [0.0, 1.0])
    assert isinstance(make_spring_basis("hermite", 0, 1, intervals=3.0).intervals, int)


@FAST
@given(basis=spring_bases(), data=st.data())
def test_spring_basis_casadi_path_matches_numpy_everywhere(basis, data):
    """The symbolic Ψ^{(d)} equals the NumPy one for d = 0, 1, 2, at the nodes, ends and outside the range."""
    p = np.array(data.draw(st.lists(finite, min_size=basis.n_params, max_size=basis.n_params)))
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1)))
    L = basis.hi - basis.lo
    qs = np.concatenate([[basis.lo - 0.2 * L, basis.lo, basis.hi, basis.hi + 0.2 * L],
                         rng.uniform(basis.lo, basis.hi, 4)])
    sym = ca.SX.sym("q")
    for d in (0, 1, 2):
        f = ca.Function("psi", [sym], [basis.evaluate(sym, d)])
        num = basis.evaluate(qs, d)
        got = np.stack([np.asarray(f(x)).ravel() for x in qs])
        np.testing.assert_allclose(got, num, atol=1e-9 * (1 + np.abs(num).max()))
        np.testing.assert_allclose(basis.evaluate(float(qs[1]), d), num[1], atol=1e-12 * (1 + np.abs(num).max()))
    if basis.kind == "nodal":  # piecewise linear: it interpolates the nodes, extrapolates the end pieces
        np.testing.assert_allclose(basis.values(p, basis.nodes), p, atol=1e-12 * (1 + np.abs(p).max()))
        h = L / basis.intervals
        np.testing.assert_allclose(basis.values(p, basis.hi + 0.5 * h), p[-1] + 0.5 * (p[-1] - p[-2]),
                                   atol=1e-12 * (1 + np.abs(p).max()))
        np.testing.assert_allclose(basis.values(p, basis.lo - 0.5 * h), p[0] - 0.5 * (p[1] - p[0]),
                                   atol=1e-12 * (1 + np.abs(p).max()))


@FAST
@given(phi=st.floats(-0.3, 0.3), sigma=st.floats(0.02, 0.3), amplitude=st.floats(1, 80), rate=st.floats(1, 20),
       k=st.floats(0.1, 500))
def test_element_stiffness_is_the_derivative_of_the_torque(phi, sigma, amplitude, rate, k):
    """stiffness_at = ∂τ_J/∂φ by central differences, for the linear, variable and QA elements (CasADi
    and the NumPy twins qa_torque/qa_stiffness)."""
    from springocp.model.elements import LinearSpring, QASpring, VariableLinearSpring, qa_stiffness, qa_torque

    step = 1e-6
    cases = [(LinearSpring(k), []), (VariableLinearSpring(0.5 * k, 2 * k), [k]),
             (QASpring(amplitude, rate, sigma=sigma), []), (QASpring(amplitude, rate), [sigma])]
    for element, w in cases:
        tau = lambda x, e=element, w=w: float(e.torque(ca.DM(x), [ca.DM(v) for v in w]))  # noqa: E731
        fd = (tau(phi + step) - tau(phi - step)) / (2 * step)
        got = float(element.stiffness_at(ca.DM(phi), [ca.DM(v) for v in w]))
        assert got == pytest.approx(fd, rel=1e-5, abs=1e-6 * (1 + abs(fd)))
    assert LinearSpring(k).torque(phi, []) == pytest.approx(k * phi)
    assert float(QASpring(amplitude, rate).torque(ca.DM(phi), [ca.DM(sigma)])) == pytest.approx(
        amplitude * (math.exp(rate * (phi - sigma)) - math.exp(-rate * (phi + sigma))), rel=1e-12, abs=1e-12)
    assert qa_torque(phi, sigma, amplitude, rate) == pytest.approx(
        amplitude * (math.exp(rate * (phi - sigma)) - math.exp(-rate * (phi + sigma))), rel=1e-12, abs=1e-12)
    fd = (qa_torque(phi + step, sigma, amplitude, rate) - qa_torque(phi - step, sigma, amplitude, rate)) / (2 * step)
    assert qa_stiffness(phi, sigma, amplitude, rate) == pytest.approx(fd, rel=1e-5)
    assert QASpring().controls == ("sigma",) and QASpring(sigma=0.1).controls == ()
    assert QASpring(sigma_min=0.01, sigma_max=0.2).control_bounds == ([0.01], [0.2])


nonzero = st.one_of(st.floats(-20, -0.01), st.floats(0.01, 20))


@FAST
@given(tau=nonzero, qd=nonzero, kt=st.floats(0.01, 2), R=st.floats(0.01, 10), i0=st.floats(0, 1),
       n=st.floats(1, 200), eta=st.floats(0.3, 1), eta_b=st.floats(0.3, 1), jm=st.floats(0, 1e-3),
       jt=st.floats(0, 1e-3))
def test_drive_power_against_the_written_out_model(tau, qd, kt, R, i0, n, eta, eta_b, jm, jt):
    """Drive (exact switches): T_m = τ/(C n), C = η motoring (τ q̇ > 0) or 1/η' generating,
    I = T_m/k_t + I₀ sign(q̇), P_el = (I R + k_t n q̇) I (van der Spaa et al. 2019, eqs. 6–7), each
    written out here; the transmission loss (n T_m − τ) q̇ is never negative."""
    from springocp.model.drives import DCMotor, Drive, Transmission

    motor, trans = DCMotor(kt, R, i0, jm), Transmission(n, eta, eta_b, jt)
    drive = Drive(motor, trans)
    C = eta if tau * qd > 0 else 1 / eta_b
    Tm = tau / (C * n)
    current = Tm / kt + i0 * np.sign(qd)
    power = (current * R + kt * n * qd) * current
    assert drive.motor_torque(tau, qd) == pytest.approx(Tm, rel=1e-12)
    assert drive.current(tau, qd) == pytest.approx(current, rel=1e-12, abs=1e-12)
    assert drive.electrical_power(tau, qd) == pytest.approx(power, rel=1e-9, abs=1e-9 * (1 + abs(power)))
    assert drive.joule_power(tau, qd) == pytest.approx(current**2 * R, rel=1e-12)
    assert drive.armature == pytest.approx((jm + jt) * n**2, rel=1e-12)
    assert trans.reflected_inertia() == pytest.approx(jt * n**2, rel=1e-12, abs=1e-300)
    assert motor.voltage(current, n * qd) == pytest.approx(current * R + kt * n * qd, rel=1e-12, abs=1e-12)
    loss = trans.loss_power(tau, qd)
    assert loss == pytest.approx((n * Tm - tau) * qd, rel=1e-9, abs=1e-12 * (1 + abs(tau * qd)))
    assert loss >= -1e-12 * (1 + abs(tau * qd))
    # symbolic twins give the same numbers
    t_s, v_s = ca.SX.sym("t"), ca.SX.sym("v")
    f = ca.Function("p", [t_s, v_s], [drive.electrical_power(t_s, v_s), trans.loss_power(t_s, v_s)])
    p_sym, loss_sym = (float(x) for x in f(tau, qd))
    assert p_sym == pytest.approx(power, rel=1e-9, abs=1e-9 * (1 + abs(power)))
    assert loss_sym == pytest.approx(loss, rel=1e-9, abs=1e-12 * (1 + abs(tau * qd)))


def test_unit_armature_is_not_skipped():
    """armature exactly 1 (the RNEA skips zero armature only): τ gains 1·q̈ (an example Hypothesis rarely draws)."""
    body = ChainBody(1.0, (0.3, 0, 0), np.eye(3) * 0.01)
    robot = Robot.from_chain([ChainJoint("j0", "revolute", (0, 0, 1), body=body),
                              ChainJoint("j1", "prismatic", (1, 0, 0), xyz=(0.3, 0, 0), body=ChainBody(0.5))])
    heavy = robot.with_armature([1.0, 1.0])
    q, v, a = np.array([0.3, 0.1]), np.array([0.5, -0.2]), np.array([1.5, -2.0])
    np.testing.assert_allclose(np.asarray(heavy.inverse_dynamics(q, v, a)).ravel(),
                               pin.rnea(heavy.model, heavy.model.createData(), q, v, a), atol=1e-10)
