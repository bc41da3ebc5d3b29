"""Regenerate the independent references of tests/references/ (too costly to re-solve in every test run).

    python tests/references/make_references.py

``ur5_pick_and_place_best_of_20.json``: problems/ur5_pick_and_place.yaml solved from 20 seeded starts
(``multistart.starts=20``, seed 0; starts 0-3 are the file's own 4). tests/test_ur5_pick_and_place.py
checks that the file's default multi-start reaches within 1 % of this best (issue 10's done-when).
"""

from __future__ import annotations

import json
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]


def best_of_20() -> dict:
    import casadi
    import pinocchio

    import springocp

    t0 = time.perf_counter()
    problem = springocp.load_problem(REPO / "problems" / "ur5_pick_and_place.yaml",
                                     ["multistart.starts=20", "multistart.workers=2"])
    result = springocp.solve_problem(problem)
    ms = result.details["multistart"]
    return {"file": "problems/ur5_pick_and_place.yaml", "overrides": ["multistart.starts=20"],
            "best_objective": ms["best_objective"], "best_start": ms["best_start"],
            "starts_at_best": ms["starts_at_best"],
            "starts": [{k: s[k] for k in ("start", "status", "objective", "iterations", "overrides")}
                       for s in ms["starts"]],
            "wall_s": time.perf_counter() - t0, "casadi": casadi.__version__, "pinocchio": pinocchio.__version__}


if __name__ == "__main__":
    record = best_of_20()
    path = HERE / "ur5_pick_and_place_best_of_20.json"
    path.write_text(json.dumps(record, indent=1) + "\n")
    print(f"{path}: best {record['best_objective']:.9g} (start {record['best_start']}), "
          f"{record['starts_at_best']} of 20 at the best, {record['wall_s']:.0f} s")
