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

from typing import Literal

from pydantic import Field

from springocp.problem.common import MultiStartSpec, PositiveFloat, ProblemBase, Strict
from springocp.problem.errors import ProblemError
from springocp.problem.system import ActuatorSpec, CollocationSpec, DurationSpec, SeriesSpec, SwitchingSpec

Level = Literal["max", "min"]


class LinkSpec(Strict):
    """``link:`` the rigid link on the revolute joint (a Pinocchio body)."""

    inertia: PositiveFloat


class ElasticJointProblem(ProblemBase):
    """A ``kind: elastic_joint`` problem file (Haddadin et al. 2011, cases A–H of Table 1)."""

    kind: Literal["elastic_joint"]
    multistart: MultiStartSpec = Field(default_factory=MultiStartSpec)
    link: LinkSpec
    motor: ActuatorSpec
    joint: SeriesSpec
    horizon: DurationSpec
    formulation: Literal["collocation", "switching_times"] = "collocation"
    collocation: CollocationSpec = Field(default_factory=CollocationSpec)
    switching: SwitchingSpec | None = None

    def expand(self) -> dict:
        """This preset as a ``kind: system`` problem: a one-link Pinocchio robot (a revolute joint about z
        carrying inertia M, no gravity), one actuation chain motor → element → link, max q̇(t_f)."""
        dump = self.model_dump(mode="json", exclude_none=True)
        transcription = {"method": "collocation" if self.formulation == "collocation" else "switching_times",
                         "collocation": dump["collocation"]}
        if self.switching is not None:
            transcription["switching"] = dump["switching"]
        inertia = float(self.link.inertia)
        body = {"mass": 1.0, "inertia": [inertia, inertia, inertia]}
        return {
            "kind": "system", "name": self.name, "description": self.description, "preset": "elastic_joint",
            "solver": dump["solver"],
            "robot": {"chain": {"joints": [{"name": "link_joint", "type": "revolute", "axis": [0.0, 0.0, 1.0],
                                            "body": body}]},
                      "gravity": [0.0, 0.0, 0.0]},
            "actuation": [{"joint": "link_joint", "actuator": dump["motor"], "series": dump["joint"]}],
            "phases": [{"duration": dump["horizon"]}],
            "cost": [{"term": "final_joint_speed", "joint": "link_joint"}],
            "transcription": transcription,
        }

    def check_references(self) -> None:
        """Cross-field checks: half periods need a linear spring; switching needs its block."""
        if self.motor.model == "torque_source":
            raise ProblemError("motor.model", "a torque_source drives a rigid joint; an elastic joint needs "
                               "velocity_source, pt1 or pt2")
        if self.horizon.half_periods is not None and self.joint.model != "linear":
            raise ProblemError("horizon.half_periods", "needs joint model linear (t_f = kπ/ω)")
        uses_switching = self.formulation == "switching_times" or self.collocation.initial_guess == "switching_times"
        if uses_switching and self.switching is None:
            key = "switching" if self.formulation == "switching_times" else "collocation.initial_guess"
            raise ProblemError(key, "needs a switching: block")
        if uses_switching and self.joint.model == "basis":
            raise ProblemError("joint.model", "a designed (basis) characteristic needs collocation: its "
                               "parameters are NLP variables")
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
