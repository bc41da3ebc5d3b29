"""One workflow per problem kind: problem object -> model -> transcription -> solve -> Result.

A workflow module exposes ``run(problem) -> springocp.report.Result``. This is the only layer that
sees both the problem schema and the numerical layers; the CLI and the Python API call it.
"""

from __future__ import annotations

import importlib

#: problem kind -> workflow module
WORKFLOWS: dict[str, str] = {
    "system": "springocp.workflows.system",
    "multibody_trajectory": "springocp.workflows.multibody_trajectory",
    "elastic_joint": "springocp.workflows.elastic_joint",
    "gait_spring": "springocp.workflows.gait_spring",
    "spindle_cycle": "springocp.workflows.spindle_cycle",
}


def run_problem(problem, **kwargs):
    """Solve a validated problem with the workflow of its kind."""
    module = importlib.import_module(WORKFLOWS[problem.kind])
    return module.run(problem, **kwargs)


def check_problem(problem) -> None:
    """Model-level checks without solving (joint and frame names against the robot), where a workflow has
    them; raises :class:`springocp.problem.ProblemError`."""
    module = importlib.import_module(WORKFLOWS[problem.kind])
    check = getattr(module, "check", None)
    if check is not None:
        check(problem)
