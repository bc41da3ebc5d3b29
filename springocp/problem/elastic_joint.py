"""Schema of ``kind: elastic_joint``: maximum link velocity of an elastic or variable-stiffness joint.

Haddadin et al. 2011: a link of inertia M driven through an elastic element by a motor, objective
max q̇(t_f) (eq. 4) from rest. Angles in rad, velocities in rad/s, torques in N m, inertias in kg m².

```yaml
kind: elastic_joint
link: {inertia: 1.0}
motor: {model: velocity_source | pt1 | pt2, velocity_max: 1.0, inertia, kp, kd, torque_feedback,
        torque_max}
joint: {model: linear | variable_linear | qa, stiffness, stiffness_min, stiffness_max, deflection_max,
        amplitude, rate, sigma, sigma_min, sigma_max}
horizon: {final_time: 0.63} | {half_periods: 2} | {final_time_min: 0.1, final_time_max: 1.0}
formulation: collocation | switching_times
collocation: {method: hermite_simpson | radau, intervals: 400, degree: 3}
switching: {motor: [max, min, max] | {arcs: 3, first: max}, stiffness: [max, ...] | preset | eq47,
            durations: [...], steps_per_arc: 40}
```
"""

from __future__ import annotations

import math
from typing import Annotated, Literal, Union

from pydantic import Discriminator, Field, Tag, model_validator

from springocp.problem.common import NonNegativeFloat, PositiveFloat, PositiveInt, ProblemBase, Strict
from springocp.problem.errors import ProblemError

Level = Literal["max", "min"]


class LinkSpec(Strict):
    """``link:`` the rigid link on the revolute joint (a Pinocchio body)."""

    inertia: PositiveFloat


class MotorSpec(Strict):
    """``motor:`` the motor model (Table 2) and the command bounds θ̇_d ∈ [velocity_min, velocity_max].

    ``velocity_source``: θ̇ = u (case A, F, G). ``pt1``: B θ̈ = K_P(u − θ̇) (case B). ``pt2``: PD position
    control B θ̈ = K_D(u − θ̇) + K_P(θ_d − θ) [− τ_J with ``torque_feedback``] (cases C, D, E, H), the
    PD torque clipped to ±``torque_max`` (eq. 38).
    """

    model: Literal["velocity_source", "pt1", "pt2"]
    velocity_max: PositiveFloat
    velocity_min: float | None = None  # default −velocity_max
    inertia: PositiveFloat | None = None
    kp: PositiveFloat | None = None
    kd: NonNegativeFloat | None = None
    torque_feedback: bool = False
    torque_max: PositiveFloat | None = None

    @model_validator(mode="after")
    def _needs(self):
        required = {"velocity_source": (), "pt1": ("inertia", "kp"), "pt2": ("inertia", "kp", "kd")}
        for key in required[self.model]:
            if getattr(self, key) is None:
                raise ValueError(f"{key} is required for motor model {self.model}")
        if self.model != "pt2" and (self.torque_feedback or self.torque_max is not None):
            raise ValueError("torque_feedback and torque_max apply to motor model pt2 only")
        if self.velocity_min is not None and self.velocity_min >= self.velocity_max:
            raise ValueError("velocity_min must be below velocity_max")
        return self


class JointSpec(Strict):
    """``joint:`` the elastic element.

    ``linear``: τ_J = K_J φ (``stiffness``). ``variable_linear``: K_J(t) ∈ [stiffness_min,
    stiffness_max] a control (eq. 22). ``qa``: τ_J = amplitude (e^{rate(φ−σ)} − e^{rate(−φ−σ)}) (eq. 36)
    with σ fixed (``sigma``) or a control in [sigma_min, sigma_max] and |φ| ≤ σ (eq. 44).
    ``deflection_max``: |φ| ≤ φ_max (eq. 14); for ``qa`` the limit is σ itself.
    """

    model: Literal["linear", "variable_linear", "qa"]
    stiffness: PositiveFloat | None = None
    stiffness_min: PositiveFloat | None = None
    stiffness_max: PositiveFloat | None = None
    deflection_max: PositiveFloat | None = None
    amplitude: PositiveFloat = 40.0
    rate: PositiveFloat = 15.0
    sigma: PositiveFloat | None = None
    sigma_min: PositiveFloat = math.radians(3.0)
    sigma_max: PositiveFloat = math.radians(15.0)

    @model_validator(mode="after")
    def _needs(self):
        if self.model == "linear" and self.stiffness is None:
            raise ValueError("stiffness is required for joint model linear")
        if self.model == "variable_linear":
            if self.stiffness_min is None or self.stiffness_max is None:
                raise ValueError("stiffness_min and stiffness_max are required for joint model variable_linear")
            if self.stiffness_min >= self.stiffness_max:
                raise ValueError("stiffness_min must be below stiffness_max")
        if self.model == "qa":
            if self.sigma_min >= self.sigma_max:
                raise ValueError("sigma_min must be below sigma_max")
            if self.deflection_max is not None:
                raise ValueError("deflection_max does not apply to joint model qa (the limit is sigma, eq. 44)")
        return self

    @property
    def stiffness_is_control(self) -> bool:
        return self.model == "variable_linear" or (self.model == "qa" and self.sigma is None)


class HorizonSpec(Strict):
    """``horizon:`` fixed ``final_time``, ``half_periods`` k (t_f = kπ/ω, linear joints), or free t_f."""

    final_time: PositiveFloat | None = None
    half_periods: PositiveInt | None = None
    final_time_min: PositiveFloat | None = None
    final_time_max: PositiveFloat | None = None

    @model_validator(mode="after")
    def _one_kind(self):
        fixed = [self.final_time is not None, self.half_periods is not None]
        free = self.final_time_min is not None or self.final_time_max is not None
        if sum(fixed) + free != 1:
            raise ValueError("give exactly one of final_time, half_periods, or final_time_min/final_time_max")
        if free:
            if self.final_time_min is None or self.final_time_max is None:
                raise ValueError("a free final time needs both final_time_min and final_time_max")
            if self.final_time_min >= self.final_time_max:
                raise ValueError("final_time_min must be below final_time_max")
        return self

    @property
    def free(self) -> bool:
        return self.final_time_min is not None


class CollocationSpec(Strict):
    """``collocation:`` direct collocation settings (piecewise-constant controls)."""

    method: Literal["hermite_simpson", "radau"] = "hermite_simpson"
    intervals: Annotated[int, Field(ge=4, le=20000)] = 400
    degree: Annotated[int, Field(ge=1, le=9)] = 3
    # zero: controls at mid-range; resonant: the rectangle of eq. 10 at the small-deflection ω;
    # switching_times: the solution of the file's ``switching:`` block (solved first)
    initial_guess: Literal["zero", "resonant", "switching_times"] = "zero"


class AlternatingArcs(Strict):
    """``switching.motor: {arcs: n, first: max}``: n arcs alternating between the bounds."""

    arcs: PositiveInt
    first: Level = "max"

    def levels(self) -> list[str]:
        other = {"max": "min", "min": "max"}
        return [self.first if i % 2 == 0 else other[self.first] for i in range(self.arcs)]


class SwitchingSpec(Strict):
    """``switching:`` the reduced transcription (bang-bang control by its switching times).

    ``motor``: the command level on each arc. ``stiffness`` (when the stiffness is a control): the
    control's level on each arc (``max``/``min`` of K_J or σ), or ``eq47`` for the state feedback
    σ = clip(|φ|, σ_min, σ_max) of eq. 47 (put it on an arc that starts at the deflection maximum t_b).
    ``durations``: initial arc durations (default: equal split of t_f, or of the mid free t_f).
    """

    # a list of levels or {arcs, first}; tagged so an error names the form that was written (tags
    # contain '-' so the loader leaves them out of the key path)
    motor: Annotated[Union[Annotated[list[Level], Tag("level-list")],  # noqa: UP007
                           Annotated[AlternatingArcs, Tag("alternating-arcs")]],
                     Discriminator(lambda v: "alternating-arcs" if isinstance(v, (dict, AlternatingArcs))
                                   else "level-list")]
    stiffness: list[Literal["max", "min", "eq47"]] | None = None
    durations: list[NonNegativeFloat] | None = None
    steps_per_arc: Annotated[int, Field(ge=1, le=5000)] = 40

    def motor_levels(self) -> list[str]:
        return self.motor.levels() if isinstance(self.motor, AlternatingArcs) else list(self.motor)

    @model_validator(mode="after")
    def _lengths(self):
        n = len(self.motor_levels())
        if n == 0:
            raise ValueError("motor needs at least one arc")
        if isinstance(self.stiffness, list) and len(self.stiffness) != n:
            raise ValueError(f"stiffness needs one level per arc ({n})")
        if self.durations is not None and len(self.durations) != n:
            raise ValueError(f"durations needs one value per arc ({n})")
        return self


class ElasticJointProblem(ProblemBase):
    """A ``kind: elastic_joint`` problem file (Haddadin et al. 2011, cases A–H of Table 1)."""

    kind: Literal["elastic_joint"]
    link: LinkSpec
    motor: MotorSpec
    joint: JointSpec
    horizon: HorizonSpec
    formulation: Literal["collocation", "switching_times"] = "collocation"
    collocation: CollocationSpec = Field(default_factory=CollocationSpec)
    switching: SwitchingSpec | None = None

    def check_references(self) -> None:
        """Cross-field checks: half periods need a linear spring; switching needs its block."""
        if self.horizon.half_periods is not None and self.joint.model != "linear":
            raise ProblemError("horizon.half_periods", "needs joint model linear (t_f = kπ/ω)")
        uses_switching = self.formulation == "switching_times" or self.collocation.initial_guess == "switching_times"
        if uses_switching and self.switching is None:
            key = "switching" if self.formulation == "switching_times" else "collocation.initial_guess"
            raise ProblemError(key, "needs a switching: block")
        if uses_switching:
            # only a block that is used must match the joint: a file's switching: block stays valid when
            # --set fixes the preset for a collocation run
            stiffness = self.switching.stiffness
            if self.joint.stiffness_is_control and stiffness is None:
                raise ProblemError("switching.stiffness", "required when the stiffness is a control")
            if not self.joint.stiffness_is_control and stiffness is not None:
                raise ProblemError("switching.stiffness", "the stiffness is not a control in this problem")
            if "eq47" in (stiffness or []) and self.joint.model != "qa":
                raise ProblemError("switching.stiffness", "eq47 applies to joint model qa")
