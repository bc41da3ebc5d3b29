# The two-link throw of two_link_sea_throw.yaml made variable-stiffness, with the stiffness priced (issue 23
# item 2): each joint's series spring has K(t) moved by a stiffness actuator (its shaft angle s sets
# K = K_min + gain·s; K a state, its rate K̇ the control), and DC drives on both the PT2 motors and the
# adjusters. Maximize the hand speed at release minus weight × the drives' electrical energy (motors +
# adjusters), so the optimizer pays for every stiffening.
# No paper prints these values; chosen:
#   robot, PT2 motors (B 0.1 kg m², K_P 40, K_D 2.8, |θ̇_d| <= 3 rad/s) and |φ| <= 0.3 rad: as two_link_sea_throw;
#   K in [20, 200] N m/rad (shoulder) and [2, 20] N m/rad (elbow), around that file's 100 and 10, starting
#     at K_min (stiffness_initial default);
#   adjusters: the whole range in about 0.2 s (rate_max 1000 and 100 N m/rad/s) over 6 rad of shaft travel
#     (gain 30 and 3 N m/rad per rad): |τ_s| = gain·½φ² <= 1.35 and 0.135 N m, ω_s <= 33 rad/s;
#   motor drives (as docs/energy.md's issue-23 numbers): k_t 0.1 N m/A, R 0.5 Ω, I₀ 0.2 A, n 50,
#     η 0.9 / 0.85; adjuster drives: a smaller motor, k_t 0.05 N m/A, R 1 Ω, I₀ 0.05 A, n 10, η 0.8 / 0.7,
#     σ(ω_s) of its no-load current smoothed over 0.5 rad/s (1.5 % of its 33 rad/s; the default 0.02 took
#     2260 IPOPT iterations to a worse local optimum, -9.4773, this 809 to -9.5239);
#   cost weight 0.05 per J, so that both terms matter: measured 11.76 m/s for 44.8 J of electrical energy,
#     against 12.02 m/s for 55.5 J with weight 0 (speed alone) and 11.22 m/s for 37.7 J with 0.1
#     (tests/test_stiffness_actuator.py re-measures the weight-0 solve);
#   duration fixed at 0.6 s and 40 intervals: coarse, to solve in well under a minute.
# The robot's velocity and effort limits are opted out of, as in two_link_sea_throw.yaml (its measured
# closed forms exceed them); the deflection and stiffness ranges are kept.
kind: system
name: two_link_vsa_throw_electrical
description: Two-link variable-stiffness arm with stiffness actuators and DC drives, max hand speed minus electrical energy
robot: {urdf: robots/two_link_planar.urdf, gravity: [0.0, 0.0, -9.81]}
actuation:
  - joint: shoulder
    actuator: {model: pt2, velocity_max: 3.0, inertia: 0.1, kp: 40.0, kd: 2.8}
    series:
      model: variable_linear
      stiffness_min: 20.0
      stiffness_max: 200.0
      deflection_max: 0.3
      stiffness_actuator:
        rate_max: 1000.0
        gain: 30.0
        drive:
          motor: {torque_constant: 0.05, resistance: 1.0, no_load_current: 0.05}
          transmission: {ratio: 10.0, eta_forward: 0.8, eta_backward: 0.7}
          velocity_smoothing: 0.5
    drive:
      motor: {torque_constant: 0.1, resistance: 0.5, no_load_current: 0.2}
      transmission: {ratio: 50.0, eta_forward: 0.9, eta_backward: 0.85}
  - joint: elbow
    actuator: {model: pt2, velocity_max: 3.0, inertia: 0.1, kp: 40.0, kd: 2.8}
    series:
      model: variable_linear
      stiffness_min: 2.0
      stiffness_max: 20.0
      deflection_max: 0.3
      stiffness_actuator:
        rate_max: 100.0
        gain: 3.0
        drive:
          motor: {torque_constant: 0.05, resistance: 1.0, no_load_current: 0.05}
          transmission: {ratio: 10.0, eta_forward: 0.8, eta_backward: 0.7}
          velocity_smoothing: 0.5
    drive:
      motor: {torque_constant: 0.1, resistance: 0.5, no_load_current: 0.2}
      transmission: {ratio: 50.0, eta_forward: 0.9, eta_backward: 0.85}
phases:
  - duration: {final_time: 0.6}
cost:
  - {term: final_frame_speed, frame: hand}
  - {term: electrical_energy, weight: 0.05}
constraints: {use_robot_limits: false, use_joint_limits: false}
transcription:
  method: collocation
  collocation: {method: hermite_simpson, intervals: 40, initial_guess: resonant}
