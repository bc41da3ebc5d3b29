"""Run the springocp benchmark suite: ``python benchmarks/run.py [--quick] [--out benchmarks/results]``.

Writes ``<out>/<date>.json`` (every measurement), ``<out>/<date>.md`` (the tables, also printed) and
``<out>/<date>_scaling.png``. Full run < 30 min on 2 cores, ``--quick`` < 2 min. Nothing here fails
on a timing; a problem whose code is missing or broken is reported in the tables.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from benchmarks import baselines, casadi_options, joint_vs_reduced, parity, report, scaling  # noqa: E402
from benchmarks import sweep as sweep_bench  # noqa: E402
from benchmarks.common import machine  # noqa: E402
from benchmarks.registry import registry  # noqa: E402
from springocp.report.result import write_json_atomic  # noqa: E402

#: repeats of each formulation, random starts, scaling budget [s], per-measurement cap [s]
MODES = {"full": {"repeats": 3, "seeds": 20, "scaling_budget": 480.0, "timeout": 600.0},
         "quick": {"repeats": 1, "seeds": 2, "scaling_budget": 60.0, "timeout": 120.0},
         "tiny": {"repeats": 1, "seeds": 0, "scaling_budget": 30.0, "timeout": 60.0}}


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="coarse problems, one repeat, < 2 min")
    parser.add_argument("--tiny", action="store_true", help=argparse.SUPPRESS)  # smoke test of every benchmark
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results")
    parser.add_argument("--only", default="", help="comma list of: jvr,scaling,baselines,options,sweep,parity "
                        "(default all)")
    parser.add_argument("--render", type=Path, default=None, help="re-write the markdown of a saved <date>.json")
    args = parser.parse_args(argv)
    if args.render is not None:
        return render(args.render)
    mode = "tiny" if args.tiny else ("quick" if args.quick else "full")
    cfg = MODES[mode]
    only = set(filter(None, args.only.split(","))) or {"jvr", "scaling", "baselines", "options", "sweep", "parity"}
    date = dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%d")
    stem = date if mode == "full" else f"{date}-{mode}"
    args.out.mkdir(parents=True, exist_ok=True)
    png = args.out / f"{stem}_scaling.png"
    t0 = time.perf_counter()
    print(f"springocp benchmarks, {mode} run -> {args.out}/{stem}.*", flush=True)
    jvr = joint_vs_reduced.run(registry(mode), cfg["repeats"], cfg["seeds"], cfg["timeout"]) if "jvr" in only else []
    sc = scaling.run(mode, cfg["scaling_budget"]) if "scaling" in only else []
    if sc:
        scaling.plot(sc, png)
    bl = baselines.run(mode, cfg["timeout"], jvr) if "baselines" in only else {}
    op = casadi_options.run(mode) if "options" in only else []
    sw = sweep_bench.run(mode) if "sweep" in only else {}
    pa = parity.run_mode(mode) if "parity" in only else []
    wall = time.perf_counter() - t0
    meta = {"date": date, "utc": dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"), "mode": mode,
            "wall_s": wall, "machine": machine(), "argv": sys.argv[1:] if argv is None else argv}
    payload = {"meta": meta, "headline": report.headline(jvr, op, bl), "joint_vs_reduced": jvr, "scaling": sc,
               "baselines": bl, "casadi_options": op, "sweep": sw, "parity": pa}
    write_json_atomic(args.out / f"{stem}.json", payload)  # NaN/inf as null, NumPy values as Python
    md = _markdown(payload, png.name)
    (args.out / f"{stem}.md").write_text(md)
    print(md)
    return payload


def _markdown(payload: dict[str, Any], png: str) -> str:
    try:
        md = report.document(payload["meta"], payload["joint_vs_reduced"], payload["scaling"], payload["baselines"],
                             payload["casadi_options"], png)
        md += ("\n" + sweep_bench.markdown(payload["sweep"])) if payload.get("sweep") else ""
        return md + ("\n" + parity.markdown(payload["parity"]) if payload.get("parity") else "")
    except Exception:  # noqa: BLE001 - the JSON is written; the tables can be re-rendered with --render
        import traceback

        return f"# report rendering failed\n\n```\n{traceback.format_exc()}```\n"


def _nan(obj: Any) -> Any:
    """Inverse of the JSON cleaning for rendering: null back to NaN."""
    if isinstance(obj, dict):
        return {k: _nan(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_nan(v) for v in obj]
    return math.nan if obj is None else obj


def render(path: Path) -> dict[str, Any]:
    """Re-render ``<stem>.md`` and the scaling PNG from a saved ``<stem>.json`` (after a change to the report
    only; no measurement is repeated)."""
    payload = _nan(json.loads(path.read_text()))
    png = path.with_name(f"{path.stem}_scaling.png")
    if payload["scaling"]:
        scaling.plot(payload["scaling"], png)  # the same measurements, re-drawn
    md = _markdown(payload, png.name)
    path.with_suffix(".md").write_text(md)
    print(md)
    return payload


if __name__ == "__main__":
    main()
