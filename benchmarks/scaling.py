"""Benchmark 2: the same problem at growing resolution, log–log slopes, and a PNG.

Series (each point one fresh build + solve from the default start, isolated with a time cap):
- Schmit & Okada, joint formulation, time intervals 20 → …  (windows at whole seconds of T = 20 s need
  a multiple of 20 intervals);
- Schmit & Okada, reduced formulation, where its dense Hessian is affordable (4 spring intervals);
- Schmit & Okada, joint, spring intervals 4 → … at the shipped 40 time intervals;
- the spine's spring-free arm (``arm_3dof_waypoints``), time intervals 12 → 768 (multiples of 12).
A series stops growing when the next point is predicted (from the fitted slope of total time) to exceed
its budget, or when a point fails or times out; what was skipped is recorded.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

from benchmarks.common import isolated, loglog_slope
from benchmarks.registry import TrajectoryCase, file_loader, schmit_loader


def _point(case: TrajectoryCase, formulation: str, extra: list[str]) -> dict[str, Any]:
    return case.measure(formulation, extra=tuple(extra))


def series(label: str, case: TrajectoryCase, formulation: str, key: str, sizes: list[int], budget_s: float,
           extra: tuple[str, ...] = (), size_name: str = "time intervals") -> dict[str, Any]:
    """Measure one series; ``key`` is the override path the size goes to (``trajectory.intervals``)."""
    points, skipped, spent = [], [], 0.0
    for n in sizes:
        totals = [p["total_s"] for p in points if p.get("success")]
        if len(totals) >= 2:
            slope = loglog_slope([p["size"] for p in points if p.get("success")], totals)
            predicted = totals[-1] * (n / points[-1]["size"]) ** max(slope, 1.0)
        elif totals:
            predicted = totals[-1] * 2.0 * n / points[-1]["size"]
        else:
            predicted = 0.0
        if spent + predicted > budget_s:
            skipped.append({"size": n, "reason": f"predicted {predicted:.0f} s exceeds the series budget"})
            continue
        overrides = list(extra) + ([f"springs[{i}].intervals={n}" for i in range(3)] if key == "springs.intervals"
                                   else [f"{key}={n}"])
        t0 = time.perf_counter()
        res = isolated(_point, case, formulation, overrides, timeout=max(30.0, budget_s - spent))
        spent += time.perf_counter() - t0
        if not res["ok"]:
            skipped.append({"size": n, "reason": res["error"]})
            break
        m = res["value"]
        m["total_s"] = m["graph_s"] + m["build_s"] + m["solve_s"]
        points.append({"size": n, **m})
    ok = [p for p in points if p.get("success")]
    sz = [p["size"] for p in ok]
    return {"label": label, "problem": case.name, "formulation": formulation, "size_name": size_name,
            "points": points, "skipped": skipped,
            "slopes": {k: loglog_slope(sz, [p[k] for p in ok]) for k in ("solve_s", "per_iter_s", "build_s",
                                                                             "total_s")},
            "variables_slope": loglog_slope(sz, [p["sizes"]["variables"] for p in ok]),
            "hessian_nnz_slope": loglog_slope(sz, [p["sizes"]["hessian_nonzeros"] for p in ok])}


def run(mode: str, budget_s: float) -> list[dict[str, Any]]:
    """All series for ``mode`` (``full``, ``quick`` or ``tiny``) within about ``budget_s`` seconds."""
    schmit = TrajectoryCase("schmit_okada_2013_3dof", schmit_loader(False))
    arm = TrajectoryCase("arm_3dof_waypoints", file_loader("arm_3dof_waypoints"), pair=("joint",))
    coarse_springs = tuple(f"springs[{i}].intervals=4" for i in range(3)) + ("trajectory.quadrature_points=3",)
    if mode == "full":
        plan = [("schmit joint, time intervals", schmit, "joint", "trajectory.intervals",
                 [20, 40, 80, 160, 320, 640, 1280], 0.30, ()),
                ("schmit reduced (4 spring intervals), time intervals", schmit, "reduced", "trajectory.intervals",
                 [20, 40], 0.20, coarse_springs),
                ("schmit joint, spring intervals (40 time intervals)", schmit, "joint", "springs.intervals",
                 [4, 8, 16, 32, 64], 0.15, ()),
                ("arm (no springs), time intervals", arm, "joint", "trajectory.intervals",
                 [12, 24, 48, 96, 192, 384, 768], 0.35, ())]
    elif mode == "quick":
        plan = [("schmit joint, time intervals", schmit, "joint", "trajectory.intervals", [20, 40], 0.5,
                 coarse_springs),
                ("arm (no springs), time intervals", arm, "joint", "trajectory.intervals", [12, 24, 48], 0.5, ())]
    else:
        plan = [("arm (no springs), time intervals", arm, "joint", "trajectory.intervals", [12, 24], 1.0, ())]
    out = []
    for label, case, form, key, sizes, share, extra in plan:
        print(f"  scaling: {label}", flush=True)
        name = "spring intervals" if key == "springs.intervals" else "time intervals"
        out.append(series(label, case, form, key, sizes, share * budget_s, extra, name))
    return out


def plot(results: list[dict[str, Any]], path: Path) -> Path | None:
    """Solve time and time per iteration against size, log–log, with the fitted slopes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(15, 5.2))
    for s in results:
        ok = [p for p in s["points"] if p.get("success")]
        if not ok:
            continue
        x = [p["size"] for p in ok]
        springs = s["size_name"] == "spring intervals"
        style = "s--" if springs else "o-"
        slopes = ", ".join(f"{k} {s['slopes'][key]:.2f}" for k, key in (("solve", "solve_s"), ("s/iter", "per_iter_s"),
                                                                         ("build", "build_s"))
                           if math.isfinite(s["slopes"][key]))
        label = s["label"] + (" [x = spring intervals]" if springs else "") + (f" — slopes {slopes}" if slopes else "")
        for i, (ax, key) in enumerate(zip(axes, ("solve_s", "per_iter_s", "build_s"))):
            ax.loglog(x, [p[key] + (p["graph_s"] if key == "build_s" else 0.0) for p in ok], style,
                      color=f"C{results.index(s)}", label=label if i == 0 else None)
    titles = ("IPOPT solve time [s]", "time per iteration [s]", "build time (graph + nlpsol) [s]")
    for ax, title in zip(axes, titles):
        ax.set_title(title)
        ax.set_xlabel("intervals")
        ax.grid(alpha=0.3, which="both")
    handles, labels = axes[0].get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, loc="lower center", ncol=2, fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.14, 1, 1))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path

