"""The schema fuzz of issue 22 in the suite: 300 mutated shipped problem files through ``springocp check``,
in a subprocess under a 3 GiB address-space limit and a 20 CPU-second budget per case (tests/fuzz_schema.py;
the 10,000-case run is documented in docs/security.md). Every case exits 0, or 2 with one keyed line.
"""

import json
import subprocess
import sys
from pathlib import Path

HARNESS = Path(__file__).resolve().parent / "fuzz_schema.py"


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(HARNESS), *args], capture_output=True, text=True, timeout=1800)


def test_schema_fuzz_300_cases():
    run = _run("--cases", "300", "--seed", "22")
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    report = json.loads(run.stdout.splitlines()[0])
    assert report["cases"] == 300 and set(report["exit"]) <= {"0", "2"}, report


def test_harness_finds_a_planted_defect(tmp_path):
    """The harness is not blind: with the keyed-error handler of the CLI removed (every ProblemError then
    an internal error, exit 3) the same run reports findings."""
    planted = tmp_path / "planted.py"
    planted.write_text(
        "import sys, runpy\n"
        "import springocp.cli as cli\n"
        "from springocp.problem import ProblemError\n"
        "original = cli._check\n"
        "def broken(args):\n"
        "    try:\n"
        "        return original(args)\n"
        "    except ProblemError as exc:\n"
        "        raise RuntimeError(str(exc)) from None\n"
        "cli._check = broken\n"
        f"sys.argv = [{str(HARNESS)!r}, '--cases', '20', '--seed', '22']\n"
        f"runpy.run_path({str(HARNESS)!r}, run_name='__main__')\n")
    run = subprocess.run([sys.executable, str(planted)], capture_output=True, text=True, timeout=600)
    assert run.returncode == 1 and "FINDING" in run.stdout and "exit 3" in run.stdout, run.stdout[-2000:]
