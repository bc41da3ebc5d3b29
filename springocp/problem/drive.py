"""Schema of a drive: a DC motor behind a lossy transmission (van der Spaa et al. 2019, Table I, eqs. 6–7).

```yaml
drive:
  motor: {torque_constant: 0.13, resistance: 0.35, no_load_current: 0.3, rotor_inertia: 1.2e-5}
  transmission: {ratio: 101, eta_forward: 0.85, eta_backward: 0.80, inertia: 0.0}
  armature: true        # add the reflected inertia (J_m + J_t) n² to the joint (Pinocchio armature)
  power_smoothing: 1.0       # δ_P [W] of the motoring/generating switch σ(τ q̇) (eq. 6)
  velocity_smoothing: 0.02   # δ_v [rad/s] of σ(q̇) in the no-load current
```
Units: k_t N m/A, R Ω, I₀ A, inertias kg m² at the motor, n rad/rad (m⁻¹ for a spindle).
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field

from springocp.problem.common import NonNegativeFloat, PositiveFloat, Strict


class MotorSpec(Strict):
    """A permanent-magnet DC motor."""

    torque_constant: PositiveFloat
    resistance: PositiveFloat
    no_load_current: NonNegativeFloat = 0.0
    rotor_inertia: NonNegativeFloat = 0.0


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
