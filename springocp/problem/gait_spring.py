"""``kind: gait_spring`` — the analytic optimal parallel spring for a joint of a gait cycle.

(van der Spaa et al. 2019, section III.) Fields are documented in docs/vanderspaa_2019.md.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, field_validator

from springocp.problem.common import MultiStartSpec, NonNegativeFloat, PositiveFloat, ProblemBase, Strict
from springocp.problem.errors import ProblemError


class GaitData(Strict):
    """``data:`` — the gait table (Winter's normal cadence by default, shipped with the package)."""

    file: str | None = None  # CSV in the layout of springocp/data/winter_normal_gait.csv
    joint: Literal["ankle", "knee", "hip"] = "ankle"
    repair_outlier: bool = False  # replace the ankle moment at 94 % by the mean of its neighbours
    closing_row: Literal["drop", "average"] = "drop"  # the 100 % row does not close the cycle exactly


class GaitProcessing(Strict):
    """``processing:`` — how the 2 % samples become a cycle and phases."""

    time_interpolation: Literal["spline", "fourier"] = "spline"  # periodic cubic spline or truncated series
    harmonics: Annotated[int, Field(gt=0, le=200)] = 8  # fourier only
    samples: int = Field(default=200000, ge=500, le=2_000_000)  # time samples of the interpolated cycle
    eps: PositiveFloat = 0.01  # velocity floor [rad/s]
    phase_interpolation: Literal["time", "angle"] = "time"


class GaitSprings(Strict):
    """``springs:`` — the parameterized springs compared with the analytic one (Fig. 4)."""

    polynomial_orders: list[Annotated[int, Field(gt=0, le=40)]] = Field(max_length=40,
                                                                        default_factory=lambda: list(range(1, 21)))
    piecewise_breakpoints: list[float] | None = None  # [a, b] in rad; None: searched on a grid
    piecewise_search: Annotated[int, Field(gt=0, le=1000)] = 24
    smoothing_window: NonNegativeFloat = 0.02  # moving-average width [rad] of the smoothed characteristic
    characteristic_points: Annotated[int, Field(gt=0, le=100_000)] = 2000
    check_bins: list[Annotated[int, Field(gt=0, le=100_000)]] = Field(max_length=20,
                                                                      default_factory=lambda: [50, 200, 1000])

    @field_validator("piecewise_breakpoints")
    @classmethod
    def _two_increasing(cls, bp):
        if bp is not None and (len(bp) != 2 or not bp[0] < bp[1]):
            raise ValueError("must be two increasing angles [a, b] in rad")
        return bp


class GaitSpringProblem(ProblemBase):
    """A gait joint, its analytic optimal spring (eq. 5) and parameterized springs beside it."""

    kind: Literal["gait_spring"] = "gait_spring"
    #: accepted for uniformity; the spring is a closed form (convex), so one start is solved
    multistart: MultiStartSpec = Field(default_factory=MultiStartSpec)
    data: GaitData = Field(default_factory=GaitData)
    processing: GaitProcessing = Field(default_factory=GaitProcessing)
    springs: GaitSprings = Field(default_factory=GaitSprings)

    def expand(self) -> dict:
        """This preset as a ``kind: system`` problem: no robot (the motion and the joint moment are the
        gait data), one torque-driven joint carrying the spring, transcription ``prescribed``."""
        dump = self.model_dump(mode="json")
        return {
            "kind": "system", "name": self.name, "description": self.description, "preset": self.kind,
            "solver": dump["solver"],
            "actuation": [{"joint": self.data.joint, "actuator": {"model": "torque_source"}}],
            "phases": [{"name": "gait_cycle"}],
            "cost": [{"term": "effort"}],
            "transcription": {"method": "prescribed", "prescribed": {k: dump[k] for k in ("data", "processing",
                                                                                          "springs")}},
        }

    def check_references(self) -> None:
        if self.data.file is not None and not self.resolve_path(self.data.file).exists():
            raise ProblemError("data.file", f"file not found: {self.data.file}")
