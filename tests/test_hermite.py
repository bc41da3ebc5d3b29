"""Cubic Hermite basis (Schmit & Okada 2013, eqs. 15–29, 64–69): interpolation, C¹, ρ(q_max) = 1."""

import casadi as ca
import numpy as np

from springocp.numerics.hermite import hermite_basis, hermite_values, node_parameters


def test_interpolates_node_values_and_slopes():
    lo, hi, n = -1.0, 2.0, 6
    nodes = np.linspace(lo, hi, n + 1)
    rng = np.random.default_rng(0)
    f, s = rng.normal(size=n + 1), rng.normal(size=n + 1)
    y = node_parameters(f, s, (hi - lo) / n)
    np.testing.assert_allclose(hermite_values(y, nodes, lo, hi, n), f, atol=1e-13)
    np.testing.assert_allclose(hermite_values(y, nodes, lo, hi, n, 1), s, atol=1e-12)


def test_reproduces_cubics_exactly():
    lo, hi, n = 0.0, 3.0, 5
    p = np.poly1d([0.7, -1.2, 0.3, 2.0])
    nodes = np.linspace(lo, hi, n + 1)
    y = node_parameters(p(nodes), p.deriv()(nodes), (hi - lo) / n)
    x = np.linspace(lo, hi, 101)
    for d, poly in enumerate((p, p.deriv(), p.deriv(2))):
        np.testing.assert_allclose(hermite_values(y, x, lo, hi, n, d), poly(x), atol=1e-11)


def test_c1_continuity_across_nodes():
    lo, hi, n = 0.0, 1.0, 4
    y = np.random.default_rng(1).normal(size=2 * (n + 1))
    eps = 1e-9
    for node in np.linspace(lo, hi, n + 1)[1:-1]:
        for d in (0, 1):
            left = hermite_values(y, node - eps, lo, hi, n, d)
            right = hermite_values(y, node + eps, lo, hi, n, d)
            assert abs(left - right) < 1e-6


def test_rho_at_upper_end_is_one():
    lo, hi, n = -2.0, 2.0, 4
    psi = hermite_basis(hi, lo, hi, n)
    expected = np.zeros(2 * (n + 1))
    expected[-2] = 1.0  # α(1) = 1 on the last node value, everything else 0 (eq. 21: ρ(q_max) = 1)
    np.testing.assert_allclose(psi, expected)
    np.testing.assert_allclose(hermite_basis(lo, lo, hi, n)[:2], [1.0, 0.0])


def test_symbolic_matches_numeric_and_finite_differences():
    lo, hi, n = -1.0, 1.0, 5
    y = np.random.default_rng(2).normal(size=2 * (n + 1))
    q = ca.SX.sym("q")
    f = ca.Function("f", [q], [hermite_values(y, q, lo, hi, n)])
    df = ca.Function("df", [q], [ca.jacobian(hermite_values(y, q, lo, hi, n), q)])
    for x in np.linspace(lo + 0.013, hi - 0.013, 17):
        assert abs(float(f(x)) - hermite_values(y, x, lo, hi, n)) < 1e-13
        fd = (hermite_values(y, x + 1e-6, lo, hi, n) - hermite_values(y, x - 1e-6, lo, hi, n)) / 2e-6
        assert abs(float(df(x)) - fd) < 1e-6
