"""Schema pieces shared by every problem kind: strict base model, solver options, numeric types."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, PrivateAttr

# IPOPT linear solvers that load from the PyPI casadi wheel. The HSL ones are not shipped: ma27/ma57
# return Invalid_Option and ma97 crashes the process, so they are rejected here rather than passed on.
LINEAR_SOLVERS = ("mumps", "spral")

PositiveFloat = Annotated[float, Field(gt=0)]
NonNegativeFloat = Annotated[float, Field(ge=0)]
PositiveInt = Annotated[int, Field(gt=0)]


class Strict(BaseModel):
    """Base for every schema node: unknown keys are errors, no silent coercion of strings to numbers."""

    model_config = ConfigDict(extra="forbid", strict=False, frozen=False, populate_by_name=True)


class SolverOptions(Strict):
    """``solver:`` — which NLP solver and its options.

    ``options`` are passed to the plugin unchanged (IPOPT option names, e.g. ``mu_strategy``).
    """

    name: Literal["ipopt"] = "ipopt"
    max_iter: PositiveInt = 3000
    tol: PositiveFloat = 1e-8
    linear_solver: Literal[LINEAR_SOLVERS] = "mumps"  # type: ignore[valid-type]
    print_level: Annotated[int, Field(ge=0, le=12)] = 0
    hessian: Literal["exact", "limited-memory"] = "exact"
    expand: bool = True
    #: expression graph of the NLP: ``SX`` (scalar, fastest to evaluate, slower to build) or ``MX``
    #: (matrix graph of function calls, fast to build; ``expand: true`` turns it into SX inside IPOPT)
    graph: Literal["SX", "MX"] = "SX"
    #: ``structured`` gives IPOPT the gradient, Jacobian and Lagrangian Hessian assembled stage by stage
    #: (:mod:`springocp.solve.structured`; the same NLP) where the transcription's stage-wise builder covers
    #: the problem, else the whole-graph AD; ``graph``: always the whole-graph AD; null (default): the
    #: transcription's default, measured (docs/performance.md) — structured for Hermite time
    #: (``multibody_trajectory``, ``system`` with ``hermite_time``: same optimum and iterations, 4-15x
    #: faster), graph for the plugless position transcription (same optimum, 2.4-2.7x faster, but not in the
    #: same iterations). Collocation has its own key, ``collocation.derivatives``.
    derivatives: Literal["structured", "graph"] | None = None
    options: dict[str, Any] = Field(default_factory=dict)


class MultiStartSpec(Strict):
    """``multistart:`` (every kind but ``spindle_cycle``, which has its own): the problem from ``starts``
    seeded initial guesses on a local process pool, the best kept (what each start varies, per kind:
    :mod:`springocp.workflows.multistart`). Start 0 is the problem as written; start k draws from
    ``numpy.random.default_rng([seed, k])``. ``workers``: processes (default min(starts, cores))."""

    starts: PositiveInt = 1
    seed: Annotated[int, Field(ge=0)] = 0
    workers: PositiveInt | None = None
    #: solve start ``only`` alone (its initial guess, no pool): re-runs one start of a multi-start, and
    #: is what a sweep's ``starts`` set
    only: Annotated[int, Field(ge=0)] | None = None


class ProblemBase(Strict):
    """Fields every problem file has, whatever its ``kind``."""

    kind: str
    name: str = ""
    description: str = ""
    solver: SolverOptions = Field(default_factory=SolverOptions)

    # Set by the loader: the file it came from and the folder relative paths resolve against.
    _source: str = PrivateAttr(default="")
    _base_dir: Any = PrivateAttr(default=None)
    # Set by ``springocp.load_problem`` (the API and the CLI): the ``--set`` overrides as given and the
    # SHA-256 of the file's bytes as read, recorded in ``result.json`` under ``provenance``.
    _overrides: list[str] = PrivateAttr(default_factory=list)
    _source_sha256: str = PrivateAttr(default="")

    @property
    def source(self) -> str:
        """The file the problem was read from ("" for a mapping validated directly)."""
        return self._source

    @property
    def overrides(self) -> list[str]:
        """The ``--set key.path=value`` overrides applied when loading, in order, as given."""
        return list(self._overrides)

    def resolve_path(self, relative: str):
        """A path from the file, resolved beside the file."""
        from pathlib import Path

        path = Path(relative)
        return path if path.is_absolute() or self._base_dir is None else Path(self._base_dir) / path
