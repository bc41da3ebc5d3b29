"""The crocoddyl side of ``benchmarks/peers.py``: the rigid UR5 reach with FDDP, run in crocoddyl's own venv.

Reads one JSON request on stdin (URDF, the joints to lock, frame, target, horizon, intervals, penalty
weight, q0, start states ``xs0`` and torques ``us0``, max_iter, the joint names peers.py expects), prints
one JSON line: torques, states, iterations, status, its own cost and the CPU seconds of building (models,
problem, solver) and solving (``time.process_time``). ``--versions`` prints the venv's versions. Imports
nothing from springocp (this venv has neither it nor its CasADi).

Model: ``DifferentialActionModelFreeFwdDynamics`` (ABA) with full actuation, integrated by RK4
(``IntegratedActionModelRK``, ``RKType.four``) at Δt = T/N; running cost ½‖τ‖² (integrated: ½‖τ‖²Δt); the
stop as a terminal penalty W·½(‖p_frame − p*‖² + ‖q̇‖²).
"""

from __future__ import annotations

import json
import sys
import time


def versions() -> dict[str, str]:
    from importlib.metadata import version

    return {pkg: version(pkg) for pkg in ("crocoddyl", "pin", "numpy")}


def solve(req: dict) -> dict:
    import crocoddyl
    import numpy as np
    import pinocchio as pin

    c0 = time.process_time()
    model = pin.buildModelFromUrdf(req["urdf"])
    if req.get("locked"):  # the joints springocp locks, at the same values (springocp.model.system.lock_joints)
        q_ref = pin.neutral(model)
        ids = [model.getJointId(name) for name in req["locked"]]
        for jid, value in zip(ids, req["locked"].values()):
            q_ref[model.joints[jid].idx_q] = value
        model = pin.buildReducedModel(model, ids, q_ref)
    names = [model.names[i] for i in range(1, model.njoints)]
    if names != req["joint_names"] or model.nq != model.nv:
        raise ValueError(f"joint order or configuration space differs: {names} (nq {model.nq}, nv {model.nv})")
    nq, nv = model.nq, model.nv
    state = crocoddyl.StateMultibody(model)
    actuation = crocoddyl.ActuationModelFull(state)
    nu = actuation.nu
    dt = req["horizon"] / req["intervals"]

    running = crocoddyl.CostModelSum(state, nu)
    running.addCost("effort", crocoddyl.CostModelResidual(state, crocoddyl.ResidualModelControl(state, nu)), 1.0)
    terminal = crocoddyl.CostModelSum(state, nu)
    fid = model.getFrameId(req["frame"])
    target = np.asarray(req["target"], float)
    terminal.addCost("stop", crocoddyl.CostModelResidual(
        state, crocoddyl.ResidualModelFrameTranslation(state, fid, target, nu)), req["penalty"])
    rest = crocoddyl.ActivationModelWeightedQuad(np.concatenate([np.zeros(nq), np.ones(nv)]))
    terminal.addCost("rest", crocoddyl.CostModelResidual(
        state, rest, crocoddyl.ResidualModelState(state, np.zeros(nq + nv), nu)), req["penalty"])
    run_model = crocoddyl.IntegratedActionModelRK(
        crocoddyl.DifferentialActionModelFreeFwdDynamics(state, actuation, running), crocoddyl.RKType.four, dt)
    end_model = crocoddyl.IntegratedActionModelRK(
        crocoddyl.DifferentialActionModelFreeFwdDynamics(state, actuation, terminal), crocoddyl.RKType.four, 0.0)
    x0 = np.concatenate([np.asarray(req["q0"], float), np.zeros(nv)])
    problem = crocoddyl.ShootingProblem(x0, [run_model] * req["intervals"], end_model)
    solver = crocoddyl.SolverFDDP(problem)
    xs0 = [np.asarray(x, float) for x in req["xs0"]]
    xs0[0] = x0
    us0 = [np.asarray(u, float) for u in req["us0"]]
    c1 = time.process_time()
    converged = solver.solve(xs0, us0, int(req["max_iter"]), False)
    c2 = time.process_time()
    return {"status": "converged" if converged else f"not converged (stop {solver.stop:.2e})",
            "iterations": int(solver.iter), "own_objective": float(solver.cost),
            "build_cpu_s": c1 - c0, "solve_cpu_s": c2 - c1, "total_cpu_s": c2 - c0,
            "us": [np.asarray(u).tolist() for u in solver.us], "xs": [np.asarray(x).tolist() for x in solver.xs]}


def main() -> int:
    if "--versions" in sys.argv:
        print(json.dumps(versions()))
        return 0
    print(json.dumps(solve(json.loads(sys.stdin.read()))))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
