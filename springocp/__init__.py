"""springocp: co-design robot motions and the springs that drive them.

Every problem is one symbolic CasADi NLP (trajectory nodes, spring nodes, stiffness and motor inputs as
decision variables) with Pinocchio rigid-body dynamics, solved by IPOPT. Where the cost is quadratic in
the spring parameters the springs can be eliminated in closed form instead (the *reduced*
transcription); both must reach the same optimum.

Python API (what the CLI does)::

    import springocp
    problem = springocp.load_problem("problems/arm_3dof_waypoints.yaml", overrides=["formulation=reduced"])
    result = springocp.solve_problem(problem)
    result.write("out/")          # result.json (with provenance), arrays.npz, figures
    again = springocp.report.Result.read("out/")
"""

from __future__ import annotations

from pathlib import Path

from springocp.errors import ProblemError

__all__ = ["ProblemError", "load_problem", "solve_problem"]
__version__ = "0.1.0"


def load_problem(path: str | Path, overrides: list[str] | None = None):
    """Read, override and validate a problem file (:func:`springocp.problem.load_problem`), remembering
    the overrides as given and the SHA-256 of the file's bytes for ``result.json``'s ``provenance``.

    Raises :class:`ProblemError` on any bad input.
    """
    import hashlib

    from springocp.problem import load_problem as _load

    try:
        sha = hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError:
        sha = ""  # the loader reports the unreadable file
    problem = _load(path, overrides)
    problem._overrides = [str(o) for o in overrides or []]
    problem._source_sha256 = sha
    return problem


# Not named ``solve``: that is the subpackage ``springocp.solve``, whose import would shadow it.
def solve_problem(problem, overrides: list[str] | None = None, **kwargs):
    """Solve a loaded problem with the workflow of its ``kind``; returns a :class:`springocp.report.Result`
    whose ``provenance`` records the overrides (``overrides``, else those :func:`load_problem` saw), the
    resolved problem, the source file's hash and the versions. ``kwargs`` go to the workflow's ``run``.
    """
    from springocp.report.provenance import problem_provenance
    from springocp.workflows import run_problem

    record = problem_provenance(problem, overrides)  # before solving: the problem as it was posed
    result = run_problem(problem, **kwargs)
    result.provenance = {**record, **(result.provenance or {})}
    return result
