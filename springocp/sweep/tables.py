"""A sweep's tables and figure: ``sweep.csv``, ``sweep.md``, ``sweep.png`` (each written atomically).

One row per point, read back from the point's ``result.json`` (so a resumed sweep tabulates finished
points exactly as the run that solved them): ``point`` (its folder), the grid parameters, ``objective``,
``status``, ``success``, ``iterations``, ``time_s`` (the point's wall time in its worker, all starts),
``starts``, ``starts_at_best`` (successful starts within 1e-6 relative of the best), the chosen
``metrics``, and ``state`` (``done`` | ``failed`` | ``pending``: not finished yet, e.g. interrupted);
besides (not a column) ``graphs``, the NLP graph keys the point's starts solved (build once), and
``start_graphs``, the graph each start solved first.
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import Any

from springocp.report import write_atomic
from springocp.sweep.seal import read_sealed
from springocp.sweep.spec import Plan, Point, format_value
from springocp.workflows.multistart import BEST_RTOL

BASE_COLUMNS = ["objective", "status", "success", "iterations", "time_s", "starts", "starts_at_best"]


def read_point(folder: Path) -> dict[str, Any] | None:
    """The ``result.json`` of a point folder, or None if there is none, it cannot be read or the folder's seal
    does not hold (:func:`springocp.sweep.seal.read_sealed`: a file edited, missing or unsealed)."""
    return read_sealed(folder)


def _metric(data: dict, name: str) -> Any:
    """A metric of a point's ``result.json``: ``metrics[name]``, else (a dotted name) the value at that path
    of the whole record, e.g. ``details.springs.joint1.curvature`` or ``verification.passed``; None if absent."""
    metrics = data.get("metrics") or {}
    if name in metrics:
        value = metrics[name]
    elif "." in name:
        value = data
        for part in name.split("."):
            if isinstance(value, dict) and part in value:
                value = value[part]
            elif isinstance(value, list) and part.lstrip("-").isdigit() and -len(value) <= int(part) < len(value):
                value = value[int(part)]
            else:
                return None
    else:
        return None
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return float(value)
    return value


#: columns of a sweep with continuation: the kept start (``start k`` or ``from neighbour <id16>``), the
#: point's continuation solves, and how much continuation lowered the objective (0: not improved)
CONTINUATION_COLUMNS = ["best", "continuation_solves", "continuation_gain"]


def kept_start(record: dict[str, Any]) -> dict[str, Any]:
    """The entry of the kept start in a point's ``provenance.sweep`` (``{}`` when it has none)."""
    best = record.get("best_start")
    return (record.get("starts") or [{}])[best] if best is not None else {}


def continuation_cells(record: dict[str, Any]) -> dict[str, Any]:
    """The :data:`CONTINUATION_COLUMNS` of a point's ``provenance.sweep``."""
    best, entry = record.get("best_start"), kept_start(record)
    summary = record.get("continuation") or {}
    return {"best": (f"from neighbour {entry['from'][:16]}" if entry.get("from") else f"start {best}")
            if best is not None else None,
            "continuation_solves": int(summary.get("links") or 0),
            "continuation_gain": float(summary["gain"]) if summary.get("gain") is not None else 0.0}


def point_row(plan: Plan, point: Point, data: dict | None) -> dict[str, Any]:
    """The table row of one point (``data``: its ``result.json``, None when pending)."""
    row: dict[str, Any] = {"point": point.folder, **point.parameters}
    record = ((data or {}).get("provenance") or {}).get("sweep") or {}
    if data is None or record.get("key") != point.key:
        row.update({c: None for c in BASE_COLUMNS + (CONTINUATION_COLUMNS if plan.spec.continuation else [])})
        row.update({m: None for m in plan.spec.metrics})
        row["state"] = "pending"
        return row
    objective = data.get("objective")
    row.update({
        "objective": float(objective) if objective is not None else math.nan,
        "status": data.get("status"), "success": bool(data.get("success")),
        "iterations": int(data.get("iterations") or 0), "time_s": float(record.get("wall_s") or 0.0),
        "starts": len([s for s in record.get("starts") or [] if not s.get("from")]) or len(point.starts),
        "starts_at_best": int(record.get("starts_at_best") or 0),
    })
    row.update({m: _metric(data, m) for m in plan.spec.metrics})
    row["state"] = "done" if row["success"] else "failed"
    if plan.spec.continuation:
        row.update(continuation_cells(record))
    row["graphs"] = sorted({g for s in record.get("starts") or [] for g in s.get("graphs") or []})
    row["start_graphs"] = sorted({s["graphs"][0] for s in record.get("starts") or [] if s.get("graphs")})
    return row


#: what :func:`key_roles` says of a grid key
ROLE_TEXT = {"re-solved": "moves only bounds, the start or parameter values: one compiled solver for all its values",
             "rebuilt": "changes the NLP graph: a solver per value", "unknown": "not observed"}


def key_roles(plan: Plan, table: list[dict[str, Any]]) -> dict[str, str]:
    """Per grid key, from the graph keys the points solved (build once): ``re-solved`` when every pair of
    finished points that differ only in this key began their starts on the same graphs (``start_graphs``:
    the NLP each start solves first; a limit-refinement round's graph carries check points placed where
    that start's solve ended, so it differs with the solution, not with the key), ``rebuilt`` when some
    pair did not, ``unknown`` when no such pair was observed (one value, or graph keys not recorded:
    ``build_once`` off)."""
    seen = [r for r in table if r.get("state") in ("done", "failed") and r.get("start_graphs")]
    roles: dict[str, str] = {}
    for key in plan.keys:
        groups: dict[str, dict[str, tuple]] = {}
        for r in seen:
            rest = " ".join(format_value(r[k]) for k in plan.keys if k != key)
            groups.setdefault(rest, {})[format_value(r[key])] = tuple(r["start_graphs"])
        compared = [set(g.values()) for g in groups.values() if len(g) > 1]
        roles[key] = ("rebuilt" if any(len(c) > 1 for c in compared) else "re-solved") if compared else "unknown"
    return roles


def build_once_lines(plan: Plan, table: list[dict[str, Any]], summary: dict[str, Any]) -> list[str]:
    """Markdown lines: which grid keys rebuilt the NLP and how many solvers this run built and re-solved."""
    if not plan.spec.build_once:
        return ["", "Build once: off (every NLP rebuilt)."]
    roles = key_roles(plan, table)
    lines = ["", f"Build once: {summary.get('solver_builds', 0)} solver builds and {summary.get('solver_reuses', 0)} "
                 "re-solves of a compiled solver in this run (a worker keeps its solvers from point to point)."]
    lines += [f"- `{key}` {ROLE_TEXT[role]} ({role})" for key, role in roles.items()]
    return lines


def rows(plan: Plan, out: Path) -> list[dict[str, Any]]:
    """Every point's row, in plan order."""
    return [point_row(plan, p, read_point(out / "points" / p.folder)) for p in plan.points]


def columns(plan: Plan) -> list[str]:
    extra = CONTINUATION_COLUMNS if plan.spec.continuation else []
    return ["point", *plan.keys, *BASE_COLUMNS, *extra, *plan.spec.metrics, "state"]


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "" if math.isnan(value) else repr(value)
    if isinstance(value, (list, dict)):
        return format_value(value)
    return str(value)


def csv_text(plan: Plan, table: list[dict[str, Any]]) -> str:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    cols = columns(plan)
    writer.writerow(cols)
    for row in table:
        writer.writerow([_cell(row.get(c)) for c in cols])
    return buffer.getvalue()


def _md_cell(value: Any) -> str:
    if isinstance(value, float) and not isinstance(value, bool):
        return "—" if math.isnan(value) else f"{value:.6g}"
    if value is None:
        return "—"
    return _cell(value).replace("|", "\\|")


def markdown_text(plan: Plan, table: list[dict[str, Any]], summary: dict[str, Any]) -> str:
    spec = plan.spec
    lines = [f"# Sweep {spec.name or plan.problem_path.stem}", ""]
    if spec.description:
        lines += [spec.description, ""]
    fixed = ", ".join(f"`{k}={format_value(v)}`" for k, v in spec.fixed.items()) or "none"
    lines += [f"- base problem: `{plan.problem_path}` (SHA-256 `{plan.base_sha256[:16]}…`)",
              f"- fixed overrides: {fixed}",
              f"- grid ({spec.mode}): " + ", ".join(f"`{k}` ({len(v)} values)" for k, v in spec.grid.items()),
              f"- points: {len(plan.points)}, starts per point: {len(plan.points[0].starts) if plan.points else 0}",
              f"- this run: {summary.get('executor', '')}; solved {summary.get('solved', 0)}, skipped (finished "
              f"before) {summary.get('skipped', 0)}, failed {summary.get('failed', 0)}, pending "
              f"{summary.get('pending', 0)}; wall {summary.get('wall_s', 0.0):.1f} s"
              + (f", {summary['solves_per_s']:.2f} solves/s" if summary.get("solves_per_s") else ""), ""]
    cols = columns(plan)
    lines.append("| " + " | ".join(cols) + " |")
    lines.append("|" + "---|" * len(cols))
    for row in table:
        lines.append("| " + " | ".join(_md_cell(row.get(c)) for c in cols) + " |")
    lines += starts_summary(plan, table)
    lines += continuation_lines(plan, table, summary)
    lines += build_once_lines(plan, table, summary)
    return "\n".join(lines) + "\n"


def starts_summary(plan: Plan, table: list[dict[str, Any]]) -> list[str]:
    """Markdown lines on how many starts reached each point's best (with several starts per point): a point
    whose best only one start found is the likeliest to be a local optimum that more starts would improve."""
    n = len(plan.points[0].starts) if plan.points else 0
    done = [r for r in table if r.get("state") == "done"]
    if n <= 1 or not done:
        return []
    counts: dict[int, int] = {}
    for r in done:
        counts[int(r.get("starts_at_best") or 0)] = counts.get(int(r.get("starts_at_best") or 0), 0) + 1
    alone = [r for r in done if int(r.get("starts_at_best") or 0) <= 1]
    lines = ["", f"Starts reaching the best objective (successful starts within {BEST_RTOL:g} relative), of {n}: "
             + ", ".join(f"{k} at {v} point{'s' if v > 1 else ''}" for k, v in sorted(counts.items(), reverse=True))
             + "."]
    if alone:
        labels = "; ".join(" ".join(f"{k}={_short(r[k])}" for k in plan.keys) for r in alone)
        lines.append(f"Found by a single start (the likeliest to stay local; more starts may improve them): {labels}.")
    return lines


def continuation_lines(plan: Plan, table: list[dict[str, Any]], summary: dict[str, Any]) -> list[str]:
    """Markdown lines on continuation: this run's passes and the points a neighbour's solves improved."""
    if not plan.spec.continuation:
        return []
    passes = summary.get("continuation") or []
    lines = ["", f"Continuation (≤ {plan.spec.continuation} passes, each point re-solved from its finished grid "
                 "neighbours' saved solves): this run "
             + ("; ".join(f"pass {p['pass']}: {p['solves']} solves, {p['improved']} points improved" for p in passes)
                or "solved nothing new") + "."]
    better = [r for r in table if r.get("state") == "done" and str(r.get("best") or "").startswith("from")]
    if better:
        lines.append(f"Improved by continuation ({len(better)} points; their own starts stayed local): "
                     + "; ".join(" ".join(f"{k}={_short(r[k])}" for k in plan.keys)
                                 + f" by {_md_cell(r['continuation_gain'])} ({r['best']})" for r in better) + ".")
    return lines


# ---------------------------------------------------------------------------------------------- figure
def _short(value: Any) -> str:
    """A parameter value for a tick or a legend (4 significant digits for floats)."""
    return f"{value:.4g}" if isinstance(value, float) else format_value(value)


def _axis(values: list[Any]) -> tuple[list[float], list[str] | None]:
    """Numeric positions of parameter values, and tick labels when they are not numbers."""
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
        return [float(v) for v in values], None
    labels = [_short(v) for v in values]
    return list(range(len(values))), labels


def _numeric(value: Any) -> float:
    return float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else math.nan


def figure(plan: Plan, table: list[dict[str, Any]]):
    """Objective (and each chosen metric) against the parameter; a heat map for a two-parameter product
    grid; with more parameters, against the first one, a line per combination of the others (≤ 12)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    quantities = ["objective", *plan.spec.metrics]
    varying = [k for k in plan.keys if len({format_value(r[k]) for r in table}) > 1] or plan.keys[:1]
    fig, axes = plt.subplots(1, len(quantities), figsize=(5.2 * len(quantities), 4.0), squeeze=False)
    for ax, name in zip(axes[0], quantities):
        if len(varying) == 2 and plan.spec.mode == "product":
            kx, ky = varying
            xs = list(dict.fromkeys(format_value(r[kx]) for r in table))
            ys = list(dict.fromkeys(format_value(r[ky]) for r in table))
            grid = [[math.nan] * len(xs) for _ in ys]
            for r in table:
                grid[ys.index(format_value(r[ky]))][xs.index(format_value(r[kx]))] = (
                    _numeric(r.get(name)) if r.get("success") else math.nan)
            image = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis")
            xlabels = [_short(next(r[kx] for r in table if format_value(r[kx]) == x)) for x in xs]
            ylabels = [_short(next(r[ky] for r in table if format_value(r[ky]) == y)) for y in ys]
            ax.set_xticks(range(len(xs)), xlabels, rotation=45 if len(xs) > 5 else 0)
            ax.set_yticks(range(len(ys)), ylabels)
            ax.set_xlabel(kx)
            ax.set_ylabel(ky)
            fig.colorbar(image, ax=ax, label=name)
            if len(xs) * len(ys) <= 48:  # small grids: the numbers in the cells
                for iy, line in enumerate(grid):
                    for ix, value in enumerate(line):
                        if math.isfinite(value):
                            ax.text(ix, iy, f"{value:.4g}", ha="center", va="center", fontsize=7,
                                    color="k" if image.norm(value) > 0.6 else "w")
            for r in table:
                if r.get("state") != "done":
                    ax.plot(xs.index(format_value(r[kx])), ys.index(format_value(r[ky])), "rx")
        elif varying:
            kx, rest = varying[0], varying[1:]
            groups: dict[str, list[dict]] = {}
            for r in table:
                groups.setdefault(" ".join(f"{k}={_short(r[k])}" for k in rest), []).append(r)
            bad: list[float] = []
            for label, members in list(groups.items())[:12]:
                pos, ticks = _axis([m[kx] for m in members])
                ok = [(p, _numeric(m.get(name))) for p, m in zip(pos, members) if m.get("state") == "done"]
                bad += [p for p, m in zip(pos, members) if m.get("state") != "done"]
                if ok:
                    ax.plot([p for p, _ in ok], [v for _, v in ok], "o-", ms=3, label=label or None)
                if ticks:
                    ax.set_xticks(pos, ticks)
            if bad:  # at the bottom edge of the data
                ax.plot(sorted(set(bad)), [ax.get_ylim()[0]] * len(set(bad)), "rx", label="failed or pending")
            xs_all = [_numeric(r[kx]) for r in table]
            if all(math.isfinite(x) and x > 0 for x in xs_all) and max(xs_all) >= 100 * min(xs_all):
                ax.set_xscale("log")  # a geometric grid (λ 0.02 … 20): evenly spaced
            ax.set_xlabel(kx)
            ax.set_ylabel(name)
            if (rest and len(groups) > 1) or bad:
                ax.legend(fontsize=7)
            ax.grid(alpha=0.3)
        else:
            ax.plot([_numeric(r.get(name)) for r in table], "o")
            ax.set_xlabel("point")
            ax.set_ylabel(name)
        ax.set_title(name)
    fig.suptitle(plan.spec.name or plan.problem_path.stem)
    fig.tight_layout()
    return fig


def write_tables(plan: Plan, out: Path, summary: dict[str, Any], table: list[dict[str, Any]] | None = None,
                 with_figure: bool = True) -> list[dict[str, Any]]:
    """Write ``sweep.csv``, ``sweep.md`` and (``with_figure``, at least one finished point) ``sweep.png``
    from ``table`` (default: :func:`rows`); returns the rows."""
    table = rows(plan, out) if table is None else table
    csv_body = csv_text(plan, table)
    md_body = markdown_text(plan, table, summary)
    write_atomic(out / "sweep.csv", lambda tmp: Path(tmp).write_text(csv_body))
    write_atomic(out / "sweep.md", lambda tmp: Path(tmp).write_text(md_body))
    if with_figure and any(r["state"] == "done" for r in table):
        import matplotlib.pyplot as plt

        fig = figure(plan, table)
        try:
            write_atomic(out / "sweep.png", lambda tmp: fig.savefig(tmp, dpi=110, bbox_inches="tight"), suffix=".png")
        finally:
            plt.close(fig)
    return table
