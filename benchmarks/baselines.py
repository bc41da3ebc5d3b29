"""Benchmark 3: what a user would reach for instead of the toolkit, measured beside it in one run.

(a) Schmit & Okada's route: SQP (``scipy.optimize.minimize(method='SLSQP')``) on the *reduced* cost with
    finite-difference gradients of the objective and the constraints, capped in iterations and time;
(b) the same Schmit & Okada problem written directly with ``casadi.Opti`` (its own short transcription
    below: Hermite nodes, Gauss points, springs as variables; the dynamics and the spring basis taken
    from the model layer, as a user would take them from Pinocchio and their own spring code);
(c) Haddadin et al.: Nelder–Mead over the switching times of the bang-bang cases A and B;
(d) van der Spaa et al.: random multi-start of the paper's own parameterization of the plugless arm,
    starts needed to reach a given net energy, beside the position transcription's multi-start.
Every baseline is compared with the toolkit's fastest route on the same problem in the same run.
"""

from __future__ import annotations

import math
import time
from typing import Any

import casadi as ca
import numpy as np

from benchmarks.common import AGREEMENT_RTOL, agreement, isolated
from benchmarks.registry import TrajectoryCase, schmit_loader

# --------------------------------------------------------------------------------------------------
# (a) SLSQP on the reduced cost, finite differences


class _TimeCap(Exception):
    pass


def slsqp_reduced(quick_grid: bool, max_iter: int, time_cap_s: float) -> dict[str, Any]:
    """SLSQP with 2-point finite differences on the reduced NLP (objective and constraints as plain
    functions of X), from the default start; the IPOPT reduced and joint solves of the same problem
    beside it."""
    from scipy.optimize import minimize

    case = TrajectoryCase("schmit", schmit_loader(quick_grid))
    problem = case.problem("reduced")
    ctx = case.setup(problem)
    ctx["problem"] = problem
    from springocp.workflows import multibody_trajectory as mt

    t0 = time.perf_counter()
    tnlp = mt.build_trajectory_nlp(problem, ctx["robot"], ctx["grid"], ctx["springs"], ctx["x0"], ctx["v0"],
                                   "reduced")
    nlp = tnlp.nlp
    fg = ca.Function("fg", [nlp.x], [nlp.f, nlp.g])  # values only: no derivative generation
    graph_s = time.perf_counter() - t0
    x0 = nlp.pack({"positions": ctx["x0"], "scaled_velocities": ctx["v0"]})
    cache: dict[bytes, tuple[float, np.ndarray]] = {}
    evals = {"n": 0}
    start = time.perf_counter()

    def values(x: np.ndarray) -> tuple[float, np.ndarray]:
        key = x.tobytes()
        if key not in cache:
            if time.perf_counter() - start > time_cap_s:
                raise _TimeCap
            f, g = fg(x)
            evals["n"] += 1
            if len(cache) > 4096:
                cache.clear()
            cache[key] = (float(f), np.asarray(g).ravel())
        return cache[key]

    eq = np.flatnonzero(nlp.lbg == nlp.ubg)
    lo = np.flatnonzero((nlp.lbg != nlp.ubg) & np.isfinite(nlp.lbg))
    hi = np.flatnonzero((nlp.lbg != nlp.ubg) & np.isfinite(nlp.ubg))
    cons = [{"type": "eq", "fun": lambda x: values(x)[1][eq] - nlp.lbg[eq]},
            {"type": "ineq", "fun": lambda x: np.concatenate([values(x)[1][lo] - nlp.lbg[lo],
                                                              nlp.ubg[hi] - values(x)[1][hi]])}]
    bounds = list(zip(np.where(np.isfinite(nlp.lbx), nlp.lbx, None), np.where(np.isfinite(nlp.ubx), nlp.ubx, None)))
    best = {"x": x0}

    def remember(xk: np.ndarray) -> None:
        best["x"] = np.array(xk)

    status, nit = "", -1
    try:
        res = minimize(lambda x: values(x)[0], x0, method="SLSQP", bounds=bounds, constraints=cons,
                       callback=remember, options={"maxiter": max_iter, "ftol": 1e-10})
        status, nit, x = f"{res.message} (status {res.status})", int(res.nit), res.x
    except _TimeCap:
        status, x = f"time cap {time_cap_s:.0f} s reached", best["x"]
    wall = time.perf_counter() - start
    f, g = fg(x)
    g = np.asarray(g).ravel()
    viol = float(np.max(np.concatenate([[0.0], nlp.lbg - g, g - nlp.ubg])))
    return {"problem": f"schmit_okada_2013_3dof ({'coarse' if quick_grid else 'full'})", "method": "SLSQP + FD",
            "status": status, "iterations": nit, "function_evaluations": evals["n"], "objective": float(f),
            "max_violation": viol, "graph_s": graph_s, "solve_s": wall, "total_s": graph_s + wall,
            "variables": int(nlp.x.shape[0]), "constraints": int(nlp.g.shape[0])}


# --------------------------------------------------------------------------------------------------
# (b) the same problem in plain casadi.Opti


def _hermite01(tau: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cubic Hermite basis h00, h10, h01, h11 on [0, 1] and its first two derivatives, rows per τ."""
    t = np.asarray(tau, float)
    h = np.stack([2 * t**3 - 3 * t**2 + 1, t**3 - 2 * t**2 + t, -2 * t**3 + 3 * t**2, t**3 - t**2], 1)
    dh = np.stack([6 * t**2 - 6 * t, 3 * t**2 - 4 * t + 1, -6 * t**2 + 6 * t, 3 * t**2 - 2 * t], 1)
    ddh = np.stack([12 * t - 6, 6 * t - 4, -12 * t + 6, 6 * t - 2], 1)
    return h, dh, ddh


#: the NLP :func:`opti_schmit` writes: limits at the nodes and Gauss points only, the uniform ridge εT·I
#: (springocp's defaults add the Bernstein hulls and refinement, and scale the ridge to K)
OPTI_AS_WRITTEN = ("constraints.continuous_limits=false", "constraints.use_robot_limits=false",
                   *(f"springs[{i}].ridge=uniform" for i in range(3)))


def opti_schmit(quick_grid: bool, expand: bool) -> dict[str, Any]:
    """Schmit & Okada 2013 written as a user would in ``casadi.Opti`` (the joint formulation).

    Variables: node positions X, scaled node velocities V = q̇Δt, spring parameters y_i. On every
    interval, q(τ) = h00 x_k + h10 v_k + h01 x_{k+1} + h11 v_{k+1} at Gauss–Legendre points; the cost
    ½Σω(u₀ − ψ(q)ᵀy)² + ½Σ yᵀ(λΓ + εI)y; periodicity, stops (position, hold, rest), joint and spring
    ranges at the nodes and the Gauss points. Started from the toolkit's default start.
    """
    from springocp.workflows import multibody_trajectory as mt

    case = TrajectoryCase("schmit", schmit_loader(quick_grid, OPTI_AS_WRITTEN))
    problem = case.problem("joint")
    ctx = case.setup(problem)
    robot, springs = ctx["robot"], ctx["springs"]
    lo, hi = ctx["lo"], ctx["hi"]
    T, N, P, nq = problem.horizon, problem.trajectory.intervals, problem.trajectory.quadrature_points, robot.nq
    dt = T / N
    t0 = time.perf_counter()
    opti = ca.Opti()
    X, V = opti.variable(nq, N + 1), opti.variable(nq, N + 1)
    Y = [opti.variable(s.basis.n_params) for s in springs]
    tau, wts = np.polynomial.legendre.leggauss(P)
    tau, wts = (tau + 1) / 2, wts / 2 * dt
    h, dh, ddh = _hermite01(tau)
    Q, QD, QDD = [], [], []
    for j in range(P):
        nodes = (X[:, :N], V[:, :N], X[:, 1:], V[:, 1:])
        Q.append(sum(h[j, m] * nodes[m] for m in range(4)))
        QD.append(sum(dh[j, m] * nodes[m] for m in range(4)) / dt)
        QDD.append(sum(ddh[j, m] * nodes[m] for m in range(4)) / dt**2)
    Q, QD, QDD = ca.horzcat(*Q), ca.horzcat(*QD), ca.horzcat(*QDD)  # (nq, P·N), point-major
    U = robot.inverse_dynamics.map(N * P)(Q, QD, QDD)
    w_row = ca.DM(np.repeat(wts, N)).T
    cost = 0
    rows = [U[i, :] for i in range(nq)]
    q_sym = ca.SX.sym("q")
    for s, y in zip(springs, Y):
        psi = ca.Function("psi", [q_sym], [s.basis.evaluate(q_sym)]).map(N * P)(Q[s.joint, :])
        rows[s.joint] = rows[s.joint] - (psi.T @ y).T
        cost += 0.5 * ca.dot(y, ca.DM(s.gram) @ y)
    for r in rows:
        cost += 0.5 * ca.sum2(r**2 * w_row)
    opti.minimize(cost)
    opti.subject_to(X[:, N] == X[:, 0])
    opti.subject_to(V[:, N] == V[:, 0])
    for stop in problem.constraints.frame_stops:
        k0, k1 = (round(t / dt) for t in stop.span)
        opti.subject_to(robot.frame_position(stop.frame)(X[:, k0]) == ca.DM(stop.position))
        for k in range(k0 + 1, k1 + 1):
            opti.subject_to(X[:, k] == X[:, k0])
        opti.subject_to(ca.vec(V[:, k0:k1 + 1]) == 0)
    for i in range(nq):
        opti.subject_to(opti.bounded(lo[i], X[i, :], hi[i]))
        opti.subject_to(opti.bounded(lo[i], Q[i, :], hi[i]))
    opti.set_initial(X, ctx["x0"])
    opti.set_initial(V, ctx["v0"])
    qp = mt.optimal_springs(problem, robot, ctx["grid"], springs, ctx["x0"], ctx["v0"])
    for y, (y0, _, _) in zip(Y, qp):
        opti.set_initial(y, y0)
    opti.solver("ipopt", {"expand": expand, "print_time": False},
                {"tol": problem.solver.tol, "print_level": 0, "sb": "yes", "max_iter": problem.solver.max_iter})
    graph_s = time.perf_counter() - t0
    t1 = time.perf_counter()
    try:
        sol = opti.solve()
        objective, status = float(sol.value(cost)), opti.stats()["return_status"]
    except RuntimeError:
        objective, status = float(opti.debug.value(cost)), opti.stats().get("return_status", "failed")
    wall = time.perf_counter() - t1
    stats = opti.stats()
    return {"problem": f"schmit_okada_2013_3dof ({'coarse' if quick_grid else 'full'})",
            "method": f"casadi.Opti (MX{', expand' if expand else ''})", "status": str(status),
            "iterations": int(stats.get("iter_count", -1)), "objective": objective, "graph_s": graph_s,
            "solve_s": wall, "total_s": graph_s + wall, "variables": int(opti.nx), "constraints": int(opti.ng)}


# --------------------------------------------------------------------------------------------------
# (c) Nelder–Mead over switching times


def nelder_mead_switching(case_letter: str, max_fev: int) -> dict[str, Any]:
    """Nelder–Mead on the arc durations of the case's bang-bang structure (the last arc fills t_f), path
    constraints and negative durations penalized; the same RK4 arcs as the switching-time NLP."""
    from scipy.optimize import minimize

    from springocp.problem import load_problem
    from springocp.reproduce.haddadin_2011 import PROBLEMS
    from springocp.transcription.switching_times import SwitchingTimeProblem, build_switching_time_nlp
    from springocp.workflows import elastic_joint as ej
    from springocp.workflows import system as sw

    problem = ej.expanded(load_problem(PROBLEMS / f"haddadin_2011_case_{case_letter}.yaml",
                                       ["formulation=switching_times"]))
    joint = sw.build_system(problem)
    tf = sw.final_time_of(problem, joint)
    if isinstance(tf, tuple):
        raise ValueError("free final time: not a Nelder–Mead case here")
    arcs = sw.switching_arcs(problem, joint)
    spec = problem.transcription.switching
    durations = np.asarray(spec.durations or [tf / len(arcs)] * len(arcs), float)
    durations = durations * tf / durations.sum()
    cost = sw.cost_model(problem, joint)
    stp = SwitchingTimeProblem(cost.ode, cost.x0, arcs, tf, cost.objective, sw.path_constraints(joint, cost.augmented),
                               steps_per_arc=spec.steps_per_arc)
    t0 = time.perf_counter()
    tr = build_switching_time_nlp(stp, durations)
    nlp = tr.nlp
    fg = ca.Function("fg", [nlp.x], [nlp.f, nlp.g])
    graph_s = time.perf_counter() - t0
    path = np.array([not (n.startswith("final_time")) for n, b in nlp.g_blocks.items() for _ in range(b.size)], bool)

    def penalized(z: np.ndarray) -> float:
        d = np.append(z, tf - z.sum())
        f, g = fg(d)
        g = np.asarray(g).ravel()
        viol = np.sum(np.maximum(0, -d)) + (np.sum(np.maximum(0, nlp.lbg - g)[path] + np.maximum(0, g - nlp.ubg)[path])
                                            if path.any() else 0.0)
        return float(f) + 1e3 * viol

    t1 = time.perf_counter()
    res = minimize(penalized, durations[:-1], method="Nelder-Mead",
                   options={"maxfev": max_fev, "xatol": 1e-9, "fatol": 1e-12})
    wall = time.perf_counter() - t1
    d = np.append(res.x, tf - res.x.sum())
    return {"problem": f"haddadin_2011_case_{case_letter}", "method": "Nelder–Mead over switching times",
            "status": str(res.message), "function_evaluations": int(res.nfev), "iterations": int(res.nit),
            "objective": float(fg(d)[0]), "link_velocity_final": -float(fg(d)[0]), "graph_s": graph_s,
            "solve_s": wall, "total_s": graph_s + wall, "durations": d.tolist()}


# --------------------------------------------------------------------------------------------------
# (d) plugless multi-start: the paper's parameterization vs the position transcription


def plugless_multistart(quick_grid: bool, transcription: str, starts: int) -> dict[str, Any]:
    """Seeded starts of the plugless arm, each evaluated on the exact model (net energy per cycle)."""
    from springocp.reproduce import vanderspaa_2019 as vs
    from springocp.workflows import spindle_cycle as sc

    fields: dict[str, Any] = {}
    if transcription == "paper":
        fields = {"transcription": "paper", "solver": {"max_iter": 300}}
    problem = vs._plugless(quick_grid, **fields)
    rows = []
    for seed in range(starts):
        s = sc.solve_start(problem, seed)
        net = math.nan
        if s["success"]:
            try:
                net = float(sc.evaluate(problem, s["x"])["ledger"]["net_energy"])
            except Exception:  # noqa: BLE001 - a start whose evaluation fails counts as not reached
                net = math.nan
        rows.append({"seed": seed, "success": bool(s["success"]), "status": s["status"], "time_s": float(s["time"]),
                     "iterations": int(s["iterations"]), "net_energy": net})
    return {"problem": "vanderspaa_2019_plugless", "transcription": transcription, "starts": rows,
            "grid": "quick" if quick_grid else "full"}


def starts_to_reach(rows: list[dict], target: float) -> dict[str, Any]:
    """Fraction of starts with net energy ≤ target, the expected starts to reach it (1/p), and the time."""
    hits = [r for r in rows if math.isfinite(r["net_energy"]) and r["net_energy"] <= target]
    n = len(rows)
    p = len(hits) / n if n else 0.0
    mean_t = float(np.mean([r["time_s"] for r in rows])) if rows else math.nan
    first = next((i + 1 for i, r in enumerate(rows) if r in hits), None)
    return {"target": target, "hits": len(hits), "starts": n, "fraction": p,
            "expected_starts": (1 / p) if p > 0 else math.inf, "first_hit_at_start": first,
            "expected_time_s": (mean_t / p) if p > 0 else math.inf, "mean_start_s": mean_t}


# --------------------------------------------------------------------------------------------------


def reference(jvr: list[dict[str, Any]], entry: str, formulation: str) -> dict[str, Any]:
    """The toolkit's measurement of ``entry``/``formulation`` from benchmark 1 of the same run (medians)."""
    for e in jvr:
        if e["name"] == entry and e.get("available"):
            f = e["formulations"].get(formulation, {})
            if f.get("available"):
                return {"method": f"springocp {formulation}", "objective": f["objective"], "status": f["status"],
                        "iterations": f["iterations"], "total_s": f["total_s"]["median"],
                        "solve_s": f["solve_s"]["median"]}
            return {"error": f.get("error", "not measured")}
    return {"error": f"{entry} not in this run"}


def _measure_reference(quick_grid: bool, formulation: str, extra: tuple[str, ...] = ()) -> dict[str, Any]:
    m = TrajectoryCase("schmit", schmit_loader(quick_grid, extra)).measure(formulation)
    return {"method": f"springocp {formulation}", "objective": m["objective"], "status": m["status"],
            "iterations": m["iterations"], "total_s": m["graph_s"] + m["build_s"] + m["solve_s"],
            "solve_s": m["solve_s"]}


def _compare(baseline: dict, reference: dict, names: tuple[str, str]) -> dict[str, Any]:
    return {"time_ratio": baseline["total_s"] / reference["total_s"] if reference.get("total_s") else math.nan,
            "objective": agreement(baseline["objective"], reference["objective"], names, AGREEMENT_RTOL)}


def run(mode: str, timeout: float, jvr: list[dict[str, Any]]) -> dict[str, Any]:
    """All baselines for ``mode``; each isolated (time-capped), failures reported."""
    full = mode == "full"
    out: dict[str, Any] = {}

    def call(fn, *args, cap: float = timeout):
        res = isolated(fn, *args, timeout=cap)
        return res["value"] if res["ok"] else {"error": res["error"]}

    coarse = "schmit_okada_2013_3dof (coarse)"
    refs = {f: reference(jvr, coarse, f) for f in ("joint", "reduced")}
    if "error" in refs["joint"]:  # not in this run's benchmark 1 (tiny smoke run): measure the joint one here
        refs["joint"] = call(_measure_reference, True, "joint")
    print("  baselines: (a) SLSQP + finite differences", flush=True)
    cap = 120.0 if full else (6.0 if mode == "quick" else 4.0)
    a = call(slsqp_reduced, True, 500 if full else 20, cap, cap=cap + 120)
    out["slsqp"] = {"baseline": a, "references": refs}
    if "error" not in a:
        out["slsqp"]["vs"] = {f: _compare(a, r, ("SLSQP", f)) for f, r in refs.items() if "error" not in r}
    print("  baselines: (b) casadi.Opti", flush=True)
    opti = {}
    for grid in ([True, False] if full else [True]):
        for expand in (False, True):
            if mode == "tiny" and expand:
                continue
            b = call(opti_schmit, grid, expand)
            ref = call(_measure_reference, grid, "joint", OPTI_AS_WRITTEN)  # springocp on the same NLP
            key = f"{'coarse' if grid else 'full'}/{'MX+expand' if expand else 'MX'}"
            opti[key] = {"baseline": b, "reference": ref}
            if "error" not in b and "error" not in ref:
                opti[key]["vs"] = _compare(b, ref, ("Opti", "springocp joint"))
    out["opti"] = opti
    print("  baselines: (c) Nelder–Mead over switching times", flush=True)
    nm = {}
    for letter in (("a", "b") if mode == "full" else ("a",)):
        c = call(nelder_mead_switching, letter, 4000 if full else 400)
        refs_c = {f: reference(jvr, f"haddadin_2011_case_{letter}", f) for f in ("switching_times", "collocation")}
        nm[letter] = {"baseline": c, "references": refs_c}
        if "error" not in c:
            nm[letter]["vs"] = {f: _compare(c, r, ("Nelder–Mead", f)) for f, r in refs_c.items() if "error" not in r}
    out["nelder_mead"] = nm
    if mode != "tiny":
        print("  baselines: (d) plugless multi-start", flush=True)
        # The paper's parameterization costs ~1 min per start on the full grid (RK4 at 1 mm): both
        # transcriptions run on the coarse grid (24 intervals, 5 mm RK4 step), side by side.
        n = 8 if full else 1
        paper = call(plugless_multistart, True, "paper", n, cap=timeout * 2)
        position = call(plugless_multistart, True, "position", n, cap=timeout * 2)
        d: dict[str, Any] = {"paper": paper, "position": position}
        if "error" not in paper and "error" not in position:
            best = min([r["net_energy"] for r in paper["starts"] + position["starts"]
                        if math.isfinite(r["net_energy"])], default=math.nan)
            targets = {"best + 0.01 J": best + 0.01, "best + 0.5 J": best + 0.5, "best + 2 J": best + 2.0}
            d["best_net_energy"] = best
            d["targets"] = {label: {"paper": starts_to_reach(paper["starts"], t),
                                    "position": starts_to_reach(position["starts"], t)}
                            for label, t in targets.items()}
        out["plugless_multistart"] = d
    return out
