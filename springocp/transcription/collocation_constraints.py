"""The constraints of a Hermite–Simpson collocation beyond its defects (issue 19: constraints everywhere):
point constraints at given times (frame stops, rests; at a node its state, inside an interval the method's
interpolant), periodicity, and the Bernstein hull that holds positions between nodes. Used by the graph
build (:func:`springocp.transcription.collocation.build_collocation`) and the stage-wise one
(:mod:`springocp.transcription.collocation_stages`) alike, so both pose the same rows.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from springocp.solve import NlpBuilder
from springocp.solve.nlp import stage_bounds


def point_locations(times, final_time: float, intervals: int) -> list[tuple[int, float]]:
    """(interval k, fraction s ∈ [0, 1]) of each time on the uniform grid of ``intervals`` over
    [0, ``final_time``]: s = 0 on a node (k = N − 1, s = 1 at t_f), times within 1e-9 of a node snapped."""
    h = final_time / intervals
    out = []
    for t in np.atleast_1d(np.asarray(times, float)):
        r = t / h
        k = int(np.floor(r + 1e-9))
        s = r - k
        if abs(s) < 1e-9 or abs(s - 1) < 1e-9:
            k, s = int(round(r)), 0.0
        if k >= intervals:
            k, s = intervals - 1, 1.0
        out.append((k, float(s)))
    return out


def position_hull_rows(problem, xk, xk1, h):
    """The inner Bernstein coefficients of each held position on an interval, (b₁, b₂) stacked.

    The position rows of the Hermite–Simpson interpolant (:func:`hermite_simpson_state`) are the cubic
    Hermite q(s) with end slopes h q̇_k, h q̇_{k+1}; in Bernstein form its coefficients are b₀ = q_k,
    b₁ = q_k + h q̇_k/3, b₂ = q_{k+1} − h q̇_{k+1}/3, b₃ = q_{k+1}, and lo ≤ b_j ≤ hi implies lo ≤ q(s) ≤ hi
    on the whole interval (the convex-hull property; sufficient, conservative by O(h²) near an active
    limit) — the position limits of Hermite time (``constraints.continuous_limits``) on collocation. b₀ and
    b₃ are the nodes' own (the path constraints hold them)."""
    rows, rates = (np.asarray(r, int).tolist() for r in problem.position_hull[:2])
    return ca.vertcat(xk[rows] + h / 3 * xk[rates], xk1[rows] - h / 3 * xk1[rates])


def point_constraints(builder: NlpBuilder, problem, ode, X, U, h) -> None:
    """``point_<name>``: g(x(t)) at each time (the node's state, or the interpolant inside an interval),
    ``periodic``: x_i(t_f) − x_i(0) = 0, and ``position_hull`` (:func:`position_hull_rows`) per interval."""
    from springocp.transcription.collocation import hermite_simpson_state

    N = U.shape[1]
    if problem.position_hull is not None:
        lo, hi = (np.tile(np.asarray(b, float), 2) for b in problem.position_hull[2:])
        values = ca.horzcat(*[position_hull_rows(problem, X[:, k], X[:, k + 1], h) for k in range(N)])
        builder.constraint("position_hull", values, lb=stage_bounds(lo, lo.size, N), ub=stage_bounds(hi, hi.size, N))
    for name, fn, lb, ub, times in problem.point_constraints:
        states = [X[:, k] if s == 0.0 else X[:, k + 1] if s == 1.0 else
                  hermite_simpson_state(ode, X[:, k], X[:, k + 1], U[:, k], h, s)
                  for k, s in point_locations(times, float(problem.final_time), N)]
        values = [fn(x) for x in states]
        rows, n = values[0].shape[0], len(values)
        builder.constraint(f"point_{name}", ca.vertcat(*values), lb=stage_bounds(lb, rows, n),
                           ub=stage_bounds(ub, rows, n))
    if problem.periodic is not None:
        idx = np.asarray(problem.periodic, int)
        builder.constraint("periodic", X[idx, -1] - X[idx, 0])
