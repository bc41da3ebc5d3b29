"""Schema of ``kind: multibody_trajectory``: a robot (YAML chain or URDF) moved along a cubic-Hermite
trajectory, optionally with parallel springs w_i(q_i) co-designed with it (Schmit & Okada 2013).

The YAML fields are documented in the README ("Problem files"); every class below is one mapping.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from typing import Annotated, Literal

import numpy as np
from pydantic import Field, field_validator, model_validator

from springocp.problem.common import NonNegativeFloat, PositiveFloat, PositiveInt, ProblemBase, Strict
from springocp.problem.drive import DriveSpec
from springocp.problem.errors import ProblemError

Vec3 = tuple[float, float, float]


def _lo_below_hi(value, what: str):
    """An optional ``[lo, hi]`` pair must have lo < hi."""
    if value is not None and not value[0] < value[1]:
        raise ValueError(f"{what} must satisfy lo < hi")
    return value


class Placement(Strict):
    """Placement relative to the parent: translation ``xyz`` [m], roll-pitch-yaw ``rpy`` [rad]."""

    xyz: Vec3 = (0.0, 0.0, 0.0)
    rpy: Vec3 = (0.0, 0.0, 0.0)


class Body(Strict):
    """Rigid body of a joint: ``mass`` [kg], ``com`` [m] (joint frame), ``inertia`` about the com [kg m²].

    ``inertia`` is a 3×3 matrix, ``[ixx, iyy, izz]`` or ``[ixx, iyy, izz, ixy, ixz, iyz]``; it must be
    symmetric positive definite.
    """

    mass: NonNegativeFloat
    com: Vec3 = (0.0, 0.0, 0.0)
    inertia: list[float] | list[list[float]] = Field(default_factory=lambda: [1e-6, 1e-6, 1e-6], validate_default=True)

    @field_validator("inertia")
    @classmethod
    def _inertia_spd(cls, value):
        arr = np.asarray(value, float)
        if arr.shape == (3,):
            mat = np.diag(arr)
        elif arr.shape == (6,):
            ixx, iyy, izz, ixy, ixz, iyz = arr
            mat = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        elif arr.shape == (3, 3):
            mat = arr
            if not np.allclose(mat, mat.T):
                raise ValueError("inertia matrix must be symmetric")
        else:
            raise ValueError("inertia must be a 3x3 matrix, 3 diagonal values or 6 values")
        if np.linalg.eigvalsh(mat).min() <= 0:
            raise ValueError("inertia must be positive definite")
        return mat.tolist()


class JointLimits(Strict):
    """``position: [lo, hi]`` [rad or m], ``velocity`` and ``effort`` magnitudes."""

    position: tuple[float, float] | None = None
    velocity: PositiveFloat | None = None
    effort: PositiveFloat | None = None

    @field_validator("position")
    @classmethod
    def _ordered(cls, value):
        return _lo_below_hi(value, "position limits")


class Joint(Strict):
    """One joint of a chain; ``parent`` names a joint (default: the previous one; first: the world)."""

    name: str
    type: Literal["revolute", "prismatic"] = "revolute"
    axis: Vec3 = (0.0, 0.0, 1.0)
    parent: str | None = None
    placement: Placement = Field(default_factory=Placement)
    body: Body | None = None
    limits: JointLimits = Field(default_factory=JointLimits)

    @field_validator("axis")
    @classmethod
    def _nonzero(cls, value):
        if np.linalg.norm(value) < 1e-12:
            raise ValueError("axis must be a non-zero vector")
        return value


class FrameSpec(Strict):
    """A named frame fixed to the body of joint ``parent``."""

    name: str
    parent: str
    placement: Placement = Field(default_factory=Placement)


class Chain(Strict):
    """A robot written out in the file: ``joints`` (in order) and named ``frames``."""

    joints: Annotated[list[Joint], Field(min_length=1)]
    frames: list[FrameSpec] = Field(default_factory=list)

    def check_names(self, key: str) -> None:
        """Unique joint names, parents that come earlier, frames on known joints."""
        seen: set[str] = set()
        for k, joint in enumerate(self.joints):
            if joint.name in seen:
                raise ProblemError(f"{key}.joints[{k}].name", f"duplicate joint name {joint.name!r}")
            if joint.parent is not None and joint.parent not in seen:
                raise ProblemError(f"{key}.joints[{k}].parent", f"{joint.parent!r} is not an earlier joint")
            seen.add(joint.name)
        for k, frame in enumerate(self.frames):
            if frame.parent not in seen:
                raise ProblemError(f"{key}.frames[{k}].parent", f"unknown joint {frame.parent!r}")


class RobotSpec(Strict):
    """Exactly one of ``chain`` (written out) or ``urdf`` (a path, relative to the problem file)."""

    chain: Chain | None = None
    urdf: str | None = None
    gravity: Vec3 = (0.0, 0.0, -9.81)

    @model_validator(mode="after")
    def _one_source(self):
        if (self.chain is None) == (self.urdf is None):
            raise ValueError("give exactly one of robot.chain or robot.urdf")
        return self


class StiffnessConstraint(Strict):
    """Local stiffness −dw/dq ≥ ``min_stiffness`` at ``position`` (Schmit & Okada 2013, eq. 63)."""

    position: float
    min_stiffness: float


class SpringShape(Strict):
    """A parallel spring torque w(q), linear in its parameters (``springocp.model.springs``).

    ``range`` defaults to the joint's position limits; the trajectory is kept inside it. ``intervals``
    (hermite, nodal) or ``order`` (polynomial) size the basis. ``curvature_weight`` is λ of eq. 48;
    ``regularization`` a relative ridge on the parameters that makes position intervals the motion
    never visits well-defined at λ = 0 (see README, "Unvisited spring intervals").
    """

    type: Literal["none", "linear", "polynomial", "hermite", "nodal"] = "hermite"
    range: tuple[float, float] | None = None
    intervals: PositiveInt = 8
    order: Annotated[int, Field(ge=0, le=30)] = 3
    curvature_weight: NonNegativeFloat = 0.0
    regularization: NonNegativeFloat = 1e-8
    stiffness_constraints: list[StiffnessConstraint] = Field(default_factory=list)

    @field_validator("range")
    @classmethod
    def _ordered(cls, value):
        return _lo_below_hi(value, "range")


class Spring(SpringShape):
    """``springs[i]``: a :class:`SpringShape` on joint ``joint``."""

    joint: str


class InitialGuess(Strict):
    """How the start trajectory is made.

    ``waypoints``: inverse kinematics at every frame stop (seeded from ``seed`` or the previous stop),
    held during the stop windows, joined by cubic smoothstep in joint space. ``configurations`` gives
    the joint vectors at the stops directly instead of IK. ``constant``: ``seed`` for all times.
    """

    method: Literal["waypoints", "constant"] = "waypoints"
    seed: list[float] | None = None
    configurations: list[list[float]] | None = None


class Trajectory(Strict):
    """Cubic Hermite joint trajectory on ``intervals`` uniform time intervals (eqs. 30–36).

    ``quadrature_points``: Gauss–Legendre points per interval for ∫‖u‖²dt and path constraints.
    ``fixed: true`` keeps the initial trajectory and optimizes the springs alone (Table 2, first row).
    """

    intervals: PositiveInt = 40
    quadrature_points: Annotated[int, Field(ge=1, le=12)] = 4
    samples_per_interval: Annotated[int, Field(ge=1, le=200)] = 10
    fixed: bool = False
    initial_guess: InitialGuess = Field(default_factory=InitialGuess)


class FrameStop(Strict):
    """The frame ``frame`` rests at ``position`` during ``window: [t0, t1]`` (or at the instant ``time``).

    Windows must start and end on time nodes, so the rest is exact: the Hermite nodes inside the window
    share one configuration and have zero velocity (Schmit & Okada 2013, eqs. 7–10).
    """

    frame: str
    position: Vec3
    window: tuple[float, float] | None = None
    time: float | None = None

    @model_validator(mode="after")
    def _when(self):
        if (self.window is None) == (self.time is None):
            raise ValueError("give exactly one of window or time")
        if self.window is not None and not self.window[0] <= self.window[1]:
            raise ValueError("window must satisfy t0 <= t1")
        return self

    @property
    def span(self) -> tuple[float, float]:
        return tuple(self.window) if self.window is not None else (self.time, self.time)


class BoundaryState(Strict):
    """Joint positions ``q`` and/or velocities ``qd`` at a boundary (omitted: free)."""

    q: list[float] | None = None
    qd: list[float] | None = None


class Constraints(Strict):
    """Boundary states, periodicity, rest windows and bounds on the motion."""

    periodic: bool = False
    initial_state: BoundaryState = Field(default_factory=BoundaryState)
    final_state: BoundaryState = Field(default_factory=BoundaryState)
    frame_stops: list[FrameStop] = Field(default_factory=list)
    rest_windows: list[tuple[float, float]] = Field(default_factory=list)
    use_joint_limits: bool = True
    velocity_limit: list[PositiveFloat] | None = None
    torque_limit: list[PositiveFloat] | None = None


class Cost(Strict):
    """``actuator_torque_squared``: ½∫ Σ_i c_i u_i² dt with u = u₀ − w (eq. 11; ``weights`` c_i, default 1).

    ``electrical_energy``: ``weight`` · ∫ Σ_i U_i I_i dt, the energy the motors draw (regeneration
    credited) through the ``drives`` of every joint (van der Spaa et al. 2019, eqs. 6–7 with the motor
    torque from u = u₀ − w). Not quadratic in the spring parameters: formulation joint only.
    """

    type: Literal["actuator_torque_squared", "electrical_energy"] = "actuator_torque_squared"
    weights: list[PositiveFloat] | None = None
    weight: PositiveFloat = 1.0


class ActiveSet(Strict):
    """Reduced formulation with stiffness constraints: enumerate all 2^m active sets per joint (as the
    paper does) up to ``max_enumerated`` constraints, above that solve the spring QP; re-solve the
    trajectory until the active set at the optimum is the one it was solved with (``max_rounds``)."""

    max_enumerated: Annotated[int, Field(ge=0, le=16)] = 12
    max_rounds: Annotated[int, Field(ge=1, le=50)] = 10


class MultibodyTrajectoryProblem(ProblemBase):
    kind: Literal["multibody_trajectory"]
    robot: RobotSpec
    horizon: PositiveFloat
    trajectory: Trajectory = Field(default_factory=Trajectory)
    springs: list[Spring] = Field(default_factory=list)
    cost: Cost = Field(default_factory=Cost)
    constraints: Constraints = Field(default_factory=Constraints)
    formulation: Literal["joint", "reduced"] = "joint"
    active_set: ActiveSet = Field(default_factory=ActiveSet)
    #: joint name -> its motor and transmission (armature, electrical energy)
    drives: dict[str, DriveSpec] = Field(default_factory=dict)

    @model_validator(mode="after")
    def _graph_default(self):
        # Measured (docs/performance.md): for these Hermite NLPs an MX graph of mapped function calls,
        # not expanded, builds and solves several times faster than an SX graph (whose exact-Hessian
        # construction dominates). Applies unless the file sets solver.graph or solver.expand itself.
        chosen = self.solver.model_fields_set
        if "graph" not in chosen and "expand" not in chosen:
            self.solver.graph, self.solver.expand = "MX", False
        return self

    def expand(self) -> dict:
        """This preset as a ``kind: system`` problem: every joint torque-driven (its spring and drive in
        its ``actuation`` entry, in joint order), one phase of length ``horizon``, transcription
        ``hermite_time``. :func:`springocp.workflows.system.trajectory_problem` maps it back exactly."""
        springs = {s.joint: s.model_dump(mode="json", exclude={"joint"}) for s in self.springs}
        actuation = []
        for name in self.joint_names():
            entry = {"joint": name, "actuator": {"model": "torque_source"}}
            if name in springs:
                entry["parallel"] = springs[name]
            if name in self.drives:
                entry["drive"] = self.drives[name].model_dump(mode="json")
            actuation.append(entry)
        if self.cost.type == "electrical_energy":
            cost = [{"term": "electrical_energy", "weight": self.cost.weight}]
        else:
            cost = [{"term": "effort", **({"weights": self.cost.weights} if self.cost.weights else {})}]
        return {
            "kind": "system", "name": self.name, "description": self.description, "preset": self.kind,
            # only the keys the file set: the MX default of this transcription applies to the rest
            "solver": self.solver.model_dump(mode="json", exclude_unset=True),
            "robot": self.robot.model_dump(mode="json"),
            "actuation": actuation,
            "phases": [{"duration": {"final_time": self.horizon}}],
            "cost": cost,
            "constraints": self.constraints.model_dump(mode="json"),
            "transcription": {"method": "hermite_time", "hermite_time": self.trajectory.model_dump(mode="json"),
                              "active_set": self.active_set.model_dump(mode="json")},
            "formulation": self.formulation,
        }

    # --- cross-field checks -------------------------------------------------------------------------
    def joint_names(self) -> list[str]:
        if self.robot.chain is not None:
            return [j.name for j in self.robot.chain.joints]
        return _urdf_names(self.resolve_path(self.robot.urdf))[0]

    def frame_names(self) -> set[str]:
        if self.robot.chain is not None:
            chain = self.robot.chain
            return {f.name for f in chain.frames} | {j.name for j in chain.joints} | {
                f"{j.name}_body" for j in chain.joints}
        joints, links = _urdf_names(self.resolve_path(self.robot.urdf))[1:]
        return joints | links

    def joint_position_limits(self) -> list[tuple[float, float]]:
        if self.robot.chain is not None:
            return [j.limits.position or (-math.inf, math.inf) for j in self.robot.chain.joints]
        return _urdf_limits(self.resolve_path(self.robot.urdf))

    def check_references(self) -> None:
        if self.robot.chain is not None:
            self.robot.chain.check_names("robot.chain")
        if self.robot.urdf is not None and not self.resolve_path(self.robot.urdf).is_file():
            raise ProblemError("robot.urdf", f"file not found: {self.resolve_path(self.robot.urdf)}")
        names = self.joint_names()
        nq = len(names)
        frames = self.frame_names()
        dt = self.horizon / self.trajectory.intervals
        for k, stop in enumerate(self.constraints.frame_stops):
            key = f"constraints.frame_stops[{k}]"
            if stop.frame not in frames:
                raise ProblemError(f"{key}.frame", f"unknown frame {stop.frame!r}")
            for t in stop.span:
                _check_on_node(t, dt, self.horizon, f"{key}.{'window' if stop.window else 'time'}")
        for k, (a, b) in enumerate(self.constraints.rest_windows):
            if not a <= b:
                raise ProblemError(f"constraints.rest_windows[{k}]", "must satisfy t0 <= t1")
            for t in (a, b):
                _check_on_node(t, dt, self.horizon, f"constraints.rest_windows[{k}]")
        for side in ("initial_state", "final_state"):
            state = getattr(self.constraints, side)
            for field in ("q", "qd"):
                value = getattr(state, field)
                if value is not None and len(value) != nq:
                    raise ProblemError(f"constraints.{side}.{field}", f"needs {nq} values, got {len(value)}")
        for field in ("velocity_limit", "torque_limit"):
            value = getattr(self.constraints, field)
            if value is not None and len(value) != nq:
                raise ProblemError(f"constraints.{field}", f"needs {nq} values, got {len(value)}")
        if self.cost.weights is not None and len(self.cost.weights) != nq:
            raise ProblemError("cost.weights", f"needs {nq} values, got {len(self.cost.weights)}")
        guess = self.trajectory.initial_guess
        if guess.seed is not None and len(guess.seed) != nq:
            raise ProblemError("trajectory.initial_guess.seed", f"needs {nq} values, got {len(guess.seed)}")
        if guess.configurations is not None:
            if len(guess.configurations) != len(self.constraints.frame_stops):
                raise ProblemError("trajectory.initial_guess.configurations", "needs one configuration per frame stop")
            for k, conf in enumerate(guess.configurations):
                if len(conf) != nq:
                    raise ProblemError(f"trajectory.initial_guess.configurations[{k}]", f"needs {nq} values")
        limits = self.joint_position_limits()
        seen: set[str] = set()
        for k, spring in enumerate(self.springs):
            key = f"springs[{k}]"
            if spring.joint not in names:
                raise ProblemError(f"{key}.joint", f"unknown joint {spring.joint!r}; one of {', '.join(names)}")
            if spring.joint in seen:
                raise ProblemError(f"{key}.joint", f"a second spring on joint {spring.joint!r}")
            seen.add(spring.joint)
            lo, hi = spring.range or limits[names.index(spring.joint)]
            if spring.type != "none" and not (math.isfinite(lo) and math.isfinite(hi)):
                raise ProblemError(f"{key}.range", "required: the joint has no finite position limits")
            for j, con in enumerate(spring.stiffness_constraints):
                if not lo <= con.position <= hi:
                    raise ProblemError(f"{key}.stiffness_constraints[{j}].position",
                                       f"{con.position} is outside the spring range [{lo}, {hi}]")
        for joint in self.drives:
            if joint not in names:
                raise ProblemError(f"drives.{joint}", f"unknown joint; one of {', '.join(names)}")
        if self.cost.type == "electrical_energy":
            missing = [n for n in names if n not in self.drives]
            if missing:
                raise ProblemError("drives", "electrical_energy needs a drive on every joint; missing: "
                                   + ", ".join(missing))
            if self.formulation == "reduced":
                raise ProblemError("formulation", "reduced needs a cost quadratic in the spring parameters; "
                                   "electrical_energy is not (use joint)")
        if self.trajectory.fixed and self.formulation == "joint" and not any(
            s.type != "none" for s in self.springs
        ):
            raise ProblemError("trajectory.fixed", "nothing to optimize: no spring and a fixed trajectory")

    def spring_range(self, spring: Spring) -> tuple[float, float]:
        names = self.joint_names()
        return spring.range or self.joint_position_limits()[names.index(spring.joint)]


def _check_on_node(t: float, dt: float, horizon: float, key: str) -> None:
    if not -1e-9 <= t <= horizon + 1e-9:
        raise ProblemError(key, f"time {t} is outside [0, horizon={horizon}]")
    k = round(t / dt)
    if abs(k * dt - t) > 1e-9 * max(1.0, horizon):
        raise ProblemError(key, f"time {t} is not on a time node (Δt = {dt:g}); choose trajectory.intervals "
                                "so that it is")


def _urdf_names(path) -> tuple[list[str], set[str], set[str]]:
    """Moving joint names (in file order), all joint names and link names of a URDF, without Pinocchio."""
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise ProblemError("robot.urdf", f"not valid XML: {exc}") from None
    joints = root.findall("joint")
    moving = [j.get("name") for j in joints if j.get("type") in ("revolute", "continuous", "prismatic")]
    rejected = [f"{j.get('name')} ({j.get('type')})" for j in joints if j.get("type") in ("floating", "planar")]
    if rejected:
        # continuous joints load as revolute joints without position limits (Robot.from_urdf)
        raise ProblemError("robot.urdf", "floating and planar joints are not supported: " + ", ".join(rejected))
    return moving, {j.get("name") for j in joints}, {link.get("name") for link in root.findall("link")}


def _urdf_limits(path) -> list[tuple[float, float]]:
    root = ET.parse(path).getroot()
    out = []
    for j in root.findall("joint"):
        if j.get("type") == "continuous":  # a continuous joint's <limit> carries effort and velocity only
            out.append((-math.inf, math.inf))
        elif j.get("type") in ("revolute", "prismatic"):
            lim = j.find("limit")
            out.append((float(lim.get("lower", "-inf")), float(lim.get("upper", "inf"))) if lim is not None
                       else (-math.inf, math.inf))
    return out
