"""springocp.transcription.collocation on a problem outside the paper: minimum-time double integrator."""

import casadi as ca
import numpy as np
import pytest

from springocp.solve import solve_nlp
from springocp.transcription.collocation import OptimalControlProblem, build_collocation, switching_instants


def _double_integrator():
    x, u = ca.SX.sym("x", 2), ca.SX.sym("u", 1)
    return ca.Function("di", [x, u], [ca.vertcat(x[1], u)])


@pytest.mark.parametrize("method,intervals", [("hermite_simpson", 100), ("radau", 40)])
def test_minimum_time_rest_to_rest(method, intervals):
    """From rest at 0 to rest at 1 with |u| ≤ 1: t_f = 2, bang-bang with one switch at t = 1."""
    xf = ca.SX.sym("xf", 2)
    target = ca.Function("target", [xf], [xf - ca.DM([1.0, 0.0])])
    ocp = OptimalControlProblem(_double_integrator(), np.zeros(2), (np.array([-1.0]), np.array([1.0])),
                                (0.5, 5.0), lambda x, tf: tf, terminal_constraints=[("rest", target, 0.0, 0.0)])
    col = build_collocation(ocp, intervals, method, control_guess=np.ones((1, intervals)))
    sol = solve_nlp(col.nlp)
    assert sol.success
    assert col.final_time(sol) == pytest.approx(2.0, rel=1e-6)
    (switch,) = switching_instants(col.node_times(sol), col.controls(sol))
    assert switch == pytest.approx(1.0, abs=2.0 / intervals)
    # velocity bound as a path constraint: |v| <= 0.5 makes it 1 / 0.5 + 0.5 = 2.5 s
    x, u = ca.SX.sym("x", 2), ca.SX.sym("u", 1)
    vel = ca.Function("v", [x, u], [x[1]])
    ocp.path_constraints = [("speed", vel, -0.5, 0.5)]
    col = build_collocation(ocp, intervals, method, control_guess=np.ones((1, intervals)))
    sol = solve_nlp(col.nlp)
    assert sol.success and col.final_time(sol) == pytest.approx(2.5, rel=1e-3)
