"""``kind: spindle_cycle``: the plugless pick-and-place arm of van der Spaa et al. 2019, section IV.

problem -> SpindleDrive -> position transcription (joint | reduced | fixed spring) or the paper's
parameterization -> multi-start IPOPT on a process pool (seeded starts, ≤ 2 workers) -> the best
start on the exact non-smooth model (Table II measures, energy ledger) and an independent RK4
re-evaluation at 1 mm -> Result.

``solver.derivatives``: ``structured`` builds the position transcription stage-wise
(:mod:`springocp.transcription.position_stages`: the same NLP, IPOPT's derivatives assembled per grid
interval), ``graph`` builds it as one SX graph (``PluglessTranscription.build``); the paper's
parameterization always takes the graph (:func:`derivatives_path` says why). ``details.derivatives``
of the result names the path that ran.
"""

from __future__ import annotations

import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from springocp.analysis import ledgers
from springocp.model.spindle import SpindleDrive
from springocp.report import Result
from springocp.solve.nlp import solve_nlp
from springocp.solve.structured import StructuredNlp, solve_structured
from springocp.transcription import position as pos
from springocp.transcription.position_stages import build_plugless_stages, structured_support

#: IPOPT options of a warm-started polish solve (see polish_joint).
WARM = {"warm_start_init_point": "yes", "bound_push": 1e-12, "bound_frac": 1e-12, "mu_init": 1e-10,
        "warm_start_bound_push": 1e-12, "warm_start_bound_frac": 1e-12, "warm_start_mult_bound_push": 1e-12}
TABLE_KEYS = ledgers.TABLE_KEYS
#: |F_m| [N] below which the result's own RK4 re-evaluation counts the motor off (issue 11: strict)
STRICT_MOTOR_OFF = 1e-9


def make_drive(problem) -> SpindleDrive:
    return SpindleDrive(**problem.drive.model_dump())


def make_limits(problem) -> pos.Limits:
    lim = problem.limits
    if not lim.enabled:
        return pos.Limits()
    return pos.Limits(voltage=lim.voltage, speed=lim.speed, spring_force=lim.spring_force,
                      acceleration=lim.acceleration)


def make_transcription(problem, coasting: dict | None = None):
    drive, limits = make_drive(problem), make_limits(problem)
    if problem.transcription == "paper":
        p = problem.paper
        return pos.PaperTranscription(drive, problem.task.bottom, problem.task.top, p.segments, p.step, p.eps,
                                      problem.candidates, limits, problem.spring)
    grid = pos.PositionGrid(problem.task.bottom, problem.task.top, problem.grid.intervals)
    return pos.PluglessTranscription(drive, grid, problem.spring, problem.formulation, limits,
                                     problem.candidates, problem.grid.min_speed, coasting)


#: Why the plugless default stays the graph (``solver.derivatives`` left at null, the transcription's
#: default): measured on the
#: shipped records (docs/performance.md, "Plugless position transcription"), the structured path reaches
#: the same objectives (4e-14, 3e-13 relative) 2.4-2.7x faster but not in the same iterations (joint 195
#: -> 201, reduced 123 -> 113: the delta = 0.01 continuation stage and the choice among four starts equal
#: to 1e-12 are decided by rounding)
GRAPH_DEFAULT = "solver.derivatives null: the plugless default is graph (docs/performance.md)"


def derivatives_path(problem) -> tuple[str, str]:
    """(``structured`` or ``graph``, why the graph where structured was asked for or left unset):
    ``solver.derivatives`` (null, the default: graph, :data:`GRAPH_DEFAULT`) and what the stage-wise
    builder covers (:func:`springocp.transcription.position_stages.structured_support`)."""
    if problem.solver.derivatives is None:
        return "graph", GRAPH_DEFAULT
    if problem.solver.derivatives != "structured":
        return "graph", ""
    why = structured_support(problem)
    return ("graph", why) if why else ("structured", "")


def build_position_nlp(tr: pos.PluglessTranscription, problem, smoothing: float = 0.0,
                       timing: list | None = None):
    """The position-transcription NLP of ``tr`` on the path :func:`derivatives_path` picks (the same NLP);
    ``timing`` receives (seconds, 0) of the build (see :func:`solve_position_nlp`)."""
    t0 = time.perf_counter()
    nlp = build_plugless_stages(tr, smoothing) if derivatives_path(problem)[0] == "structured" else tr.build(smoothing)
    if timing is not None:
        timing.append((time.perf_counter() - t0, 0.0))
    return nlp


def solve_position_nlp(nlp, solver_options, x0: np.ndarray, timing: list | None = None):
    """IPOPT on ``nlp``: the structured derivatives for a stage-wise NLP, else the graph's AD. The
    structured path keeps MUMPS' own pivot order (``solver.options`` as given, no
    ``STRUCTURED_IPOPT_DEFAULTS``), so both paths run the same linear algebra. ``timing``: a list that
    receives (build seconds, solve seconds) of the call (wall, as ``NlpSolution`` reports them)."""
    if isinstance(nlp, StructuredNlp):
        from springocp.solve.nlp import check_solver_options, ipopt_options

        check_solver_options(solver_options)
        sol = solve_structured(nlp, solver_options, x0=x0, plugin_options=ipopt_options(solver_options))
    else:
        sol = solve_nlp(nlp, solver_options, x0=x0)
    if timing is not None:
        timing.append((sol.build_time_s, sol.solve_time_s))
    return sol


def _uses_continuation(problem) -> bool:
    return problem.transcription == "position" and (problem.formulation == "joint" or problem.spring != "optimal")


def solve_start(problem, seed: int) -> dict:
    """One start (runs in a worker process): build, draw the seeded guess, solve (with continuation)."""
    tr = make_transcription(problem)
    rng = np.random.default_rng(seed)
    t0 = time.perf_counter()
    timing: list = []
    if problem.transcription == "paper":
        nlp, _ = tr.build()
        sol = solve_position_nlp(nlp, problem.solver, tr.initial_guess(nlp, rng), timing)
        stages = [(0.0, sol.status, sol.iterations)]
    else:
        deltas = problem.grid.continuation if _uses_continuation(problem) else [0.0]
        x, stages = None, []
        for delta in deltas:
            nlp = build_position_nlp(tr, problem, delta, timing)
            if x is None:
                x = tr.initial_guess(nlp, rng)
            sol = solve_position_nlp(nlp, problem.solver, x, timing)
            x = sol.x
            stages.append((delta, sol.status, sol.iterations))
        if problem.spring == "optimal" and problem.formulation == "joint":
            sol = polish_joint(tr, nlp, sol, problem, stages, timing=timing)
        tr, nlp, sol = resolve_coasting(tr, nlp, sol, problem, stages, timing=timing)
    violation = float(np.max(np.concatenate([[0.0], nlp.lbg - sol.g, sol.g - nlp.ubg])))
    # The paper's parameterization is non-smooth by construction (|ẏ| clipped at ε, the candidate
    # switch of eq. 8 at every millimetre): IPOPT often stops at a kink of a feasible point
    # (Error_In_Step_Computation). Such a feasible end point counts, with its status reported.
    accepted = sol.success or (problem.transcription == "paper" and violation <= 1e-6 and np.isfinite(sol.objective))
    coasting = getattr(tr, "coasting", None)
    return {"seed": seed, "x": sol.x, "objective": sol.objective, "status": sol.status, "success": accepted,
            "coasting": None if coasting is None else {k: np.asarray(v, bool) for k, v in coasting.items()},
            "converged": sol.success, "violation": violation,
            "iterations": sum(s[2] for s in stages), "stages": stages, "time": time.perf_counter() - t0,
            "sizes": sol.sizes, "build_s": sum(t[0] for t in timing), "solve_s": sum(t[1] for t in timing)}


def polish_joint(tr: pos.PluglessTranscription, nlp, sol, problem, stages: list, rounds: int = 3,
                 timing: list | None = None):
    """Global steps on the separable spring variables between local joint solves.

    The exact pointwise cost of an interval has several local minima in F_s (the eq. 8 stationary point
    and the kinks where one phase coasts, section IV-B); a gradient method keeps the one it started
    in. Each round sets every F_s,k to its global pointwise minimum for the current trajectory (the
    candidate check), then re-solves the joint NLP at the final smoothing; kept only if it improves.
    """
    for _ in range(rounds):
        values = nlp.unpack(sol.x)
        spring = tr.exact_optimal_spring(values["speed_down"], values["speed_up"])
        x0 = tr.consistent_split(nlp, nlp.pack({"spring_force": spring}, base=sol.x), margin=0.0)
        # Start on the kinks exactly: no bound push, a small barrier (the coasting wells are δ wide).
        opts = problem.solver.model_copy(update={"options": {**problem.solver.options, **WARM}})
        trial = solve_position_nlp(nlp, opts, x0, timing)
        stages.append(("polish", trial.status, trial.iterations))
        if not trial.success or trial.objective >= sol.objective - 1e-9:
            break
        sol = trial
    return sol


def interval_motor_forces(tr: pos.PluglessTranscription, values: dict) -> dict:
    """Mean motor force F_j − F_s of every interval, per phase, of a solution's values."""
    spring = tr.spring_values(values)
    return {name: pos.phase_forces(tr.drive, np.asarray(values[f"speed_{name}"], float), tr.grid.dy, loaded, d)[2]
            - spring for name, loaded, d in pos.PHASES}


def resolve_coasting(tr: pos.PluglessTranscription, nlp, sol, problem, stages: list, rounds: int = 3,
                     timing: list | None = None):
    """Make coasting exact: intervals where the solution's mean motor force is ≈ 0 (|F_m| ≤
    ``pos.COAST_DETECT``) are re-solved as the exact motor-off motion (:func:`pos.coast_interval`: the
    node speeds joined by F_j = F_s, no current at all), warm from the solution; repeated while new
    coasting intervals appear. With the constant-acceleration interval such an interval only coasts on
    average: its viscous force (and a linear spring) vary inside it, so a strict replay (motor off only
    at |F_m| ≤ 1e-9 N) would see the no-load current there."""
    delta = problem.grid.continuation[-1] if _uses_continuation(problem) else 0.0
    opts = problem.solver.model_copy(update={"options": {**problem.solver.options, **WARM}})
    for _ in range(rounds):
        values = nlp.unpack(sol.x)
        forces = interval_motor_forces(tr, values)
        old = {name: tr.coast_mask(name) for name, _, _ in pos.PHASES}
        new = {name: old[name] | pos.detect_coasting(forces[name]) for name in old}
        if all(np.array_equal(new[n], old[n]) for n in old):
            break
        spring = tr.spring_values(values)
        trial_tr = make_transcription(problem, new)
        trial_nlp = build_position_nlp(trial_tr, problem, delta, timing)
        start = {k: v for k, v in values.items() if k in trial_nlp.x_blocks}
        if "coast_spring" in trial_nlp.x_blocks:
            start["coast_spring"] = spring[trial_tr.coast_spring_intervals()]
        for name in old:  # the motor off where it coasts
            for block in (f"motoring_{name}", f"generating_{name}"):
                if block in start:
                    start[block] = np.where(new[name], 0.0, start[block])
        trial = solve_position_nlp(trial_nlp, opts, trial_nlp.pack(start), timing)
        stages.append(("coasting", trial.status, trial.iterations))
        if not trial.success:
            break
        tr, nlp, sol = trial_tr, trial_nlp, trial
    return tr, nlp, sol


def run_starts(problem) -> list[dict]:
    """All starts of the multi-start, seeds ``seed .. seed + starts − 1``, on ≤ 2 worker processes."""
    ms = problem.multistart
    seeds = [ms.seed + k for k in range(ms.starts)]
    workers = min(ms.workers, 2, len(seeds))
    if workers <= 1:
        return [solve_start(problem, s) for s in seeds]
    with ProcessPoolExecutor(max_workers=workers) as pool:
        return list(pool.map(solve_start, [problem] * len(seeds), seeds))


def evaluate(problem, x: np.ndarray, coasting: dict | None = None) -> dict:
    """The exact-model ledger of a solution vector, and (position transcription) the RK4 re-evaluation;
    ``coasting`` the start's coasting intervals (``solve_start``)."""
    tr = make_transcription(problem, coasting)
    if problem.transcription == "paper":
        nlp, outputs = tr.build()
        led = tr.ledger(nlp, outputs, x)
        rates = nlp.unpack(x)
        return {"ledger": led, "rk4": None, "spring": led["spring"], "spring_positions": led["position"],
                "trajectory": {"down": led["speed_down"], "up": led["speed_up"], "position": led["position"]},
                "rates": {"down": np.asarray(rates["rate_down"], float), "up": np.asarray(rates["rate_up"], float)}}
    nlp = build_position_nlp(tr, problem, problem.grid.continuation[-1] if _uses_continuation(problem) else 0.0)
    values = nlp.unpack(x)
    spring = tr.spring_values(values)
    sd, su = values["speed_down"], values["speed_up"]
    masks = {name: tr.coast_mask(name) for name, _, _ in pos.PHASES}
    led = pos.exact_ledger(tr.drive, tr.grid, sd, su, spring, problem.check.motor_off_tolerance, masks,
                           tr.spring_function(spring))
    spring_at = spring_function(tr, spring)
    # strict: the motor is off only at |F_m| ≤ 1e-9 N (coasting intervals are the exact motor-off motion)
    rk4 = ledgers.rk4_reevaluation(tr.drive, tr.grid, pos.PHASES, sd, su, spring_at, problem.check.rk4_step,
                                   STRICT_MOTOR_OFF, (masks["down"], masks["up"]))
    return {"ledger": led, "rk4": rk4, "spring": spring, "spring_positions": tr.grid.midpoints,
            "trajectory": {"down": sd, "up": su, "position": tr.grid.nodes}, "coasting": masks}


def spring_function(tr: pos.PluglessTranscription, spring: np.ndarray):
    """F_s(y) as the transcription defines it: the fixed spring's formula, or piecewise constant."""
    if tr.spring == "linear":
        return lambda y: pos.linear_spring_force(tr.drive, tr.grid, y)
    if tr.spring == "none":
        return lambda y: np.zeros_like(np.asarray(y, float))
    nodes = tr.grid.nodes

    def piecewise_constant(y):
        k = np.clip(np.searchsorted(nodes, y, side="right") - 1, 0, spring.size - 1)
        return spring[k]

    return piecewise_constant


def formulation_name(problem) -> str:
    if problem.transcription == "paper":
        return "paper-parameterization" if problem.spring == "optimal" else f"paper-parameterization-{problem.spring}"
    return problem.formulation if problem.spring == "optimal" else f"fixed-{problem.spring}"


#: starts whose objectives differ by less than this (relative) reached one optimum: the first of them is kept
TIE_RTOL = 1e-9


def first_at_best(starts: list[dict]) -> dict:
    """The best start, ties broken by start order: starts at one optimum differ in the 12th digit by rounding,
    which a machine's BLAS decides (measured on the plugless joint NLP: four starts within 2e-12 of each
    other, 195 or 818 IPOPT iterations for the 'best' on two machines), so the minimum alone is not
    reproducible; the first start within ``TIE_RTOL`` of it is."""
    low = min(s["objective"] for s in starts)
    return next(s for s in starts if s["objective"] <= low + TIE_RTOL * max(1.0, abs(low)))


def run(problem) -> Result:
    t0 = time.perf_counter()
    starts = run_starts(problem)
    wall = time.perf_counter() - t0
    ok = [s for s in starts if s["success"]]
    pool = ok or starts
    best = first_at_best(pool)
    ev = evaluate(problem, best["x"], best.get("coasting"))
    led = ev["ledger"]
    metrics = {**ledgers.measures(led), "nlp_objective": best["objective"], "starts": len(starts),
               "successful_starts": len(ok), "best_seed": best["seed"],
               "start_objectives": [s["objective"] for s in starts],
               "peak_speed": float(max(np.max(np.abs(ev["trajectory"]["down"])),
                                       np.max(np.abs(ev["trajectory"]["up"])))),
               "peak_spring_force": float(np.max(np.abs(ev["spring"])))}
    if ev["rk4"] is not None:
        metrics["rk4"] = ledgers.measures(ev["rk4"])
    arrays = {"spring_positions": ev["spring_positions"], "spring_force": ev["spring"],
              "positions": ev["trajectory"]["position"], "speed_down": ev["trajectory"]["down"],
              "speed_up": ev["trajectory"]["up"]}
    if "coasting" in ev:  # intervals moved by the exact motor-off motion (F_j = F_s), per phase
        arrays |= {f"coasting_{k}": v.astype(float) for k, v in ev["coasting"].items()}
    if "rates" in ev:  # the paper's decision variables: ÿ/ẏ at the segment nodes, per distance travelled
        arrays |= {"rate_down": ev["rates"]["down"], "rate_up": ev["rates"]["up"]}
    return Result(
        problem=problem.name or "spindle_cycle", kind=problem.kind, formulation=formulation_name(problem),
        status=best["status"], success=bool(ok), objective=float(led["net_energy"]),
        iterations=int(best["iterations"]), solve_time_s=wall, nlp=best["sizes"], metrics=metrics,
        arrays=arrays, figures=figure_makers(ev, problem), source=problem.source,
        message="" if ok else "no start converged; the best unsuccessful start is reported",
        details={"stages": [list(map(str, st)) for st in best["stages"]],
                 "derivatives": dict(zip(("path", "graph_because"), derivatives_path(problem)))},
    )


# ------------------------------------------------------------------------------------------------
# Figures like Fig. 7 of van der Spaa et al. 2019


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def figure_trajectory(ev: dict, title: str):
    """Speed against position for both motions, and the spring with the joint forces (Fig. 7)."""
    plt = _plt()
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 3.8))
    traj = ev["trajectory"]
    ax1.plot(traj["position"], -np.abs(traj["down"]), label="down (loaded)")
    ax1.plot(traj["position"], np.abs(traj["up"]), label="up (empty)")
    ax1.set_xlabel("y [m]")
    ax1.set_ylabel("ẏ [m/s]")
    ax1.legend(fontsize=8)
    ax1.grid(True, alpha=0.3)
    led = ev["ledger"]
    if "phases" in led:
        mids = ev["spring_positions"]
        ax2.plot(mids, led["phases"]["down"]["f_joint"], label="F_j down")
        ax2.plot(mids, led["phases"]["up"]["f_joint"], label="F_j up")
    ax2.plot(ev["spring_positions"], ev["spring"], "k", lw=1.5, label="F_s")
    ax2.set_xlabel("y [m]")
    ax2.set_ylabel("force [N]")
    ax2.legend(fontsize=8)
    ax2.grid(True, alpha=0.3)
    fig.suptitle(title, fontsize=9)
    return fig


def figure_makers(ev: dict, problem) -> dict:
    title = f"{problem.name}: {formulation_name(problem)}, spring {problem.spring}"
    return {"fig7_trajectory.png": lambda: figure_trajectory(ev, title)}
