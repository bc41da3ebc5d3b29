"""``kind: spindle_cycle`` — a spindle-driven slider's pick-and-place cycle with a parallel spring.

(van der Spaa et al. 2019, section IV: the plugless arm.) Fields are documented in
docs/vanderspaa_2019.md. Options of the issue: (a) the model as printed (default), (b) the paper's
own parameterization (``transcription: paper``), (c) physical limits (``limits.enabled: true``).
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, field_validator

from springocp.problem.common import NonNegativeFloat, PositiveFloat, ProblemBase, Seed, Strict


def balanced_linear_spring(arm_mass: float, package: float, g: float, bottom: float, top: float) -> dict:
    """The paper's linear spring as a given spring: F_s = (arm + package) g at the bottom, arm g at the
    top (van der Spaa et al. 2019, IV-D), written F_s = −K (y − rest)."""
    stiffness = package * g / (top - bottom)
    return {"type": "given", "stiffness": stiffness, "rest": bottom + (arm_mass + package) * g / stiffness}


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

    intervals: int = Field(50, ge=4, le=5000)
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

    segments: Annotated[int, Field(gt=0, le=1000)] = 16
    step: Annotated[float, Field(ge=1e-5)] = 1e-3
    eps: PositiveFloat = 1e-3


class MultiStartSpec(Strict):
    """``multistart:`` — seeded random initial guesses on a local process pool (≤ 2 workers)."""

    starts: Annotated[int, Field(gt=0, le=1000)] = 4
    seed: Seed = 0
    workers: int = Field(2, ge=1, le=2)


class CheckSpec(Strict):
    """``check:`` — the independent RK4 re-evaluation on the exact model."""

    #: at least 1e-5 s: a cycle of a few seconds is then at most a few 10⁵ RK4 steps
    rk4_step: Annotated[float, Field(ge=1e-5)] = 1e-3
    motor_off_tolerance: PositiveFloat = 1e-6  # |F_m| [N] below which σ(T_m) = 0 (exact model)
    # Of the re-evaluation of a saved result without its coasting flags (``springocp verify`` through
    # springocp.workflows): there a coasting interval is replayed with constant acceleration, where the
    # viscous force varies by ~μ_v Δẏ. Strict (1e-9 N) as a solve's own metrics.rk4 (coasting intervals
    # replayed as the motor-off motion, docs/vanderspaa_2019.md): 0.1 N hid the no-load current of
    # intervals that still need 0.01–0.1 N (issue 11); such an old result now shows it.
    rk4_motor_off_tolerance: PositiveFloat = 1e-9


class PositionGridOptions(Strict):
    """The position transcription's settings (shared by this kind and ``transcription.position`` of the
    one schema)."""

    candidates: Literal["all", "paper"] = "all"
    grid: GridSpec = Field(default_factory=GridSpec)
    paper: PaperSpec = Field(default_factory=PaperSpec)
    limits: LimitsSpec = Field(default_factory=LimitsSpec)
    multistart: MultiStartSpec = Field(default_factory=MultiStartSpec)
    check: CheckSpec = Field(default_factory=CheckSpec)


class SpindleCycleProblem(ProblemBase, PositionGridOptions):
    """The plugless arm: one NLP over the down and up phases, position the independent variable."""

    kind: Literal["spindle_cycle"] = "spindle_cycle"
    drive: DriveSpec = Field(default_factory=DriveSpec)
    task: TaskSpec = Field(default_factory=TaskSpec)
    spring: Literal["optimal", "linear", "none"] = "optimal"
    formulation: Literal["joint", "reduced"] = "joint"
    transcription: Literal["position", "paper"] = "position"

    def expand(self) -> dict:
        """This preset as a ``kind: system`` problem: a vertical prismatic joint (slider + gripper) driven
        by a DC motor through the spindle, the package a payload of the down phase, the spring the NLP's
        nodal spring on the position grid (``optimal``), the paper's balanced linear spring (a given
        spring) or none; transcription ``position``. ``springocp.workflows.system.spindle_problem`` maps
        it back."""
        d, task = self.drive, self.task
        g = d.g
        actuation = {"joint": "slider", "actuator": {"model": "torque_source"},
                     "drive": {"motor": {"torque_constant": d.torque_constant, "resistance": d.resistance,
                                         "no_load_current": d.no_load_current, "rotor_inertia": d.j_motor},
                               "transmission": {"ratio": d.ratio, "eta_forward": d.eta_forward,
                                                "eta_backward": d.eta_backward, "inertia": d.j_spindle},
                               "friction": {"coulomb": d.mu_coulomb, "viscous": d.mu_viscous,
                                            "side": "joint" if d.friction_side == "slider" else "motor"},
                               "overhead_power": d.overhead_power}}
        if self.spring == "optimal":
            actuation["parallel"] = {"type": "nodal", "range": [task.bottom, task.top],
                                     "intervals": self.grid.intervals}
        elif self.spring == "linear":
            actuation["parallel"] = balanced_linear_spring(d.m_slider + d.m_gripper, d.m_package, g, task.bottom,
                                                           task.top)
        dump = self.model_dump(mode="json")
        return {
            "kind": "system", "name": self.name, "description": self.description, "preset": self.kind,
            "solver": dump["solver"],
            "robot": {"chain": {"joints": [{"name": "slider", "type": "prismatic", "axis": [0.0, 0.0, 1.0],
                                            "body": {"mass": d.m_slider + d.m_gripper}}]},
                      "gravity": [0.0, 0.0, -g]},
            "actuation": [actuation],
            "phases": [{"name": "down", "initial_q": {"slider": task.top}, "final_q": {"slider": task.bottom},
                        "payload": {"mass": d.m_package}},
                       {"name": "up", "initial_q": {"slider": task.bottom}, "final_q": {"slider": task.top}}],
            "cost": [{"term": "electrical_energy"}],
            "formulation": self.formulation,
            "transcription": {"method": "position", "position": {
                "parameterization": self.transcription, "candidates": self.candidates, "grid": dump["grid"],
                "paper": dump["paper"], "limits": dump["limits"], "multistart": dump["multistart"],
                "check": dump["check"]}},
        }

    def check_references(self) -> None:
        from springocp.problem.errors import ProblemError

        if not self.task.top > self.task.bottom:
            raise ProblemError("task.top", "must be above task.bottom")
