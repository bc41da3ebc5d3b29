"""The plugless position transcription of :class:`springocp.transcription.position.PluglessTranscription`
built stage-wise (``solver.derivatives: structured``, ``kind: spindle_cycle``, ``transcription: position``).

The same NLP as ``PluglessTranscription.build`` — the variable blocks ``speed_down``, ``speed_up``,
``spring_force`` (joint) or ``coast_spring`` (reduced with coasting intervals), ``motoring_<phase>``,
``generating_<phase>`` (joint and fixed springs) in the same order with the same bounds and start, the
constraint blocks ``coast_<phase>``, ``motor_force_<phase>``, ``accel_<phase>``, ``voltage_<phase>`` with
the same rows and bounds, the same objective — given as stage terms of :mod:`springocp.solve.structured`,
so IPOPT's gradient, Jacobian and Lagrangian Hessian (eqs. 4–6 there) are assembled from a few small SX
functions differentiated once instead of AD over the whole graph.

*Interval stage* (van der Spaa et al. 2019, eq. 7 on the shared grid, position.py): interval k reads
w_k = (s^d_k, s^d_{k+1}, s^u_k, s^u_{k+1}[, F_s,k][, p^d_k, q^d_k, p^u_k, q^u_k]) and, per phase i,

    v̄_k = (s_k + s_{k+1})/2,  ÿ_k = (s_{k+1}² − s_k²)/(2Δy),  F_j = m̃ÿ_k + m g + F_f(v̄^pos_k)
    φ_k = Σ_{i moving at k} [σ(ẏ) n_s T_m Δy + R I² Δy/v̄_k + P_oh Δy/v̄_k]                    (eq. 7)

with the spring F_s,k a variable (joint; the split σ(ẏ)F_m = p − q, T_m and the no-load factor r/(r + δ)
of ``SpindleDrive.split_interval_energy``), a constant datum (fixed ``linear`` / ``none`` springs, also
split), or eq. (8) with the candidate check of ``optimal_interval_force`` (reduced: the exact model, a
function of the interval's four speeds only). Its rows: d(F_j − F_s) − (p − q) = 0 (moving phases of the
split forms), ÿ_k (``limits.acceleration``) and U = R I + k_t n_s ẏ (``limits.voltage``). The cost is
separable by interval, so every interval is one stage; intervals are grouped into one term per coasting
pattern (which phases coast there: those drop their eq. 7 part and their motor-force row, and in
``reduced`` F_s,k is the ``coast_spring`` variable instead of eq. 8), each group's function built once.

*Coasting stage* (position.py ``coast_interval``): a coasting interval of a phase reads (s_k, s_{k+1}[, F_s])
and its data (y_from, y_to); its row is z_to − Φ(z_from) with Φ the RK4 (``COAST_SUBSTEPS``) motor-off
motion dz/dy = (F_s(y) − m g − F_f)/m̃, its cost P_oh t. One term per kind of interval: the first (from
rest forwards, the ξ² substitution), the last (from rest backwards), interior ones (forwards).

Every piece of the graph NLP has its stage here, so the stage-wise build covers every combination
``PluglessTranscription.build`` supports (:func:`structured_support` names what it does not: the
paper's parameterization, a cumulative integral over the whole path with no interval stages).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from springocp.solve.structured import StageTerm, StructuredBuilder, StructuredNlp
from springocp.transcription import position as pos


def structured_support(problem) -> str:
    """Why the stage-wise builder cannot build this ``spindle_cycle`` problem ("" if it can)."""
    if problem.transcription != "position":
        return (f"transcription {problem.transcription!r}: the paper's parameterization integrates the speed "
                "along the whole path (a cumulative sum), it has no interval stages")
    return ""


def build_plugless_stages(tr: pos.PluglessTranscription, smoothing: float = 0.0) -> StructuredNlp:
    """The stage-wise NLP of ``tr`` (the same NLP as ``tr.build(smoothing)``, module docstring)."""
    n, lim = tr.grid.intervals, tr.limits
    optimal, joint = tr.spring == "optimal", tr.formulation == "joint"
    split = joint or not optimal
    b = StructuredBuilder()
    vmax = lim.speed if lim.speed is not None else np.inf
    speed = {}
    for name, _, _ in pos.PHASES:
        lb, ub = np.full(n + 1, tr.min_speed), np.full(n + 1, vmax)
        lb[[0, -1]] = ub[[0, -1]] = 0.0
        speed[name] = b.variable(f"speed_{name}", n + 1, lb=lb, ub=ub, init=0.5).ravel()
    fmax = np.inf if lim.spring_force is None else lim.spring_force
    spring_var = np.full(n, -1, np.int64)  # x-index of F_s,k where it is a variable
    if optimal and joint:
        spring_var[:] = b.variable("spring_force", n, lb=-fmax, ub=fmax, init=12.0).ravel()
    elif optimal:
        coast = tr.coast_spring_intervals()
        if coast.size:
            spring_var[coast] = b.variable("coast_spring", coast.size, lb=-fmax, ub=fmax, init=12.0).ravel()
    fixed = None if optimal else tr.fixed_spring()
    masks = {name: tr.coast_mask(name) for name, _, _ in pos.PHASES}

    # coasting rows come first (PluglessTranscription._add_coasting runs before the objective)
    for name, loaded, d in pos.PHASES:
        idx = np.flatnonzero(masks[name])
        rows = b.rows(f"coast_{name}", idx.size)
        if rows is not None:
            _coast_terms(b, tr, name, loaded, d, idx, rows, speed[name], spring_var)

    # split variables and the interval rows, block by block in the graph's order
    pq, row_of = {}, {}
    for name, _, _ in pos.PHASES:
        coast = masks[name]
        if split:
            ub = np.where(coast, 0.0, np.inf)
            init = np.where(coast, 0.0, 1.0)
            pq[name] = (b.variable(f"motoring_{name}", n, lb=0.0, ub=ub, init=init).ravel(),
                        b.variable(f"generating_{name}", n, lb=0.0, ub=ub, init=init).ravel())
            moving = np.flatnonzero(~coast)
            rows = b.rows(f"motor_force_{name}", moving.size)
            at = np.full(n, -1, np.int64)
            if rows is not None:
                at[moving] = rows
            row_of[("motor_force", name)] = at
        if lim.acceleration is not None:
            row_of[("accel", name)] = b.rows(f"accel_{name}", n, -lim.acceleration, lim.acceleration)
        if lim.voltage is not None:
            row_of[("voltage", name)] = b.rows(f"voltage_{name}", n, -lim.voltage, lim.voltage)

    # one interval term per coasting pattern (down coasts, up coasts)
    pattern = np.stack([masks["down"], masks["up"]], axis=1)
    for key in sorted({tuple(bool(v) for v in r) for r in pattern}):
        ks = np.flatnonzero(np.all(pattern == np.array(key), axis=1))
        _interval_term(b, tr, ks, dict(zip(("down", "up"), key)), speed, spring_var, fixed, pq, row_of,
                       smoothing)
    return b.build()


def _interval_term(b: StructuredBuilder, tr: pos.PluglessTranscription, ks: np.ndarray, coasts: dict,
                   speed: dict, spring_var: np.ndarray, fixed, pq: dict, row_of: dict, smoothing: float) -> None:
    """The interval stages k ∈ ``ks`` (all with the same coasting pattern ``coasts``): cost and rows."""
    drive, dy, lim = tr.drive, tr.grid.dy, tr.limits
    sym, cols = [], []

    def take(label: str, index: np.ndarray):
        sym.append(ca.SX.sym(label))
        cols.append(index)
        return sym[-1]

    s = {name: ca.vertcat(take(f"s_{name}_k", speed[name][ks]), take(f"s_{name}_k1", speed[name][ks + 1]))
         for name, _, _ in pos.PHASES}
    data, values = None, None
    kin = {name: pos.phase_forces(drive, s[name], dy, loaded, d) for name, loaded, d in pos.PHASES}
    if spring_var[ks[0]] >= 0:
        spring = take("F_s", spring_var[ks])
    elif fixed is not None:
        data, values = ca.SX.sym("F_s"), fixed[ks].reshape(-1, 1)
        spring = data
    else:  # reduced: eq. (8) with the candidate check on this interval's joint forces (position.py)
        fmax = tr.limits.spring_force
        spring = pos.optimal_interval_force(drive, [kin["down"][2], kin["up"][2]], [kin["down"][0], kin["up"][0]],
                                            [d for _, _, d in pos.PHASES], dy, tr.candidates,
                                            None if fmax is None else (-fmax, fmax))
    split = bool(pq)
    pqs = {name: (take(f"p_{name}", pq[name][0][ks]), take(f"q_{name}", pq[name][1][ks])) if split else (None, None)
           for name, _, _ in pos.PHASES}
    cost, rows, row_cols = ca.SX(0), [], []
    for name, _, d in pos.PHASES:
        vbar, acc, fj = kin[name]
        p, q = pqs[name]
        terms = pos.phase_energy(drive, dy, d, split, fj, vbar, spring, p, q, smoothing)
        if not coasts[name]:
            cost = cost + terms["motor_work"] + terms["joule"] + drive.overhead_power * terms["time"]
            if split:
                rows.append(d * (fj - spring) - (p - q))
                row_cols.append(row_of[("motor_force", name)][ks])
        if lim.acceleration is not None:
            rows.append(acc)
            row_cols.append(row_of[("accel", name)][ks])
        if lim.voltage is not None:
            rows.append(drive.voltage(terms["current"], d * vbar))
            row_cols.append(row_of[("voltage", name)][ks])
    label = "interval" + "".join(f"_{n}_coasts" for n, c in coasts.items() if c)
    b.stage_term(StageTerm(label, ca.vertcat(*sym), np.stack(cols, axis=1), cost=cost,
                           constraints=ca.vertcat(*rows) if rows else None,
                           rows=np.stack(row_cols, axis=1) if rows else None, data=data, values=values))


def _coast_terms(b: StructuredBuilder, tr: pos.PluglessTranscription, name: str, loaded: bool, d: float,
                 idx: np.ndarray, rows: np.ndarray, speed: np.ndarray, spring_var: np.ndarray) -> None:
    """The coasting stages of one phase: row z_to − Φ(z_from), cost P_oh t (``pos.coast_interval``), one
    term per kind of interval (first: from rest forwards; last: from rest backwards; interior: forwards)."""
    n, nodes = tr.grid.intervals, tr.grid.nodes
    kinds = np.where(idx == n - 1, 2, np.where(idx == 0, 1, 0))
    for kind in (0, 1, 2):
        sel = np.flatnonzero(kinds == kind)
        if not sel.size:
            continue
        ks = idx[sel]
        s0, s1, y = ca.SX.sym("s_k"), ca.SX.sym("s_k1"), ca.SX.sym("y", 2)
        w, cols = [s0, s1], [speed[ks], speed[ks + 1]]
        if spring_var[ks[0]] >= 0:
            w.append(ca.SX.sym("F_s"))
            cols.append(spring_var[ks])
            spring_at = (lambda f: lambda yy: f)(w[-1])
        elif tr.spring == "linear":
            def spring_at(yy):
                return pos.linear_spring_force(tr.drive, tr.grid, yy)
        else:
            def spring_at(yy):
                return 0.0 * yy
        z0, z1 = s0**2 / 2, s1**2 / 2
        # coast_ends: the last interval runs from its rest end (node k+1) back to node k
        z_from, z_to = (z1, z0) if kind == 2 else (z0, z1)
        ends = np.stack([nodes[ks + 1], nodes[ks]] if kind == 2 else [nodes[ks], nodes[ks + 1]], axis=1)
        z_end, t, _ = pos.coast_interval(tr.drive, loaded, d, y[0], y[1], z_from, spring_at, rest=kind != 0)
        b.stage_term(StageTerm(f"coast_{name}_{('interior', 'first', 'last')[kind]}", ca.vertcat(*w),
                               np.stack(cols, axis=1), cost=tr.drive.overhead_power * t,
                               constraints=z_to - z_end, rows=rows[sel].reshape(-1, 1), data=y, values=ends))
