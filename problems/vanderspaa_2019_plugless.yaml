# van der Spaa, Wolfslag & Wisse 2019, section IV: the plugless pick-and-place arm. A 1 kg package is
# carried down from 1 m to 0 m and the empty gripper returns; one NLP over both motions with position as
# the independent variable on one shared grid, the cycle time free, the spring F_s(y) shared.
# Fields and the reading of Table I: docs/vanderspaa_2019.md.
#   (a) the model as printed:          springocp solve problems/vanderspaa_2019_plugless.yaml
#   (b) the paper's parameterization:  --set transcription=paper
#   (c) documented physical limits:    --set limits.enabled=true
#   springs / formulations:            --set spring=linear | none ; --set formulation=reduced
kind: spindle_cycle
name: vanderspaa_2019_plugless
description: Plugless spindle arm, Table II of van der Spaa et al. 2019
drive:                      # Table I, SI units
  m_package: 1.0
  m_gripper: 0.20
  m_slider: 0.65
  ratio: 157.0              # n_s [rad/m]
  j_spindle: 519.0e-6       # J_s [kg m^2] (519 kg mm^2)
  j_motor: 306.0e-6         # J_m [kg m^2]
  eta_forward: 0.89
  eta_backward: 0.87
  mu_coulomb: 0.2           # [N] on the slider (Table I prints N m: see the doc)
  mu_viscous: 0.05          # [N s/m] on the slider (Table I prints N m s/rad)
  friction_side: slider     # or motor: the literal units, reflected through n_s
  no_load_current: 0.538    # [A]
  torque_constant: 71.1e-3  # k_t [N m/A]
  resistance: 0.343         # R [Ohm]
  overhead_power: 4.0       # P_oh [W]
task: {bottom: 0.0, top: 1.0}
spring: optimal             # optimal | linear (the paper's: balanced loaded at the bottom, empty at the top) | none
formulation: joint          # joint (F_s at the grid intervals are NLP variables) | reduced (eq. 8 eliminates them)
transcription: position     # position (shared grid) | paper (16 segments of ydd/yd per motion, RK4 at 1 mm)
candidates: all             # eq. 8 candidate check: all regions + kinks, or paper (the three of IV-B)
grid:
  intervals: 50
  min_speed: 1.0e-4
  continuation: [1.0, 0.1, 0.01, 1.0e-3, 1.0e-4]   # smoothing widths [N] of the no-load on/off
paper: {segments: 16, step: 1.0e-3, eps: 1.0e-3}
limits:                     # option (c): a 24 V supply, 1.5 m/s spindle, 100 N spring, 10 m/s^2
  enabled: false
  voltage: 24.0
  speed: 1.5
  spring_force: 100.0
  acceleration: 10.0
multistart: {starts: 4, seed: 0, workers: 2}
check: {rk4_step: 1.0e-3, motor_off_tolerance: 1.0e-6, rk4_motor_off_tolerance: 1.0e-9}
solver: {max_iter: 1000, tol: 1.0e-8}
