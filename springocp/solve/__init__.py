"""Solver-generic core: build an NLP by named blocks, solve it with a CasADi plugin (IPOPT by default)."""

from springocp.solve.nlp import NlpBuilder, NlpProblem, NlpSolution, SolverFailure, solve_nlp

__all__ = ["NlpBuilder", "NlpProblem", "NlpSolution", "SolverFailure", "solve_nlp"]
