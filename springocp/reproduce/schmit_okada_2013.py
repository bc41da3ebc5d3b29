"""Reproduction of Schmit & Okada 2013, section 5: Table 2 and Figs. 3–7 for the 3-DOF arm.

``springocp reproduce schmit_okada_2013 --out DIR`` writes ``table2.md``/``table2.json`` (the average
absolute actuator torque (1/T)∫|u_i|dt per joint, for no spring / optimal linear spring (large λ, as the
paper does) / optimal nonlinear spring, each for the initial and the optimal trajectory; the paper's
numbers beside ours), ``lambda_sweep.json``, ``stiffness_constraints.json`` and the figures. The λ₁
sweep of Fig. 6 is ``problems/sweeps/schmit_okada_2013_lambda.sweep.yaml`` run by the sweep engine into
``DIR/lambda_sweep/`` (the same code as ``springocp sweep`` on that file).

The paper's arm dimensions are not printed (see ``problems/schmit_okada_2013_3dof.yaml``), so absolute
torques differ; the comparable quantities are ratios within one table: each design against no spring on
the same row, and the optimal against the initial trajectory for the same design.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from springocp.problem import read_problem_data, validate_problem
from springocp.report.result import make_dirs
from springocp.reproduce.common import markdown_table, problem_path, save_figure, write_table
from springocp.workflows import multibody_trajectory as mt

#: Schmit & Okada 2013, Table 2: (1/T)∫|u_i|dt [N m], joints 1..3.
PAPER_TABLE2 = {
    "initial": {"no_spring": [0.139, 5.16, 1.58], "linear": [0.159, 0.647, 0.642], "nonlinear": [0.153, 0.254, 0.467]},
    "optimal": {"no_spring": [0.0152, 2.12, 0.748], "linear": [0.127, 0.316, 0.271],
                "nonlinear": [0.0907, 0.102, 0.109]},
}
#: λ giving "almost linear" Hermite profiles (Section 5: "setting the coefficients λ_i big enough").
LINEAR_LAMBDA = 1.0e4
NOMINAL_LAMBDA = 0.2  # λ₁ of Fig. 5(a) / Fig. 6
LAMBDA_SWEEP = (0.02, 0.2, 2.0, 20.0)
MIN_STIFFNESS = 0.05  # Fig. 7: stiffness > 0.05 N m/rad at p1–p4
#: Our arm's optimal spring 1 is already stiffer than 0.05 at every stop (nothing active), so Fig. 7 is
#: also drawn for a demand that the unconstrained optimum violates, to exercise the active-set closed form.
MIN_STIFFNESS_DEMANDING = 0.5


def _design_overrides(design: str, n_joints: int = 3) -> list[str]:
    if design == "no_spring":
        return ["springs=[]"]
    lam = LINEAR_LAMBDA if design == "linear" else NOMINAL_LAMBDA
    return [f"springs[{i}].curvature_weight={lam}" for i in range(n_joints)]


def load(overrides: list[str], quick: bool):
    base = ["trajectory.intervals=20", "trajectory.quadrature_points=3"] + [
        f"springs[{i}].intervals=4" for i in range(3)] if quick else []
    data = read_problem_data(problem_path("schmit_okada_2013_3dof"), base + overrides)
    return validate_problem(data, source=problem_path("schmit_okada_2013_3dof"))


def solve_design(design: str, trajectory: str, quick: bool, formulation: str = "joint", extra=()):
    """One cell of Table 2: the design's springs on the initial (fixed) or optimal trajectory."""
    overrides = _design_overrides(design) + [f"formulation={formulation}"] + list(extra)
    if trajectory == "initial":
        overrides += ["trajectory.fixed=true", "formulation=reduced"]  # closed form Y*(X₀), eq. 44
    problem = load(overrides, quick)
    if trajectory == "initial" and design == "no_spring":
        problem.trajectory.fixed = True
        return _no_spring_initial(problem)
    return mt.run(problem)


def _no_spring_initial(problem):
    """u = u₀ on the initial trajectory: nothing to optimize, evaluate directly."""
    robot = mt.build_robot(problem)
    grid = mt.HermiteTimeGrid(problem.horizon, problem.trajectory.intervals, problem.trajectory.quadrature_points)
    lo, hi = mt.position_bounds(problem, robot, [])
    x0, v0 = mt.initial_trajectory(problem, robot, grid, lo, hi)
    return mt._closed_form_result(problem, robot, grid, [], x0, v0, [], 0.0, [])


def stop_joint_angles(problem, joint: int = 0) -> list[float]:
    """Angle of ``joint`` at each frame stop of the initial trajectory (IK), for the Fig. 7 constraints."""
    robot = mt.build_robot(problem)
    grid = mt.HermiteTimeGrid(problem.horizon, problem.trajectory.intervals, problem.trajectory.quadrature_points)
    lo, hi = mt.position_bounds(problem, robot, mt.build_springs(problem, robot))
    x0, _ = mt.initial_trajectory(problem, robot, grid, lo, hi)
    return [float(x0[joint, grid.node_index(stop.span[0])]) for stop in problem.constraints.frame_stops]


def table2(quick: bool) -> dict:
    cells = {}
    for trajectory in ("initial", "optimal"):
        for design in ("no_spring", "linear", "nonlinear"):
            result = solve_design(design, trajectory, quick)
            cells[(trajectory, design)] = result
    return cells


def reproduce(out_dir: Path, quick: bool = False) -> dict:
    out_dir = Path(out_dir)
    make_dirs(out_dir)
    lines, ok = [], True
    cells = table2(quick)
    rows, payload = [], {"paper": PAPER_TABLE2, "ours": {}, "ratios": {}, "cost": {}, "status": {}}
    for trajectory in ("initial", "optimal"):
        for design in ("no_spring", "linear", "nonlinear"):
            r = cells[(trajectory, design)]
            ok &= r.success
            ours = r.metrics["mean_abs_torque"]
            base = cells[(trajectory, "no_spring")].metrics["mean_abs_torque"]
            paper, paper_base = PAPER_TABLE2[trajectory][design], PAPER_TABLE2[trajectory]["no_spring"]
            ratio = [o / b for o, b in zip(ours, base)]
            paper_ratio = [p / b for p, b in zip(paper, paper_base)]
            key = f"{trajectory}/{design}"
            payload["ours"][key] = ours
            payload["ratios"][key] = {"ours_vs_no_spring": ratio, "paper_vs_no_spring": paper_ratio}
            payload["cost"][key] = r.metrics["cost_actuator"]
            payload["status"][key] = r.status
            rows.append([trajectory, design] + [f"{o:.4g} ({p:.4g})" for o, p in zip(ours, paper)]
                        + [f"{a:.3f} ({b:.3f})" for a, b in zip(ratio, paper_ratio)] + [r.metrics["cost_actuator"]])
    header = ["trajectory", "design", "u1 ours (paper)", "u2 ours (paper)", "u3 ours (paper)",
              "u1/no-spring ours (paper)", "u2/no-spring", "u3/no-spring", "½∫‖u‖²dt ours"]
    md = ["# Schmit & Okada 2013, Table 2: average absolute actuator torque (1/T)∫|u_i|dt [N m]\n",
          "Ours beside the paper's (in parentheses). The arm's dimensions are not printed in the paper (ours are in "
          "`problems/schmit_okada_2013_3dof.yaml`), so compare the ratios to no spring on the same row. "
          f"Linear spring = Hermite profile with λ = {LINEAR_LAMBDA:g} (as the paper); nonlinear λ = {NOMINAL_LAMBDA}. "
          f"Grid: {'quick (coarse)' if quick else 'full'}.\n", markdown_table(header, rows)]
    # optimal ≤ initial per design, nonlinear ≤ linear ≤ no spring per row (½∫‖u‖²dt)
    checks = {}
    for design in ("no_spring", "linear", "nonlinear"):
        checks[f"optimal<=initial/{design}"] = payload["cost"][f"optimal/{design}"] <= payload["cost"][
            f"initial/{design}"] * (1 + 1e-9)
    for trajectory in ("initial", "optimal"):
        c = [payload["cost"][f"{trajectory}/{d}"] for d in ("nonlinear", "linear", "no_spring")]
        checks[f"nonlinear<=linear<=no_spring/{trajectory}"] = c[0] <= c[1] * (1 + 1e-9) and c[1] <= c[2] * (1 + 1e-9)
    payload["checks"] = checks
    md.append("\nStructure of the paper's table (in ½∫‖u‖²dt): " + ", ".join(
        f"{k}: {'holds' if v else 'FAILS'}" for k, v in checks.items()) + "\n")
    write_table(out_dir, "table2", "".join(md), payload)
    lines.append(f"Table 2 written ({sum(checks.values())}/{len(checks)} structural checks hold)")
    ok &= all(checks.values())

    nominal = cells[("optimal", "nonlinear")]
    sweep = lambda_sweep(out_dir / "lambda_sweep", quick)
    write_table(out_dir, "lambda_sweep", markdown_table(
        ["λ₁", "curvature of spring 1 (1/Δ)∫w''²dq", "½∫‖u‖²dt", "objective", "status"],
        [[s["lambda"], s["curvature"], s["cost_actuator"], s["objective"], s["status"]] for s in sweep]),
        {"sweep": sweep})
    curvatures = [s["curvature"] for s in sweep]
    ok &= all(s["success"] for s in sweep)
    ok &= all(a is not None and b is not None and a > b for a, b in zip(curvatures, curvatures[1:]))
    lines.append("λ₁ sweep: curvature " + " > ".join(f"{c:.3g}" if c is not None else "—" for c in curvatures))
    runs = [stiffness_constrained(nominal, quick, d) for d in (MIN_STIFFNESS, MIN_STIFFNESS_DEMANDING)]
    write_table(out_dir, "stiffness_constraints", markdown_table(
        ["position q̄ [rad]", "min stiffness", "stiffness −w'(q̄)", "active"],
        [[c["position"], c["min_stiffness"], c["stiffness"], c["active"]] for r in runs for c in r["constraints"]]),
        {"paper_min_stiffness": runs[0], "demanding_min_stiffness": runs[1]})
    for r in runs:
        cons = r["constraints"]
        ok &= r["success"] and all(c["satisfied"] for c in cons)
        lines.append(f"stiffness ≥ {cons[0]['min_stiffness']}: {sum(c['active'] for c in cons)} active of "
                     f"{len(cons)}, all satisfied: {all(c['satisfied'] for c in cons)}")
    _figures(out_dir, cells, sweep, runs[1])
    return {"success": bool(ok), "lines": lines}


SWEEP_FILE = problem_path("schmit_okada_2013_3dof").parent / "sweeps" / "schmit_okada_2013_lambda.sweep.yaml"
#: the coarse grid of ``quick`` runs, as overrides
QUICK_OVERRIDES = {"trajectory.intervals": 20, "trajectory.quadrature_points": 3,
                   **{f"springs[{i}].intervals": 4 for i in range(3)}}


def lambda_spec(quick: bool = False, lambdas=None):
    """The Fig. 6 sweep (:data:`SWEEP_FILE`); ``quick``: on the coarse grid; ``lambdas``: other λ₁ values."""
    from springocp.sweep import read_sweep_file

    spec = read_sweep_file(SWEEP_FILE)
    if quick:
        spec.fixed = {**spec.fixed, **QUICK_OVERRIDES}
        spec.name += "_quick"
    if lambdas is not None:
        spec.grid["springs[0].curvature_weight"] = [float(v) for v in lambdas]
    return spec


def lambda_sweep(out: Path, quick: bool, executor=None, lambdas=None) -> list[dict]:
    """Fig. 6: λ₁ varied, the others at 0.2, trajectory and springs re-optimized at each λ₁ — the sweep file
    run by the sweep engine into ``out`` (resuming what is there), one entry per λ₁ in grid order."""
    from springocp.report import Result
    from springocp.sweep import run_sweep

    run = run_sweep(lambda_spec(quick, lambdas), out, executor=executor, progress=False)
    sweep = []
    for row in run.rows:
        entry = {"lambda": row["springs[0].curvature_weight"], "status": row["status"], "success": row["success"],
                 "curvature": row["details.springs.joint1.curvature"], "cost_actuator": row["cost_actuator"],
                 "objective": row["objective"], "point": row["point"]}
        if row["state"] != "pending":
            r = Result.read(Path(out) / "points" / row["point"])
            entry |= {"q": r.arrays["spring_joint1_q"], "w": r.arrays["spring_joint1_w"]}
        sweep.append(entry)
    return sweep


def stiffness_constrained(nominal, quick: bool, min_stiffness: float = MIN_STIFFNESS) -> dict:
    """Fig. 7: stiffness of spring 1 at least ``min_stiffness`` at the joint-1 angles of the stops p1–p4."""
    probe = load(_design_overrides("nonlinear"), quick)
    angles = stop_joint_angles(probe)
    cons = ",".join(f"{{position: {a:.6f}, min_stiffness: {min_stiffness}}}" for a in angles)
    problem = load(_design_overrides("nonlinear") + [f"springs[0].stiffness_constraints=[{cons}]"], quick)
    x0, v0 = np.asarray(nominal.details["node_positions"]), np.asarray(nominal.details["node_scaled_velocities"])
    r = mt.run(problem, x0=x0, v0=v0)
    spring = r.details["springs"]["joint1"]
    return {"status": r.status, "success": r.success, "constraints": spring["stiffness_constraints"],
            "q": r.arrays["spring_joint1_q"], "w": r.arrays["spring_joint1_w"], "params": spring["parameters"],
            "range": spring["range"], "intervals": len(spring["nodes"]) - 1,
            "cost_actuator": r.metrics["cost_actuator"]}


def _figures(out_dir: Path, cells, sweep, stiff) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from springocp.model.springs import make_spring_basis

    initial, optimal = cells[("initial", "nonlinear")], cells[("optimal", "nonlinear")]
    names = optimal.metrics["joint_names"]
    # Fig. 3: joint trajectories, initial vs optimal
    fig, axes = plt.subplots(3, 1, figsize=(7, 7), sharex=True)
    for i, ax in enumerate(axes):
        ax.plot(initial.arrays["t"], initial.arrays["q"][:, i], "--", label="initial")
        ax.plot(optimal.arrays["t"], optimal.arrays["q"][:, i], label="optimal")
        ax.set_ylabel(f"q{i + 1} [rad]")
        ax.grid(alpha=0.3)
    axes[0].legend()
    axes[-1].set_xlabel("t [s]")
    save_figure(fig, out_dir / "fig3_joint_trajectories.png")
    # Fig. 4: end-effector path
    fig = plt.figure(figsize=(6, 5))
    ax = fig.add_subplot(projection="3d")
    for r, style, label in ((initial, "--", "initial"), (optimal, "-", "optimal")):
        p = r.arrays["frame_path"]
        ax.plot(p[:, 0], p[:, 1], p[:, 2], style, label=label)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.legend()
    save_figure(fig, out_dir / "fig4_end_effector_path.png")
    # Fig. 5: spring profiles with nodes (left), spring/actuator/total torque (right)
    fig, axes = plt.subplots(3, 2, figsize=(10, 8))
    for i, name in enumerate(names):
        spring = optimal.details["springs"][name]
        axes[i, 0].plot(optimal.arrays[f"spring_{name}_q"], optimal.arrays[f"spring_{name}_w"])
        for node in spring["nodes"]:
            axes[i, 0].axvline(node, color="0.7", ls="--", lw=0.7)
        axes[i, 0].set_ylabel(f"w{i + 1} [N m]")
        t = optimal.arrays["t"]
        axes[i, 1].plot(t, optimal.arrays["w"][:, i], label="spring")
        axes[i, 1].plot(t, optimal.arrays["u"][:, i], label="actuator")
        axes[i, 1].plot(t, optimal.arrays["u0"][:, i], label="total")
        axes[i, 1].grid(alpha=0.3)
    axes[0, 1].legend(fontsize=8)
    axes[-1, 0].set_xlabel("q [rad]")
    axes[-1, 1].set_xlabel("t [s]")
    fig.tight_layout()
    save_figure(fig, out_dir / "fig5_springs_and_torques.png")
    # Fig. 6: λ₁ sweep
    fig, ax = plt.subplots(figsize=(6, 4))
    for s in sweep:
        ax.plot(s["q"], s["w"], label=f"λ₁ = {s['lambda']:g}")
    ax.set_xlabel("q1 [rad]")
    ax.set_ylabel("w1 [N m]")
    ax.legend()
    ax.grid(alpha=0.3)
    save_figure(fig, out_dir / "fig6_lambda_sweep.png")
    # Fig. 7: stiffness-constrained profile with active (red dash-dot) and inactive (blue dotted) tangents
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(stiff["q"], stiff["w"], "k")
    basis = make_spring_basis("hermite", *stiff["range"], intervals=stiff["intervals"])
    for c in stiff["constraints"]:
        q0 = c["position"]
        w0 = basis.values(np.asarray(stiff["params"]), q0)
        dq = 0.25
        style = ("r-." if c["active"] else "b:")
        ax.plot([q0 - dq, q0 + dq], [w0 + c["stiffness"] * dq, w0 - c["stiffness"] * dq], style)
    ax.set_xlabel("q1 [rad]")
    ax.set_ylabel("w1 [N m]")
    ax.grid(alpha=0.3)
    save_figure(fig, out_dir / "fig7_stiffness_constraints.png")
