"""`make mutation`: mutmut 3 on the core numerical modules, in a scratch folder (out/mutation/).

    python tests/mutation/run.py [--only springocp/model/springs.py ...] [--max-children N] [--fresh]
                                 [--retest-survivors]

Copies springocp/, tests/, problems/, pyproject.toml and tests/mutation/setup.cfg into out/mutation/,
runs ``mutmut run`` there (results are kept: a second run only re-tests what changed; ``--fresh``
starts over) and prints the kill rate per module and the surviving mutants. Exit status 0 whatever
the score: the record of what survives and why is docs/testing.md.
"""

from __future__ import annotations

import argparse
import configparser
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
WORK = ROOT / "out" / "mutation"
CONFIG = Path(__file__).resolve().with_name("setup.cfg")
COPIED = ("springocp", "tests", "problems")


def _copy_tree(src: Path, dst: Path) -> None:
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", ".hypothesis", "mutation")
    shutil.copytree(src, dst, ignore=ignore, dirs_exist_ok=True, copy_function=shutil.copy2)


def prepare(only: list[str], fresh: bool) -> None:
    if fresh and WORK.exists():
        shutil.rmtree(WORK)
    WORK.mkdir(parents=True, exist_ok=True)
    for name in COPIED:
        target = WORK / name
        if target.exists():
            shutil.rmtree(target)
        _copy_tree(ROOT / name, target)
    # pyproject.toml without a [tool.mutmut] table, so mutmut reads setup.cfg
    shutil.copy2(ROOT / "pyproject.toml", WORK / "pyproject.toml")
    cfg = configparser.ConfigParser()
    cfg.read(CONFIG)
    if only:
        cfg["mutmut"]["only_mutate"] = "\n" + "\n".join(only)
    with open(WORK / "setup.cfg", "w") as fh:
        cfg.write(fh)
    # mutmut keeps a module copied unmutated by an earlier run with another selection ("unmodified"), and
    # its record of which tests call which function: on a new selection, drop both for the new modules
    selection = sorted(cfg["mutmut"]["only_mutate"].split())
    record = WORK / "selection.json"
    previous = json.loads(record.read_text()) if record.exists() else []
    if selection != previous:
        (WORK / "mutants" / "mutmut-stats.json").unlink(missing_ok=True)
        for name in set(selection) - set(previous):
            for path in (WORK / "mutants" / name, WORK / "mutants" / (name + ".meta")):
                path.unlink(missing_ok=True)
    record.write_text(json.dumps(selection))


def mutmut(*args: str) -> int:
    exe = Path(sys.executable).with_name("mutmut")
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1", SPRINGOCP_HYPOTHESIS="mutation")
    return subprocess.call([str(exe), *args], cwd=WORK, env=env)


def summary(previous: dict | None = None) -> dict:
    """Counts per module from mutmut's .meta files, by mutmut's own status of each exit code.

    With ``previous`` (the summary of the run before a ``--retest-survivors`` run), a mutant mutmut did
    not check this time keeps its earlier result: killed unless the earlier summary listed it.
    """
    from mutmut.stats import status_by_exit_code

    earlier_modules = set((previous or {}).get("modules", {}))
    earlier_survivors = {n.split()[0] for n in (previous or {}).get("survivors", [])}

    group = {"killed": "killed", "caught by type check": "killed", "timeout": "timeout",
             "survived": "survived", "no tests": "no_tests"}
    out: dict[str, dict[str, int]] = {}
    survivors: list[str] = []
    for meta in sorted((WORK / "mutants").rglob("*.py.meta")):
        data = json.loads(meta.read_text())
        module = str(meta.relative_to(WORK / "mutants"))[: -len(".meta")]
        counts = out.setdefault(module, {"killed": 0, "survived": 0, "timeout": 0, "no_tests": 0, "other": 0})
        for name, code in data.get("exit_code_by_key", {}).items():
            status = status_by_exit_code[code]
            if status == "not checked" and module in earlier_modules and name not in earlier_survivors:
                status = "killed"  # killed in the earlier run, not re-tested now
            counts[group.get(status, "other")] += 1
            if status != "killed" and status != "timeout":
                survivors.append(name if status == "survived" else f"{name}  ({status})")
    return {"modules": out, "survivors": survivors}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="*", default=[], help="source files to mutate (default: setup.cfg's)")
    parser.add_argument("--max-children", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--fresh", action="store_true", help="discard earlier results")
    parser.add_argument("--retest-survivors", action="store_true",
                        help="re-test the survivors of the last run (after adding tests) instead of new mutants")
    args = parser.parse_args(argv)
    names = []
    previous = None
    if args.retest_survivors and (WORK / "summary.json").exists():
        previous = json.loads((WORK / "summary.json").read_text())
        # only the survivors of the modules mutated now (summary.json also lists other modules' earlier runs)
        cfg = configparser.ConfigParser()
        cfg.read(CONFIG)
        selected = args.only or cfg["mutmut"]["only_mutate"].split()
        prefixes = tuple(m[: -len(".py")].replace("/", ".") + "." for m in selected)
        names = [n.split()[0] for n in previous["survivors"] if n.startswith(prefixes)]
    prepare(args.only, args.fresh)
    code = mutmut("run", "--max-children", str(args.max_children), *names)
    result = summary(previous)
    total = {"killed": 0, "survived": 0, "timeout": 0, "no_tests": 0, "other": 0}
    print("\nmodule                                          killed survived timeout no-tests other  kill rate")
    for module, c in result["modules"].items():
        for k in total:
            total[k] += c[k]
        n = sum(c.values())
        rate = (c["killed"] + c["timeout"]) / n if n else float("nan")
        print(f"{module:48s}{c['killed']:6d}{c['survived']:9d}{c['timeout']:8d}{c['no_tests']:9d}{c['other']:6d}"
              f"  {rate:8.1%}")
    n = sum(total.values())
    if n:
        print(f"{'total':48s}{total['killed']:6d}{total['survived']:9d}{total['timeout']:8d}{total['no_tests']:9d}"
              f"{total['other']:6d}  {(total['killed'] + total['timeout']) / n:8.1%}")
    if result["survivors"]:
        print("\nsurvivors (inspect with: cd out/mutation && mutmut show NAME):")
        for name in result["survivors"]:
            print("  " + name)
    (WORK / "summary.json").write_text(json.dumps(result, indent=1))
    return 0 if code == 0 else code


if __name__ == "__main__":
    sys.exit(main())
