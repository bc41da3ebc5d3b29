"""The stage-wise plugless position transcription (springocp/transcription/position_stages.py) against the
graph NLP of ``PluglessTranscription.build``.

Reference: CasADi's AD of the graph NLP (one SX expression of the whole cycle, built by position.py),
independent of the stage terms, their index maps and the scatter-adds of springocp.solve.structured. At
random points (speeds positive, p, q ≥ 0, random multipliers and σ) f, g, ∇f, ∂g/∂x and the upper
triangle of ∇²(σf + λᵀg) must agree, for joint (δ > 0), reduced (eq. 8 with the candidate check), a
fixed linear spring and with the physical limits, each also with coasting intervals (the RK4 motor-off
rows, first / interior / last intervals). Then one NLP solve per path from the same start must reach the
same optimum in the same iterations, and the workflow must report the path it ran.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from springocp.problem import ProblemError, load_problem
from springocp.solve.structured import StructuredNlp
from springocp.transcription.position_stages import build_plugless_stages
from springocp.workflows import spindle_cycle as sc

FILE = "problems/vanderspaa_2019_plugless.yaml"
N = 10
#: intervals moved by the exact motor-off motion: the first and last (from rest) and interior ones
COASTING = {"down": np.isin(np.arange(N), [0, 3, 7, N - 1]), "up": np.isin(np.arange(N), [2, 3, N - 1])}
CASES = [(["formulation=joint"], 0.1), (["formulation=reduced"], 0.0), (["spring=linear"], 0.01),
         (["formulation=joint", "limits.enabled=true"], 0.01), (["formulation=reduced", "limits.enabled=true"], 0.0)]


def _pair(overrides: list[str], delta: float, coasting: dict | None):
    problem = load_problem(FILE, [*overrides, f"grid.intervals={N}"])
    tr = sc.make_transcription(problem, coasting)
    return tr, tr.build(delta), build_plugless_stages(tr, delta)


def _random_point(nlp, rng: np.random.Generator) -> np.ndarray:
    x = nlp.x0 + 0.1 * rng.standard_normal(nlp.x.shape[0])
    for name, block in nlp.x_blocks.items():
        if name.startswith(("speed_", "motoring_", "generating_")):
            sl = slice(block.start, block.start + block.shape[0] * block.shape[1])
            x[sl] = np.abs(x[sl]) + 0.1
    return x


@pytest.mark.parametrize("coasting", [None, COASTING], ids=["moving", "coasting"])
@pytest.mark.parametrize("overrides, delta", CASES, ids=["joint", "reduced", "linear", "joint_limits",
                                                         "reduced_limits"])
def test_structured_derivatives_equal_graph_ad(overrides, delta, coasting):
    _, graph, stages = _pair(overrides, delta, coasting)
    assert isinstance(stages, StructuredNlp)
    assert list(stages.x_blocks.items()) == list(graph.x_blocks.items())
    assert list(stages.g_blocks.items()) == list(graph.g_blocks.items())
    for attr in ("lbx", "ubx", "x0", "lbg", "ubg"):
        np.testing.assert_array_equal(getattr(stages, attr), getattr(graph, attr), err_msg=attr)
    lam, sigma = ca.SX.sym("lam", graph.g.shape[0]), ca.SX.sym("sigma")
    ref = ca.Function("ref", [graph.x, sigma, lam], [
        graph.f, graph.g, ca.gradient(graph.f, graph.x), ca.jacobian(graph.g, graph.x),
        ca.triu(ca.hessian(sigma * graph.f + ca.dot(lam, graph.g), graph.x)[0])])
    der = stages.derivative_functions()
    rng = np.random.default_rng(13)
    for _ in range(2):
        x, s, mu = _random_point(graph, rng), rng.uniform(0.5, 2.0), rng.standard_normal(graph.g.shape[0])
        f, g, grad, jac, hess = (ca.DM(v).full() for v in ref(x, s, mu))
        fs, grads = (ca.DM(v).full() for v in der["grad_f"](x, []))
        gs, jacs = (ca.DM(v).full() for v in der["jac_g"](x, []))
        hesss = ca.DM(der["hess_lag"](x, [], s, mu)).full()
        for name, want, got in (("f", f, fs), ("g", g, gs), ("grad_f", grad, grads), ("jac_g", jac, jacs),
                                ("hess_lag", hess, hesss)):
            assert np.all(np.isfinite(want)), name  # a physical point: every coasting RK4 stage real
            scale = 1.0 + (np.max(np.abs(want)) if want.size else 0.0)
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-9 * scale, err_msg=name)


@pytest.mark.parametrize("overrides, delta", [(["formulation=joint"], 0.01), (["formulation=reduced"], 0.0)],
                         ids=["joint", "reduced"])
def test_both_paths_reach_the_same_optimum(overrides, delta):
    tr, graph, stages = _pair(overrides, delta, None)
    x0 = tr.initial_guess(graph, np.random.default_rng(0))
    problem = load_problem(FILE, [*overrides, f"grid.intervals={N}"])
    a = sc.solve_position_nlp(graph, problem.solver, x0)
    b = sc.solve_position_nlp(stages, problem.solver, x0)
    assert a.success and b.success
    assert b.objective == pytest.approx(a.objective, rel=1e-9)
    assert abs(a.iterations - b.iterations) <= 1
    np.testing.assert_allclose(b.x, a.x, atol=1e-6)


def test_the_workflow_reports_its_path():
    overrides = [f"grid.intervals={N}", "multistart.starts=1", "multistart.workers=1", "formulation=reduced"]
    structured = sc.run(load_problem(FILE, [*overrides, "solver.derivatives=structured"]))
    graph = sc.run(load_problem(FILE, [*overrides, "solver.derivatives=graph"]))
    assert structured.details["derivatives"] == {"path": "structured", "graph_because": ""}
    assert graph.details["derivatives"] == {"path": "graph", "graph_because": ""}
    assert structured.objective == pytest.approx(graph.objective, rel=1e-9)
    assert structured.iterations == graph.iterations
    assert sc.derivatives_path(load_problem(FILE)) == ("graph", sc.GRAPH_DEFAULT)  # unset: the plugless default
    paper = load_problem(FILE, ["transcription=paper", "solver.derivatives=structured"])
    path, why = sc.derivatives_path(paper)
    assert path == "graph" and why.startswith("transcription 'paper'")


def test_bad_derivatives_value_is_a_keyed_error():
    with pytest.raises(ProblemError, match="solver.derivatives"):
        load_problem(FILE, ["solver.derivatives=fast"])
