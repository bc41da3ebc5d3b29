"""Issue 20 item 6: the peers in our own benchmark — springocp beside rockit and crocoddyl, one run.

Two tasks, each posed once from springocp's problem layer (robot, springs, bounds, stops, start) and
handed to every tool:

- **Schmit & Okada 2013** (``problems/schmit_okada_2013_3dof.yaml``): trajectory and three Hermite
  springs, periodic, four frame stops held for 1 s, as ``baselines.OPTI_AS_WRITTEN`` poses it (limits at
  the nodes / quadrature points, the uniform ridge) — against rockit (``rockit-meco``), the spring
  parameters as ``ocp.variable``, one rockit stage per hold and per move (the stop windows), multiple
  shooting (RK4) and direct collocation (Radau, degree 4);
- **a rigid UR5 reach** (``problems/robots/ur5_robot.urdf``, 1.5 s from rest at ``REACH_Q0`` to rest with
  tool0 where ``REACH_GOAL`` puts it, ½∫‖τ‖²dt) — against rockit and crocoddyl FDDP (RK4, the stop as a terminal
  penalty of weight ``REACH_PENALTY``; crocoddyl runs in its own venv, ``benchmarks/peers_crocoddyl.py``).

Rockit's states are (q, q̇) and its control q̈ (piecewise constant), the torque the model layer's CasADi
inverse dynamics, as in ``baselines.opti_schmit``: the dynamics are linear, so RK4 and collocation
are exact and the motion is the piecewise quadratic through the node states.

Measurements (the issue's rules): CPU time (``time.process_time`` in the forked child, ``isolated``);
``solve`` = the ``nlpsol`` call's own CPU clock (``t_proc_total``; crocoddyl: ``solve()``), ``build`` =
the rest of the tool's work (posing, transcription, derivative generation); the minimum of the repeats,
tools interleaved (A B C A B C …); every objective re-evaluated by :func:`evaluate` — NumPy Pinocchio
RNEA of each tool's motion on ``EVAL_POINTS`` Gauss points per interval, minus the springs, plus the
springs' penalty ½yᵀ(λΓ + εI)y — and the stop errors of that motion. Crocoddyl's piecewise-constant
torques are re-simulated (NumPy Pinocchio ABA, RK4 with ``RESIM_SUBSTEPS`` substeps per interval): its
effort is ½Σ‖τ_k‖²Δt (exact for those torques), its stop error that of the re-simulated motion.
"lead" = the peer's total CPU / springocp's at the same size. A missing peer is a row "unavailable:
<reason>", a failed or timed-out run a row with the error; nothing here fails on a timing.

    python benchmarks/peers.py            # full, ~13 min on 2 cores (760 s on 2026-12-24)
    python benchmarks/peers.py --quick    # 20 and 40 intervals, ~1 min
"""

from __future__ import annotations

import argparse
import datetime
import importlib.util
import json
import math
import os
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from benchmarks.baselines import OPTI_AS_WRITTEN  # noqa: E402
from benchmarks.common import isolated, machine, markdown_table  # noqa: E402
from benchmarks.registry import TrajectoryCase, schmit_loader  # noqa: E402

CROCODDYL_PYTHON = ROOT / "benchmarks" / ".venv-crocoddyl" / "bin" / "python"
CROCODDYL_SCRIPT = ROOT / "benchmarks" / "peers_crocoddyl.py"
#: Gauss–Legendre points per interval of the independent re-evaluation (the tools use 3–5)
EVAL_POINTS = 12
#: RK4 substeps per interval when crocoddyl's torques are re-simulated
RESIM_SUBSTEPS = 20
#: the UR5 reach: shoulder pan, shoulder lift and elbow from rest at REACH_Q0 to rest with tool0 where
#: REACH_GOAL puts it, after REACH_HORIZON; the wrist locked at REACH_WRIST (``locked:``; crocoddyl:
#: ``pinocchio.buildReducedModel``, as springocp locks). With the wrist free the effort reach is badly
#: conditioned: the wrist's directions cost almost nothing, and from one start springocp, rockit and
#: FDDP ended in three basins 2.6x apart (190 / 74 / 195, the wrist swung through a full turn). No joint
#: limits in any tool: FDDP poses none, and the effort optimum folds the elbow past its ±π limit to shed
#: gravity torque (with the limit: 161 against 36 without, 40 intervals).
REACH_WRIST = {"wrist_1_joint": -1.2, "wrist_2_joint": -1.57, "wrist_3_joint": 0.0}
REACH_Q0 = (0.0, -1.57, 1.2)
REACH_GOAL = (0.8, -1.3, 1.0)
REACH_HORIZON = 1.5
#: crocoddyl's terminal penalty weight on the stop (tool0 position and joint velocity), the issue's W
REACH_PENALTY = 1e6
MAX_ITER = 3000


# --------------------------------------------------------------------------------------------------
# the tasks, posed once from the problem layer


def reach_problem(intervals: int):
    """The rigid UR5 reach as a springocp problem (no springs, robot limits off: the peers pose none)."""
    import pinocchio as pin

    from springocp.problem import validate_problem

    model = pin.buildModelFromUrdf(str(ROOT / "problems" / "robots" / "ur5_robot.urdf"))
    pdata = model.createData()
    pin.framesForwardKinematics(model, pdata, np.array([*REACH_GOAL, *REACH_WRIST.values()]))
    target = pdata.oMf[model.getFrameId("tool0")].translation.round(4).tolist()

    data = {
        "kind": "multibody_trajectory", "name": "ur5_reach", "description": "rigid UR5 reach, effort",
        "robot": {"urdf": "robots/ur5_robot.urdf"}, "locked": dict(REACH_WRIST), "horizon": REACH_HORIZON,
        "trajectory": {"intervals": intervals, "quadrature_points": 4,
                       "initial_guess": {"seed": list(REACH_Q0)}},
        "constraints": {"initial_state": {"q": list(REACH_Q0), "qd": [0.0] * 3},
                        "frame_stops": [{"frame": "tool0", "position": target, "time": REACH_HORIZON}],
                        "use_robot_limits": False, "use_joint_limits": False, "continuous_limits": False},
        "formulation": "joint", "solver": {"tol": 1e-8},
    }
    return validate_problem(data, source=ROOT / "problems" / "ur5_pick_and_place.yaml")


def task_case(task: str, intervals: int) -> TrajectoryCase:
    """springocp's case of ``task`` (``schmit`` or ``reach``) at ``intervals`` time intervals."""
    if task == "schmit":
        return TrajectoryCase("schmit", schmit_loader(False, (*OPTI_AS_WRITTEN, f"trajectory.intervals={intervals}")),
                              pair=("joint",))
    return TrajectoryCase("reach", lambda _overrides: reach_problem(intervals), pair=("joint",))


@dataclass
class Task:
    """What every tool is given: the problem, springocp's set-up (robot, springs, bounds, default start)."""

    name: str
    intervals: int
    case: TrajectoryCase
    problem: Any
    ctx: dict
    stops: list = field(default_factory=list)  # (frame, position, t0, t1)

    @property
    def dt(self) -> float:
        return self.problem.horizon / self.intervals


def make_task(task: str, intervals: int) -> Task:
    case = task_case(task, intervals)
    problem = case.problem("joint")
    ctx = case.setup(problem)
    ctx["problem"] = problem
    if task == "reach":  # springocp's start holds the stop's IK from t = 0 (the initial state unmet): smoothstep
        s = np.linspace(0.0, 1.0, intervals + 1)
        q0, qg = np.asarray(REACH_Q0, float)[:, None], np.asarray(REACH_GOAL, float)[:, None]
        ctx["x0"] = q0 + (qg - q0) * (3 * s**2 - 2 * s**3)
        ctx["v0"] = (qg - q0) * (6 * s - 6 * s**2) / intervals  # q̇ Δt
    stops = [(s.frame, np.asarray(s.position, float), *(s.window if s.window is not None else (s.time, s.time)))
             for s in problem.constraints.frame_stops]
    if problem.cost.weights is not None or problem.cost.type != "actuator_torque_squared":
        raise ValueError("peers.py poses the unweighted effort cost only")
    return Task(task, intervals, case, problem, ctx, sorted(stops, key=lambda s: s[2]))


def start_springs(task: Task) -> list[np.ndarray]:
    from springocp.workflows import multibody_trajectory as mt

    c = task.ctx
    return [y for y, _, _ in mt.optimal_springs(task.problem, c["robot"], c["grid"], c["springs"], c["x0"], c["v0"])]


# --------------------------------------------------------------------------------------------------
# motions: per interval, polynomial coefficients of q in the local time s ∈ [0, Δt]


def hermite_coefficients(X: np.ndarray, V: np.ndarray, dt: float) -> np.ndarray:
    """(nq, N, 4) coefficients of the cubic Hermite pieces through nodes X and scaled velocities V = q̇Δt."""
    x0, x1, v0, v1 = X[:, :-1], X[:, 1:], V[:, :-1], V[:, 1:]
    c2 = 3 * (x1 - x0) - 2 * v0 - v1
    c3 = 2 * (x0 - x1) + v0 + v1
    return np.stack([x0, v0 / dt, c2 / dt**2, c3 / dt**3], axis=2)


def quadratic_coefficients(q: np.ndarray, qd: np.ndarray, a: np.ndarray) -> np.ndarray:
    """(nq, N, 3) coefficients of the pieces q_k + q̇_k s + ½a_k s² (node states, piecewise-constant q̈)."""
    return np.stack([q[:, :-1], qd[:, :-1], 0.5 * a], axis=2)


def motion_at(coef: np.ndarray, k: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """q, q̇, q̈ (nq × n) of the piecewise polynomial at local times ``s`` of intervals ``k``."""
    c = coef[:, k, :]  # nq × n × (deg+1)
    powers = np.arange(c.shape[2])
    sp = s[None, :, None] ** powers[None, None, :]
    q = np.sum(c * sp, axis=2)
    d1 = np.sum(c[:, :, 1:] * powers[1:] * (s[None, :, None] ** (powers[1:] - 1)), axis=2)
    d2 = (np.sum(c[:, :, 2:] * (powers[2:] * (powers[2:] - 1)) * (s[None, :, None] ** (powers[2:] - 2)), axis=2)
          if c.shape[2] > 2 else np.zeros_like(q))
    return q, d1, d2


# --------------------------------------------------------------------------------------------------
# the independent evaluation (one routine for every tool)


def _frame_positions(model, frame: str, q: np.ndarray) -> np.ndarray:
    import pinocchio as pin

    data, fid = model.createData(), model.getFrameId(frame)
    out = []
    for i in range(q.shape[1]):
        pin.framesForwardKinematics(model, data, q[:, i])
        out.append(data.oMf[fid].translation.copy())
    return np.array(out).T


def _spring_torques(task: Task, y: list[np.ndarray], q: np.ndarray) -> np.ndarray:
    w = np.zeros_like(q)
    for s, yi in zip(task.ctx["springs"], y):
        w[s.joint] = np.asarray(s.basis.values(np.asarray(yi, float), q[s.joint]), float).ravel()
    return w


def spring_penalty(task: Task, y: list[np.ndarray]) -> float:
    """½ Σ yᵢᵀ(λΓ + R)yᵢ with the problem's matrices (the same term for every tool)."""
    return sum(0.5 * float(np.asarray(yi) @ s.gram @ np.asarray(yi)) for s, yi in zip(task.ctx["springs"], y))


def evaluate(task: Task, coef: np.ndarray | None = None, y: list[np.ndarray] | None = None,
             torques: np.ndarray | None = None, states: np.ndarray | None = None) -> dict[str, float]:
    """The objective and stop errors of one tool's result, computed the same way for every tool.

    ``coef``: the motion (:func:`motion_at`), its torques by NumPy Pinocchio RNEA on ``EVAL_POINTS``
    Gauss points per interval minus the springs ``y``; or ``torques`` (nq × N, piecewise constant) with
    ``states`` their re-simulation at ``RESIM_SUBSTEPS`` points per interval (nq·2 × (N·S + 1)), effort
    ½Σ‖τ_k‖²Δt. Stop errors: the frame's distance to each stop on the window (max over samples), joint
    speed there, and for a periodic task |x(T) − x(0)|.
    """
    import pinocchio as pin

    from springocp.analysis.verification import rnea_samples

    model = task.ctx["robot"].model
    N, dt, T = task.intervals, task.dt, task.problem.horizon
    y = list(y or [])
    if coef is not None:
        xg, wg = np.polynomial.legendre.leggauss(EVAL_POINTS)
        s = np.tile((xg + 1) / 2 * dt, N)
        k = np.repeat(np.arange(N), EVAL_POINTS)
        q, qd, qdd = motion_at(coef, k, s)
        u = rnea_samples(model, q, qd, qdd) - _spring_torques(task, y, q)
        effort = 0.5 * float(np.sum(u**2 * np.tile(wg / 2 * dt, N)))

        def state_at(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            kk = np.clip(np.floor(t / dt + 1e-9).astype(int), 0, N - 1)
            qq, vv, _ = motion_at(coef, kk, t - kk * dt)
            return qq, vv
    else:
        effort = 0.5 * float(np.sum(torques**2) * dt)
        nq = model.nq
        t_res = np.linspace(0, T, states.shape[1])

        def state_at(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            idx = np.clip(np.rint(t / T * (states.shape[1] - 1)).astype(int), 0, states.shape[1] - 1)
            return states[:nq, idx], states[nq:, idx]

        del t_res
    penalty = spring_penalty(task, y)
    stop_err, stop_speed = 0.0, 0.0
    for frame, p, t0, t1 in task.stops:
        ts = np.linspace(t0, t1, max(2, int(round((t1 - t0) / dt)) * 4 + 1))
        qq, vv = state_at(ts)
        stop_err = max(stop_err, float(np.max(np.linalg.norm(_frame_positions(model, frame, qq) - p[:, None], axis=0))))
        stop_speed = max(stop_speed, float(np.max(np.abs(vv))))
    cons = task.problem.constraints
    q0, v0 = state_at(np.array([0.0]))
    qT, vT = state_at(np.array([T]))
    out = {"objective": effort + penalty, "effort": effort, "spring_penalty": penalty, "stop_error_m": stop_err,
           "stop_speed": stop_speed}
    if cons.periodic:
        out["periodic_error"] = float(max(np.max(np.abs(qT - q0)), np.max(np.abs(vT - v0))))
    if cons.final_state.qd is not None:
        out["final_speed"] = float(np.max(np.abs(vT)))
    if cons.initial_state.q is not None:
        out["initial_error"] = float(np.max(np.abs(q0[:, 0] - np.asarray(cons.initial_state.q, float))))
    del pin
    return out


def resimulate(task: Task, torques: np.ndarray, x0: np.ndarray, substeps: int = RESIM_SUBSTEPS) -> np.ndarray:
    """States (2nq × (N·substeps + 1)) of the forward dynamics (Pinocchio ABA, RK4) under
    piecewise-constant ``torques`` (nq × N) from ``x0``."""
    import pinocchio as pin

    model = task.ctx["robot"].model
    data, nq = model.createData(), model.nq
    h = task.dt / substeps

    def f(x, tau):
        return np.concatenate([x[nq:], pin.aba(model, data, x[:nq], x[nq:], tau)])

    x, out = np.array(x0, float), [np.array(x0, float)]
    for k in range(torques.shape[1]):
        tau = torques[:, k]
        for _ in range(substeps):
            k1 = f(x, tau)
            k2 = f(x + h / 2 * k1, tau)
            k3 = f(x + h / 2 * k2, tau)
            k4 = f(x + h * k3, tau)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            out.append(x.copy())
    return np.array(out).T


# --------------------------------------------------------------------------------------------------
# the tools (each runs in a forked child: its CPU clock is its own)


def _ipopt_options(task: Task) -> dict:
    return {"tol": task.problem.solver.tol, "print_level": 0, "sb": "yes", "max_iter": MAX_ITER}


def _springocp_options(problem):
    """The file's IPOPT options as ``run`` completes them (structured defaults), CasADi's call clock on."""
    from springocp.solve.nlp import ipopt_options
    from springocp.solve.structured import ReducedNlp, StructuredNlp, with_structured_defaults

    def options(nlp) -> dict:
        opts = ipopt_options(problem.solver)
        if isinstance(nlp, (StructuredNlp, ReducedNlp)):
            opts = with_structured_defaults(nlp, opts, "ipopt")
        return {**opts, "record_time": True}

    return options


def run_springocp(task: Task) -> dict[str, Any]:
    """springocp's default path (``TrajectoryCase.build``: stage-structured derivatives) from its start."""
    c0 = time.process_time()
    solver, ctx, tnlp = task.case.build("joint", options=_springocp_options(task.problem), ctx=dict(task.ctx))
    out = solver.solve(task.case.start(solver, ctx, "joint", task.ctx["x0"], task.ctx["v0"]))
    total = time.process_time() - c0
    solve = float(solver.solver.stats().get("t_proc_total", math.nan))
    v = tnlp.nlp.unpack(out["x"])
    X, V = np.atleast_2d(v["positions"]), np.atleast_2d(v["scaled_velocities"])
    y = [np.atleast_1d(v[f"spring_{s.name}"]) for s in task.ctx["springs"]]
    return {"status": out["status"], "iterations": out["iterations"], "own_objective": out["objective"],
            "build_cpu_s": total - solve, "solve_cpu_s": solve, "total_cpu_s": total,
            "coef": hermite_coefficients(X, V, task.dt), "y": y}


def _phases(task: Task) -> list[dict]:
    """The rockit stages: a hold per stop window, a move between; instants and the ends as boundary rows."""
    T, dt = task.problem.horizon, task.dt
    events, t = [], 0.0
    for frame, p, t0, t1 in task.stops:
        if t0 > t + 1e-9:
            events.append({"kind": "move", "t0": t, "t1": t0, "stop_end": None})
        if t1 > t0 + 1e-9:
            events.append({"kind": "hold", "t0": t0, "t1": t1, "stop": (frame, p)})
        elif events and events[-1]["t1"] >= t0 - 1e-9:
            events[-1]["stop_end"] = (frame, p)
        else:
            events.append({"kind": "point", "t0": t0, "stop": (frame, p)})
        t = max(t, t1)
    if t < T - 1e-9:
        events.append({"kind": "move", "t0": t, "t1": T, "stop_end": None})
    stages = [e for e in events if e["kind"] != "point"]
    for e in stages:
        e["k0"], e["k1"] = int(round(e["t0"] / dt)), int(round(e["t1"] / dt))
    points = [e for e in events if e["kind"] == "point"]
    if any(p["t0"] > 1e-9 for p in points):
        raise ValueError("an instant stop inside the horizon after a hold: not posed")
    for p in points:  # an instant stop at t = 0
        stages[0]["stop_start"] = p["stop"]
    return stages


def run_rockit(task: Task, method: str) -> dict[str, Any]:
    """The task in rockit: states q, q̇, control q̈, one stage per hold / move, springs as ``ocp.variable``."""
    import casadi as ca
    import rockit

    c0 = time.process_time()
    robot, springs, lo, hi = task.ctx["robot"], task.ctx["springs"], task.ctx["lo"], task.ctx["hi"]
    nq, dt = robot.nq, task.dt
    cons = task.problem.constraints
    ocp = rockit.Ocp()
    q_sym = ca.SX.sym("q")
    psi = [ca.Function("psi", [q_sym], [s.basis.evaluate(q_sym)]) for s in springs]
    stages = []
    X0, QD0 = task.ctx["x0"], task.ctx["v0"] / dt
    A0 = np.diff(QD0, axis=1) / dt
    grid_t = np.linspace(0, task.problem.horizon, task.intervals + 1)
    y0 = start_springs(task) if springs else []
    for i, ph in enumerate(_phases(task)):
        st = ocp.stage(t0=ph["t0"], T=ph["t1"] - ph["t0"])
        q, qd, a = st.state(nq), st.state(nq), st.control(nq)
        # the springs: one variable per stage (a stage's integrator sees only its own symbols), all equal
        Y = [st.variable(s.basis.n_params) for s in springs]
        st.set_der(q, qd)
        st.set_der(qd, a)
        tau = robot.inverse_dynamics(q, qd, a)
        for s, f, y in zip(springs, psi, Y):
            tau[s.joint] -= ca.dot(f(q[s.joint]), y)
        st.add_objective(st.integral(0.5 * ca.sumsqr(tau)))
        if np.isfinite(lo).any() or np.isfinite(hi).any():
            st.subject_to(ca.DM(lo) <= (q <= ca.DM(hi)))
        if ph["kind"] == "hold":
            frame, p = ph["stop"]
            st.subject_to(st.at_t0(robot.frame_position(frame)(q)) == ca.DM(p))
            st.subject_to(st.at_t0(qd) == 0)
            st.subject_to(a == 0)
        if ph.get("stop_end"):  # an instant stop is a rest too, as in springocp
            frame, p = ph["stop_end"]
            st.subject_to(st.at_tf(robot.frame_position(frame)(q)) == ca.DM(p))
            st.subject_to(st.at_tf(qd) == 0)
        if ph.get("stop_start"):
            frame, p = ph["stop_start"]
            st.subject_to(st.at_t0(robot.frame_position(frame)(q)) == ca.DM(p))
            st.subject_to(st.at_t0(qd) == 0)
        n = ph["k1"] - ph["k0"]
        if method == "multiple_shooting":
            st.method(rockit.MultipleShooting(N=n, M=1, intg="rk"))
        else:
            st.method(rockit.DirectCollocation(N=n, M=1, degree=4, scheme="radau"))
        # the start as functions of time (rockit 0.6.7's collocation refuses a matrix: NameError kron)
        for sym, values in ((q, X0), (qd, QD0), (a, np.hstack([A0, A0[:, -1:]]))):
            st.set_initial(sym, ca.vertcat(*[ca.interpolant("start", "linear", [grid_t], values[j])(st.t)
                                             for j in range(nq)]))
        for s, y, yi in zip(springs, Y, y0):
            st.set_initial(y, yi)
            if i == 0:
                st.add_objective(0.5 * ca.bilin(ca.DM(s.gram), y, y))
            else:
                ocp.subject_to(st.at_t0(y) == stages[0][0].at_t0(stages[0][4][springs.index(s)]))
        stages.append((st, q, qd, a, Y))
    for (s1, q1, v1, *_), (s2, q2, v2, *_) in zip(stages[:-1], stages[1:]):
        ocp.subject_to(s2.at_t0(q2) == s1.at_tf(q1))
        ocp.subject_to(s2.at_t0(v2) == s1.at_tf(v1))
    (sa, qa, va, *_), (sb, qb, vb, *_) = stages[0], stages[-1]
    if cons.periodic:
        ocp.subject_to(sb.at_tf(qb) == sa.at_t0(qa))
        ocp.subject_to(sb.at_tf(vb) == sa.at_t0(va))
    if cons.initial_state.q is not None:
        ocp.subject_to(sa.at_t0(qa) == ca.DM(cons.initial_state.q))
    if cons.initial_state.qd is not None:
        ocp.subject_to(sa.at_t0(va) == ca.DM(cons.initial_state.qd))
    if cons.final_state.qd is not None:
        ocp.subject_to(sb.at_tf(vb) == ca.DM(cons.final_state.qd))
    ocp.solver("ipopt", {"record_time": True, "print_time": False, "ipopt": _ipopt_options(task)})
    try:
        sol = ocp.solve()
        status_ok = True
    except RuntimeError:
        sol, status_ok = ocp.non_converged_solution, False
    total = time.process_time() - c0
    stats = sol.stats
    qs, vs, As = [], [], []
    for i, (st, q, qd, a, _) in enumerate(stages):
        _, qv = sol(st).sample(q, grid="control")
        _, vv = sol(st).sample(qd, grid="control")
        _, av = sol(st).sample(a, grid="control")
        sl = slice(0 if i == 0 else 1, None)  # the shared node once
        qs.append(np.atleast_2d(qv).reshape(-1, nq)[sl])
        vs.append(np.atleast_2d(vv).reshape(-1, nq)[sl])
        As.append(np.atleast_2d(av).reshape(-1, nq)[:-1])
    q, qd, a = np.vstack(qs).T, np.vstack(vs).T, np.vstack(As).T
    solve = float(stats.get("t_proc_total", math.nan))
    return {"status": str(stats.get("return_status", "")) + ("" if status_ok else " (failed)"),
            "iterations": int(stats.get("iter_count", -1)),
            "own_objective": float(sum(sol(st).value(st.objective) for st, *_ in stages)),
            "build_cpu_s": total - solve, "solve_cpu_s": solve, "total_cpu_s": total,
            "coef": quadratic_coefficients(q, qd, a),
            "y": [np.atleast_1d(sol(stages[0][0]).value(y)) for y in stages[0][4]]}


def run_crocoddyl(task: Task, timeout: float) -> dict[str, Any]:
    """crocoddyl FDDP in its own venv (``peers_crocoddyl.py``), from springocp's start; JSON both ways."""
    import pinocchio as pin

    from springocp.analysis.verification import rnea_samples

    c = task.ctx
    model = c["robot"].model
    X0, QD0 = c["x0"], c["v0"] / task.dt
    mid = hermite_coefficients(X0, c["v0"], task.dt)
    qm, vm, am = motion_at(mid, np.arange(task.intervals), np.full(task.intervals, task.dt / 2))
    us0 = rnea_samples(model, qm, vm, am)
    frame, p, _, _ = task.stops[-1]
    request = {"urdf": str(ROOT / "problems" / "robots" / "ur5_robot.urdf"), "frame": frame, "target": p.tolist(),
               "horizon": task.problem.horizon, "intervals": task.intervals, "penalty": REACH_PENALTY,
               "q0": list(REACH_Q0), "xs0": np.vstack([X0, QD0]).T.tolist(), "us0": us0.T.tolist(),
               "max_iter": MAX_ITER, "locked": REACH_WRIST,
               "joint_names": [model.names[i] for i in range(1, model.njoints)]}
    proc = subprocess.run([str(CROCODDYL_PYTHON), str(CROCODDYL_SCRIPT)], input=json.dumps(request),
                          capture_output=True, text=True, timeout=timeout)
    if proc.returncode != 0:
        raise RuntimeError(f"peers_crocoddyl.py exit {proc.returncode}: {proc.stderr.strip()[-300:]}")
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    us = np.array(out.pop("us"), float).T
    xs = np.array(out.pop("xs"), float).T
    out["own_stop_error_m"] = float(np.linalg.norm(_frame_positions(model, frame, xs[:model.nq, -1:])[:, 0] - p))
    x0 = np.concatenate([np.asarray(REACH_Q0, float), np.zeros(model.nv)])
    out["torques"], out["states"] = us, resimulate(task, us, x0)
    del pin
    return out


def crocoddyl_available() -> str:
    """"" when the crocoddyl venv runs, else why not."""
    if not CROCODDYL_PYTHON.exists():
        return f"unavailable: no {CROCODDYL_PYTHON.relative_to(ROOT)} (make bench-peers creates it)"
    proc = subprocess.run([str(CROCODDYL_PYTHON), str(CROCODDYL_SCRIPT), "--versions"], capture_output=True, text=True,
                          timeout=120)
    if proc.returncode != 0:
        return f"unavailable: crocoddyl venv broken: {proc.stderr.strip().splitlines()[-1] if proc.stderr else ''}"
    return ""


# --------------------------------------------------------------------------------------------------
# the run


TOOLS = {
    "schmit": ["springocp", "rockit MS (RK4)", "rockit DC (Radau 4)"],
    "reach": ["springocp", "rockit MS (RK4)", "crocoddyl FDDP (RK4)"],
}


def _one(tool: str, task: Task, timeout: float) -> dict[str, Any]:
    if tool == "springocp":
        return run_springocp(task)
    if tool.startswith("rockit"):
        return run_rockit(task, "multiple_shooting" if " MS" in tool else "collocation")
    return run_crocoddyl(task, timeout)


def measure(tool: str, task: Task, timeout: float) -> dict[str, Any]:
    """One isolated run of ``tool`` on ``task`` and its independent evaluation (in this process)."""
    res = isolated(_one, tool, task, timeout, timeout=timeout + 30, quiet=True)
    if not res["ok"]:
        return {"error": res["error"]}
    r = res["value"]
    if "coef" in r:
        ev = evaluate(task, coef=r.pop("coef"), y=r.pop("y"))
    else:
        ev = evaluate(task, torques=r.pop("torques"), states=r.pop("states"))
    return {**r, **ev}


def availability() -> dict[str, str]:
    out = {"springocp": ""}
    missing = "unavailable: rockit-meco not installed (make bench-peers)"
    out["rockit"] = "" if importlib.util.find_spec("rockit") else missing
    try:
        out["crocoddyl"] = crocoddyl_available()
    except Exception as exc:  # noqa: BLE001 - a row, never a crash
        out["crocoddyl"] = f"unavailable: {type(exc).__name__}: {exc}"
    return out


def _peer(tool: str) -> str:
    return tool.split()[0]


def run(mode: str, timeout: float, sizes: dict[str, list[int]], repeats: int, budget_s: float) -> dict[str, Any]:
    avail = availability()
    results: dict[str, Any] = {"mode": mode, "repeats": repeats, "availability": avail, "tasks": {}}
    for name, ns in sizes.items():
        rows: list[dict] = []
        last_total: dict[str, float] = {}
        last_n: dict[str, int] = {}
        for n in ns:
            print(f"  {name}: {n} intervals", flush=True)
            try:
                task = make_task(name, n)
            except Exception as exc:  # noqa: BLE001
                rows.append({"tool": "all", "intervals": n, "error": f"set-up failed: {type(exc).__name__}: {exc}"})
                continue
            tools = []
            for tool in TOOLS[name]:
                why = avail.get(_peer(tool), "")
                if why:
                    rows.append({"tool": tool, "intervals": n, "error": why})
                elif tool in last_total and last_total[tool] * (n / last_n[tool]) ** 1.5 > budget_s:
                    rows.append({"tool": tool, "intervals": n,
                                 "error": f"skipped: predicted over {budget_s:.0f} s (N^1.5 from {last_n[tool]})"})
                else:
                    tools.append(tool)
            runs: dict[str, list[dict]] = {t: [] for t in tools}
            for _ in range(repeats):  # interleaved: A B C A B C …
                for tool in tools:
                    if runs[tool] and "error" in runs[tool][-1]:
                        continue
                    runs[tool].append(measure(tool, task, timeout))
            for tool in tools:
                good = [r for r in runs[tool] if "error" not in r]
                if not good:
                    rows.append({"tool": tool, "intervals": n, "error": runs[tool][-1]["error"]})
                    continue
                best = min(good, key=lambda r: r["total_cpu_s"])
                row = {"tool": tool, "intervals": n, **best, "repeats": len(good),
                       "total_cpu_s_all": [r["total_cpu_s"] for r in good]}
                rows.append(row)
                last_total[tool], last_n[tool] = best["total_cpu_s"], n
        _ratios(rows)
        results["tasks"][name] = rows
    return results


def _ratios(rows: list[dict]) -> None:
    """Our lead (their total CPU / ours at the same size) and each objective's gap to the best found."""
    ours = {r["intervals"]: r for r in rows if r["tool"] == "springocp" and "error" not in r}
    objs = [r["objective"] for r in rows if "error" not in r and np.isfinite(r.get("objective", math.nan))]
    ref = min(objs) if objs else math.nan
    for r in rows:
        if "error" in r:
            continue
        o = ours.get(r["intervals"])
        r["lead"] = r["total_cpu_s"] / o["total_cpu_s"] if o else math.nan
        r["gap_to_best"] = (r["objective"] - ref) / abs(ref) if np.isfinite(ref) else math.nan


def render(results: dict[str, Any]) -> str:
    m = results.get("machine", {})
    command = f"python benchmarks/peers.py{' --quick' if results['mode'] == 'quick' else ''}"
    lines = [f"# Peers — {results.get('date', '')} ({results['mode']})", "",
             f"`{command}`; machine: {m.get('cpu')}, {m.get('cores')} cores, load average "
             f"{results.get('load', '?')} at the start; Python {m.get('python')}, CasADi {m.get('casadi')}, "
             f"versions {results.get('versions', {})}. CPU seconds, the minimum of "
             f"{results['repeats']} interleaved repeats; objectives re-evaluated by `peers.evaluate` "
             f"({EVAL_POINTS} Gauss points per interval, NumPy Pinocchio); lead = their total / springocp's.", ""]
    titles = {"schmit": "Schmit & Okada 2013 co-design (3 Hermite springs, periodic, 4 held stops)",
              "reach": f"Rigid UR5 reach ({REACH_HORIZON} s, effort; crocoddyl: stop as a terminal penalty "
                       f"W = {REACH_PENALTY:g})"}
    for name, rows in results["tasks"].items():
        lines += [f"## {titles.get(name, name)}", ""]
        header = ["intervals", "tool", "status", "iterations", "build CPU [s]", "solve CPU [s]", "total CPU [s]",
                  "lead", "objective (re-evaluated)", "gap to best", "own objective", "stop error [m]",
                  "own stop error [m]"]
        body = []
        for r in sorted(rows, key=lambda r: (r["intervals"], TOOLS[name].index(r["tool"])
                                               if r["tool"] in TOOLS[name] else 9)):
            if "error" in r:
                body.append([r["intervals"], r["tool"], r["error"]] + ["–"] * (len(header) - 3))
                continue
            stop = max(r.get("stop_error_m", 0.0), 0.0)
            body.append([r["intervals"], r["tool"], r["status"], r["iterations"], r["build_cpu_s"], r["solve_cpu_s"],
                         r["total_cpu_s"], r["lead"], f"{r['objective']:.8g}", r["gap_to_best"],
                         f"{r['own_objective']:.8g}", stop, r.get("own_stop_error_m", "exact")])
        lines.append(markdown_table(header, body))
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="20 and 40 intervals (~1 min)")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results"))
    ap.add_argument("--sizes", help="comma-separated interval counts for both tasks (overrides the mode)")
    ap.add_argument("--repeats", type=int)
    ap.add_argument("--only", help="schmit or reach")
    args = ap.parse_args(argv)
    mode = "quick" if args.quick else "full"
    if args.sizes:
        ns = [int(s) for s in args.sizes.split(",")]
        sizes = {"schmit": ns, "reach": ns}
    elif args.quick:
        sizes = {"schmit": [20, 40], "reach": [20, 40]}
    else:
        sizes = {"schmit": [20, 40, 80, 160, 320], "reach": [20, 40, 80, 160, 320]}
    if args.only:
        sizes = {k: v for k, v in sizes.items() if k == args.only}
    repeats = args.repeats or 3
    t0 = time.perf_counter()
    results = run(mode, timeout=600.0, sizes=sizes, repeats=repeats, budget_s=150.0 if mode == "full" else 30.0)
    results["machine"] = machine()
    results["date"] = datetime.date.today().isoformat()
    results["load"] = round(os.getloadavg()[0], 2)
    results["wall_s"] = time.perf_counter() - t0
    results["versions"] = _versions(results["availability"])
    text = render(results)
    print(text)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    stem = out / f"{results['date']}{'-quick' if mode == 'quick' else ''}_peers"
    stem.with_suffix(".json").write_text(json.dumps(results, indent=1, default=_json))
    stem.with_suffix(".md").write_text(text)
    print(f"wrote {stem}.json, {stem}.md ({results['wall_s']:.0f} s)")
    return 0


def _versions(avail: dict[str, str]) -> dict[str, str]:
    from importlib.metadata import PackageNotFoundError, version

    out = {}
    for pkg in ("pin", "rockit-meco"):
        try:
            out[pkg] = version(pkg)
        except PackageNotFoundError:
            out[pkg] = "missing"
    if not avail.get("crocoddyl"):
        proc = subprocess.run([str(CROCODDYL_PYTHON), str(CROCODDYL_SCRIPT), "--versions"], capture_output=True,
                              text=True, timeout=120)
        out.update({f"crocoddyl venv {k}": v for k, v in json.loads(proc.stdout).items()})
    return out


def _json(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    return str(value)


if __name__ == "__main__":
    raise SystemExit(main())
