"""Position as the independent variable: the plugless arm's down and up phases on one shared grid.

(van der Spaa et al. 2019, sections II and IV.) Both phases are sampled on the same grid
y_0 < … < y_N, so the spring force F_s(y) — one value per grid interval, piecewise constant in y — is
the same function of position for both: its work over a cycle is exactly zero (a time-domain grid with
one nodal spring lets the phases sample it at different positions and invent energy, DESIGN.md).

Transcription ("constant acceleration per interval"): the speed magnitudes s_k ≥ 0 at the nodes are the
variables of each phase, s = 0 at both ends (rest). On interval k the acceleration is constant,

    ÿ_k = (s_{k+1}² − s_k²) / (2Δy)        (ẏ²/2 is linear in y: d(ẏ²/2)/dy = ÿ, any direction)
    v̄_k = (s_k + s_{k+1}) / 2,  Δt_k = Δy / v̄_k   (exact for constant acceleration, also at rest)

and every force and energy term is evaluated at the interval: F_j = m̃ÿ + m g + F_f (the arm's
Pinocchio inverse dynamics, the reflected rotor and spindle inertia as armature and the friction at the
position-mean speed, so its work is exact: :meth:`SpindleDrive.joint_force`), F_m = F_j − F_s,
motor work σ(ẏ) n_s T_m Δy, Joule heat R I² Δt, overhead P_oh Δt (eq. 7). The cycle time Σ Δt is free.
The cost is separable in the interval spring values, which is what lets ``reduced`` eliminate them
exactly by the pointwise candidate check of eq. (8) (:func:`optimal_interval_force`).

Formulations of the spring: ``joint`` (F_s,k are NLP variables, sign terms smoothed with δ, solved by
continuation in δ), ``reduced`` (F_s eliminated by eq. 8 on the exact model) and fixed springs
(``linear``: the paper's, balancing the loaded arm at the bottom and the unloaded arm at the top;
``none``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from springocp.analysis import ledgers
from springocp.analysis.optimal_spring import best_candidate, eq8_spring_force
from springocp.model.spindle import SpindleDrive
from springocp.solve.nlp import NlpBuilder, NlpProblem

#: (name, loaded, direction): down carries the package from the top to the bottom, up returns empty.
PHASES = (("down", True, -1.0), ("up", False, 1.0))


@dataclass(frozen=True)
class Limits:
    """Optional physical limits (problem option (c)); ``None`` = unlimited, as printed in the paper."""

    voltage: float | None = None  # |U| [V]
    speed: float | None = None  # |ẏ| [m/s] (motor speed / n_s)
    spring_force: float | None = None  # |F_s| [N]
    acceleration: float | None = None  # |ÿ| [m/s²]


@dataclass(frozen=True)
class PositionGrid:
    """Uniform grid on [lo, hi] shared by both phases; spring values live on its intervals."""

    lo: float
    hi: float
    intervals: int

    @property
    def dy(self) -> float:
        return (self.hi - self.lo) / self.intervals

    @property
    def nodes(self) -> np.ndarray:
        return np.linspace(self.lo, self.hi, self.intervals + 1)

    @property
    def midpoints(self) -> np.ndarray:
        n = self.nodes
        return (n[:-1] + n[1:]) / 2


def linear_spring_force(drive: SpindleDrive, grid: PositionGrid, y):
    """The paper's linear spring: F_s = m_loaded g at the bottom, m_unloaded g at the top (section IV-D)."""
    bottom, top = drive.mass(True) * drive.g, drive.mass(False) * drive.g
    y = y if isinstance(y, (ca.SX, ca.MX)) else np.asarray(y, float)  # symbolic: a coasting stage's data
    return bottom + (top - bottom) * (y - grid.lo) / (grid.hi - grid.lo)


def interval_kinematics(speeds, dy: float):
    """Interval mean speed v̄ and constant acceleration ÿ from node speeds (NumPy or CasADi vectors)."""
    s0, s1 = speeds[:-1], speeds[1:]
    return (s0 + s1) / 2, (s1**2 - s0**2) / (2 * dy)


def position_mean_speed(speeds):
    """(1/Δy)∫|ẏ| dy over an interval of constant acceleration: (2/3)(s₀² + s₀s₁ + s₁²)/(s₀ + s₁).

    The friction work ∫F_f dy is then exact on every interval (v̄ is the time mean, not this one).
    """
    s0, s1 = speeds[:-1], speeds[1:]
    return 2.0 / 3.0 * (s0**2 + s0 * s1 + s1**2) / (s0 + s1)


def phase_forces(drive: SpindleDrive, speeds, dy: float, loaded: bool, direction: float):
    """(v̄, ÿ, F_j) of one phase on every interval (friction at the position-mean speed)."""
    vbar, acc = interval_kinematics(speeds, dy)
    return vbar, acc, drive.joint_force(acc, direction * position_mean_speed(speeds), loaded, direction)


def phase_energy(drive: SpindleDrive, dy: float, direction: float, split: bool, fj, vbar, spring, p=None, q=None,
                 smoothing: float = 0.0) -> dict:
    """The eq. (7) terms of one phase on its intervals: with the motor force split as p − q (``split``: joint
    and fixed springs, the no-load on/off smoothed by δ = ``smoothing``,
    :meth:`SpindleDrive.split_interval_energy`), else of F_m = F_j − F_s exactly (reduced,
    :meth:`SpindleDrive.interval_energy`)."""
    if split:
        return drive.split_interval_energy(p, q, vbar, direction, dy, max(smoothing, 1e-12))
    return drive.interval_energy(fj - spring, vbar, direction, dy, 0.0)


def pointwise_cost(drive: SpindleDrive, spring, f_joint, vbar, directions, dy: float,
                   smoothing: float = 0.0, zero_tol: float = 1e-9):
    """Σ_phases [σ(ẏ) n_s T_m Δy + R I² Δy/v̄] at one interval: the part of eq. (7) that F_s changes."""
    total = 0.0
    for fj, v, d in zip(f_joint, vbar, directions):
        terms = drive.interval_energy(fj - spring, v, d, dy, smoothing, zero_tol)
        total = total + terms["motor_work"] + terms["joule"]
    return total


#: RK4 substeps of a coasting interval's motor-off motion (in the NLP and the ledger)
COAST_SUBSTEPS = 8
#: |F_m| [N] at or below which an interval's mean motor force counts as coasting (``detect_coasting``)
COAST_DETECT = 1e-3


def coast_interval(drive: SpindleDrive, loaded: bool, direction: float, y0: float, y1: float, z0, spring_at,
                   substeps: int = COAST_SUBSTEPS, rest: bool = False):
    """The motor-off motion from y0 to y1 starting with z0 = ẏ²/2 at y0: F_j = F_s exactly, i.e.

        dz/dy = ÿ = (F_s(y) − m g − F_f(ẏ)) / m̃,   F_f = μ_C σ(ẏ) + μ_v ẏ,  ẏ = σ √(2z)
        dt = |dy|/√(2z),   friction work = σ F_f |dy|

    (z as a function of position, whichever way the phase moves and whichever way y0 → y1 runs), by
    classic RK4 with ``substeps`` steps in ξ ∈ [0, 1]: y = y0 + (y1 − y0)ξ, or, from a rest point
    (``rest``: z0 = 0 at y0), y = y0 + (y1 − y0)ξ² so that dt/dξ stays finite (→ √(2|y1 − y0|/|ÿ|) at
    ξ = 0). Returns (z1, time, friction work); NumPy or CasADi (``z0`` and the spring may be symbols).
    On such an interval F_m = 0 identically: no motor work, no current, no Joule heat, only the overhead
    P_oh t (the constant-acceleration interpolation cannot do this: its viscous force and a linear
    spring vary inside the interval while ÿ does not)."""
    symbolic = isinstance(z0, (ca.SX, ca.MX)) or isinstance(spring_at(y0), (ca.SX, ca.MX))
    sqrt = ca.sqrt if symbolic else np.sqrt
    fabs = ca.fabs if symbolic else np.abs
    m_eff, span = drive.effective_mass(loaded), y1 - y0

    def rate(xi, x, first=False):
        """d(state)/dξ; the state is z, or from rest the speed w = √(2z) (dw/dξ = ÿ (dy/dξ)/w → √(2|ÿ Δy|)
        at ξ = 0: z itself would not leave 0 in the first RK4 stages)."""
        y = y0 + span * (xi**2 if rest else xi)
        dy = 2 * span * xi if rest else span
        v = 0.0 if first else (x if rest else sqrt(2 * x))
        f_static = drive.joint_force(0.0, direction * v, loaded, direction)  # m g + F_f
        friction = f_static - drive.mass(loaded) * drive.g
        acc = (spring_at(y) - f_static) / m_eff
        if first:
            return [sqrt(2 * fabs(acc * span)), sqrt(2 * abs(span) / fabs(acc)), 0.0]
        return [acc * dy / v if rest else acc * dy, fabs(dy) / v, direction * friction * abs(dy)]

    h = 1.0 / substeps
    state = [0.0 * z0 if rest else z0, 0.0, 0.0]
    for i in range(substeps):
        xi = i * h
        k1 = rate(xi, state[0], first=rest and i == 0)
        k2 = rate(xi + h / 2, state[0] + h / 2 * k1[0])
        k3 = rate(xi + h / 2, state[0] + h / 2 * k2[0])
        k4 = rate(xi + h, state[0] + h * k3[0])
        state = [x + h / 6 * (a + 2 * b + 2 * c + d) for x, a, b, c, d in zip(state, k1, k2, k3, k4)]
    if rest:
        return state[0] ** 2 / 2, state[1], state[2]
    return state[0], state[1], state[2]


def coast_ends(grid: PositionGrid, k: int, speeds) -> tuple[float, float, object, bool, object]:
    """(y_from, y_to, z_from, from rest, z_to) of coasting interval k: integrated from its rest end
    (the first and last intervals start and end at rest) or else forwards in y."""
    nodes, n = grid.nodes, grid.intervals
    if k == n - 1:
        return nodes[k + 1], nodes[k], speeds[k + 1] ** 2 / 2, True, speeds[k] ** 2 / 2
    return nodes[k], nodes[k + 1], speeds[k] ** 2 / 2, k == 0, speeds[k + 1] ** 2 / 2


def detect_coasting(f_motor, tol: float = COAST_DETECT) -> np.ndarray:
    """Intervals whose mean motor force is |F_m| ≤ ``tol``: where the solution coasts (p = q = 0 up to
    the barrier), to be re-solved as the exact motor-off motion."""
    return np.abs(np.asarray(f_motor, float)) <= tol


def _region_signs(f_joint, region: str):
    """σ(T_m,i) = σ(F_j,i − F_s) assumed inside a region (below both, between, above both)."""
    if region == "low":
        return [1.0, 1.0]
    if region == "high":
        return [-1.0, -1.0]
    upper = ca.sign(f_joint[0] - f_joint[1]) if isinstance(f_joint[0], (ca.SX, ca.MX)) else np.sign(
        f_joint[0] - f_joint[1])
    return [upper, -upper]


def optimal_interval_force(drive: SpindleDrive, f_joint, vbar, directions, dy: float,
                           candidates: str = "all", bounds: tuple[float, float] | None = None,
                           zero_tol: float = 1e-9):
    """The spring force minimizing the exact cost of one interval, both phases (eq. 8 + section IV-B).

    The cost is a convex quadratic between the kinks F_s = F_j,i (where T_m,i = 0 and, with σ(0) = 0,
    the no-load current vanishes: a local drop). Candidates: the kinks F_j,1, F_j,2 and the eq. (8)
    stationary point of the middle region ("paper": the three of section IV-B, which assume the optimum
    lies between the joint forces); "all" adds the stationary points of the two outer regions, and
    ``bounds`` (a spring-force limit) adds the bounds and drops candidates outside them. Candidates
    outside their own region are skipped. Works on NumPy arrays (vectorized) and CasADi expressions.
    """
    symbolic = isinstance(f_joint[0], (ca.SX, ca.MX))
    mn = ca.fmin if symbolic else np.minimum
    mx = ca.fmax if symbolic else np.maximum
    lo_j, hi_j = mn(f_joint[0], f_joint[1]), mx(f_joint[0], f_joint[1])
    speed = list(vbar)
    cands, valid = [f_joint[0], f_joint[1]], [True, True]
    regions = ["mid"] if candidates == "paper" else ["low", "mid", "high"]
    for region in regions:
        signs = _region_signs(f_joint, region)
        eff = [drive.transmission_factor(sg, d) for sg, d in zip(signs, directions)]
        f = eq8_spring_force(f_joint, speed, directions, eff, signs, drive.resistance,
                             drive.torque_constant, drive.ratio, drive.no_load_current)
        cands.append(f)
        inside = {"low": f < lo_j, "mid": (f > lo_j) * (f < hi_j), "high": f > hi_j}[region]
        valid.append(True if candidates == "paper" else inside)
    if bounds is not None:
        clip = (lambda v: ca.fmin(ca.fmax(v, bounds[0]), bounds[1])) if symbolic else (
            lambda v: np.clip(v, bounds[0], bounds[1]))
        cands[:2] = [clip(c) for c in cands[:2]]  # a kink beyond a bound: the bound (motor on)
        cands += [bounds[0] + 0 * lo_j, bounds[1] + 0 * lo_j]
        valid += [True, True]
        valid = [v * (c >= bounds[0] - 1e-12) * (c <= bounds[1] + 1e-12) for c, v in zip(cands, valid)]
    costs = [pointwise_cost(drive, c, f_joint, speed, directions, dy, 0.0, zero_tol) for c in cands]
    return best_candidate(cands, costs, valid)


@dataclass
class PluglessTranscription:
    """The plugless-arm cycle NLP on a shared position grid (see module docstring)."""

    drive: SpindleDrive
    grid: PositionGrid
    spring: str = "optimal"  # optimal | linear | none
    formulation: str = "joint"  # joint | reduced (optimal spring only)
    limits: Limits = field(default_factory=Limits)
    candidates: str = "all"
    min_speed: float = 1e-4  # interior node speeds [m/s]: keeps Δt = Δy/v̄ finite
    #: phase name -> bool per interval: intervals moved by the exact motor-off motion (:func:`coast_interval`)
    coasting: dict | None = None

    def coast_mask(self, name: str) -> np.ndarray:
        if not self.coasting or name not in self.coasting:
            return np.zeros(self.grid.intervals, bool)
        return np.asarray(self.coasting[name], bool)

    def coast_spring_intervals(self) -> np.ndarray:
        """Intervals whose spring force is an NLP variable in ``reduced`` because a phase coasts there."""
        return np.flatnonzero(self.coast_mask("down") | self.coast_mask("up"))

    def spring_function(self, spring):
        """F_s(y) as the transcription defines it (NumPy, or CasADi for a symbolic interval vector): the
        fixed spring's formula, or piecewise constant on the intervals."""
        if self.spring == "linear":
            return lambda y, k=None: linear_spring_force(self.drive, self.grid, y)
        if self.spring == "none":
            return lambda y, k=None: 0.0 * np.asarray(y, float)
        return lambda y, k: spring[k]

    def fixed_spring(self) -> np.ndarray:
        """Interval spring values of a fixed spring (midpoint values)."""
        if self.spring == "linear":
            return linear_spring_force(self.drive, self.grid, self.grid.midpoints)
        return np.zeros(self.grid.intervals)

    def build(self, smoothing: float = 0.0) -> NlpProblem:
        """The NLP. ``smoothing`` δ (joint only) smooths σ(T_m); reduced and fixed springs are exact."""
        n, dy = self.grid.intervals, self.grid.dy
        b = NlpBuilder("SX")
        vmax = self.limits.speed if self.limits.speed is not None else np.inf
        speeds = {}
        for name, _, _ in PHASES:
            lb = np.full(n + 1, self.min_speed)
            ub = np.full(n + 1, vmax)
            lb[[0, -1]] = ub[[0, -1]] = 0.0
            speeds[name] = b.variable(f"speed_{name}", n + 1, lb=lb, ub=ub, init=0.5)
        kin = {name: phase_forces(self.drive, speeds[name], dy, loaded, d) for name, loaded, d in PHASES}
        spring = self._spring_expr(b, kin, dy)
        coast_time = self._add_coasting(b, speeds, spring)
        self._add_objective_and_limits(b, kin, spring, smoothing, coast_time)
        return b.build()

    def _add_coasting(self, b: NlpBuilder, speeds: dict, spring) -> dict:
        """Coasting intervals: the node speeds joined by the exact motor-off motion (one equality per
        interval, z_{k+1} = Φ(z_k)); returns each phase's time on them (the only energy: P_oh t)."""
        out = {}
        spring_at = self.spring_function(spring)
        for name, loaded, d in PHASES:
            idx = np.flatnonzero(self.coast_mask(name))
            out[name] = 0.0
            if idx.size == 0:
                continue
            s, gaps, times = speeds[name], [], []
            for k in idx:
                y_from, y_to, z_from, rest, z_to = coast_ends(self.grid, int(k), s)
                z1, t, _ = coast_interval(self.drive, loaded, d, y_from, y_to, z_from,
                                          lambda y, k=k: spring_at(y, k), rest=rest)
                gaps.append(z_to - z1)
                times.append(t)
            b.constraint(f"coast_{name}", ca.vertcat(*gaps))
            out[name] = ca.sum1(ca.vertcat(*times))
        return out

    def _spring_expr(self, b: NlpBuilder, kin: dict, dy: float):
        if self.spring != "optimal":
            return ca.DM(self.fixed_spring())
        fmax = self.limits.spring_force
        if self.formulation == "joint":
            lim = np.inf if fmax is None else fmax
            return b.variable("spring_force", self.grid.intervals, lb=-lim, ub=lim, init=12.0)
        dirs = [d for _, _, d in PHASES]
        bounds = None if fmax is None else (-fmax, fmax)
        values = [optimal_interval_force(self.drive, [kin["down"][2][k], kin["up"][2][k]],
                                         [kin["down"][0][k], kin["up"][0][k]], dirs, dy,
                                         self.candidates, bounds)
                  for k in range(self.grid.intervals)]
        coast = self.coast_spring_intervals()
        if coast.size:  # where a phase coasts, F_s is what keeps it motor-off: a variable (its ODE fixes it)
            lim = np.inf if fmax is None else fmax
            free = b.variable("coast_spring", coast.size, lb=-lim, ub=lim, init=12.0)
            for i, k in enumerate(coast):
                values[k] = free[i]
        return ca.vertcat(*values)

    def _add_objective_and_limits(self, b: NlpBuilder, kin: dict, spring, smoothing: float,
                                  coast_time: dict | None = None) -> None:
        dy, lim, total = self.grid.dy, self.limits, 0.0
        split = self.formulation == "joint" or self.spring != "optimal"
        for name, _, d in PHASES:
            vbar, acc, fj = kin[name]
            coast = self.coast_mask(name)
            moving = np.flatnonzero(~coast)
            p = q = None
            if split:  # motor force as p − q (exact efficiency switch), no-load on/off smoothed by δ
                n = self.grid.intervals
                ub = np.where(coast, 0.0, np.inf)  # coasting: the motor is off (p = q = 0)
                p = b.variable(f"motoring_{name}", n, lb=0.0, ub=ub, init=np.where(coast, 0.0, 1.0))
                q = b.variable(f"generating_{name}", n, lb=0.0, ub=ub, init=np.where(coast, 0.0, 1.0))
                b.constraint(f"motor_force_{name}", (d * (fj - spring) - (p - q))[moving.tolist()])
            terms = phase_energy(self.drive, dy, d, split, fj, vbar, spring, p, q, smoothing)
            keep = ca.DM((~coast).astype(float))
            total = total + ca.sum1(keep * (terms["motor_work"] + terms["joule"]
                                            + self.drive.overhead_power * terms["time"]))
            if coast_time is not None:
                total = total + self.drive.overhead_power * coast_time[name]
            if lim.acceleration is not None:
                b.constraint(f"accel_{name}", acc, -lim.acceleration, lim.acceleration)
            if lim.voltage is not None:
                u = self.drive.voltage(terms["current"], d * vbar)
                b.constraint(f"voltage_{name}", u, -lim.voltage, lim.voltage)
        b.objective = total

    def initial_guess(self, nlp: NlpProblem, rng: np.random.Generator) -> np.ndarray:
        """A random start: per phase a smooth speed bump with random peak and skew, a random spring level."""
        y = (self.grid.nodes - self.grid.lo) / (self.grid.hi - self.grid.lo)
        vcap = self.limits.speed if self.limits.speed is not None else 3.0
        values = {}
        for name, _, _ in PHASES:
            peak, skew = rng.uniform(0.2, 1.0) * min(vcap, 3.0), rng.uniform(0.6, 1.6)
            shape = np.sin(np.pi * y**skew) ** 0.7
            values[f"speed_{name}"] = np.maximum(peak * shape, 0.0)
            values[f"speed_{name}"][1:-1] = np.maximum(values[f"speed_{name}"][1:-1], 2 * self.min_speed)
        if "spring_force" in nlp.x_blocks:
            fj = [self.drive.mass(loaded) * self.drive.g for _, loaded, _ in PHASES]
            level = rng.uniform(min(fj), max(fj))
            if self.limits.spring_force is not None:
                level = float(np.clip(level, -self.limits.spring_force, self.limits.spring_force))
            values["spring_force"] = np.full(self.grid.intervals, level)
        x = nlp.pack(values)
        if "motoring_down" in nlp.x_blocks:
            x = self.consistent_split(nlp, x)
        return x

    def consistent_split(self, nlp: NlpProblem, x: np.ndarray, margin: float = 1e-3) -> np.ndarray:
        """Set p, q of a start to the positive and negative parts of σ(ẏ)F_m of its trajectory."""
        v = nlp.unpack(x)
        spring = self.spring_values(v)
        values = {}
        for name, loaded, d in PHASES:
            fj = phase_forces(self.drive, np.asarray(v[f"speed_{name}"]), self.grid.dy, loaded, d)[2]
            fm = d * (fj - spring)
            values[f"motoring_{name}"] = np.maximum(fm, 0) + margin
            values[f"generating_{name}"] = np.maximum(-fm, 0) + margin
        return nlp.pack(values, base=x)

    def spring_values(self, values: dict) -> np.ndarray:
        """Interval spring forces of a solution: the variables (joint), eq. (8) (reduced) or fixed."""
        if self.spring != "optimal":
            return self.fixed_spring()
        if self.formulation == "joint":
            return np.asarray(values["spring_force"], float)
        spring = self.exact_optimal_spring(values["speed_down"], values["speed_up"])
        coast = self.coast_spring_intervals()
        if coast.size:
            spring[coast] = np.asarray(values["coast_spring"], float)
        return spring

    def exact_optimal_spring(self, speed_down, speed_up) -> np.ndarray:
        """Eq. (8) with the candidate check on the exact model for a given trajectory (NumPy)."""
        dy, fmax = self.grid.dy, self.limits.spring_force
        kd = phase_forces(self.drive, np.asarray(speed_down, float), dy, True, -1.0)
        ku = phase_forces(self.drive, np.asarray(speed_up, float), dy, False, 1.0)
        return optimal_interval_force(self.drive, [kd[2], ku[2]], [kd[0], ku[0]], [-1.0, 1.0], dy,
                                      self.candidates, None if fmax is None else (-fmax, fmax))


def exact_ledger(drive: SpindleDrive, grid: PositionGrid, speed_down, speed_up, spring,
                 zero_tol: float = 1e-9, coasting: dict | None = None, spring_at=None) -> dict:
    """Table II measures of one cycle on the exact model, on the transcription's own quadrature
    (interval values × Δy; :mod:`springocp.analysis.ledgers` defines the measures), and per phase
    the interval trajectory: times, speeds, accelerations, joint and motor forces, torque, current,
    voltage. ``coasting`` (phase name -> bool per interval) marks the intervals moved by the exact
    motor-off motion (:func:`coast_interval` with the spring ``spring_at(y)``, default piecewise
    constant): F_m = 0 there, their time and friction work from that motion."""
    dy, spring = grid.dy, np.asarray(spring, float)
    nodes = grid.nodes
    if spring_at is None:
        def spring_at(y, k=None):
            return spring[np.clip(np.searchsorted(nodes, y, side="right") - 1, 0, spring.size - 1)]
    raw, phases = ledgers.empty_raw(), {}
    for (name, loaded, d), s in zip(PHASES, (speed_down, speed_up)):
        s = np.asarray(s, float)
        coast = np.zeros(grid.intervals, bool) if not coasting or name not in coasting else (
            np.asarray(coasting[name], bool))
        vbar, acc, fj = phase_forces(drive, s, dy, loaded, d)
        fm = np.where(coast, 0.0, fj - spring)
        part, terms = ledgers.phase_integrals(drive, fm, vbar, d, np.where(coast, 0.0, dy), zero_tol,
                                              friction_speed=position_mean_speed(s))
        dt = terms["time"] * dy
        for k in np.flatnonzero(coast):
            y_from, y_to, z_from, rest, _ = coast_ends(grid, int(k), s)
            _, t, work = coast_interval(drive, loaded, d, y_from, y_to, z_from, lambda y, k=k: spring_at(y, k),
                                        rest=rest)
            dt[k] = t
            part["time"] += t
            part["friction_loss"] += work
        ledgers.add_into(raw, part)
        phases[name] = {"t": np.concatenate([[0.0], np.cumsum(dt)]), "speed": s, "coasting": coast,
                        "accel": acc, "f_joint": fj, "f_motor": fm, "torque": terms["torque"],
                        "current": terms["current"], "voltage": drive.voltage(terms["current"], d * vbar),
                        "vbar": vbar, "time": float(np.sum(dt))}
    return ledgers.table_measures(drive, raw) | {"phases": phases}


@dataclass
class PaperTranscription:
    """The paper's own trajectory parameterization (van der Spaa et al. 2019, section IV-C).

    Per motion, ÿ/ẏ is piecewise linear in position over ``segments`` segments (node values g are the
    NLP variables, a ``nodal`` spring basis serves as the hat functions). Since dẏ/dy = ÿ/ẏ, the speed
    along the path is u(σ) = ∫₀^σ g dσ' (σ the distance travelled), computed on a fine grid of half steps
    Δy/2 (exact for piecewise-linear g); speed and acceleration are clipped at |ẏ| ≥ ε. Time and the
    energy terms of eq. (7) are integrated by RK4 with step Δy (Simpson's rule: the rates do not depend
    on the state). The spring force is eliminated pointwise by eq. (8) with the candidate check at every
    fine position, the same for both motions. End conditions: u(end) = 0 (then ÿ = g u = 0 as well).
    """

    drive: SpindleDrive
    lo: float = 0.0
    hi: float = 1.0
    segments: int = 16
    step: float = 1e-3
    eps: float = 1e-3
    candidates: str = "paper"
    limits: Limits = field(default_factory=Limits)
    spring: str = "optimal"  # optimal (eq. 8 at every fine position) | linear | none

    @property
    def fine(self) -> np.ndarray:
        """Distance travelled at the RK4 stage points (half steps)."""
        n = int(round((self.hi - self.lo) / self.step))
        return np.linspace(0.0, self.hi - self.lo, 2 * n + 1)

    def _phase(self, g, loaded: bool, direction: float):
        from springocp.model.springs import make_spring_basis

        length = self.hi - self.lo
        sigma = self.fine
        psi = make_spring_basis("nodal", 0.0, length, intervals=self.segments).evaluate(sigma)
        rate = ca.mtimes(ca.DM(psi), g)  # ÿ/ẏ at the fine points
        h = sigma[1] - sigma[0]
        u = ca.vertcat(0, ca.cumsum((rate[:-1] + rate[1:]) * h / 2))  # exact: g is linear between points
        speed = ca.fmax(u, self.eps)
        acc = direction * rate * speed
        y = self.lo + sigma if direction > 0 else self.hi - sigma
        fj = self.drive.joint_force(acc, direction * speed, loaded, direction, position=y)
        return u, speed, acc, fj

    def build(self) -> tuple[NlpProblem, dict]:
        b = NlpBuilder("SX")
        gd = b.variable("rate_down", self.segments + 1, init=0.0)
        gu = b.variable("rate_up", self.segments + 1, init=0.0)
        ud, sd, ad, fd = self._phase(gd, True, -1.0)
        uu, su, au, fu = self._phase(gu, False, 1.0)
        # The down motion starts at the top: reverse it so index i is position lo + σ_i for both.
        rev = list(range(sd.shape[0] - 1, -1, -1))
        sd, ad, fd = sd[rev], ad[rev], fd[rev]
        fmax = self.limits.spring_force
        bounds = None if fmax is None else (-fmax, fmax)
        h = self.fine[1] - self.fine[0]
        simpson = np.ones(self.fine.size)
        simpson[1:-1:2], simpson[2:-1:2] = 4.0, 2.0
        simpson *= h / 3
        if self.spring == "optimal":
            spring = optimal_interval_force(self.drive, [fd, fu], [sd, su], [-1.0, 1.0], 1.0, self.candidates,
                                            bounds)
        else:
            grid = PositionGrid(self.lo, self.hi, 1)
            fixed = linear_spring_force(self.drive, grid, self.lo + self.fine) if self.spring == "linear" else (
                np.zeros(self.fine.size))
            spring = ca.DM(fixed)
        total, pieces = 0.0, {}
        for name, f, s, d in (("down", fd, sd, -1.0), ("up", fu, su, 1.0)):
            terms = self.drive.interval_energy(f - spring, s, d, 1.0)
            rate = terms["motor_work"] + terms["joule"] + self.drive.overhead_power * terms["time"]
            total = total + ca.dot(ca.DM(simpson), rate)
            pieces[name] = terms
        b.objective = total
        b.constraint("end_speed_down", ud[-1])
        b.constraint("end_speed_up", uu[-1])
        self._add_limits(b, {"down": (sd, ad, pieces["down"], -1.0), "up": (su, au, pieces["up"], 1.0)})
        outputs = {"spring": spring, "speed_down": sd, "speed_up": su, "f_down": fd, "f_up": fu,
                   "simpson": simpson, "pieces": pieces}
        return b.build(), outputs

    def _add_limits(self, b: NlpBuilder, phases: dict) -> None:
        lim = self.limits
        for name, (s, a, terms, d) in phases.items():
            coarse = slice(0, None, 20)  # every 10 mm: limits on the fine grid would only add rows
            if lim.speed is not None:
                b.constraint(f"speed_{name}", s[coarse], -np.inf, lim.speed)
            if lim.acceleration is not None:
                b.constraint(f"accel_{name}", a[coarse], -lim.acceleration, lim.acceleration)
            if lim.voltage is not None:
                u = self.drive.voltage(terms["current"], d * s)
                b.constraint(f"voltage_{name}", u[coarse], -lim.voltage, lim.voltage)

    def initial_guess(self, nlp: NlpProblem, rng: np.random.Generator) -> np.ndarray:
        """Random ÿ/ẏ nodes of a feasible motion: the speed u(σ) = 4 u_max σ(1 − σ) (ÿ/ẏ linear, ends
        at rest) with a random peak, plus random node perturbations that keep ∫g = 0 and u > 0."""
        n, values = self.segments + 1, {}
        sigma = np.linspace(0.0, 1.0, n)
        if rng.random() < 0.5:
            return self._wild_guess(nlp, rng)
        for name in ("rate_down", "rate_up"):
            cap = self.limits.speed
            peak = np.exp(rng.uniform(np.log(0.3), np.log(12.0))) if cap is None else rng.uniform(0.2, 1.0) * cap
            base = 4 * peak * (1 - 2 * sigma) / (self.hi - self.lo)
            for scale in (0.5, 0.25, 0.1, 0.0):
                g = base + scale * 4 * peak * rng.normal(size=n)
                g -= np.sum(g[1:] + g[:-1]) / 2 / (n - 1)  # ∫g dσ = 0: the motion ends at rest
                u = np.concatenate([[0.0], np.cumsum((g[1:] + g[:-1]) / 2 / (n - 1))])
                if np.all(u[1:-1] > 0):
                    break
            values[name] = g
        return nlp.pack(values)

    def _wild_guess(self, nlp: NlpProblem, rng: np.random.Generator) -> np.ndarray:
        """Uniformly random nodes around an accelerate-decelerate ramp (∫g = 0), as random as the
        paper's draws: many are infeasible crawls (|ẏ| clipped at ε) that the solver must repair."""
        n, values = self.segments + 1, {}
        for name in ("rate_down", "rate_up"):
            g = rng.uniform(-1, 1, n) * rng.uniform(1, 20)
            g = g - np.mean(g) + np.linspace(1, -1, n) * rng.uniform(1, 10)
            values[name] = g - (np.sum(g[1:] + g[:-1]) / 2) / (n - 1)
        return nlp.pack(values)

    def ledger(self, nlp: NlpProblem, outputs: dict, x: np.ndarray) -> dict:
        """Table II measures of a solution, on the parameterization's own RK4 (Simpson) quadrature."""
        fn = ca.Function("paper_eval", [nlp.x], [outputs["spring"], outputs["speed_down"], outputs["speed_up"],
                                                 outputs["f_down"], outputs["f_up"]])
        spring, sd, su, fd, fu = (np.asarray(v).ravel() for v in fn(x))
        raw = ledgers.empty_raw()
        for f, s, d in ((fd, sd, -1.0), (fu, su, 1.0)):
            ledgers.add_into(raw, ledgers.phase_integrals(self.drive, f - spring, s, d, outputs["simpson"])[0])
        return ledgers.table_measures(self.drive, raw) | {"spring": spring, "speed_down": sd, "speed_up": su,
                                                     "position": self.lo + self.fine}
