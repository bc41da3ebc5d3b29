"""Designed parallel springs of a ``kind: system`` problem under collocation (issue 19: a design spring is a
System element): Hermite time's spring (basis, curvature, stiffness and torque-limit rows) built on the
spring's fixed range, its parameters design states of the System, the motion held inside the range."""

from __future__ import annotations

import numpy as np

from springocp.model.elements import DesignedParallelSpring
from springocp.model.springs import make_spring_basis
from springocp.problem import ProblemError
from springocp.problem.multibody_trajectory import Constraints, SpringShape, resolve_spring_energy
from springocp.workflows import multibody_trajectory as mt


def designed_parallel_spring(problem, robot, k: int) -> DesignedParallelSpring:
    """The design spring of ``actuation[k].parallel`` under collocation: Hermite time's spring
    (:func:`springocp.workflows.multibody_trajectory.joint_spring`: basis, curvature λΓ, stiffness rows, the
    torque limit on its Bernstein hull) on its fixed range (``[lo, hi]`` or ``limits``; the motion is held
    inside it, :func:`spring_ranges`), with the ridge R = ε t_f I (``ridge: uniform``: there is no reference
    motion to scale ``singular`` by before the solve; on Schmit & Okada the two differ by 1.4e-5 relative)."""
    a = problem.actuation[k]
    spec = a.parallel
    j = robot.joint_names.index(a.joint)
    lo, hi = spring_ranges(problem, robot)[a.joint]
    basis = make_spring_basis(spec.type, lo, hi, intervals=spec.intervals, order=spec.order)
    tf = problem.phases[0].duration.final_time or problem.phases[0].duration.final_time_max or 1.0
    ridge = spec.regularization * tf * np.eye(basis.n_params)
    s = mt.joint_spring(spec.model_copy(update={"joint": a.joint}), j, robot, basis,
                        spec.curvature_weight * basis.curvature_gram(), ridge)
    return DesignedParallelSpring(s.basis, s.gram, s.theta, s.d, charge_price=spring_energy_mode(problem)[1])


def spring_energy_mode(problem) -> tuple[str, float]:
    """(mode, price) of the designed springs' energy between the ends under collocation, resolved as Hermite
    time's (:func:`springocp.problem.multibody_trajectory.resolve_spring_energy`, the price of a joule the
    ``electrical_energy`` term's weight); the charge price · [E(q(0)) − E(q(T))] is carried by the running
    cost as price · Σ w_i(q_i) q̇_i (its integral is that difference), so the objective pays for what the
    springs give and credits what they take."""
    electrical = [t.weight for t in problem.cost if t.term == "electrical_energy"]
    cons = problem.constraints if problem.constraints is not None else Constraints()
    return resolve_spring_energy(cons, electrical[0] if electrical else None)


def spring_ranges(problem, robot) -> dict[str, tuple[float, float]]:
    """[lo, hi] of each designed parallel spring by joint: as given, or the joint's position limits
    (``limits``); ``auto`` is refused by the schema under collocation (it refits to the optimal motion)."""
    out = {}
    lo_all, hi_all = (np.asarray(b, float) for b in robot.position_limits)
    for k, a in enumerate(problem.actuation):
        if isinstance(a.parallel, SpringShape):
            if a.parallel.range == "limits":
                i = robot.joint_names.index(a.joint)
                if not (np.isfinite(lo_all[i]) and np.isfinite(hi_all[i]) and abs(lo_all[i]) < mt._NO_LIMIT
                        and abs(hi_all[i]) < mt._NO_LIMIT):
                    raise ProblemError(f"actuation[{k}].parallel.range", f"joint {a.joint!r} has no finite "
                                       "position limits: give [lo, hi]")
                out[a.joint] = (float(lo_all[i]), float(hi_all[i]))
            else:
                out[a.joint] = tuple(float(v) for v in a.parallel.range)
    return out


def within_spring_ranges(problem, robot, position_limits):
    """The position limits (lo, hi) intersected with every designed spring's range (its basis spans no
    more; None when nothing is limited)."""
    ranges = spring_ranges(problem, robot)
    if not ranges:
        return position_limits
    lo, hi = position_limits or (np.full(robot.nq, -np.inf), np.full(robot.nq, np.inf))
    lo, hi = lo.copy(), hi.copy()
    for joint, (a, b) in ranges.items():
        i = robot.joint_names.index(joint)
        lo[i], hi[i] = max(lo[i], a), min(hi[i], b)
    return lo, hi
