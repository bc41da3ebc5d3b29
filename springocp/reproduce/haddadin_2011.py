"""Reproduce Haddadin et al. 2011: speed gains (Figs. 7–8), time courses (Fig. 9), stiffness
adjustment (eq. 47, Figs. 10–11), and the analytic cases, from the problem files in ``problems/``.

``springocp reproduce haddadin_2011 --out DIR`` writes ``table_haddadin_2011.md`` / ``.json`` (the
paper's statements beside ours) and PNG figures. Every number comes from solving the case files
(with ``--set``-style overrides), nothing is copied from the paper except the "paper" column.

The Figs. 7–8 grid and the Fig. 9 points are the sweep ``problems/sweeps/haddadin_2011_figs7_8.sweep.yaml``
run by the sweep engine (:func:`springocp.sweep.run_sweep`, a process pool) into ``DIR/figs7_8_sweep/``
and ``DIR/fig9_sweep/`` — the same code as ``springocp sweep`` on that file, so a re-run resumes.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from springocp.problem import load_problem
from springocp.report.result import make_dirs, write_json_atomic
from springocp.reproduce.common import save_figure, write_text_atomic
from springocp.workflows.elastic_joint import run

PROBLEMS = Path(__file__).resolve().parents[2] / "problems"
SIGMA_9 = math.radians(9.0)
# Starts for the one-cycle (strike out, throw) switching-time NLP: it is non-convex, so a few starts.
ONE_CYCLE_STARTS = ([0.15, 0.3], [0.1, 0.2], [0.25, 0.25])
# The one-cycle throw launches when the link is fastest: a free final time.
FREE_LAUNCH = ("horizon.final_time=null", "horizon.final_time_min=0.1", "horizon.final_time_max=0.8")


def _case(case: str, *overrides: str):
    return load_problem(PROBLEMS / f"haddadin_2011_case_{case}.yaml", list(overrides))


def _best(results):
    ok = [r for r in results if r.success]
    return max(ok, key=lambda r: r.metrics["link_velocity_final"]) if ok else None


def one_cycle_fixed_preset(velocity: float, sigma: float, starts=ONE_CYCLE_STARTS):
    """Case H at a fixed preset σ with one strike-out/throw cycle (the premise of Figs. 7–8)."""
    results = []
    for start in starts:
        results.append(run(_case("h", *FREE_LAUNCH, "formulation=switching_times", f"joint.sigma={sigma}",
                                 f"motor.velocity_max={velocity}", "switching.stiffness=null",
                                 "switching.motor=[min, max]", f"switching.durations={list(start)}")))
    return _best(results)


def one_cycle_eq47(velocity: float, sigma: float):
    """Same cycle with the stiffness law of eq. 47 from the deflection maximum on (σ ≤ preset)."""
    results = []
    for start in ([0.17, 0.16, 0.16], [0.15, 0.15, 0.2], [0.2, 0.1, 0.2]):
        results.append(run(_case("h", *FREE_LAUNCH, "formulation=switching_times", f"joint.sigma_max={sigma}",
                                 f"motor.velocity_max={velocity}", f"switching.durations={start}")))
    return _best(results)


SWEEP_FILE = PROBLEMS / "sweeps" / "haddadin_2011_figs7_8.sweep.yaml"
QUICK_VELOCITIES, QUICK_SIGMAS, QUICK_STARTS = (65, 100), (9, 15), 3
FIG9_POINTS = ((60, 3), (100, 11))  # (θ̇_d [°/s], σ [°]) of Fig. 9


def _deg(value: float) -> float:
    """A grid value in rad back to the degrees it was written in (``radians(…)`` in the sweep file)."""
    d = round(math.degrees(value), 6)
    return int(d) if d.is_integer() else d


def speed_gain_spec(quick: bool = False, velocities_deg=None, sigmas_deg=None, starts: int | None = None):
    """The Figs. 7–8 sweep (:func:`springocp.sweep.read_sweep_file` of :data:`SWEEP_FILE`), optionally on
    fewer velocities/presets (degrees) or with only its first ``starts`` starts; ``quick``: 2 × 2 points,
    3 starts."""
    from springocp.sweep import read_sweep_file

    spec = read_sweep_file(SWEEP_FILE)
    if quick:
        velocities_deg = velocities_deg or QUICK_VELOCITIES
        sigmas_deg = sigmas_deg or QUICK_SIGMAS
        starts = starts or QUICK_STARTS
    if sigmas_deg is not None:
        spec.grid["joint.sigma"] = [math.radians(s) for s in sigmas_deg]
    if velocities_deg is not None:
        spec.grid["motor.velocity_max"] = [math.radians(v) for v in velocities_deg]
    if starts is not None:
        spec.starts = spec.starts[:starts]
    return spec


def speed_gain_sweep(out: Path, quick: bool = False, executor=None, **grid) -> dict:
    """Run the Figs. 7–8 sweep into ``out`` (resuming what is there) and tabulate it per preset:
    ``{"velocities_deg", "sigmas_deg", "starts", "cells": {σ: [cell per velocity]}, "run": summary}``, a cell
    ``{link_velocity_final, speed_gain, status, starts_at_best, point}`` (q̇ and gain None without success)."""
    from springocp.sweep import run_sweep

    spec = speed_gain_spec(quick, **grid)
    run = run_sweep(spec, out, executor=executor, progress=False)
    velocities = [_deg(v) for v in spec.grid["motor.velocity_max"]]
    sigmas = [_deg(s) for s in spec.grid["joint.sigma"]]
    cells: dict = {s: [None] * len(velocities) for s in sigmas}
    for row in run.rows:
        s, v = _deg(row["joint.sigma"]), _deg(row["motor.velocity_max"])
        ok = row["state"] == "done"
        cells[s][velocities.index(v)] = {
            "link_velocity_final": row["link_velocity_final"] if ok else None,
            "speed_gain": row["speed_gain"] if ok else None, "status": row["status"],
            "final_time": row["final_time"] if ok else None,
            "starts_at_best": row["starts_at_best"], "point": row["point"], "time_s": row["time_s"]}
    flag_local(cells)
    return {"velocities_deg": velocities, "sigmas_deg": sigmas, "starts": len(spec.starts) or 1, "cells": cells,
            "final_time_max": spec.fixed.get("horizon.final_time_max"), "run": run.summary(), "dir": str(out)}


def _arc_durations(sweep_dir: Path, point: str) -> list[float] | None:
    import json

    try:
        data = json.loads((Path(sweep_dir) / "points" / point / "result.json").read_text())
    except (OSError, ValueError):
        return None
    durations = (data.get("metrics") or {}).get("arc_durations")
    return [round(float(d), 9) for d in durations] if durations and data.get("success") else None


def continuation(sweep: dict, out: Path, executor=None, passes: int = 3) -> dict:
    """Polish the multi-start grid by continuation, on the same engine: every point is solved again from each
    grid neighbour's optimal arc durations (σ or θ̇_d one step away; a zipped sweep of (σ, θ̇_d, durations)
    into ``out``), and a cell takes a continuation optimum better than its own by more than 1e-4 relative
    (``continued_from``: the neighbour, ``multistart_gain``: what the starts had found). A cell so improved
    had stayed local. Repeated while a pass improves a cell (at most ``passes``). Returns the pass summary."""
    from springocp.sweep import run_sweep

    velocities, sigmas = sweep["velocities_deg"], sweep["sigmas_deg"]
    cells = sweep["cells"]
    sources = {(s, j): (sweep["dir"], c["point"]) for s, row in cells.items() for j, c in enumerate(row)
               if c and c["speed_gain"] is not None}
    changed = set(sources)
    history = []
    for k in range(passes):
        tasks = []  # (target σ, target j, source σ, source j, durations)
        for (s, j), (sweep_dir, point) in sources.items():
            if (s, j) not in changed:
                continue
            durations = _arc_durations(sweep_dir, point)
            i = sigmas.index(s)
            for ti, tj in ((i - 1, j), (i + 1, j), (i, j - 1), (i, j + 1)):
                if 0 <= ti < len(sigmas) and 0 <= tj < len(velocities) and durations:
                    tasks.append((sigmas[ti], tj, s, j, durations))
        if not tasks:
            break
        spec = speed_gain_spec(starts=1)
        spec.name, spec.mode = "haddadin_2011_figs7_8_continuation", "zip"
        spec.metrics = ["speed_gain", "final_time"]
        spec.grid = {"joint.sigma": [math.radians(t[0]) for t in tasks],
                     "motor.velocity_max": [math.radians(velocities[t[1]]) for t in tasks],
                     "switching.durations": [t[4] for t in tasks]}
        run = run_sweep(spec, out, executor=executor, progress=False, figure=False)
        def key(sigma, velocity, durations):
            return (round(sigma, 12), round(velocity, 12), tuple(round(float(d), 9) for d in durations))

        rows = {key(r["joint.sigma"], r["motor.velocity_max"], r["switching.durations"]): r for r in run.rows}
        changed = set()
        for s, j, s0, j0, durations in tasks:
            row = rows.get(key(math.radians(s), math.radians(velocities[j]), durations))
            if row is None or row["state"] != "done":
                continue
            cell = cells[s][j]
            gain = row["speed_gain"]
            if cell is None or cell["speed_gain"] is None or gain > cell["speed_gain"] * (1 + 1e-4):
                base = cell or {"status": "", "starts_at_best": 0, "time_s": 0.0}
                cells[s][j] = {**base, "link_velocity_final": gain * math.radians(velocities[j]),
                               "speed_gain": gain, "status": row["status"], "point": row["point"],
                               "final_time": row["final_time"],
                               "continued_from": [s0, velocities[j0]],
                               "multistart_gain": base.get("multistart_gain", base.get("speed_gain"))}
                sources[(s, j)] = (str(out), row["point"])
                changed.add((s, j))
        history.append({"pass": k + 1, "solves": run.solves, "points": len(run.plan.points),
                        "improved": len(changed), "wall_s": run.wall_s})
        if not changed:
            break
    flag_local(cells)
    sweep["continuation"] = {"dir": str(out), "passes": history}
    return sweep["continuation"]


def flag_local(cells: dict) -> None:
    """Mark cells that break the physics' monotonicity as ``local``: across presets at one velocity the
    optimum of a one-cycle throw is smooth in σ, and a cell below both of its σ-neighbours (by > 2 %) or
    without a solution between two solved ones is taken as a start that missed the best cycle."""
    sigmas = list(cells)
    n = len(next(iter(cells.values()))) if cells else 0
    for j in range(n):
        column = [cells[s][j] for s in sigmas]
        for i, cell in enumerate(column):
            if cell is None:
                continue
            cell["local"] = False
            if 0 < i < len(column) - 1 and column[i - 1] and column[i + 1]:
                lo, hi = column[i - 1]["speed_gain"], column[i + 1]["speed_gain"]
                g = cell["speed_gain"]
                if lo is not None and hi is not None and (g is None or g < 0.98 * min(lo, hi)):
                    cell["local"] = True


def fig9_runs(out: Path, quick: bool = False, executor=None) -> dict:
    """The two Fig. 9 throws, a zipped sweep of the Figs. 7–8 file (same starts) into ``out``;
    ``{label: Result}`` of the points that solved."""
    from springocp.report import Result
    from springocp.sweep import run_sweep

    spec = speed_gain_spec(quick)
    spec.name, spec.mode = "haddadin_2011_fig9", "zip"
    spec.grid = {"joint.sigma": [math.radians(s) for _, s in FIG9_POINTS],
                 "motor.velocity_max": [math.radians(v) for v, _ in FIG9_POINTS]}
    spec.metrics = ["speed_gain"]
    run = run_sweep(spec, out, executor=executor, progress=False, figure=False)
    runs = {}
    for (v, s), row in zip(FIG9_POINTS, run.rows):
        if row["state"] == "done":
            runs[f"θ̇_d = {v} °/s, σ = {s}°"] = Result.read(Path(out) / "points" / row["point"])
    return runs


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _sweep_figures(out: Path, sweep: dict) -> list[str]:
    plt = _plt()
    names = []
    velocities = sweep["velocities_deg"]
    for fname, gain in (("fig7_final_link_velocity.png", False), ("fig8_speed_gain.png", True)):
        fig, ax = plt.subplots(figsize=(6, 4))
        for s, row in sweep["cells"].items():
            solved = [(v, c) for v, c in zip(velocities, row) if c and c["speed_gain"] is not None]
            v = np.array([v for v, _ in solved], float)
            y = np.array([c["speed_gain"] if gain else math.degrees(c["link_velocity_final"]) for _, c in solved])
            (line,) = ax.plot(v, y, "o-", label=f"σ = {s:g}°")
            local = [(vv, yy) for (vv, c), yy in zip(solved, y) if c.get("local")]
            if local:
                ax.plot(*zip(*local), "x", color=line.get_color(), ms=9)
            continued = [(vv, yy) for (vv, c), yy in zip(solved, y) if c.get("continued_from")]
            if continued:
                ax.plot(*zip(*continued), "s", mfc="none", color=line.get_color(), ms=10)
        ax.set_xlabel("commanded motor velocity θ̇_d [°/s]")
        ax.set_ylabel("q̇(t_f)/θ̇_d" if gain else "q̇(t_f) [°/s]")
        ax.set_title(f"best of {sweep['starts']} starts per point and continuation (□: improved by a neighbour's "
                     "optimum, x: below both σ-neighbours)", fontsize=8)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
        save_figure(fig, out / fname)
        names.append(fname)
    return names


def _time_course_figure(out: Path, fname: str, runs: dict) -> str:
    """Link velocity, deflection and joint torque side by side (Fig. 9, Figs. 10–11)."""
    plt = _plt()
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.4))
    for label, r in runs.items():
        a = r.arrays
        axes[0].plot(a["t"], np.degrees(a["link_velocity"]), label=label)
        axes[1].plot(a["t"], np.degrees(a["deflection"]), label=label)
        axes[2].plot(a["t"], a["joint_torque"], label=label)
    for ax, yl in zip(axes, ("q̇ [°/s]", "φ [°]", "τ_J [N m]")):
        ax.set_xlabel("t [s]")
        ax.set_ylabel(yl)
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, out / fname)
    return fname


def _case_a_adjoint_figure(out: Path) -> str:
    """Fig. 3: the case-A adjoints from the NLP multipliers over the analytic ones, and the control."""
    from springocp.analysis.bang_bang import case_a_costates

    r = run(_case("a", "horizon.half_periods=3"))
    a = r.arrays
    exact = case_a_costates(a["costate_t"], r.metrics["final_time"], 10.0)
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.6))
    for k, name in enumerate(("λ₁", "λ₂", "λ₃")):
        axes[0].plot(a["costate_t"], a["costates"][k], label=f"{name} multipliers")
        axes[0].plot(a["costate_t"], exact[k], "k:", lw=1)
    axes[0].set_title("adjoints (dotted: analytic, eq. 9)")
    axes[1].step(a["t"], a["controls"][0], where="post", label="θ̇_d")
    axes[1].plot(a["t"], a["link_velocity"], label="q̇")
    for ax in axes:
        ax.set_xlabel("t [s]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    save_figure(fig, out / "fig3_case_a_adjoints.png")
    return "fig3_case_a_adjoints.png"


def _analytic_rows(quick: bool) -> list[dict]:
    rows = []
    for k in (1, 2, 3, 4):
        r = run(_case("a", f"horizon.half_periods={k}"))
        rows.append({"item": f"case A, t_f = {k}π/ω", "paper": f"q̇(t_f) = 2kθ̇_max = {2 * k}",
                     "ours": f"{r.metrics['link_velocity_final']:.6f} (rel. err {r.metrics['relative_error']:.1e})",
                     "pass": r.metrics["relative_error"] < 1e-3})
    r = run(_case("a", "horizon.half_periods=8", "joint.deflection_max=0.2", "collocation.intervals=800"))
    rows.append({"item": "case A + |φ| ≤ 0.2 rad, 8 half periods", "paper": "set by the deflection limit (Fig. 5)",
                 "ours": f"{r.metrics['link_velocity_final']:.5f} vs bound θ̇_max + ωφ_max = "
                         f"{r.metrics['deflection_limited_bound']:.5f}",
                 "pass": abs(r.metrics["fraction_of_bound"] - 1) < 1e-3})
    for case, eq in (("b", "eq. 11"), ("c", "eqs. 12–13 (re-derived)")):
        r = run(_case(case))
        m = r.metrics
        rows.append({"item": f"case {case.upper()} switching times", "paper": f"zeros of {eq}",
                     "ours": f"{np.round(m['switching_times'], 4).tolist()} vs "
                             f"{np.round(m['analytic_switching_times'], 4).tolist()} "
                             f"({m['switching_time_max_error_intervals']:.2f} intervals)",
                     "pass": m["switching_time_max_error_intervals"] <= 1})
    r = run(_case("f"))
    m = r.metrics
    rows.append({"item": "case F stiffness", "paper": "bang-bang, eq. 31",
                 "ours": f"{100 * m['stiffness_control_at_bounds']:.1f}% of intervals at a bound, "
                         f"{100 * m['switching_function_agreement']['stiffness']:.1f}% agree with eq. 31",
                 "pass": m["stiffness_control_at_bounds"] > 0.95})
    r = run(_case("g"))
    rows.append({"item": "case G (constant φ_max)", "paper": "changing the stiffness does not help (Sec. 5.2)",
                 "ours": f"{r.metrics['link_velocity_final']:.4f} = {r.metrics['fraction_of_bound']:.5f} × bound "
                         f"with K_J = K_max",
                 "pass": abs(r.metrics["fraction_of_bound"] - 1) < 2e-3})
    return rows


def reproduce(out_dir: Path, quick: bool = False) -> dict:
    """Solve, tabulate and plot; returns ``{"success": bool, "lines": [...]}``."""
    out = Path(out_dir)
    make_dirs(out)
    rows = _analytic_rows(quick)
    sweep = speed_gain_sweep(out / "figs7_8_sweep", quick)
    continuation(sweep, out / "figs7_8_continuation")
    velocities = sweep["velocities_deg"]
    figures = [_case_a_adjoint_figure(out)] + _sweep_figures(out, sweep)
    solved = [(c["speed_gain"], s, v) for s, row in sweep["cells"].items() for c, v in zip(row, velocities)
              if c and c["speed_gain"] is not None]
    best = max(solved)
    rows.append({"item": "largest speed gain (Figs. 7–8)", "paper": "2.7 at θ̇_d = 65 °/s, moderate stiffness",
                 "ours": f"{best[0]:.2f} at θ̇_d = {best[2]} °/s, σ = {best[1]}°", "pass": None})
    fig9 = fig9_runs(out / "fig9_sweep", quick)
    for label, r in fig9.items():
        rows.append({"item": f"Fig. 9, {label}", "paper": "q̇(t_f) ≈ 2 θ̇_d",
                     "ours": f"q̇(t_f)/θ̇_d = {r.metrics['speed_gain']:.2f}", "pass": None})
    figures.append(_time_course_figure(out, "fig9_time_courses.png", fig9))
    v65 = math.radians(65)
    fixed, adjusted = one_cycle_fixed_preset(v65, SIGMA_9), one_cycle_eq47(v65, SIGMA_9)
    gain47 = adjusted.metrics["link_velocity_final"] / fixed.metrics["link_velocity_final"] - 1
    best_fixed = max((c["link_velocity_final"], s) for s, row in sweep["cells"].items()
                     for c, v in zip(row, velocities) if v == 65 and c and c["link_velocity_final"] is not None)
    rows.append({"item": "eq. 47 stiffness adjustment vs fixed σ = 9° (θ̇_d = 65 °/s, one cycle)",
                 "paper": "266 °/s, ≈ 20 % above no adjustment",
                 "ours": f"{math.degrees(adjusted.metrics['link_velocity_final']):.0f} °/s vs "
                         f"{math.degrees(fixed.metrics['link_velocity_final']):.0f} °/s: +{100 * gain47:.1f} %; "
                         f"best fixed preset {best_fixed[1]}°: {math.degrees(best_fixed[0]):.0f} °/s",
                 "pass": gain47 > 0})
    figures.append(_time_course_figure(out, "fig10_11_stiffness_adjustment.png",
                                       {"σ = 9° fixed": fixed, "eq. 47 from t_b": adjusted}))
    if not quick:
        rows.append(_collocation_sigma_row())
    success = all(r["pass"] is not False for r in rows)
    _write_table(out, rows, sweep)
    lines = [f"{r['item']}: {r['ours']}  [paper: {r['paper']}]" for r in rows]
    return {"success": success, "lines": lines + [f"figures: {', '.join(figures)}"]}


def _collocation_sigma_row() -> dict:
    """The optimizer's σ(t) (collocation, σ ∈ [3°, 9°]) against σ = 9° fixed, same 0.6 s horizon."""
    free = run(_case("h"))
    fixed = run(_case("h", f"joint.sigma={SIGMA_9}"))
    ok = free.success and fixed.success
    gain = free.metrics["link_velocity_final"] / fixed.metrics["link_velocity_final"] - 1 if ok else float("nan")
    return {"item": "collocation σ(t) ∈ [3°, 9°] vs σ = 9° fixed (t_f = 0.6 s)",
            "paper": "stiffening during relaxation raises q̇(t_f)",
            "ours": f"{free.metrics['link_velocity_final']:.3f} vs {fixed.metrics['link_velocity_final']:.3f} rad/s: "
                    f"+{100 * gain:.1f} %", "pass": ok and gain > 0}


def speed_gain_markdown(sweep: dict) -> str:
    """The Fig. 8 table: per preset and velocity the gain q̇(t_f)/θ̇_d and (k/N) the starts that reached it."""
    velocities, n = sweep["velocities_deg"], sweep["starts"]
    bound = sweep.get("final_time_max")

    def at_bound(c) -> str:  # launched at the latest allowed time: the optimum sits on the t_f bound
        return " ↑" if bound and c.get("final_time") and c["final_time"] >= bound * (1 - 1e-6) else ""

    lines = ["| σ \\ θ̇_d [°/s] | " + " | ".join(map(str, velocities)) + " |",
             "|---" * (len(velocities) + 1) + "|"]
    for s, row in sweep["cells"].items():
        cells = []
        for c in row:
            if c is None or c["speed_gain"] is None:
                cells.append("—")
            elif c.get("continued_from"):
                cells.append(f"{c['speed_gain']:.2f} †" + at_bound(c) + (" *" if c.get("local") else ""))
            else:
                cells.append(f"{c['speed_gain']:.2f} ({c['starts_at_best']}/{n})" + at_bound(c)
                             + (" *" if c.get("local") else ""))
        lines.append(f"| {s:g}° | " + " | ".join(cells) + " |")
    notes = []
    for s, row in sweep["cells"].items():
        for v, c in zip(velocities, row):
            if c and c.get("continued_from"):
                was = c.get("multistart_gain")
                s0, v0 = c["continued_from"]
                notes.append(f"σ = {s:g}°, {v} °/s: " + (f"{was:.3f}" if was is not None else "no solution")
                             + f" from the {n} starts, {c['speed_gain']:.3f} from the optimum at ({s0:g}°, {v0} °/s)")
    if notes:
        lines += ["", "† improved by continuation (the starts' best had stayed local): " + "; ".join(notes) + "."]
    return "\n".join(lines) + "\n"


def _write_table(out: Path, rows: list[dict], sweep: dict) -> None:
    lines = ["# Haddadin et al. 2011 — paper vs springocp", "", "| item | paper | ours | check |",
             "|---|---|---|---|"]
    for r in rows:
        check = "" if r["pass"] is None else ("ok" if r["pass"] else "FAIL")
        lines.append(f"| {r['item']} | {r['paper']} | {r['ours']} | {check} |")
    run = sweep["run"]
    lines += ["", f"Speed gain q̇(t_f)/θ̇_d, one strike-out/throw cycle (Fig. 8), the best of {sweep['starts']} starts "
              "per point, then continuation from each grid neighbour's optimum; (k/N): k of the N starts reached "
              "the best within 1e-6; '†': a neighbour's optimum was better (the starts had stayed local); '—': no "
              "start converged (IPOPT infeasible or restoration failure); '↑': launched at the latest allowed "
              f"t_f = {sweep.get('final_time_max')} s (the optimum sits on that bound); '*': still "
              f"below both σ-neighbours by > 2 %. Sweep: `{sweep['dir']}` ({run['points']} points, "
              f"{run['solves']} solves now, {run['skipped']} finished before, {run['wall_s']:.0f} s on "
              f"{run['executor']}); continuation: "
              + ", ".join(f"pass {h['pass']}: {h['points']} points, {h['improved']} improved"
                          for h in (sweep.get("continuation") or {}).get("passes", [])),
              "", speed_gain_markdown(sweep).rstrip()]
    write_text_atomic(out / "table_haddadin_2011.md", "\n".join(lines) + "\n")
    cells = {str(s): row for s, row in sweep["cells"].items()}
    sweep_json = {"velocities_deg": sweep["velocities_deg"], "sigmas_deg": sweep["sigmas_deg"],
                  "starts": sweep["starts"], "cells": cells, "run": run, "continuation": sweep.get("continuation"),
                  "link_velocity_final": {k: [c and c["link_velocity_final"] for c in row] for k, row in cells.items()}}
    write_json_atomic(out / "table_haddadin_2011.json", {"rows": rows, "speed_gain_sweep": sweep_json})
