"""``kind: gait_spring``: the ankle-prosthesis analysis of van der Spaa et al. 2019, section III.

Gait table -> periodic cycle (time interpolation) -> phases of monotonic angle -> the analytic optimal
spring (eq. 5), least-squares polynomial springs of order 1..20, a piecewise polynomial (affine,
quadratic, affine), the smoothed (moving-average) analytic characteristic and a fine piecewise-constant
least-squares spring; each one's motor loss ∫(T_j − T_s)² dt as a fraction of the loss without a spring
(Fig. 4). No NLP: the Result has status "analytic".
"""

from __future__ import annotations

import csv
import time
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline

from springocp.analysis import optimal_spring as osp
from springocp.model.springs import make_spring_basis
from springocp.report import Result

_COLUMNS = {"hip": (4, 9), "knee": (5, 10), "ankle": (6, 11)}  # (angle, moment) columns of the CSV
OUTLIER_SAMPLE = 47  # the ankle moment at 94 % of the cycle (0-based row)


@dataclass
class GaitCycle:
    """A periodic joint trajectory sampled uniformly in time."""

    period: float
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray
    samples_t: np.ndarray
    samples_q: np.ndarray
    samples_tau: np.ndarray

    @property
    def weights(self) -> np.ndarray:
        return osp.time_weights(self.t, self.period)


def default_data_file() -> Path:
    return Path(str(resources.files("springocp") / "data" / "winter_normal_gait.csv"))


#: the largest gait table read (Winter's is 6 KiB)
MAX_TABLE_BYTES = 4 * 1024 * 1024


def read_gait_table(path: Path, joint: str, key: str = "data.file") -> tuple[float, np.ndarray, np.ndarray]:
    """(cycle duration [s], angle [rad], moment [N m/kg]) of every sample row of the Winter CSV.

    The file is untrusted input: one that is not in this layout (no ``Gait cycle duration`` row with a
    positive number, fewer than 8 sample rows, a sample row without the joint's columns, a cell that is
    not a finite number) is a :class:`~springocp.problem.ProblemError` keyed ``key`` naming the row and
    column, never the cell's content; files over :data:`MAX_TABLE_BYTES` and non-UTF-8 bytes too.
    """
    from springocp.formats.text import UnreadableText, read_utf8
    from springocp.problem.errors import ProblemError

    try:
        text = read_utf8(path, MAX_TABLE_BYTES, encoding="utf-8-sig")
    except UnreadableText as exc:
        raise ProblemError(key, f"{Path(path).name}: {exc.message}") from None
    rows = list(csv.reader(text.splitlines()))
    period = next((_number(r[2]) for r in rows if len(r) > 2 and r[0].lower().startswith("gait cycle duration")),
                  None)
    if period is None or not period > 0:
        raise ProblemError(key, "no 'Gait cycle duration:' row with a positive duration in its third column "
                                "(the layout of springocp/data/winter_normal_gait.csv)")
    numbered = [(line, r) for line, r in enumerate(rows, start=1) if r and r[0].strip().isdigit()]
    if len(numbered) < 8:
        raise ProblemError(key, f"{len(numbered)} sample rows (a row starting with its sample number); at least 8")
    ia, im = _COLUMNS[joint]
    angle, moment = [], []
    for line, r in numbered:
        for column, out in ((ia, angle), (im, moment)):
            value = _number(r[column]) if column < len(r) else None
            if value is None:
                raise ProblemError(key, f"line {line}, column {column + 1} ({joint} "
                                        f"{'angle' if column == ia else 'moment'}): not a finite number")
            out.append(value)
    return period, np.deg2rad(angle), np.array(moment)


def _number(cell: str) -> float | None:
    """The finite number a CSV cell holds, or None."""
    try:
        value = float(cell)
    except (TypeError, ValueError):
        return None
    return value if np.isfinite(value) else None


def periodic_samples(values: np.ndarray, closing_row: str) -> np.ndarray:
    """The 0..98 % samples; the 100 % row is dropped or averaged into the 0 % row."""
    out = np.array(values[:-1], float)
    if closing_row == "average":
        out[0] = (values[0] + values[-1]) / 2
    return out


def _fourier(ts: np.ndarray, values: np.ndarray, period: float, harmonics: int):
    """A truncated Fourier series through uniform periodic samples: (f(t), f'(t)) callables."""
    coef = np.fft.rfft(values) / values.size
    k = np.arange(coef.size)
    coef[harmonics + 1:] = 0

    def f(t, nu: int = 0):
        phase = 2j * np.pi * np.outer(t, k) / period
        factor = (2j * np.pi * k / period) ** nu
        scale = np.where(k == 0, 1.0, 2.0)
        return np.real(np.exp(phase) @ (coef * factor * scale))

    return f


def gait_table_path(problem) -> Path:
    """The gait table of ``problem``: its ``data.file`` resolved beside the problem file, or the shipped one."""
    return problem.resolve_path(problem.data.file) if problem.data.file else default_data_file()


def check(problem) -> None:
    """``springocp check``: read the gait table (cheap), so a file in another layout is refused up front."""
    read_gait_table(gait_table_path(problem), problem.data.joint)


def build_cycle(problem) -> GaitCycle:
    """Read, repair (optionally) and interpolate the gait table in time (periodic)."""
    period, angle, moment = read_gait_table(gait_table_path(problem), problem.data.joint)
    if problem.data.repair_outlier and problem.data.joint == "ankle":
        moment = moment.copy()
        moment[OUTLIER_SAMPLE] = (moment[OUTLIER_SAMPLE - 1] + moment[OUTLIER_SAMPLE + 1]) / 2
    q_s = periodic_samples(angle, problem.data.closing_row)
    tau_s = periodic_samples(moment, problem.data.closing_row)
    ts = np.arange(q_s.size) * period / q_s.size
    pr = problem.processing
    t = np.arange(pr.samples) * period / pr.samples
    if pr.time_interpolation == "spline":
        sq = CubicSpline(np.r_[ts, period], np.r_[q_s, q_s[0]], bc_type="periodic")
        st = CubicSpline(np.r_[ts, period], np.r_[tau_s, tau_s[0]], bc_type="periodic")
        q, qd, tau = sq(t), sq(t, 1), st(t)
    else:
        fq = _fourier(ts, q_s, period, pr.harmonics)
        ft = _fourier(ts, tau_s, period, pr.harmonics)
        q, qd, tau = fq(t), fq(t, 1), ft(t)
    return GaitCycle(period, t, q, qd, tau, ts, q_s, tau_s)


def mark_data_knots(phases: list, cycle: GaitCycle) -> None:
    """Knots of the ``angle`` interpolation: the data samples inside each phase and its two ends."""
    spacing = cycle.period / cycle.samples_t.size
    half_step = cycle.period / cycle.t.size / 2
    for ph in phases:
        offset = np.mod(ph.t, spacing)
        knots = (offset < half_step) | (spacing - offset < half_step)
        knots[[0, -1]] = True
        ph.knots = knots


def polynomial_springs(cycle: GaitCycle, orders: list[int]) -> dict[int, tuple]:
    """order -> (basis, coefficients, spring torque at the samples), least squares (cost quadratic)."""
    lo, hi = float(cycle.q.min()), float(cycle.q.max())
    out = {}
    for order in orders:
        basis = make_spring_basis("linear" if order == 1 else "polynomial", lo, hi, order=order)
        coeffs = osp.least_squares_spring(cycle.q, cycle.tau, cycle.weights, basis.evaluate)
        out[order] = (basis, coeffs, basis.evaluate(cycle.q) @ coeffs)
    return out


def piecewise_basis(q: np.ndarray, breakpoints: tuple[float, float], lo: float, hi: float) -> np.ndarray:
    """Columns of a spring affine on [lo, a], quadratic on [a, b], affine on [b, hi] (7 parameters;
    no continuity imposed, since the optimal characteristic has jumps) built from polynomial bases."""
    a, b = breakpoints
    parts = [(lo, a, 1), (a, b, 2), (b, hi, 1)]
    cols = []
    for k, (left, right, order) in enumerate(parts):
        basis = make_spring_basis("polynomial", left, right, order=order)
        inside = (q >= left) & ((q < right) if k < 2 else (q <= right))
        cols.append(basis.evaluate(q) * inside[:, None])
    return np.hstack(cols)


def piecewise_spring(cycle: GaitCycle, breakpoints, search: int) -> dict:
    """The piecewise polynomial spring; breakpoints given or the best pair on a ``search`` grid.

    Least squares in the time-domain loss equals the weighted fit to the optimal characteristic
    (∫(T_j − T_s)² dt = E* + ∫ W (T_s − T_s*)² dφ with W = Σ_i 1/|φ̇_i|), so fitting the loss directly
    is fitting the optimal characteristic with its natural weight.
    """
    lo, hi, w = float(cycle.q.min()), float(cycle.q.max()), cycle.weights

    def fit(bp, every: int = 1):
        q, tau, ww = cycle.q[::every], cycle.tau[::every], w[::every]
        basis = lambda x, bp=bp: piecewise_basis(x, bp, lo, hi)  # noqa: E731
        p = osp.least_squares_spring(q, tau, ww, basis)
        torque = basis(q) @ p
        return osp.loss_fraction(tau, torque, ww), p, torque

    if breakpoints is not None:
        best_bp = tuple(breakpoints)
    else:  # the search scores on every k-th sample (≥ 20000 kept), the final fit uses all
        every = max(cycle.q.size // 20000, 1)
        grid = np.linspace(lo, hi, search + 2)[1:-1]
        scores = {(a, b): fit((a, b), every)[0] for i, a in enumerate(grid) for b in grid[i + 1:]}
        best_bp = min(scores, key=scores.get)
    frac, p, torque = fit(best_bp)
    return {"breakpoints": [float(best_bp[0]), float(best_bp[1])], "coefficients": p, "torque": torque,
            "loss_fraction": frac}


def analyse(problem) -> dict:
    """Every number and curve of the ankle case (van der Spaa et al. 2019, section III, Figs. 2–4)."""
    cycle = build_cycle(problem)
    pr, sp, w = problem.processing, problem.springs, cycle.weights
    phases = osp.split_phases(cycle.t, cycle.q, cycle.qd, cycle.tau)
    if pr.phase_interpolation == "angle":
        mark_data_knots(phases, cycle)
    analytic = osp.analytic_spring(phases, cycle.q, pr.eps, pr.phase_interpolation)
    grid = np.linspace(cycle.q.min(), cycle.q.max(), sp.characteristic_points)
    characteristic = osp.analytic_spring(phases, grid, pr.eps, pr.phase_interpolation)
    window = max(int(round(sp.smoothing_window / (grid[1] - grid[0]))), 1)
    smoothed = osp.moving_average(characteristic, window)
    smoothed_at = np.interp(cycle.q, grid, smoothed)
    polys = polynomial_springs(cycle, sp.polynomial_orders)
    piecewise = piecewise_spring(cycle, sp.piecewise_breakpoints, sp.piecewise_search)
    bins = {}
    for n in sp.check_bins:
        edges, vals = osp.piecewise_constant_spring(cycle.q, cycle.tau, w, n)
        bins[n] = osp.loss_fraction(cycle.tau, osp.piecewise_constant_values(edges, vals, cycle.q), w)
    return {
        "eps": pr.eps, "phase_interpolation": pr.phase_interpolation,
        "cycle": cycle, "phases": phases, "grid": grid, "characteristic": characteristic,
        "smoothed": smoothed, "polynomials": polys, "piecewise": piecewise,
        "analytic_loss_fraction": osp.loss_fraction(cycle.tau, analytic, w),
        "smoothed_loss_fraction": osp.loss_fraction(cycle.tau, smoothed_at, w),
        "polynomial_loss_fraction": {k: osp.loss_fraction(cycle.tau, v[2], w) for k, v in polys.items()},
        "piecewise_constant_loss_fraction": bins,
        "loss_without_spring": osp.motor_loss(cycle.tau, np.zeros_like(cycle.tau), w),
    }


def run(problem) -> Result:
    t0 = time.perf_counter()
    a = analyse(problem)
    elapsed = time.perf_counter() - t0
    n_params = len(problem.springs.polynomial_orders)
    metrics = {
        "analytic_loss_fraction": a["analytic_loss_fraction"],
        "smoothed_loss_fraction": a["smoothed_loss_fraction"],
        "piecewise_loss_fraction": a["piecewise"]["loss_fraction"],
        "piecewise_breakpoints": a["piecewise"]["breakpoints"],
        "polynomial_loss_fraction": {str(k): v for k, v in a["polynomial_loss_fraction"].items()},
        "piecewise_constant_loss_fraction": {str(k): v for k, v in a["piecewise_constant_loss_fraction"].items()},
        "phases": len(a["phases"]),
        "phase_bounds_percent": [[100 * p.t[0] / a["cycle"].period, 100 * p.t[-1] / a["cycle"].period]
                                 for p in a["phases"]],
    }
    realization, exports = spring_exports(problem, a)
    metrics["realization_error"] = [realization["relative_error"]]
    metrics["spring_realization"] = {problem.data.joint: realization}
    result = Result(
        problem=problem.name or "gait_spring", kind=problem.kind, formulation="analytic", status="analytic",
        success=True, objective=a["analytic_loss_fraction"], solve_time_s=elapsed, metrics=metrics,
        arrays={"angle_grid": a["grid"], "analytic_characteristic": a["characteristic"],
                "smoothed_characteristic": a["smoothed"], "t": a["cycle"].t, "angle": a["cycle"].q,
                "torque": a["cycle"].tau},
        figures=figure_makers(a), source=problem.source,
        message=f"{n_params} polynomial springs, {len(a['phases'])} phases",
    )
    result.exports = exports
    return result


#: the gait table's moments are per kilogram of body mass
TORQUE_UNIT = "N m/kg"


def spring_exports(problem, a: dict) -> tuple[dict, dict]:
    """``spring_<joint>.csv`` (the smoothed characteristic, the realizable one of van der Spaa et al.
    sec. III-B, with the analytic eq. 5 beside it) and ``spring_<joint>_spool.csv`` (its spool realization,
    :mod:`springocp.analysis.realization`); the realization's summary with its error re-evaluated from
    the file's radii. Torques are per kg of body mass: k [N/(m kg)] below scales with the mass, r does not."""
    from springocp.analysis.realization import SPOOL_TURN, realize_spring
    from springocp.report.exports import (
        REALIZATION_POINTS,
        TextFile,
        csv_text,
        parse_csv,
        realization_csv_writer,
        realization_error,
    )

    joint, grid, smoothed = problem.data.joint, a["grid"], a["smoothed"]
    stiffness = -np.gradient(smoothed, grid)

    def spring_text() -> str:
        return csv_text([f"spring on joint {joint} (revolute): the smoothed optimal characteristic (van der Spaa "
                          "et al. 2019 sec. III-B; torque_analytic: eq. 5 before smoothing)",
                          f"units: q [rad], torque [{TORQUE_UNIT}], stiffness [{TORQUE_UNIT}/rad], "
                          f"torque_analytic [{TORQUE_UNIT}]",
                          "torque: what the spring supplies to the joint (the motor supplies the rest, T_j - T_s)",
                          "stiffness: -d torque/dq (central differences of the smoothed characteristic)"],
                         ["q", "torque", "stiffness", "torque_analytic"], [grid, smoothed, stiffness,
                                                                            a["characteristic"]])

    qr = np.linspace(float(grid[0]), float(grid[-1]), REALIZATION_POINTS)
    real = realize_spring(qr, np.interp(qr, grid, smoothed), joint, spool_turn=SPOOL_TURN)
    writer = realization_csv_writer(real, "revolute", torque_unit=TORQUE_UNIT, stiffness_unit="N/m per kg of body mass")
    summary = {**real.summary(), "relative_error": realization_error(parse_csv(writer.text()), real),
               "range": [float(qr[0]), float(qr[-1])], "torque_unit": TORQUE_UNIT, "stiffness_unit": "N/(m kg)",
               "file": f"spring_{joint}_spool.csv"}
    return summary, {f"spring_{joint}.csv": TextFile(spring_text), f"spring_{joint}_spool.csv": writer}


# ------------------------------------------------------------------------------------------------
# Figures like Figs. 2–4 of van der Spaa et al. 2019

_PHASE_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown")


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def figure_phases(a: dict):
    """Fig. 2: angle and torque over the gait cycle, data points and the interpolation, by phase."""
    plt, cyc = _plt(), a["cycle"]
    fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    for k, ph in enumerate(a["phases"]):
        pct = 100 * (ph.t % cyc.period) / cyc.period
        order = np.argsort(pct)
        for ax, val in zip(axes, (ph.q, ph.tau)):
            ax.plot(pct[order], val[order], ".", ms=1.5, color=_PHASE_COLORS[k % 6], label=f"phase {k + 1}")
    axes[0].plot(100 * cyc.samples_t / cyc.period, cyc.samples_q, "k+", label="data")
    axes[1].plot(100 * cyc.samples_t / cyc.period, cyc.samples_tau, "k+")
    axes[0].set_ylabel("angle [rad]")
    axes[1].set_ylabel("moment [N m/kg]")
    axes[1].set_xlabel("gait cycle [%]")
    axes[0].legend(fontsize=7, ncol=4, markerscale=6)
    return fig


def figure_characteristics(a: dict):
    """Fig. 3: joint torque of each phase against angle, and the springs."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for k, ph in enumerate(a["phases"]):
        ax.plot(ph.q, ph.tau, color=_PHASE_COLORS[k % 6], lw=1, alpha=0.6, label=f"phase {k + 1}")
    ax.plot(a["grid"], a["characteristic"], "k", lw=1.6, label="analytic (eq. 5)")
    ax.plot(a["grid"], a["smoothed"], "k--", lw=1, label="smoothed")
    polys = a["polynomials"]
    for order in (min(polys), max(polys)):
        basis, coeffs, _ = polys[order]
        ax.plot(a["grid"], basis.evaluate(a["grid"]) @ coeffs, lw=1, label=f"polynomial {order}")
    bp = a["piecewise"]["breakpoints"]
    lo, hi = float(a["grid"][0]), float(a["grid"][-1])
    ax.plot(a["grid"], piecewise_basis(a["grid"], tuple(bp), lo, hi) @ a["piecewise"]["coefficients"],
            ":", color="tab:gray", lw=1.4, label="piecewise (1, 2, 1)")
    ax.set_xlabel("angle [rad]")
    ax.set_ylabel("torque [N m/kg]")
    ax.legend(fontsize=7)
    ax.grid(True, alpha=0.3)
    return fig


def figure_losses(a: dict):
    """Fig. 4: loss fraction of the polynomial springs by order, the analytic and piecewise springs."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 3.8))
    orders = sorted(a["polynomial_loss_fraction"])
    ax.plot(orders, [100 * a["polynomial_loss_fraction"][k] for k in orders], "o-", label="polynomial")
    ax.axhline(100 * a["analytic_loss_fraction"], color="k", label="analytic (eq. 5)")
    ax.axhline(100 * a["smoothed_loss_fraction"], color="k", ls="--", label="smoothed")
    ax.plot([6], [100 * a["piecewise"]["loss_fraction"]], "s", color="tab:red", label="piecewise, 7 parameters")
    ax.set_xlabel("polynomial order")
    ax.set_ylabel("loss / loss without spring [%]")
    ax.legend(fontsize=8)
    ax.grid(True, alpha=0.3)
    return fig


def figure_makers(a: dict) -> dict:
    return {"fig2_phases.png": lambda: figure_phases(a), "fig3_characteristics.png": lambda: figure_characteristics(a),
            "fig4_losses.png": lambda: figure_losses(a)}
