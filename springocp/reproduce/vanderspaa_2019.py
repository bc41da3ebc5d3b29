"""``springocp reproduce vanderspaa_2019``: Table II, the ankle's Fig. 4 table, Figs. 2–4 and 6–7.

van der Spaa, Wolfslag & Wisse 2019, "Unparameterized optimization of the spring characteristic of
parallel elastic actuators". Writes into ``out_dir``:

- ``table2.md`` / ``table2.json``: Table II (net energy, cycle time, mechanical loss, I²R loss,
  recovered energy) for the optimal, linear and no spring, beside the paper's numbers; the optimal row
  for (a) the model as printed, (b) the paper's parameterization, (c) the documented limits (with
  linear and no spring under the same limits), each with its RK4 re-evaluation.
- ``ledger.md`` / ``ledger.json``: per row, supplied potential energy = recovered + mechanical + I²R,
  mechanical = transmission + friction, net = −recovered + overhead, with the residuals.
- ``fig4_ankle.md`` / ``fig4_ankle.json``: loss fractions of Fig. 4 beside 20.0 % / 21.8 %, and the
  sensitivity of the analytic loss to ε, the phase splitting and the interpolation.
- ``fig2_phases.png``, ``fig3_characteristics.png``, ``fig4_losses.png``, ``fig6_springs.png``,
  ``fig7_trajectory_*.png``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from springocp.analysis import ledgers
from springocp.analysis import optimal_spring as osp
from springocp.problem import validate_problem
from springocp.report.result import make_dirs, save_figures, write_json_atomic
from springocp.reproduce.common import write_text_atomic
from springocp.workflows import gait_spring as gait
from springocp.workflows import spindle_cycle as spindle

PAPER_TABLE2 = {  # van der Spaa et al. 2019, Table II (per cycle)
    "optimal": {"net_energy": -0.06, "cycle_time": 1.80, "mechanical_loss": 1.90, "i2r_loss": 0.65,
                "recovered_energy": 7.26},
    "linear": {"net_energy": 14.78, "cycle_time": 4.17, "mechanical_loss": 2.60, "i2r_loss": 5.31,
               "recovered_energy": 1.90},
    "none": {"net_energy": 20.36, "cycle_time": 4.00, "mechanical_loss": 4.44, "i2r_loss": 9.71,
             "recovered_energy": -4.34},
}
#: van der Spaa et al. 2019, Sec. III: the ankle's loss fractions (analytic spring, smoothed characteristic)
PAPER_ANKLE = {"analytic_loss_fraction": 0.200, "smoothed_loss_fraction": 0.218}

ROWS_UNITS = {"net_energy": "J", "cycle_time": "s", "mechanical_loss": "J", "i2r_loss": "J",
              "recovered_energy": "J"}


def _plugless(quick: bool, **fields):
    data = {"kind": "spindle_cycle", "name": "vanderspaa_2019_plugless", "solver": {"max_iter": 1000}}
    data["grid"] = {"intervals": 24 if quick else 50}
    data["multistart"] = {"starts": 2 if quick else 8, "seed": 0, "workers": 2}
    data["paper"] = {"step": 1e-2 if quick else 1e-3}
    for key, value in fields.items():
        data[key] = value
    return validate_problem(data)


def plugless_cases(quick: bool) -> list[tuple[str, str, object]]:
    """(row label, paper row, problem) of every Table II row computed."""
    limits = {"enabled": True}
    paper_starts = {"starts": 2 if quick else 4, "seed": 0, "workers": 2}
    return [
        ("optimal (a) as printed, joint", "optimal", _plugless(quick)),
        ("optimal (a) as printed, reduced", "optimal", _plugless(quick, formulation="reduced")),
        ("optimal (b) paper parameterization", "optimal",
         _plugless(quick, transcription="paper", multistart=paper_starts, solver={"max_iter": 300})),
        ("optimal (c) limits, joint", "optimal", _plugless(quick, limits=limits)),
        ("linear", "linear", _plugless(quick, spring="linear")),
        ("linear (b) paper parameterization", "linear",
         _plugless(quick, spring="linear", transcription="paper", multistart=paper_starts, solver={"max_iter": 300})),
        ("linear (c) limits", "linear", _plugless(quick, spring="linear", limits=limits)),
        ("no spring", "none", _plugless(quick, spring="none")),
        ("no spring (b) paper parameterization", "none",
         _plugless(quick, spring="none", transcription="paper", multistart=paper_starts, solver={"max_iter": 300})),
        ("no spring (c) limits", "none", _plugless(quick, spring="none", limits=limits)),
    ]


def run_plugless(quick: bool) -> tuple[list[dict], dict]:
    rows, evaluations = [], {}
    for label, paper_row, problem in plugless_cases(quick):
        starts = spindle.run_starts(problem)
        ok = [s for s in starts if s["success"]] or starts
        ranked = sorted(ok, key=lambda s: s["objective"])
        best = ranked[0]
        ev = spindle.evaluate(problem, best["x"], best.get("coasting"))
        m = ledgers.measures(ev["ledger"])
        row = {"row": label, "paper_row": paper_row, "formulation": spindle.formulation_name(problem),
               "ours": {k: m[k] for k in ROWS_UNITS}, "paper": PAPER_TABLE2[paper_row],
               "ledger": m, "rk4": ledgers.measures(ev["rk4"]) if ev["rk4"] else None,
               "starts": len(starts), "successful_starts": sum(s["success"] for s in starts),
               "converged_starts": sum(s.get("converged", s["success"]) for s in starts),
               "start_objectives": [s["objective"] for s in starts],
               "status": best["status"], "peak_speed": float(max(np.max(np.abs(ev["trajectory"]["down"])),
                                                                  np.max(np.abs(ev["trajectory"]["up"])))),
               "peak_spring_force": float(np.max(np.abs(ev["spring"])))}
        rows.append(row)
        evaluations[label] = {"best": ev, "problem": problem,
                              "springs": [spindle.evaluate(problem, s["x"], s.get("coasting")) for s in ranked[:20]]
                              if paper_row == "optimal" else []}
    return rows, evaluations


def _fmt(value, digits=2) -> str:
    return "—" if value is None else f"{value:.{digits}f}"


def table2_markdown(rows: list[dict]) -> str:
    head = ["row", "starts (converged, feasible)"]
    head += [f"{k.replace('_', ' ')} [{u}] ours / paper" for k, u in ROWS_UNITS.items()]
    head += ["RK4 net [J]", "peak speed [m/s]", "peak |F_s| [N]"]
    lines = ["# Table II — van der Spaa et al. 2019 (energy measures per cycle), ours beside the paper's", "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [r["row"], f"{r['starts']} ({r['converged_starts']}, {r['successful_starts']})"]
        cells += [f"{_fmt(r['ours'][k])} / {_fmt(r['paper'][k])}" for k in ROWS_UNITS]
        cells += [_fmt(r["rk4"]["net_energy"]) if r["rk4"] else "—", _fmt(r["peak_speed"]),
                  f"{r['peak_spring_force']:.3g}"]
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", "(a) the model as printed (no speed, voltage, force or acceleration limit); (b) the paper's own",
              "parameterization (16 segments of ÿ/ẏ per motion, RK4 at Δy, |ẏ| ≥ ε = 1 mm/s); (c) limits",
              "|U| ≤ 24 V, |ẏ| ≤ 1.5 m/s, |F_s| ≤ 100 N, |ÿ| ≤ 10 m/s². The paper used 25000 starts (1347 feasible).",
              "(b) is itself integrated by RK4 at Δy (its own figures are the RK4 figures); its non-smooth NLP often",
              "ends at a feasible kink (IPOPT Error_In_Step_Computation), counted as feasible, not converged.",
              "Reading of Table I and of the measures: docs/vanderspaa_2019.md."]
    return "\n".join(lines) + "\n"


def ledger_markdown(checks: list[dict]) -> str:
    head = ["row", "recovered + mech + I²R [J] (= 9.81)", "net − (overhead − recovered)",
            "mech − (transmission + friction)", "transmission [J]", "friction [J]", "no-load EMF work [J]"]
    lines = ["# Energy ledger per cycle (exact model, the transcription's quadrature)", "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for c in checks:
        lines.append("| " + " | ".join([
            c["row"], f"{c['recovered_plus_mech_plus_i2r']:.6f}", f"{c['net_minus_(overhead_minus_recovered)']:.1e}",
            f"{c['mech_minus_(transmission_plus_friction)']:.1e}", f"{c['transmission_loss']:.3f}",
            f"{c['friction_loss']:.3f}", f"{c['no_load_emf_work_not_in_eq7']:.3f}"]) + " |")
    lines += ["", "The no-load EMF work k_t n_s I_nl σ(T_m) ẏ is part of U·I but not of eq. (7) as printed; it is",
              "reported, not counted (counting it breaks Table II's identity recovered = 9.81 − mech − I²R)."]
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------------------------------------
# Ankle: Fig. 4 and the sensitivity study

SENSITIVITY = [
    ("baseline: spline in time, ε = 0.01 rad/s, interpolate phases in time", {}),
    ("ε = 0.001 rad/s", {"processing": {"eps": 0.001}}),
    ("ε = 0.1 rad/s", {"processing": {"eps": 0.1}}),
    ("ε = 0.5 rad/s", {"processing": {"eps": 0.5}}),
    ("phases interpolated in angle (cubic spline through the 2 % samples of each phase)",
     {"processing": {"phase_interpolation": "angle"}}),
    ("94 % moment repaired", {"data": {"repair_outlier": True}}),
    ("100 % row averaged into 0 %", {"data": {"closing_row": "average"}}),
    ("Fourier, 6 harmonics", {"processing": {"time_interpolation": "fourier", "harmonics": 6}}),
    ("Fourier, 4 harmonics", {"processing": {"time_interpolation": "fourier", "harmonics": 4}}),
    ("Fourier, 3 harmonics", {"processing": {"time_interpolation": "fourier", "harmonics": 3}}),
]


def _ankle(quick: bool, extra: dict | None = None, light: bool = False):
    data = {"kind": "gait_spring", "name": "vanderspaa_2019_ankle",
            "processing": {"samples": 40000 if quick else 200000}, "springs": {}}
    if light:  # sensitivity runs need only the analytic and smoothed springs
        data["springs"] = {"polynomial_orders": [1], "piecewise_breakpoints": [0.0235, 0.1267],
                           "check_bins": [200]}
    for key, value in (extra or {}).items():
        data[key] = {**data.get(key, {}), **value}
    return validate_problem(data)


def run_ankle(quick: bool) -> tuple[dict, dict]:
    a = gait.analyse(_ankle(quick))
    sens = []
    for label, extra in SENSITIVITY:
        s = gait.analyse(_ankle(quick, extra, light=True))
        sens.append({"case": label, "phases": len(s["phases"]), "analytic": s["analytic_loss_fraction"],
                     "smoothed": s["smoothed_loss_fraction"]})
    position = []
    for mode in ("time", "angle"):
        for eps in (0.01, 0.03, 0.1, 0.3):
            b = gait.analyse(_ankle(quick, {"processing": {"phase_interpolation": mode, "eps": eps}}, light=True))
            lo, hi = float(b["cycle"].q.min()), float(b["cycle"].q.max())
            position.append({"interpolation": mode, "eps": eps, "time_domain": b["analytic_loss_fraction"],
                             "position_domain": osp.position_domain_loss_fraction(b["phases"], lo, hi, eps, mode)})
    table = {
        "position_domain": position,
        "alternative_measures": alternative_measures(a),
        "paper": {"analytic": PAPER_ANKLE["analytic_loss_fraction"], "smoothed": PAPER_ANKLE["smoothed_loss_fraction"]},
        "ours": {"analytic": a["analytic_loss_fraction"], "smoothed": a["smoothed_loss_fraction"],
                 "piecewise": a["piecewise"]["loss_fraction"], "piecewise_breakpoints": a["piecewise"]["breakpoints"],
                 "polynomial": {str(k): v for k, v in a["polynomial_loss_fraction"].items()},
                 "piecewise_constant": {str(k): v for k, v in a["piecewise_constant_loss_fraction"].items()}},
        "phases": len(a["phases"]),
        "sensitivity": sens,
    }
    return table, a


def alternative_measures(a: dict) -> list[dict]:
    """The analytic spring's loss fraction under other ways of measuring it (an investigation of the
    paper's 20 %, not a fit): the time integral (ours, eq. 3), ∫(T_j − T_s)² dφ without the 1/|φ̇|
    of dt = dφ/φ̇, and the sum over the 50 data samples only."""
    cyc = a["cycle"]
    tau_s = osp.analytic_spring(a["phases"], cyc.q, a["eps"], a["phase_interpolation"])
    w = cyc.weights
    at_samples = osp.analytic_spring(a["phases"], cyc.samples_q, a["eps"], a["phase_interpolation"])
    return [
        {"measure": "∫(T_j − T_s)² dt (eq. 3, ours)", "analytic": osp.loss_fraction(cyc.tau, tau_s, w)},
        {"measure": "∫(T_j − T_s)² dφ (no 1/|φ̇|)",
         "analytic": osp.loss_fraction(cyc.tau, tau_s, w * np.abs(cyc.qd))},
        {"measure": "Σ over the 50 data samples", "analytic": float(np.sum((cyc.samples_tau - at_samples) ** 2)
                                                                    / np.sum(cyc.samples_tau**2))},
    ]


def fig4_markdown(t: dict) -> str:
    o = t["ours"]
    lines = ["# Ankle prosthesis — Fig. 4 of van der Spaa et al. 2019 (motor loss / loss without spring)", "",
             "| spring | ours | paper |", "|---|---|---|",
             f"| analytic (eq. 5) | {100 * o['analytic']:.2f} % | {100 * t['paper']['analytic']:.1f} % |",
             f"| smoothed (moving average) | {100 * o['smoothed']:.2f} % | {100 * t['paper']['smoothed']:.1f} % |",
             f"| piecewise (affine, quadratic, affine; 7 parameters) | {100 * o['piecewise']:.2f} % | — |"]
    for k, v in o["polynomial"].items():
        lines.append(f"| polynomial, order {k} | {100 * v:.2f} % | — |")
    for k, v in o["piecewise_constant"].items():
        lines.append(f"| piecewise constant, {k} bins (check of the bound) | {100 * v:.3f} % | — |")
    lines += ["", f"Phases found: {t['phases']} (the paper: 4).", "",
              "## Sensitivity of the analytic loss (not tuned toward 20 %)", "",
              "| case | phases | analytic | smoothed |", "|---|---|---|---|"]
    for s in t["sensitivity"]:
        lines.append(f"| {s['case']} | {s['phases']} | {100 * s['analytic']:.2f} % | {100 * s['smoothed']:.2f} % |")
    lines += ["", "## Eq. (5) from splines in angle through the 2 % samples, loss in position (eq. 3) or in time", "",
              "| phase interpolation | ε [rad/s] | loss in position, eq. (3) | loss in time |", "|---|---|---|---|"]
    for p in t["position_domain"]:
        lines.append(f"| {p['interpolation']} | {p['eps']} | {100 * p['position_domain']:.2f} % | "
                     f"{100 * p['time_domain']:.2f} % |")
    lines += ["", "## The same analytic spring under other loss measures", "", "| measure | analytic |", "|---|---|"]
    for m in t["alternative_measures"]:
        lines.append(f"| {m['measure']} | {100 * m['analytic']:.2f} % |")
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------------------------------------
# Figures 6 and 7


def figure_springs(evals: list[dict], title: str):
    """Fig. 6: the spring characteristics of the best starts, the best one bold."""
    plt = spindle._plt()
    fig, ax = plt.subplots(figsize=(6, 4))
    for ev in evals[1:]:
        ax.plot(ev["spring_positions"], ev["spring"], color="0.6", lw=0.8)
    if evals:
        ax.plot(evals[0]["spring_positions"], evals[0]["spring"], "k", lw=2)
    ax.set_xlabel("y [m]")
    ax.set_ylabel("F_s [N]")
    ax.set_title(title, fontsize=9)
    ax.grid(True, alpha=0.3)
    return fig


def reproduce(out_dir: Path, quick: bool = False) -> dict:
    out = Path(out_dir)
    make_dirs(out)
    fig4, ankle = run_ankle(quick)
    write_json_atomic(out / "fig4_ankle.json", fig4)
    write_text_atomic(out / "fig4_ankle.md", fig4_markdown(fig4))
    rows, evals = run_plugless(quick)
    checks = ledgers.ledger_checks(rows, spindle.make_drive(evals[rows[0]["row"]]["problem"]).package_energy)
    write_json_atomic(out / "table2.json", {"rows": rows, "units": ROWS_UNITS})
    write_text_atomic(out / "table2.md", table2_markdown(rows))
    write_json_atomic(out / "ledger.json", {"rows": checks})
    write_text_atomic(out / "ledger.md", ledger_markdown(checks))
    makers = dict(gait.figure_makers(ankle))
    limited = "optimal (c) limits, joint"
    makers["fig6_springs.png"] = lambda: figure_springs(evals[limited]["springs"], f"best starts, {limited}")
    for label, slug in ((limited, "c_limits"), ("optimal (a) as printed, joint", "a_printed"),
                        ("optimal (b) paper parameterization", "b_paper"), ("linear", "linear")):
        ev = evals[label]["best"]
        makers[f"fig7_trajectory_{slug}.png"] = lambda ev=ev, label=label: spindle.figure_trajectory(ev, label)
    save_figures(out, makers)
    ok = ledgers.adds_up(checks)
    lines = [f"ankle: analytic {100 * fig4['ours']['analytic']:.2f} % (paper 20.0 %), smoothed "
             f"{100 * fig4['ours']['smoothed']:.2f} % (paper 21.8 %), {fig4['phases']} phases"]
    for r in rows:
        lines.append(f"{r['row']}: net {r['ours']['net_energy']:.3f} J (paper {r['paper']['net_energy']:.2f}), "
                     f"cycle {r['ours']['cycle_time']:.2f} s (paper {r['paper']['cycle_time']:.2f}), "
                     f"{r['successful_starts']}/{r['starts']} starts")
    lines.append("ledger " + ("adds up" if ok else "DOES NOT add up"))
    write_text_atomic(out / "summary.json", json.dumps({"lines": lines}, indent=2))
    return {"success": ok and all(r["successful_starts"] > 0 for r in rows), "lines": lines}
