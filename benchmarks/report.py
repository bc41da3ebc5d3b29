"""The markdown report of one benchmark run, and the per-problem headline (fastest route, ratios)."""

from __future__ import annotations

from typing import Any

from benchmarks.common import fmt, markdown_table


def _span(s: dict[str, float]) -> str:
    if not s or not s.get("n"):
        return "–"
    if s["n"] == 1:
        return fmt(s["median"])
    return f"{fmt(s['median'])} [{fmt(s['min'])}–{fmt(s['max'])}]"


def _build(f: dict) -> dict[str, float]:
    """graph + solver-creation time as one spread (medians added; min/max added)."""
    g, b = f.get("graph_s", {}), f.get("build_s", {})
    if not b.get("n"):
        return {}
    gz = {k: (g.get(k) if g.get("n") else 0.0) for k in ("median", "min", "max")}
    return {"median": gz["median"] + b["median"], "min": gz["min"] + b["min"], "max": gz["max"] + b["max"],
            "n": b["n"]}


def joint_vs_reduced_md(results: list[dict[str, Any]]) -> str:
    header = ["problem", "formulation", "status", "objective", "iter", "build s (graph + nlpsol)", "solve s",
              "s / iter", "vars", "cons", "jac nnz", "hess nnz", "same start"]
    rows, ratio_rows, ms_rows = [], [], []
    for e in results:
        if not e.get("available"):
            rows.append([e["name"], "–", e.get("error", "unavailable")] + ["–"] * 10)
            continue
        for form in e["pair"]:
            f = e["formulations"][form]
            if not f.get("available"):
                rows.append([e["name"], form, f"error: {f.get('error')}"] + ["–"] * 10)
                continue
            sz = f.get("sizes", {})
            ag = e.get("agreement")
            same = "–" if ag is None else ("agree (rel. gap " + fmt(ag["relative_gap"], 2) + ")" if ag["agree"]
                                           else ag["flag"])
            rows.append([e["name"], form, f["status"], f"{f['objective']:.10g}", f["iterations"], _span(_build(f)),
                         _span(f["solve_s"]), _span(f["per_iter_s"]), sz.get("variables"), sz.get("constraints"),
                         sz.get("jacobian_nonzeros"), sz.get("hessian_nonzeros"), same])
        if "ratios" in e:
            r = e["ratios"]
            a, b = e["pair"]
            ratio_rows.append([e["name"], f"{b} / {a}", fmt(r["build"]), fmt(r["solve"]), fmt(r["per_iter"]),
                               fmt(r["total"])])
        if "multistart" in e:
            m = e["multistart"]
            a, b = e["pair"]
            c, reach = m["counts"], m["reach"]
            ms_rows.append([e["name"], f"1 + {m['random_starts']}", c["agree"], c[a], c[b], c["failed"],
                            f"{reach[a]['reached_best']}/{reach[a]['starts']}",
                            f"{reach[b]['reached_best']}/{reach[b]['starts']}", f"{m['best_objective']:.10g}",
                            fmt(reach[a]["median_solve_s"]), fmt(reach[b]["median_solve_s"])])
    md = ["## 1. Joint vs reduced (median [min–max] over repeats, from the default start)\n\n",
          markdown_table(header, rows)]
    notes = [f"- {e['name']}: {e['note']}" for e in results if e.get("available") and e.get("note")]
    if notes:
        md.append("\n" + "\n".join(notes) + "\n")
    if ratio_rows:
        md += ["\nRatios (second formulation over the first; medians):\n\n",
               markdown_table(["problem", "ratio", "build", "solve", "s / iter", "total"], ratio_rows)]
    cc_rows = []
    for e in results:
        c = e.get("cross_check")
        if not c or "error" in c:
            continue
        a, b = e["pair"]
        cc_rows.append([e["name"], f"{c[a]:.10g}", f"{c[b]:.10g}", f"{c[f'{b} warm-started at {a}']:.10g}",
                        "stays" if c["check"][f"{b} at {a}"]["agree"] else c["check"][f"{b} at {a}"]["flag"],
                        f"{c[f'{a} warm-started at {b}']:.10g}",
                        "stays" if c["check"][f"{a} at {b}"]["agree"] else c["check"][f"{a} at {b}"]["flag"]])
    if cc_rows:
        md += ["\nCross-check (``run``, then each formulation warm-started, point and multipliers, at the other's "
               "optimum): a pair that lands apart from one start but where each stays at the other's point has the "
               "same minimizers — the gap is two local optima, not a transcription error.\n\n",
               markdown_table(["problem", "joint", "reduced", "reduced warm at joint", "", "joint warm at reduced",
                               ""], cc_rows)]
    if ms_rows:
        md += ["\nSeeded starts (the default + random perturbations of the non-stop nodes; for the plugless arm "
               "the workflow's seeded starts). Per start: both agree to 1e-6, or which ended lower; how many "
               "starts reached the best optimum found (1e-6):\n\n",
               markdown_table(["problem", "starts", "agree", "joint/1st lower", "reduced/2nd lower", "failed",
                               "1st reached best", "2nd reached best", "best objective", "1st median solve s",
                               "2nd median solve s"], ms_rows)]
    return "".join(md)


def scaling_md(results: list[dict[str, Any]], png: str) -> str:
    rows, pts = [], []
    for s in results:
        ok = [p for p in s["points"] if p.get("success")]
        sl = s["slopes"]
        rows.append([s["label"], ", ".join(str(p["size"]) for p in ok) or "–", fmt(sl["solve_s"]),
                     fmt(sl["per_iter_s"]), fmt(sl["build_s"]), fmt(sl["total_s"]), fmt(s["hessian_nnz_slope"]),
                     "; ".join(f"{k['size']}: {k['reason']}" for k in s["skipped"]) or "–"])
        for p in s["points"]:
            pts.append([s["label"], p["size"], p["status"], p["iterations"], fmt(p["graph_s"] + p["build_s"]),
                        fmt(p["solve_s"]), fmt(p["per_iter_s"]), p["sizes"]["variables"],
                        p["sizes"]["hessian_nonzeros"], f"{p['objective']:.8g}"])
    return "".join([
        "## 2. Scaling (fitted log–log slopes against size)\n\n",
        markdown_table(["series", "sizes", "slope solve", "slope s/iter", "slope build", "slope total",
                        "slope hess nnz", "skipped"], rows),
        f"\n![scaling]({png})\n\n<details><summary>points</summary>\n\n",
        markdown_table(["series", "size", "status", "iter", "build s", "solve s", "s / iter", "vars", "hess nnz",
                        "objective"], pts), "\n</details>\n"])


def _row(name: str, base: dict, ref: dict, vs: dict | None) -> list[Any]:
    if "error" in base:
        return [name, "–", f"not run: {base['error']}", "–", "–", "–", "–", "–", "–"]
    ag = (vs or {}).get("objective", {})
    same = "–" if not ag else ("agree" if ag["agree"] else ag["flag"])
    return [name, base.get("problem", "–"), base.get("status", "–"), f"{base['objective']:.10g}",
            f"{ref['objective']:.10g}" if "objective" in ref else "–", same, fmt(base.get("total_s")),
            fmt(ref.get("total_s")), fmt((vs or {}).get("time_ratio"))]


def baselines_md(b: dict[str, Any]) -> str:
    header = ["baseline", "problem", "status", "objective", "toolkit objective", "objective check",
              "baseline s", "toolkit s", "time ratio baseline / toolkit"]
    rows = []
    s = b.get("slsqp", {})
    if s:
        for form, ref in s["references"].items():
            extra = s["baseline"]
            its = extra.get("iterations", -1)
            name = "(a) SLSQP + finite differences, reduced cost" + (
                f" ({its if its >= 0 else 'capped'} it, {extra.get('function_evaluations')} evals)"
                if "error" not in extra else "")
            rows.append(_row(f"{name} vs springocp {form}", extra, ref, s.get("vs", {}).get(form)))
    for key, o in b.get("opti", {}).items():
        rows.append(_row(f"(b) casadi.Opti {key} vs springocp joint", o["baseline"], o["reference"], o.get("vs")))
    for n in b.get("nelder_mead", {}).values():
        for form, ref in n["references"].items():
            base = n["baseline"]
            name = "(c) Nelder–Mead over switching times" + (
                f" ({base.get('function_evaluations')} evals)" if "error" not in base else "")
            rows.append(_row(f"{name} vs springocp {form}", base, ref, n.get("vs", {}).get(form)))
    md = ["## 3. Baselines a user would reach for (same machine, same run)\n\n", markdown_table(header, rows)]
    d = b.get("plugless_multistart")
    if d:
        if "targets" in d:
            trows = []
            for label, t in d["targets"].items():
                for tr in ("paper", "position"):
                    x = t[tr]
                    trows.append([label, fmt(x["target"]), tr, f"{x['hits']}/{x['starts']}", fmt(x["expected_starts"]),
                                  x["first_hit_at_start"] or "–", fmt(x["mean_start_s"]), fmt(x["expected_time_s"])])
            md += [f"\n(d) Plugless arm, random multi-start: the paper's parameterization vs the position "
                   f"transcription (joint), net energy per cycle on the exact model; best found "
                   f"{fmt(d['best_net_energy'])} J.\n\n",
                   markdown_table(["target", "net energy ≤ [J]", "transcription", "starts reaching",
                                   "expected starts (1/p)", "first reaching start", "s per start",
                                   "expected s to reach"], trows)]
        else:
            md.append(f"\n(d) plugless multi-start not run: {d.get('paper', {}).get('error')} / "
                      f"{d.get('position', {}).get('error')}\n")
    return "".join(md)


def options_md(grids: list[dict[str, Any]]) -> str:
    md = ["## 4. CasADi / IPOPT options (Schmit & Okada; ratios against the default joint row: MX, no expand)\n\n"]
    for g in grids:
        rows = []
        for r in g["rows"]:
            if not r["applicable"]:
                rows.append([r["label"], "not applicable: " + r["reason"]] + ["–"] * 7)
                continue
            ag = r["vs_best_objective"]
            gap = "best (1e-6)" if ag["agree"] else f"+{fmt(ag['relative_gap'], 2)}"
            rows.append([r["label"], r["status"], f"{r['objective']:.10g}", r["iterations"],
                         fmt(r["graph_s"] + r["build_s"]), fmt(r["solve_s"]), fmt(r["total_s"]),
                         fmt(r["total_vs_default"]), gap])
        md += [f"### {g['grid']} grid\n\n", markdown_table(
            ["configuration", "status", "objective", "iter", "build s", "solve s", "total s", "total / default",
             "objective vs best"], rows), "\n"]
    return "".join(md)


def headline(jvr: list[dict], options: list[dict], baselines: dict) -> list[dict[str, Any]]:
    """Per problem: the fastest route that reached the best objective (1e-6), with its total time."""
    out = []
    for g in options:
        ok = [r for r in g["rows"] if r["applicable"] and r.get("success") and r["vs_best_objective"]["agree"]]
        if ok:
            best = min(ok, key=lambda r: r["total_s"])
            out.append({"problem": f"schmit_okada_2013_3dof ({g['grid']})", "fastest": best["label"],
                        "total_s": best["total_s"], "objective": best["objective"]})
    for e in jvr:
        if not e.get("available") or e["name"].startswith("schmit_okada_2013_3dof"):
            continue
        forms = [(f, v) for f, v in e["formulations"].items() if v.get("available") and v.get("success")]
        if forms:
            f, v = min(forms, key=lambda fv: fv[1]["total_s"]["median"])
            out.append({"problem": e["name"], "fastest": f, "total_s": v["total_s"]["median"],
                        "objective": v["objective"]})
    return out


def headline_md(items: list[dict[str, Any]]) -> str:
    rows = [[h["problem"], h["fastest"], fmt(h["total_s"]), f"{h['objective']:.10g}"] for h in items]
    return "## Fastest configuration per problem (reaching the best objective of its study)\n\n" + markdown_table(
        ["problem", "fastest configuration", "total s", "objective"], rows)


def document(meta: dict, jvr: list, scaling: list, baselines: dict, options: list, png: str) -> str:
    m = meta["machine"]
    head = [f"# springocp benchmarks — {meta['date']} ({meta['mode']} run, {fmt(meta['wall_s'])} s wall)\n\n",
            f"Machine: {m['cpu']}, {m['cores']} cores, {m['platform']}, Python {m['python']}, CasADi {m['casadi']}, "
            f"NumPy {m['numpy']}, SciPy {m['scipy']}. Times are wall-clock on a shared machine; compare ratios "
            "within one run.\n\n"]
    parts = [headline_md(headline(jvr, options, baselines)), joint_vs_reduced_md(jvr), scaling_md(scaling, png),
             baselines_md(baselines), options_md(options)]
    return "".join(head) + "\n".join(parts)

