"""Energy ledgers of the plugless arm's cycle: the Table II measures of van der Spaa et al. 2019.

Eq. (7) as printed, E = ∫ [T_m n_s + I²R/ẏ] dy + P_oh t_end, split into the measures of Table II:

    net energy       E (incl. the overhead P_oh t)
    mechanical loss  ∫ T_m n_s dy + m_package g   (motor work minus the supplied potential energy,
                                                   which the motor receives as negative work)
    I²R loss         ∫ I² R dt
    recovered        −(∫ T_m n_s dy + ∫ I² R dt)  (the loss without the overhead)

plus the physical split of the mechanical loss — transmission loss ∫(1 − C) n_s T_m ẏ dt (eq. 6) and
Coulomb + viscous friction work — and the no-load EMF work k_t n_s I_nl σ(T_m) ẏ that U·I contains but
eq. (7) omits (reported, not counted). Everything here works on sampled trajectories (NumPy): the
transcriptions supply samples and quadrature weights, :func:`table_measures` turns the integrals into
the table, :func:`ledger_residuals` reports the identities of Table II and the work-energy balance,
:func:`rk4_reevaluation` re-integrates a position-grid cycle independently (RK4 at ~1 mm).
"""

from __future__ import annotations

import numpy as np

#: The integrals a ledger accumulates (J, J, s, J, J, J).
RAW_KEYS = ("motor_work", "joule", "time", "transmission_loss", "friction_loss", "no_load_emf")
#: Table II columns, and the further measures a result reports.
TABLE_KEYS = ("net_energy", "cycle_time", "mechanical_loss", "i2r_loss", "recovered_energy")
MEASURE_KEYS = TABLE_KEYS + ("overhead_energy", "transmission_loss", "friction_loss", "no_load_emf_work",
                             "motor_work")


def empty_raw() -> dict:
    return dict.fromkeys(RAW_KEYS, 0.0)


def phase_integrals(drive, f_motor, speed, direction: float, weights, zero_tol: float = 1e-9,
                    friction_speed=None) -> tuple[dict, dict]:
    """Quadrature of the eq. (7) integrands of one phase (van der Spaa et al. 2019, eqs. 6–7).

    Samples: motor force F_m = F_j − F_s, speed |ẏ|, the phase's ``direction`` σ(ẏ); ``weights`` are
    the position quadrature weights (Δy per interval, Simpson's weights, ...). The friction work is
    taken at ``friction_speed`` (default: the speed). Returns (integrals over RAW_KEYS, pointwise terms).
    """
    terms = drive.interval_energy(f_motor, speed, direction, 1.0, 0.0, zero_tol)
    fs = speed if friction_speed is None else friction_speed
    per_length = {
        "motor_work": terms["motor_work"], "joule": terms["joule"], "time": terms["time"],
        "no_load_emf": terms["no_load_emf"],
        "transmission_loss": drive.transmission_loss(f_motor, direction, 1.0, 0.0, zero_tol),
        "friction_loss": direction * drive.friction_force(direction * np.asarray(fs, float), direction),
    }
    w = np.asarray(weights, float)
    return {k: float(np.sum(w * np.asarray(v, float))) for k, v in per_length.items()}, terms


def add_into(raw: dict, part: dict) -> dict:
    for key in RAW_KEYS:
        raw[key] += part[key]
    return raw


def table_measures(drive, raw: dict) -> dict:
    """Table II measures (van der Spaa et al. 2019) from the cycle integrals of :data:`RAW_KEYS`."""
    overhead = drive.overhead_power * raw["time"]
    return {
        "net_energy": raw["motor_work"] + raw["joule"] + overhead,
        "cycle_time": raw["time"],
        "mechanical_loss": raw["motor_work"] + drive.package_energy,
        "i2r_loss": raw["joule"],
        "recovered_energy": -(raw["motor_work"] + raw["joule"]),
        "overhead_energy": overhead,
        "transmission_loss": raw["transmission_loss"],
        "friction_loss": raw["friction_loss"],
        "no_load_emf_work": raw["no_load_emf"],
        "motor_work": raw["motor_work"],
    }


def measures(ledger: dict) -> dict:
    """The reported measures of a ledger as plain floats."""
    return {k: float(ledger[k]) for k in MEASURE_KEYS}


def ledger_residuals(m: dict, supplied: float) -> dict:
    """Table II's identities and the work-energy balance of a cycle, as residuals.

    supplied potential energy = recovered + mechanical + I²R, net = overhead − recovered (both follow
    from the definitions), and mechanical loss = transmission + friction loss, which holds only if the
    motion is consistent (rest to rest: no kinetic energy left, the spring's cycle work zero).
    """
    return {
        "supplied": supplied,
        "recovered_plus_mech_plus_i2r": m["recovered_energy"] + m["mechanical_loss"] + m["i2r_loss"],
        "net_minus_(overhead_minus_recovered)": m["net_energy"] - (m["overhead_energy"] - m["recovered_energy"]),
        "mech_minus_(transmission_plus_friction)": m["mechanical_loss"] - m["transmission_loss"] - m["friction_loss"],
        "transmission_loss": m["transmission_loss"], "friction_loss": m["friction_loss"],
        "no_load_emf_work_not_in_eq7": m["no_load_emf_work"],
    }


def ledger_checks(rows: list[dict], supplied: float) -> list[dict]:
    """:func:`ledger_residuals` of every Table II row (``row["ledger"]`` holds its measures)."""
    return [{"row": row["row"], **ledger_residuals(row["ledger"], supplied)} for row in rows]


def adds_up(checks: list[dict], tol: float = 1e-6) -> bool:
    """Whether every row's supplied potential energy equals recovered + mechanical + I²R."""
    return all(abs(c["recovered_plus_mech_plus_i2r"] - c["supplied"]) < tol for c in checks)


def rk4_reevaluation(drive, grid, phases, speed_down, speed_up, spring_at, step: float = 1e-3,
                     zero_tol: float = 1e-9, coasting=None) -> dict:
    """Independent re-evaluation of a cycle on the exact model by RK4 at a ~1 mm step (as the paper).

    The trajectory is the position transcription's (ẏ²/2 piecewise linear in y on ``grid``, node
    speeds per phase), ``phases`` its (name, loaded, direction) tuples, ``spring_at(y)`` the spring as a
    function of position. The integrands of eq. (7) are integrated along each phase with classic RK4;
    to keep dt/dy = 1/|ẏ| integrable at the rest points, position is stretched as
    y = y_a + (y_b − y_a)(1 − cos πξ)/2, ξ ∈ [0, 1] (dy ∝ ξ near the ends, where |ẏ| ∝ ξ), with
    (y_b − y_a)/step RK4 steps. ``zero_tol`` [N of motor force] is the motor-off tolerance of σ(T_m).

    ``coasting`` (one bool array per phase, per interval, or None) marks intervals the solution moves
    by the motor-off motion F_j = F_s: there z = ẏ²/2 is not interpolated but integrated from the node
    by SciPy (DOP853, rtol 1e-11) along dz/dy = (F_s(y) − m g − F_f(ẏ))/m̃ (m g + F_f from the drive's
    joint force at ÿ = 0, m̃ = ∂F_j/∂ÿ), and the motor force F_j − F_s is evaluated from that motion
    like everywhere else. ``coast_speed_mismatch`` [m/s] is the largest difference between that motion's
    speed at the interval's end and the solution's next node speed; ``coast_kinetic_jump`` [J] the kinetic
    energy Σ σ m̃ (z_c(y_{k+1}) − z_{k+1}) those joins add to the replay's work integrals (the energy
    ledger books it, :func:`springocp.analysis.energy.spindle_ledger`).
    """
    from scipy.integrate import solve_ivp

    raw = empty_raw()
    nodes = grid.nodes
    mismatch = jump = 0.0
    for i, ((_, loaded, d), s) in enumerate(zip(phases, (speed_down, speed_up))):
        z = np.asarray(s, float) ** 2 / 2
        acc = np.diff(z) / grid.dy
        coast = np.zeros(grid.intervals, bool) if coasting is None or coasting[i] is None else (
            np.asarray(coasting[i], float) > 0.5)
        m_eff = float(drive.joint_force(1.0, 0.0, loaded, d) - drive.joint_force(0.0, 0.0, loaded, d))
        dense = {}
        for k in np.flatnonzero(coast):
            def ode(y, zz, d=d, loaded=loaded, m_eff=m_eff):
                return [(spring_at(y) - drive.joint_force(0.0, d * np.sqrt(2 * max(zz[0], 0.0)), loaded, d)) / m_eff]
            sol = solve_ivp(ode, (nodes[k], nodes[k + 1]), [z[k]], method="DOP853", rtol=1e-11, atol=1e-13,
                            dense_output=True)
            dense[k] = sol.sol
            mismatch = max(mismatch, abs(np.sqrt(2 * max(sol.y[0, -1], 0.0)) - np.sqrt(2 * z[k + 1])))
            # the replayed motion leaves (d > 0) or enters (d < 0) the interval at y_{k+1} with ½ẏ² = z_c, not
            # the node's z_{k+1}: a kinetic-energy jump m̃ (z_c − z_{k+1}) the integrals above contain
            jump += d * m_eff * (max(float(sol.y[0, -1]), 0.0) - z[k + 1])
        start, end = (grid.hi, grid.lo) if d < 0 else (grid.lo, grid.hi)
        length = abs(end - start)

        def rates(xi, start=start, end=end, z=z, acc=acc, loaded=loaded, d=d, length=length, coast=coast,
                  dense=dense, m_eff=m_eff):
            y = start + (end - start) * (1 - np.cos(np.pi * xi)) / 2
            dy_dxi = length * np.pi / 2 * np.sin(np.pi * xi)
            k = np.clip(np.searchsorted(nodes, y, side="right") - 1, 0, grid.intervals - 1)
            zz = np.maximum(z[k] + acc[k] * (y - nodes[k]), 0.0)
            a = acc[k]
            for j in np.flatnonzero(coast[k]) if dense else ():
                zz[j] = max(float(dense[k[j]](y[j])[0]), 0.0)
                a[j] = (spring_at(y[j]) - drive.joint_force(0.0, d * np.sqrt(2 * zz[j]), loaded, d)) / m_eff
            v = np.sqrt(2 * zz)
            # dt/dξ = (dy/dξ)/|ẏ|; at a rest point both vanish. There y − y_a ≈ Lπ²ξ²/4 and
            # ẏ²/2 ≈ |ÿ|(y − y_a), so the limit is π √(L / (2|ÿ|)).
            with np.errstate(divide="ignore", invalid="ignore"):
                dt = np.where(v > 1e-12, dy_dxi / v, np.pi * np.sqrt(length / (2 * np.abs(a) + 1e-300)))
            fj = drive.joint_force(a, d * v, loaded, d, position=y)
            fm = fj - spring_at(y)
            torque = drive.motor_torque(fm, d, 0.0, zero_tol)
            cur = drive.current(torque, 0.0, zero_tol)
            return np.array([
                d * drive.ratio * torque * dy_dxi,
                drive.motor.joule_power(cur) * dt,
                dt,
                d * drive.ratio * torque * dy_dxi - d * fm * dy_dxi,
                d * drive.friction_force(d * v, d) * dy_dxi,
                # σ(T_m) = σ(F_m): the motor-off tolerance is on the motor force [N]
                drive.motor.no_load_emf_power(fm, drive.spindle.motor_speed(d), 0.0, zero_tol) * dy_dxi,
            ])

        steps = max(int(round(length / step)), 1)
        h = 1.0 / steps
        xi = np.arange(steps) * h
        k1, k2, k4 = rates(xi), rates(xi + h / 2), rates(xi + h)
        total = h / 6 * (k1 + 4 * k2 + k4)  # RK4 of a state-independent rate (k2 = k3)
        for key, val in zip(RAW_KEYS, total.sum(axis=1)):
            raw[key] += float(val)
    return table_measures(drive, raw) | {"coast_speed_mismatch": mismatch, "coast_kinetic_jump": jump}
