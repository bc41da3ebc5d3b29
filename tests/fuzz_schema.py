"""Schema fuzz (issue 22): mutated shipped problem files through ``springocp check``.

Every case is a shipped problem file with one to three mutations drawn by Hypothesis (a value replaced by a
hostile one — NaN, ±inf, 1e300, 10**40, a path string, a lone surrogate, a deep list, a wrong type —,
a key deleted, an unknown key added), written as YAML and checked through the CLI in this process.
A case passes when ``check`` exits 0, or exits 2 with one stderr line ``springocp: <key>: <message>``;
anything else (exit 3, a traceback, more lines, a case over the CPU budget) is a finding.

Run: ``python tests/fuzz_schema.py --cases 10000`` (docs/security.md); ``tests/test_schema_fuzz.py``
runs 300 cases under address-space and CPU limits in the fast half of the suite.
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import io
import json
import math
import resource
import signal
import sys
import tempfile
import time
from pathlib import Path

import yaml
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import seed as hypothesis_seed
from hypothesis import strategies as st

ROOT = Path(__file__).resolve().parents[1]
FILES = sorted((ROOT / "problems").glob("*.yaml"))
#: CPU seconds one case may take before it counts as a hang
CASE_CPU_SECONDS = 20

NASTY_TEXT = ["../../etc/passwd", "/tmp/springocp-fuzz", "nan", "inf", "1e30", "", " ", "${HOME}", "a-b",
              "null", "jac", "\u00fc", "x" * 300, "\ud800", "0x10", "~", "robots/../../../x.urdf"]


def _paths(node, prefix=()):
    """Every path into ``node`` (keys and indices), the root excluded."""
    out = []
    if isinstance(node, dict):
        for key, value in node.items():
            out.append((*prefix, key))
            out += _paths(value, (*prefix, key))
    elif isinstance(node, list):
        for i, value in enumerate(node):
            out.append((*prefix, i))
            out += _paths(value, (*prefix, i))
    return out


def _values():
    scalars = st.one_of(
        st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([0.0, -1.0, 1e300, -1e300, 5e-324]),
        st.integers(min_value=-(10**40), max_value=10**40), st.sampled_from([0, -1, 10**6, 10**9, 2**63]),
        st.booleans(), st.none(), st.text(max_size=12), st.sampled_from(NASTY_TEXT))
    return st.recursive(scalars, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                                        st.dictionaries(st.text(max_size=6), inner, max_size=3)),
                        max_leaves=12)


@st.composite
def mutated_problem(draw):
    path = draw(st.sampled_from(FILES))
    data = copy.deepcopy(_BASE[path])
    for _ in range(draw(st.integers(1, 3))):
        paths = _paths(data)
        if not paths:
            break
        where = draw(st.sampled_from(paths))
        parent = data
        for part in where[:-1]:
            parent = parent[part]
        op = draw(st.sampled_from(["replace", "replace", "replace", "delete", "add_key"]))
        if op == "replace":
            parent[where[-1]] = draw(_values())
        elif op == "delete":
            del parent[where[-1]]
        elif isinstance(parent, dict):
            parent[draw(st.text(min_size=1, max_size=8))] = draw(_values())
    return path, data


_BASE = {path: yaml.safe_load(path.read_text()) for path in FILES}


class _CaseTimeout(Exception):
    pass


def _on_cpu_limit(signum, frame):
    raise _CaseTimeout()


def check_case(path: Path, data: dict, folder: Path) -> dict:
    """Write the mutated file beside its original's folder layout and run ``springocp check`` on it."""
    from springocp.cli import main

    target = folder / "robots"
    if not target.exists():  # relative URDF paths of the shipped files resolve beside the written file
        target.symlink_to(ROOT / "problems" / "robots")
    case = folder / path.name
    try:
        case.write_text(yaml.safe_dump(data, allow_unicode=True, sort_keys=False))
    except UnicodeEncodeError:  # a lone surrogate cannot be written as UTF-8: write the escape instead
        case.write_text(yaml.safe_dump(data, allow_unicode=False, sort_keys=False))
    out, err = io.StringIO(), io.StringIO()
    start = time.process_time()
    signal.setitimer(signal.ITIMER_PROF, CASE_CPU_SECONDS)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = main(["check", str(case)])
    except _CaseTimeout:
        code = "timeout"
    finally:
        signal.setitimer(signal.ITIMER_PROF, 0)
    return {"code": code, "stderr": err.getvalue(), "cpu": time.process_time() - start}


def finding(outcome: dict) -> str:
    """Why an outcome is a finding ("" when it is not)."""
    lines = [line for line in outcome["stderr"].splitlines() if not line.startswith("warning: ")]
    if outcome["code"] == 0:
        return "" if not lines else "exit 0 with error lines"
    if outcome["code"] != 2:
        return f"exit {outcome['code']}"
    if "Traceback" in outcome["stderr"] or len(lines) != 1 or not lines[0].startswith("springocp: "):
        return "exit 2 without exactly one keyed line"
    return ""


def run(cases: int, seed: int) -> dict:
    """Run ``cases`` cases; a report with the exit counts, the slowest case and every finding."""
    report = {"cases": 0, "exit": {}, "max_cpu": 0.0, "findings": []}
    signal.signal(signal.SIGPROF, _on_cpu_limit)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)

        @hypothesis_seed(seed)
        @settings(max_examples=cases, database=None, deadline=None, phases=[Phase.generate],
                  suppress_health_check=list(HealthCheck))
        @given(mutated_problem())
        def one(case):
            path, data = case
            outcome = check_case(path, data, folder)
            report["cases"] += 1
            report["exit"][str(outcome["code"])] = report["exit"].get(str(outcome["code"]), 0) + 1
            report["max_cpu"] = max(report["max_cpu"], outcome["cpu"])
            why = finding(outcome)
            if why:  # the file as checked, to reproduce it
                report["findings"].append({"file": path.name, "why": why, "stderr": outcome["stderr"][-600:],
                                           "yaml": (folder / path.name).read_text()[:4000]})

        one()
    report["max_rss_mib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    report["max_cpu"] = round(report["max_cpu"], 3)
    return report


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=300)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--memory-gib", type=float, default=3.0, help="address-space limit of this process")
    args = parser.parse_args(argv)
    limit = int(args.memory_gib * 1024**3)
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    report = run(args.cases, args.seed)
    print(json.dumps({k: v for k, v in report.items() if k != "findings"}))
    for item in sorted(report["findings"], key=lambda f: not f["why"].startswith("exit 3"))[:20]:
        print(f"FINDING {item['file']}: {item['why']}: {item['stderr'].strip()[:300]}")
    return 1 if report["findings"] or not math.isfinite(report["max_cpu"]) else 0


if __name__ == "__main__":
    sys.exit(main())
