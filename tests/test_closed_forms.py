"""Closed-form references on randomized parameters, against an independent evaluation (issue 11, item 4).

``bang_bang.case_a_optimum`` (Haddadin et al. 2011, Sec. 3: q̇(t_f) at t_f = kπ/ω of a link on a linear
spring driven by a velocity source θ̇ = u ∈ [θ̇_min, θ̇_max]) is checked on parameters Hypothesis draws:

- the law it claims (k equal arcs of π/ω alternating between the bounds, ending at the maximum) is
  simulated exactly, by the matrix exponential of the affine ODE ẋ = A x + b u, x = (q, q̇, θ) — no
  springocp code — and must reach the closed form to 1e-9;
- no bang-bang control with k − 1 or k switches anywhere in (0, t_f), from either bound, found by
  Nelder–Mead from several starts on the closed-form harmonic flow (checked against the matrix
  exponential on each drawn case), may beat it (1e-7 relative);
- where the closed form refuses (``None``: bounds not straddling zero, odd k with |θ̇_min| > θ̇_max), it
  must not claim anything.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.linalg import expm
from scipy.optimize import minimize

from springocp.analysis.bang_bang import case_a_optimum


def _arc(x: np.ndarray, u: float, dt: float, stiffness: float, inertia: float) -> np.ndarray:
    """Exact flow of M q̈ = K(θ − q), θ̇ = u over ``dt`` (augmented matrix exponential)."""
    a = np.zeros((4, 4))
    a[0, 1] = 1.0
    a[1, 0], a[1, 2] = -stiffness / inertia, stiffness / inertia
    a[2, 3] = 1.0  # θ̇ = u · (the constant state 1)
    z = expm(a * dt) @ np.array([x[0], x[1], x[2], u])
    return z[:3]


def final_speed(levels: list[float], durations: list[float], stiffness: float, inertia: float) -> float:
    x = np.zeros(3)
    for u, dt in zip(levels, durations):
        x = _arc(x, u, max(dt, 0.0), stiffness, inertia)
    return float(x[1])


def final_speed_harmonic(levels: list[float], durations: list[float], stiffness: float, inertia: float) -> float:
    """The same flow by hand: e = q − θ obeys ë = −ω²e on an arc (θ̈ = 0), so e(t) = e₀cos ωt + (ė₀/ω)sin ωt
    with ė₀ = q̇₀ − u, and q̇ = u + ė; cheap enough for the Nelder–Mead search below."""
    omega = np.sqrt(stiffness / inertia)
    e, qd = 0.0, 0.0
    for u, dt in zip(levels, durations):
        c, s = np.cos(omega * max(dt, 0.0)), np.sin(omega * max(dt, 0.0))
        de = qd - u
        e, de = e * c + de / omega * s, -e * omega * s + de * c
        qd = u + de
    return qd


def _best_bang_bang(k: int, tf: float, vmax: float, vmin: float, stiffness: float, inertia: float) -> float:
    """The best q̇(t_f) found over bang-bang controls with k − 1 or k switches, both first levels."""
    best = -np.inf
    rng = np.random.default_rng(0)
    for switches in {max(k - 1, 0), k}:
        for first in (vmax, vmin):
            levels = [first if j % 2 == 0 else (vmin if first == vmax else vmax) for j in range(switches + 1)]

            def negative(z, levels=levels):
                times = np.sort(np.clip(z, 0.0, tf))
                edges = np.concatenate([[0.0], times, [tf]])
                return -final_speed_harmonic(levels, list(np.diff(edges)), stiffness, inertia)

            if switches == 0:
                best = max(best, -negative(np.zeros(0)))
                continue
            for _ in range(4):
                z0 = np.sort(rng.uniform(0.0, tf, switches))
                res = minimize(negative, z0, method="Nelder-Mead",
                               options={"xatol": 1e-10, "fatol": 1e-12, "maxiter": 4000})
                best = max(best, -res.fun)
    return best


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(k=st.integers(1, 3), stiffness=st.floats(10.0, 1000.0), inertia=st.floats(0.1, 10.0),
       vmax=st.floats(0.5, 5.0), ratio=st.floats(0.2, 1.6))
def test_case_a_closed_form_is_reached_and_not_beaten(k, stiffness, inertia, vmax, ratio):
    vmin = -ratio * vmax
    claim = case_a_optimum(k, vmax, vmin)
    if k % 2 == 1 and ratio > 1.0:
        assert claim is None  # not derived there: no claim
        return
    assert claim is not None
    omega = np.sqrt(stiffness / inertia)
    tf = k * np.pi / omega
    # the claimed law: k arcs of π/ω, alternating, the last at the maximum
    levels = [vmax if (k - 1 - j) % 2 == 0 else vmin for j in range(k)]
    reached = final_speed(levels, [np.pi / omega] * k, stiffness, inertia)
    assert reached == pytest.approx(claim, rel=1e-9)
    # the two exact flows agree on an arbitrary bang-bang control (the search below uses the cheap one)
    durations = list(np.linspace(0.3, 1.1, k + 1) / (k + 1) * tf)
    other = [vmin if u == vmax else vmax for u in [vmax, *levels]]
    assert final_speed_harmonic(other, durations, stiffness, inertia) == pytest.approx(
        final_speed(other, durations, stiffness, inertia), rel=1e-9, abs=1e-12)
    assert _best_bang_bang(k, tf, vmax, vmin, stiffness, inertia) <= claim * (1 + 1e-7)


@pytest.mark.parametrize("vmax,vmin", [(1.0, 0.5), (1.0, 0.0), (-1.0, -2.0)])
def test_case_a_refuses_bounds_that_do_not_straddle_zero(vmax, vmin):
    assert case_a_optimum(2, vmax, vmin) is None


def test_symmetric_bounds_give_2k_velocity_max():
    for k in range(1, 6):
        assert case_a_optimum(k, 1.7) == pytest.approx(2 * k * 1.7, rel=1e-15)
