"""Stage-structured derivatives (springocp.solve.structured, springocp.workflows.hermite_stages).

The reference is independent of the code under test: CasADi's AD of the whole graph NLP that
``build_trajectory_nlp`` builds (SX), at random points and random multipliers. The stage-wise NLP must be
the same NLP (blocks, bounds, start, f and g), its assembled gradient, Jacobian and upper-triangular
Lagrangian Hessian equal to AD's; and on the shipped Schmit & Okada file (joint formulation) both paths
reach the same optimum in the same iterations (±1). No timing is asserted (benchmarks/derivatives.py).
"""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from springocp import load_problem
from springocp.solve.nlp import solve_nlp
from springocp.solve.structured import StageTerm, StructuredBuilder, solve_structured
from springocp.workflows import multibody_trajectory as mt
from springocp.workflows.hermite_stages import (
    StructuredUnsupported,
    build_stage_trajectory_nlp,
    structured_support,
)

ROOT = Path(__file__).resolve().parents[1]
SCHMIT = ROOT / "problems" / "schmit_okada_2013_3dof.yaml"
COARSE = ["formulation=joint", "trajectory.intervals=20", "trajectory.quadrature_points=3",
          *[f"springs[{i}].intervals=4" for i in range(3)]]
DRIVE = "{motor: {torque_constant: 0.13, resistance: 0.4, no_load_current: 0.25}, transmission: {ratio: 50.0}}"


def _setup(overrides):
    problem = load_problem(SCHMIT, overrides)
    robot = mt.build_robot(problem)
    grid = mt.HermiteTimeGrid(problem.horizon, problem.trajectory.intervals, problem.trajectory.quadrature_points)
    x0, v0 = mt.initial_trajectory(problem, robot, grid, *mt._fixed_range_bounds(problem, robot))
    springs = mt.build_springs(problem, robot, grid, x0, v0)
    return problem, robot, grid, springs, x0, v0


def _both(overrides, checks=None):
    problem, robot, grid, springs, x0, v0 = _setup(overrides)
    problem.solver.graph = "SX"  # the reference: AD of the whole graph, as SX
    graph = mt.build_trajectory_nlp(problem, robot, grid, springs, x0, v0, "joint", checks=checks).nlp
    stage = build_stage_trajectory_nlp(problem, robot, grid, springs, x0, v0, "joint", checks=checks).nlp
    return graph, stage


def _assert_same_nlp(graph, stage):
    assert list(graph.x_blocks) == list(stage.x_blocks)
    layout = lambda blocks: [(b.start, b.shape) for b in blocks.values()]  # noqa: E731
    assert layout(graph.x_blocks) == layout(stage.x_blocks)
    assert list(graph.g_blocks) == list(stage.g_blocks)
    assert layout(graph.g_blocks) == layout(stage.g_blocks)
    for name in ("lbx", "ubx", "lbg", "ubg", "x0"):
        np.testing.assert_array_equal(getattr(graph, name), getattr(stage, name), err_msg=name)


def _assert_same_derivatives(graph, stage, seed=0, points=2):
    rng = np.random.default_rng(seed)
    ref = ca.Function("ref", [graph.x], [graph.f, graph.g])
    sigma, lam = ca.SX.sym("sigma"), ca.SX.sym("lam", graph.g.shape[0])
    ad = ca.Function("ad", [graph.x, sigma, lam],
                     [ca.gradient(graph.f, graph.x), ca.jacobian(graph.g, graph.x),
                      ca.triu(ca.hessian(sigma * graph.f + ca.dot(lam, graph.g), graph.x)[0])])
    mine = stage.derivative_functions()
    values = ca.Function("values", [stage.x], [stage.f, stage.g])
    for _ in range(points):
        x = graph.x0 + 0.05 * rng.standard_normal(graph.x0.size)
        s, multipliers = float(rng.uniform(0.5, 2.0)), rng.standard_normal(graph.g.shape[0])
        f_ref, g_ref = ref(x)
        f, g = values(x)
        assert float(f) == pytest.approx(float(f_ref), rel=1e-12)
        np.testing.assert_allclose(np.asarray(g), np.asarray(g_ref), rtol=1e-12, atol=1e-12)
        grad_ref, jac_ref, hess_ref = (np.asarray(ca.densify(v)) for v in ad(x, s, multipliers))
        f2, grad = mine["grad_f"](x, [])
        g2, jac = mine["jac_g"](x, [])
        hess = mine["hess_lag"](x, [], s, multipliers)
        assert float(f2) == pytest.approx(float(f_ref), rel=1e-12)
        np.testing.assert_allclose(np.asarray(g2), np.asarray(g_ref), rtol=1e-12, atol=1e-12)
        scale = lambda a: 1e-11 * max(1.0, np.abs(a).max())  # noqa: E731
        np.testing.assert_allclose(np.asarray(grad).ravel(), grad_ref.ravel(), atol=scale(grad_ref), rtol=0)
        np.testing.assert_allclose(np.asarray(ca.densify(jac)), jac_ref, atol=scale(jac_ref), rtol=0)
        H = np.asarray(ca.densify(hess))
        assert np.all(np.tril(H, -1) == 0), "hess_lag must be the upper triangle"
        np.testing.assert_allclose(H, hess_ref, atol=scale(hess_ref), rtol=0)


# --- the solver core on a toy problem ------------------------------------------------------------------------
def test_stage_assembly_matches_ad_with_shared_and_repeated_variables():
    """Stages that share a global variable, overlap in their nodes and list one variable twice."""
    b = StructuredBuilder()
    xs = b.variable("nodes", 2, 6, init=0.3)
    p = b.variable("p", 1, init=0.5).ravel()
    w = ca.SX.sym("w", 5)
    cost = (w[0] - w[2]) ** 2 * w[4] + ca.sin(w[1] * w[3]) + w[4] ** 3 * w[0]
    rows = b.rows("links", 5 * 2)
    index = np.array([[xs[0, k], xs[1, k], xs[0, k + 1], xs[1, k + 1], p[0]] for k in range(5)])
    b.stage_term(StageTerm("link", w, index, cost=cost, constraints=ca.vertcat(w[2] - w[0] * w[4], w[1] * w[3]),
                           rows=rows.reshape(5, 2)))
    v = ca.SX.sym("v", 2)  # the same variable twice in one stage
    b.stage_term(StageTerm("twice", v, np.array([[p[0], p[0]]]), cost=v[0] * v[1] ** 2))
    b.linear("sum", [0] * 6, xs[0, :], np.ones(6), [-1.0], lb=0.0, ub=np.inf)
    nlp = b.build()
    x = ca.SX.sym("x", nlp.x.shape[0])
    X = ca.reshape(x[: 12], 2, 6)
    pv = x[12]
    f = sum((X[0, k] - X[0, k + 1]) ** 2 * pv + ca.sin(X[1, k] * X[1, k + 1]) + pv**3 * X[0, k] for k in range(5))
    f = f + pv**3
    g = ca.vertcat(*[ca.vertcat(X[0, k + 1] - X[0, k] * pv, X[1, k] * X[1, k + 1]) for k in range(5)],
                   ca.sum2(X[0, :]) - 1)
    sigma, lam = ca.SX.sym("s"), ca.SX.sym("l", g.shape[0])
    ref = ca.Function("ref", [x, sigma, lam], [f, g, ca.gradient(f, x), ca.jacobian(g, x),
                                               ca.triu(ca.hessian(sigma * f + ca.dot(lam, g), x)[0])])
    D = nlp.derivative_functions()
    rng = np.random.default_rng(1)
    xv, s, lv = rng.standard_normal(13), 1.3, rng.standard_normal(11)
    f0, g0, gr, J, H = ref(xv, s, lv)
    assert float(D["grad_f"](xv, [])[0]) == pytest.approx(float(f0))
    np.testing.assert_allclose(np.asarray(D["jac_g"](xv, [])[0]), np.asarray(g0), atol=1e-13)
    np.testing.assert_allclose(np.asarray(D["grad_f"](xv, [])[1]), np.asarray(gr), atol=1e-12)
    np.testing.assert_allclose(np.asarray(ca.densify(D["jac_g"](xv, [])[1])), np.asarray(ca.densify(J)), atol=1e-12)
    np.testing.assert_allclose(np.asarray(ca.densify(D["hess_lag"](xv, [], s, lv))), np.asarray(ca.densify(H)),
                               atol=1e-12)


def test_rows_must_be_owned_once():
    b = StructuredBuilder()
    xs = b.variable("x", 2)
    rows = b.rows("r", 2)
    w = ca.SX.sym("w", 2)
    b.stage_term(StageTerm("t", w, xs[None, :], constraints=w[0] * w[1], rows=rows[:1][None, :]))
    with pytest.raises(ValueError, match="exactly one"):
        b.build()


# --- the Hermite-time NLP: same NLP, same derivatives ------------------------------------------------------------
def test_shipped_problem_is_the_same_nlp_with_the_same_derivatives():
    graph, stage = _both(COARSE)
    _assert_same_nlp(graph, stage)
    _assert_same_derivatives(graph, stage)


def test_spring_free_arm_is_the_same_nlp_and_solves_the_same():
    """problems/arm_3dof_waypoints.yaml: no springs (no global variables), three stops, periodic."""
    problem = load_problem(ROOT / "problems" / "arm_3dof_waypoints.yaml", ["solver.graph=SX"])
    robot = mt.build_robot(problem)
    grid = mt.HermiteTimeGrid(problem.horizon, problem.trajectory.intervals, problem.trajectory.quadrature_points)
    x0, v0 = mt.initial_trajectory(problem, robot, grid, *mt._fixed_range_bounds(problem, robot))
    graph = mt.build_trajectory_nlp(problem, robot, grid, [], x0, v0, "joint").nlp
    stage = build_stage_trajectory_nlp(problem, robot, grid, [], x0, v0, "joint").nlp
    _assert_same_nlp(graph, stage)
    _assert_same_derivatives(graph, stage, points=1)
    ref, sol = solve_nlp(graph, problem.solver), solve_structured(stage, problem.solver)
    assert sol.objective == pytest.approx(ref.objective, rel=1e-9) and abs(sol.iterations - ref.iterations) <= 1


@pytest.mark.parametrize("extra", [
    # torque and velocity limits at the points, a stiffness bound, a boundary state, a rest window
    ["constraints.torque_limit=[30.0, 40.0, 8.0]", "constraints.velocity_limit=[1.5, 1.0, 2.0]",
     "springs[1].stiffness_constraints=[{position: 0.5, min_stiffness: 1.0}, {position: 1.5, min_stiffness: -2.0}]",
     "constraints.rest_windows=[[7.0, 8.0]]", "constraints.initial_state={qd: {joint1: 0.0, joint3: 0.0}}"],
    # continuous limits: the Bernstein hull (2 subdivisions), with an orientation stop on one axis
    ["constraints.continuous_limits=true", "constraints.torque_limit=[30.0, 40.0, 8.0]",
     "constraints.frame_stops[1].axes=[x, y]", "constraints.frame_stops[1].position=[0.6, 0.8]"],
    ["constraints.continuous_limits=true", "constraints.limit_refinement.position_subdivisions=1"],
    # the electrical-energy cost (AD of the stage, not the written-out Hessian)
    ["cost.type=electrical_energy", f"drives={{joint1: {DRIVE}, joint2: {DRIVE}, joint3: {DRIVE}}}"],
])
def test_constraint_variants_are_the_same_nlp(extra):
    checks = None
    if any("continuous_limits=true" in e for e in extra):
        checks = mt.CheckPoints(velocity=[np.array([0.3, 2.5, 20.0])], torque=[np.array([0.0, 3.3, 12.1, 20.0])])
    graph, stage = _both(COARSE + extra, checks)
    _assert_same_nlp(graph, stage)
    _assert_same_derivatives(graph, stage, points=1)


def test_fixed_trajectories_are_refused():
    problem, robot, grid, springs, x0, v0 = _setup(COARSE)
    assert structured_support(problem, "joint") == "" and structured_support(problem, "reduced", robot) == ""
    assert "unknown" in structured_support(problem, "position")
    problem.trajectory.fixed = True
    with pytest.raises(StructuredUnsupported, match="fixed"):
        build_stage_trajectory_nlp(problem, robot, grid, springs, x0, v0, "joint")


# --- the shipped file solved both ways ---------------------------------------------------------------------------
def test_shipped_schmit_okada_same_optimum_and_iterations():
    """problems/schmit_okada_2013_3dof.yaml, formulation joint, from ``run``'s start: the objective to 1e-9
    relative and the iteration count within ±1 (the graph path's own options: MX, not expanded)."""
    problem, robot, grid, springs, x0, v0 = _setup(["formulation=joint"])
    qp = mt.optimal_springs(problem, robot, grid, springs, x0, v0)
    active = [a for _, _, a in qp]
    start = {"positions": x0, "scaled_velocities": v0, **{f"spring_{s.name}": y for s, (y, _, _) in zip(springs, qp)}}
    graph = mt.build_trajectory_nlp(problem, robot, grid, springs, x0, v0, "joint", active).nlp
    stage = build_stage_trajectory_nlp(problem, robot, grid, springs, x0, v0, "joint", active)
    ref = solve_nlp(graph, problem.solver, x0=graph.pack(start))
    sol = solve_structured(stage.nlp, problem.solver, x0=stage.nlp.pack(start))
    assert ref.success and sol.success, (ref.status, sol.status)
    assert sol.objective == pytest.approx(ref.objective, rel=1e-9)
    assert abs(sol.iterations - ref.iterations) <= 1
    np.testing.assert_allclose(sol.x, ref.x, atol=1e-6 * max(1.0, np.abs(ref.x).max()))
    assert set(sol.values) == set(ref.values) and set(sol.multipliers) == set(ref.multipliers)
    y = ca.Function("y", [stage.nlp.x], stage.spring_params)(sol.x)
    np.testing.assert_allclose(np.asarray(y[0] if len(springs) > 1 else y).ravel(), sol.values["spring_joint1"])
    assert sol.sizes["hessian_nonzeros"] == ref.sizes["hessian_nonzeros"]


def test_derivatives_benchmark_smoke():
    """benchmarks/derivatives.py at its tiny size: every variant measured, the table printed (no timing)."""
    import sys

    sys.path.insert(0, str(ROOT))
    from benchmarks import derivatives as bench

    rows = bench.run([20], baseline=False)
    assert {r["variant"] for r in rows} == {v[0] for v in bench.VARIANTS}
    assert all("total_s" in r and r["success"] for r in rows), [r.get("status") for r in rows]
    summary = bench.summary(rows)["medians"]
    assert all(m["objective_gap"] < 1e-9 and abs(m["iteration_gap"]) <= 1 for m in summary.values())
    assert "structured pivot 5" in bench.markdown(rows)


# --- the reduced formulation (Y eliminated: envelope gradient, Schur-complement Hessian) ---------------------
TINY_REDUCED = ["formulation=reduced", "trajectory.intervals=20", "trajectory.quadrature_points=2",
                *[f"springs[{i}].intervals=2" for i in range(3)]]


def test_reduced_is_the_same_nlp_with_the_same_derivatives_with_an_active_stiffness_bound():
    extra = ["springs[1].stiffness_constraints=[{position: 0.5, min_stiffness: 1.0}, "
             "{position: 1.5, min_stiffness: 2.0}]"]
    problem, robot, grid, springs, x0, v0 = _setup(TINY_REDUCED + extra)
    problem.solver.graph = "SX"
    active = [np.array([], bool), np.array([True, False]), np.array([], bool)]
    graph = mt.build_trajectory_nlp(problem, robot, grid, springs, x0, v0, "reduced", active).nlp
    stage = build_stage_trajectory_nlp(problem, robot, grid, springs, x0, v0, "reduced", active)
    _assert_same_nlp(graph, stage.nlp)
    _assert_same_derivatives(graph, stage.nlp, points=1)
    y = np.asarray(ca.Function("y", [stage.nlp.x], [stage.spring_params[1]])(x0.ravel(order="F").tolist()
                                                                            + v0.ravel(order="F").tolist()))
    assert float(-(springs[1].theta[:, 0] @ y.ravel())) == pytest.approx(1.0, rel=1e-9)  # the active bound holds


def _reduced_both_paths(overrides: list[str]):
    """The reduced NLP of ``overrides`` solved from the default start by the graph path (``solve_nlp``) and
    the stage-wise path (``solve_structured``): (graph solution, structured solution)."""
    problem, robot, grid, springs, x0, v0 = _setup(overrides)
    active = [a for _, _, a in mt.optimal_springs(problem, robot, grid, springs, x0, v0)]
    start = {"positions": x0, "scaled_velocities": v0}
    graph = mt.build_trajectory_nlp(problem, robot, grid, springs, x0, v0, "reduced", active).nlp
    stage = build_stage_trajectory_nlp(problem, robot, grid, springs, x0, v0, "reduced", active).nlp
    return (solve_nlp(graph, problem.solver, x0=graph.pack(start)),
            solve_structured(stage, problem.solver, x0=stage.pack(start)))


def test_reduced_same_optimum_and_iterations_as_the_graph():
    ref, sol = _reduced_both_paths(TINY_REDUCED)
    assert ref.success and sol.success
    assert sol.objective == pytest.approx(ref.objective, rel=1e-9)
    assert abs(sol.iterations - ref.iterations) <= 1


# --- the reduced formulation with rows depending on Y (torque limits): eq. (R) of ReducedNlp ----------------
def test_reduced_core_with_rows_affine_in_the_eliminated_variables_matches_ad():
    """The solver core on a toy NLP (stage Hessians by AD): a cost quadratic in the globals Y with a
    Y–Y block that depends on X, rows affine in Y, one active equality on Y. The reference is AD of
    F(X) = f(X, Y*(X)), G(X) = g(X, Y*(X)) with Y* from the inner KKT system written out in SX."""
    from springocp.solve.structured import reduce_trailing_globals

    b = StructuredBuilder()
    xs = b.variable("nodes", 2, 5, init=0.3)
    ys = b.variable("y", 2).ravel()
    w = ca.SX.sym("w", 6)  # (x_k, x_{k+1}) of both rows, then Y
    x1, x2, x3, x4, y1, y2 = (w[i] for i in range(6))
    r = ca.sin(x1) * x3 + x2**2 - (1 + x1**2) * y1 - ca.cos(x4) * y2  # a residual affine in Y
    cost = 0.5 * r**2 + 0.1 * (x1 * y1) ** 2 + 0.05 * (x1 - x3) ** 2
    rows = b.rows("limits", 4 * 2)
    cons = ca.vertcat(x2 * x4 - ca.exp(x1) * y1, x1**3 + x3 * y2 - y1)
    index = np.array([[xs[0, k], xs[1, k], xs[0, k + 1], xs[1, k + 1], ys[0], ys[1]] for k in range(4)])
    b.stage_term(StageTerm("link", w, index, cost=cost, constraints=cons, rows=rows.reshape(4, 2)))
    v = ca.SX.sym("v", 2)
    b.stage_term(StageTerm("reg", v, ys[None, :], cost=0.5 * (v[0] ** 2 + 2 * v[1] ** 2 + v[0] * v[1])))
    b.linear("sum", [0] * 5, xs[0, :], np.ones(5), [-1.0], lb=0.0, ub=np.inf)
    joint = b.build()
    E, e = np.array([[1.0], [-2.0]]), np.array([0.3])  # the active row y1 − 2 y2 + 0.3 = 0
    keep = np.arange(joint.g.shape[0])
    red = reduce_trailing_globals(joint, 2, E, e, keep, {}, {})
    assert red.y_rows
    # the reference, written out: Y*(X) from [A E; Eᵀ 0][Y; ν] = [−∇_Y f(X, 0); −e]
    X = ca.SX.sym("X", 10)
    Y = ca.SX.sym("Y", 2)
    fx = ca.Function("f", [joint.x], [joint.f]).expand()
    gx = ca.Function("g", [joint.x], [joint.g]).expand()
    f_xy = fx(ca.vertcat(X, Y))
    A = ca.hessian(f_xy, Y)[0]
    Z = -ca.substitute(ca.gradient(f_xy, Y), Y, ca.DM.zeros(2))
    kkt = ca.blockcat([[A, ca.DM(E)], [ca.DM(E).T, ca.DM.zeros(1, 1)]])
    y_star = ca.solve(kkt, ca.vertcat(Z, -ca.DM(e)))[:2]
    F = ca.substitute(f_xy, Y, y_star)
    G = ca.substitute(gx(ca.vertcat(X, Y)), Y, y_star)
    sigma, lam = ca.SX.sym("s"), ca.SX.sym("l", G.shape[0])
    ref = ca.Function("ref", [X, sigma, lam], [F, G, ca.gradient(F, X), ca.jacobian(G, X),
                                               ca.triu(ca.hessian(sigma * F + ca.dot(lam, G), X)[0])])
    D = red.derivative_functions()
    rng = np.random.default_rng(3)
    for s in (1.3, 0.0):  # σ = 0: IPOPT's restoration phase
        xv, lv = 0.4 * rng.standard_normal(10), rng.standard_normal(G.shape[0])
        f0, g0, gr, J, H = (np.asarray(ca.densify(v)) for v in ref(xv, s, lv))
        f1, gr1 = D["grad_f"](xv, [])
        g1, J1 = D["jac_g"](xv, [])
        H1 = np.asarray(ca.densify(D["hess_lag"](xv, [], s, lv)))
        assert float(f1) == pytest.approx(f0.item(), rel=1e-12)
        np.testing.assert_allclose(np.asarray(g1), g0, atol=1e-12)
        np.testing.assert_allclose(np.asarray(gr1), gr, atol=1e-11)
        np.testing.assert_allclose(np.asarray(ca.densify(J1)), J, atol=1e-11)
        np.testing.assert_allclose(H1, H, atol=1e-10 * max(1.0, np.abs(H).max()))


def test_reduced_core_refuses_rows_not_affine_in_the_eliminated_variables():
    from springocp.solve.structured import reduce_trailing_globals

    b = StructuredBuilder()
    xs = b.variable("x", 2).ravel()
    y = b.variable("y", 1).ravel()
    w = ca.SX.sym("w", 3)
    b.stage_term(StageTerm("t", w, np.r_[xs, y][None, :], cost=(w[0] - w[2]) ** 2 + w[1] ** 2,
                           constraints=w[0] * w[2] ** 2, rows=b.rows("r", 1)[None, :]))
    joint = b.build()
    with pytest.raises(ValueError, match="not linear in the eliminated"):
        reduce_trailing_globals(joint, 1, None, None, np.arange(1), {}, {})


#: torque limits below the coarse optimum's peaks (0.14, 0.63, 0.78 N·m): active in the solve
TIGHT_TORQUES = "constraints.torque_limit=[0.1, 0.5, 0.6]"


def test_reduced_with_torque_limits_is_the_same_nlp_with_the_same_derivatives():
    """Torque limits at the points and at check points (rows u₀(X) − Ψ(X)Y*(X)), an active stiffness
    bound: the stage-wise ReducedNlp against AD of the graph's reduced NLP (Y*(X) an SX expression)."""
    extra = [TIGHT_TORQUES, "springs[1].stiffness_constraints=[{position: 0.5, min_stiffness: 1.0}, "
             "{position: 1.5, min_stiffness: 2.0}]"]
    problem, robot, grid, springs, x0, v0 = _setup(TINY_REDUCED + extra)
    problem.solver.graph = "SX"
    active = [np.array([], bool), np.array([True, False]), np.array([], bool)]
    checks = mt.CheckPoints(velocity=[], torque=[np.array([0.0, 3.3, 12.1, 20.0])])
    assert structured_support(problem, "reduced", robot) == ""
    graph = mt.build_trajectory_nlp(problem, robot, grid, springs, x0, v0, "reduced", active, checks).nlp
    stage = build_stage_trajectory_nlp(problem, robot, grid, springs, x0, v0, "reduced", active, checks).nlp
    assert stage.y_rows
    _assert_same_nlp(graph, stage)
    _assert_same_derivatives(graph, stage, points=1)


def test_reduced_with_active_torque_limits_same_optimum_and_iterations_as_the_graph():
    ref, sol = _reduced_both_paths(TINY_REDUCED + [TIGHT_TORQUES])
    assert ref.success and sol.success
    assert np.abs(sol.multipliers["path_torques"]).max() > 1e-2  # the limits are active
    assert sol.objective == pytest.approx(ref.objective, rel=1e-9)
    assert abs(sol.iterations - ref.iterations) <= 1
    np.testing.assert_allclose(sol.x, ref.x, atol=1e-6 * max(1.0, np.abs(ref.x).max()))


def test_reduced_with_the_electrical_cost_is_refused():
    problem, robot, grid, springs, x0, v0 = _setup(TINY_REDUCED)
    problem.cost.type = "electrical_energy"  # the schema refuses this file; the builder says why too
    assert "not quadratic in Y" in structured_support(problem, "reduced", robot)
    with pytest.raises(StructuredUnsupported, match="electrical"):
        build_stage_trajectory_nlp(problem, robot, grid, springs, x0, v0, "reduced")
