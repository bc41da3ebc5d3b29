"""``kind: spindle_cycle`` — a spindle-driven slider's pick-and-place cycle with a parallel spring.

(van der Spaa et al. 2019, section IV: the plugless arm.) Fields are documented in
docs/vanderspaa_2019.md. Options of the issue: (a) the model as printed (default), (b) the paper's
own parameterization (``transcription: paper``), (c) physical limits (``limits.enabled: true``).
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, field_validator

from springocp.problem.common import NonNegativeFloat, PositiveFloat, PositiveInt, ProblemBase, Strict


class DriveSpec(Strict):
    """``drive:`` — Table I (SI units: kg, rad/m, kg m², A, N m/A, Ω, W)."""

    m_package: PositiveFloat = 1.0
    m_gripper: NonNegativeFloat = 0.20
    m_slider: NonNegativeFloat = 0.65
    ratio: PositiveFloat = 157.0
    j_spindle: NonNegativeFloat = 519e-6
    j_motor: NonNegativeFloat = 306e-6
    eta_forward: float = Field(0.89, gt=0, le=1)
    eta_backward: float = Field(0.87, gt=0, le=1)
    mu_coulomb: NonNegativeFloat = 0.2
    mu_viscous: NonNegativeFloat = 0.05
    friction_side: Literal["slider", "motor"] = "slider"
    no_load_current: NonNegativeFloat = 0.538
    torque_constant: PositiveFloat = 71.1e-3
    resistance: PositiveFloat = 0.343
    overhead_power: NonNegativeFloat = 4.0
    g: PositiveFloat = 9.81


class TaskSpec(Strict):
    """``task:`` — carry the package from ``top`` down to ``bottom``, return empty; rest at both ends."""

    bottom: float = 0.0
    top: float = 1.0


class LimitsSpec(Strict):
    """``limits:`` — option (c); ignored unless ``enabled``. ``null`` leaves one limit out."""

    enabled: bool = False
    voltage: PositiveFloat | None = 24.0
    speed: PositiveFloat | None = 1.5
    spring_force: PositiveFloat | None = 100.0
    acceleration: PositiveFloat | None = 10.0


class GridSpec(Strict):
    """``grid:`` — the position grid shared by both phases (``transcription: position``)."""

    intervals: int = Field(50, ge=4)
    min_speed: PositiveFloat = 1e-4
    continuation: list[PositiveFloat] = Field(default_factory=lambda: [1.0, 0.1, 0.01, 1e-3, 1e-4])

    @field_validator("continuation")
    @classmethod
    def _decreasing(cls, values):
        if not values or any(b >= a for a, b in zip(values, values[1:])):
            raise ValueError("must be a non-empty, strictly decreasing list of smoothing widths [N]")
        return values


class PaperSpec(Strict):
    """``paper:`` — option (b): ÿ/ẏ piecewise linear, RK4 at ``step``, speed clipped at ``eps``."""

    segments: PositiveInt = 16
    step: PositiveFloat = 1e-3
    eps: PositiveFloat = 1e-3


class MultiStartSpec(Strict):
    """``multistart:`` — seeded random initial guesses on a local process pool (≤ 2 workers)."""

    starts: PositiveInt = 4
    seed: int = 0
    workers: int = Field(2, ge=1, le=2)


class CheckSpec(Strict):
    """``check:`` — the independent RK4 re-evaluation on the exact model."""

    rk4_step: PositiveFloat = 1e-3
    motor_off_tolerance: PositiveFloat = 1e-6  # |F_m| [N] below which σ(T_m) = 0 (exact model)
    # In the RK4 check the viscous force varies inside an interval where the transcription uses its
    # mean, so a coasting interval shows |F_m| ~ μ_v Δẏ there: a wider motor-off band.
    rk4_motor_off_tolerance: PositiveFloat = 0.1


class SpindleCycleProblem(ProblemBase):
    """The plugless arm: one NLP over the down and up phases, position the independent variable."""

    kind: Literal["spindle_cycle"] = "spindle_cycle"
    drive: DriveSpec = Field(default_factory=DriveSpec)
    task: TaskSpec = Field(default_factory=TaskSpec)
    spring: Literal["optimal", "linear", "none"] = "optimal"
    formulation: Literal["joint", "reduced"] = "joint"
    transcription: Literal["position", "paper"] = "position"
    candidates: Literal["all", "paper"] = "all"
    grid: GridSpec = Field(default_factory=GridSpec)
    paper: PaperSpec = Field(default_factory=PaperSpec)
    limits: LimitsSpec = Field(default_factory=LimitsSpec)
    multistart: MultiStartSpec = Field(default_factory=MultiStartSpec)
    check: CheckSpec = Field(default_factory=CheckSpec)

    def check_references(self) -> None:
        from springocp.problem.errors import ProblemError

        if not self.task.top > self.task.bottom:
            raise ProblemError("task.top", "must be above task.bottom")
