"""springocp: co-design robot motions and the springs that drive them.

Every problem is one symbolic CasADi NLP (trajectory nodes, spring nodes, stiffness and motor inputs as
decision variables) with Pinocchio rigid-body dynamics, solved by IPOPT. Where the cost is quadratic in
the spring parameters the springs can be eliminated in closed form instead (the *reduced*
transcription); both must reach the same optimum.

Python API (what the CLI does)::

    import springocp
    problem = springocp.load_problem("problems/arm_3dof_waypoints.yaml", overrides=["formulation=reduced"])
    result = springocp.solve_problem(problem)
    result.write("out/")          # result.json, arrays.npz, figures
"""

from springocp.problem import ProblemError, load_problem

__all__ = ["ProblemError", "load_problem", "solve_problem"]
__version__ = "0.1.0"


# Not named ``solve``: that is the subpackage ``springocp.solve``, whose import would shadow it.
def solve_problem(problem, **kwargs):
    """Solve a loaded problem with the workflow of its ``kind``; returns a :class:`springocp.report.Result`."""
    from springocp.workflows import run_problem

    return run_problem(problem, **kwargs)
