"""Compose a problem in Python, in the order one thinks of it (as crocoddyl and rockit do): a robot, the
actuation chain of each joint, phases, the cost terms, constraints, a transcription — then solve.

The YAML file is a serialization of exactly this: every builder returns the mapping of one YAML block,
:class:`Problem` collects them into a ``kind: system`` file, validates it with the same schema
(:mod:`springocp.problem.system`) and solves it with the same workflow as ``springocp solve``::

    from springocp import compose as c

    problem = (c.Problem("two_link_throw", c.robot(urdf="problems/robots/two_link_planar.urdf"))
               .actuate("shoulder", c.pt2(velocity_max=3.0, inertia=0.1, kp=40.0, kd=2.8),
                        series=c.linear_series(100.0, deflection_max=0.3))
               .actuate("elbow", c.pt2(velocity_max=3.0, inertia=0.1, kp=40.0, kd=2.8),
                        series=c.linear_series(10.0, deflection_max=0.3))
               .phase(c.free_duration(0.2, 1.0))
               .minimize(c.final_frame_speed("hand"))
               .transcribe(c.collocation(intervals=150, initial_guess="resonant")))
    result = problem.solve()        # a springocp.report.Result
    problem.to_yaml("throw.yaml")   # the same problem as a file

Relative paths (URDFs) resolve against ``base_dir`` (default: the working directory).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

# --- robot -------------------------------------------------------------------------------------------


def robot(urdf: str | None = None, chain: dict | None = None, gravity=(0.0, 0.0, -9.81)) -> dict:
    """``robot:`` a URDF path or a written-out chain (``{joints: [...], frames: [...]}``)."""
    out: dict[str, Any] = {"gravity": list(gravity)}
    if urdf is not None:
        out["urdf"] = str(urdf)
    if chain is not None:
        out["chain"] = chain
    return out


# --- actuators, elements, drives ---------------------------------------------------------------------


def _drop_none(**kwargs) -> dict:
    return {k: v for k, v in kwargs.items() if v is not None}


def torque_source(torque_max: float | None = None) -> dict:
    """The command is the joint torque (a rigid joint), |u| ≤ torque_max."""
    return _drop_none(model="torque_source", torque_max=torque_max)


def velocity_source(velocity_max: float, velocity_min: float | None = None) -> dict:
    """θ̇ = u (Haddadin et al. 2011, Table 2 case A)."""
    return _drop_none(model="velocity_source", velocity_max=velocity_max, velocity_min=velocity_min)


def pt1(velocity_max: float, inertia: float, kp: float, velocity_min: float | None = None) -> dict:
    """B θ̈ = K_P (u − θ̇) (case B)."""
    return _drop_none(model="pt1", velocity_max=velocity_max, velocity_min=velocity_min, inertia=inertia, kp=kp)


def pt2(velocity_max: float, inertia: float, kp: float, kd: float, torque_feedback: bool = False,
        torque_max: float | None = None, velocity_min: float | None = None) -> dict:
    """PD position control with optional joint-torque feedback and torque bound (eqs. 37–38)."""
    return _drop_none(model="pt2", velocity_max=velocity_max, velocity_min=velocity_min, inertia=inertia, kp=kp,
                      kd=kd, torque_feedback=torque_feedback or None, torque_max=torque_max)


def linear_series(stiffness: float, deflection_max: float | None = None) -> dict:
    """τ_J = K φ, |φ| ≤ φ_max (eq. 14)."""
    return _drop_none(model="linear", stiffness=stiffness, deflection_max=deflection_max)


def variable_stiffness(stiffness_min: float, stiffness_max: float, deflection_max: float | None = None,
                       actuator: dict | None = None, stiffness_initial: float | None = None) -> dict:
    """τ_J = K(t) φ with K(t) ∈ [K_min, K_max] (eq. 22): a free control, or with ``actuator``
    (:func:`stiffness_actuator`) a state moved by a modelled adjuster from ``stiffness_initial`` (default K_min)."""
    return _drop_none(model="variable_linear", stiffness_min=stiffness_min, stiffness_max=stiffness_max,
                      deflection_max=deflection_max, stiffness_actuator=actuator, stiffness_initial=stiffness_initial)


def stiffness_actuator(rate_max: float, gain: float, drive: dict | None = None) -> dict:
    """The adjuster of a variable stiffness: K = K_min + gain·s, control K̇ ∈ [−rate_max, rate_max], its shaft
    torque gain·½φ² priced by ``drive`` (:func:`drive`; none: a mechanical source)."""
    return _drop_none(rate_max=rate_max, gain=gain, drive=drive)


def qa_series(sigma: float | None = None, sigma_min: float | None = None, sigma_max: float | None = None,
              amplitude: float | None = None, rate: float | None = None) -> dict:
    """The QA-joint of eq. 36, σ fixed or (``sigma=None``) a control in [σ_min, σ_max] (eq. 44)."""
    return _drop_none(model="qa", sigma=sigma, sigma_min=sigma_min, sigma_max=sigma_max, amplitude=amplitude,
                      rate=rate)


def given_spring(stiffness: float, rest: float = 0.0) -> dict:
    """A given parallel spring τ_p = −K (q − rest)."""
    return {"type": "given", "stiffness": stiffness, "rest": rest}


def design_spring(type: str = "hermite", range: tuple[float, float] | None = None, intervals: int | None = None,
                  order: int | None = None, curvature_weight: float | None = None, **more) -> dict:
    """A parallel spring whose parameters the NLP chooses (hermite, polynomial, linear, nodal)."""
    return _drop_none(type=type, range=list(range) if range else None, intervals=intervals, order=order,
                      curvature_weight=curvature_weight, **more)


def drive(torque_constant: float, resistance: float, ratio: float, no_load_current: float = 0.0,
          rotor_inertia: float = 0.0, eta_forward: float = 1.0, eta_backward: float = 1.0, **more) -> dict:
    """A DC motor behind a transmission (van der Spaa et al. 2019, Table I)."""
    return {"motor": {"torque_constant": torque_constant, "resistance": resistance,
                      "no_load_current": no_load_current, "rotor_inertia": rotor_inertia},
            "transmission": {"ratio": ratio, "eta_forward": eta_forward, "eta_backward": eta_backward}, **more}


# --- phases, cost terms, transcriptions --------------------------------------------------------------


def fixed_duration(final_time: float) -> dict:
    return {"final_time": final_time}


def free_duration(lo: float, hi: float) -> dict:
    return {"final_time_min": lo, "final_time_max": hi}


def half_periods(k: int) -> dict:
    """t_f = kπ/ω of the first actuated joint's linear series spring."""
    return {"half_periods": k}


def effort(weight: float = 1.0, weights: list[float] | None = None) -> dict:
    """½∫ Σ cᵢ uᵢ² dt."""
    return _drop_none(term="effort", weight=weight, weights=weights)


def electrical_energy(weight: float = 1.0) -> dict:
    """∫ Σ Uᵢ Iᵢ dt through the drives (hermite_time)."""
    return {"term": "electrical_energy", "weight": weight}


def final_joint_speed(joint: str, weight: float = 1.0) -> dict:
    """Maximize q̇_joint(t_f)."""
    return {"term": "final_joint_speed", "joint": joint, "weight": weight}


def final_frame_speed(frame: str, direction=None, weight: float = 1.0) -> dict:
    """Maximize the frame's speed (or its velocity along ``direction``) at t_f."""
    return _drop_none(term="final_frame_speed", frame=frame, weight=weight,
                      direction=list(direction) if direction is not None else None)


def duration(weight: float = 1.0) -> dict:
    return {"term": "duration", "weight": weight}


def collocation(method: str = "hermite_simpson", intervals: int = 400, degree: int = 3,
                initial_guess: str = "zero") -> dict:
    return {"method": "collocation", "collocation": {"method": method, "intervals": intervals, "degree": degree,
                                                     "initial_guess": initial_guess}}


def switching_times(motor: list, durations: list[float] | None = None, stiffness: list | None = None,
                    steps_per_arc: int = 40) -> dict:
    return {"method": "switching_times", "switching": _drop_none(motor=motor, durations=durations,
                                                                 stiffness=stiffness, steps_per_arc=steps_per_arc)}


def hermite_time(intervals: int = 40, quadrature_points: int = 4, **more) -> dict:
    return {"method": "hermite_time", "hermite_time": {"intervals": intervals,
                                                       "quadrature_points": quadrature_points, **more}}


# --- the problem -------------------------------------------------------------------------------------


class Problem:
    """A ``kind: system`` problem built step by step; each method returns the problem (chainable)."""

    def __init__(self, name: str, robot: dict | None = None, description: str = "",
                 base_dir: str | Path | None = None):
        self.data: dict[str, Any] = {"kind": "system", "name": name, "description": description}
        if robot is not None:
            self.data["robot"] = robot
        self.data.update(actuation=[], phases=[], cost=[])
        self.base_dir = Path(base_dir) if base_dir is not None else Path.cwd()

    def actuate(self, joint: str, actuator: dict, series: dict | None = None, parallel: dict | None = None,
                drive: dict | None = None) -> Problem:
        """The chain actuator → series element (none: rigid) → joint, with a parallel spring and drive."""
        self.data["actuation"].append(_drop_none(joint=joint, actuator=actuator, series=series, parallel=parallel,
                                                 drive=drive))
        return self

    def lock(self, joint: str, position: float = 0.0) -> Problem:
        self.data.setdefault("locked", {})[joint] = position
        return self

    def phase(self, duration: dict | None = None, initial_q: dict | None = None, name: str = "") -> Problem:
        self.data["phases"].append(_drop_none(name=name or None, duration=duration, initial_q=initial_q))
        return self

    def minimize(self, *terms: dict) -> Problem:
        self.data["cost"].extend(terms)
        return self

    def constrain(self, **constraints) -> Problem:
        """``constraints:`` (hermite_time: periodic, frame_stops, rest_windows, limits; every transcription:
        use_robot_limits, use_joint_limits)."""
        self.data.setdefault("constraints", {}).update(constraints)
        return self

    def transcribe(self, transcription: dict, formulation: str = "joint") -> Problem:
        self.data["transcription"] = transcription
        self.data["formulation"] = formulation
        return self

    def solver(self, **options) -> Problem:
        self.data.setdefault("solver", {}).update(options)
        return self

    def validated(self):
        """The :class:`springocp.problem.system.SystemProblem` (raises ProblemError naming the key)."""
        from springocp.problem import validate_problem

        return validate_problem(self.data, source=self.base_dir / f"{self.data['name'] or 'problem'}.yaml")

    def solve(self, **kwargs):
        """Solve as ``springocp solve`` would; returns a :class:`springocp.report.Result`."""
        from springocp import solve_problem

        return solve_problem(self.validated(), **kwargs)

    def to_yaml(self, path: str | Path | None = None) -> str:
        """The problem as a YAML file (written to ``path`` if given)."""
        text = yaml.safe_dump(self.data, sort_keys=False, allow_unicode=True, default_flow_style=None)
        if path is not None:
            Path(path).write_text(text)
        return text
