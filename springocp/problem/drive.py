"""Schema of a drive: a DC motor behind a lossy transmission (van der Spaa et al. 2019, Table I, eqs. 6–7).

```yaml
drive:
  motor: {torque_constant: 0.13, resistance: 0.35, no_load_current: 0.3, rotor_inertia: 1.2e-5,
          speed_max: 600.0, torque_max: 0.8, torque_rms_max: 0.25}   # limits: optional, none by default
  transmission: {ratio: 101, eta_forward: 0.85, eta_backward: 0.80, inertia: 0.0}
  armature: true        # add the reflected inertia (J_m + J_t) n² to the joint (Pinocchio armature)
  power_smoothing: 1.0       # δ_P [W] of the motoring/generating switch σ(τ q̇) (eq. 6)
  velocity_smoothing: 0.02   # δ_v [rad/s] of σ(q̇) in the no-load current
```
Units: k_t N m/A, R Ω, I₀ A, inertias kg m² at the motor, n rad/rad (m⁻¹ for a spindle); the motor's
limits at the motor shaft: speed rad/s, torques N m (docs/motor_limits.md).
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field

from springocp.problem.common import NonNegativeFloat, PositiveFloat, Strict


class MotorSpec(Strict):
    """A permanent-magnet DC motor, and optionally its datasheet limits at the motor shaft.

    The limits follow the conventions of motor catalogues (e.g. the maxon DC motor catalogue's
    "operating range" diagrams and data lines: *max. permissible speed*, the short-term / peak torque,
    and the *nominal (max. continuous) torque* whose thermal limit is an RMS value over the duty cycle):

    ``speed_max`` [rad/s]: |ω_m| ≤ ω_max, ω_m = n q̇ (the catalogue gives rpm: ω = 2π rpm/60);
    ``torque_max`` [N m]: |T_m| ≤ T_peak, T_m = τ/(C n) the motor torque of eq. (6) of van der Spaa et al.
    (2019) that delivers the joint torque τ;
    ``torque_rms_max`` [N m]: √((1/T)∫T_m² dt) ≤ T_cont over the motion (the continuous torque a winding
    dissipates I²R for, I ≈ T_m/k_t: the thermal limit as an RMS over the cycle).

    ``None`` (default): no limit. Which transcriptions enforce them: docs/motor_limits.md."""

    torque_constant: PositiveFloat
    resistance: PositiveFloat
    no_load_current: NonNegativeFloat = 0.0
    rotor_inertia: NonNegativeFloat = 0.0
    speed_max: PositiveFloat | None = None
    torque_max: PositiveFloat | None = None
    torque_rms_max: PositiveFloat | None = None

    def limits(self) -> dict:
        """The limits the file sets, by field name (none: {})."""
        return {k: getattr(self, k) for k in MOTOR_LIMITS if getattr(self, k) is not None}


#: the optional motor limits of :class:`MotorSpec`, in the order rows are built
MOTOR_LIMITS = ("speed_max", "torque_max", "torque_rms_max")


class TransmissionSpec(Strict):
    """A transmission of ratio n with forward / backward efficiencies η, η' ∈ (0, 1]."""

    ratio: PositiveFloat
    eta_forward: Annotated[float, Field(gt=0, le=1)] = 1.0
    eta_backward: Annotated[float, Field(gt=0, le=1)] = 1.0
    inertia: NonNegativeFloat = 0.0


class FrictionSpec(Strict):
    """Coulomb and viscous friction F_f = μ_C σ(q̇) + μ_v q̇, on the joint side (``side: joint``: N or N m,
    N s/m or N m s/rad) or literally at the motor (``side: motor``, reflected through n)."""

    coulomb: NonNegativeFloat = 0.0
    viscous: NonNegativeFloat = 0.0
    side: Literal["joint", "motor"] = "joint"


class DriveSpec(Strict):
    """``drive:`` the motor and transmission of one joint, their friction and the drive's overhead power
    (electronics, brakes: P_oh of van der Spaa et al. 2019, eq. 7)."""

    motor: MotorSpec
    transmission: TransmissionSpec
    friction: FrictionSpec | None = None
    overhead_power: NonNegativeFloat = 0.0
    armature: bool = True
    power_smoothing: PositiveFloat = 1.0
    velocity_smoothing: PositiveFloat = 0.02
