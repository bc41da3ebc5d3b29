# A planar two-link arm (problems/robots/two_link_planar.urdf: upper arm 0.5 m / 2 kg, forearm 0.4 m /
# 1 kg, moving in the horizontal plane) whose joints are series-elastic, each driven by a PT2
# position-controlled motor (Haddadin et al. 2011, Table 2 case C, eq. 37) commanded in velocity,
# |theta_dot_d| <= 3 rad/s. It throws: maximize the hand's speed at a free release time, from rest.
# Haddadin's question on a real arm; no paper prints these values, ours are:
#   springs K = 100 N m/rad (shoulder, omega = 12.2 rad/s with the arm stretched) and 10 N m/rad
#   (elbow, omega = 13.7 rad/s on the forearm alone), deflections |phi| <= 0.3 rad,
#   motors B = 0.1 kg m^2, K_P = 40 N m/rad, K_D = 2.8 N m s/rad (case C's, damping 0.7).
# Checks (tests/test_two_link_sea_throw.py): with the elbow locked it is the one-joint case of
# kind: elastic_joint (and case A's 2k theta_dot_max with a velocity source); collocation and switching
# times agree; the elastic arm beats the rigid-joint bound (metric rigid_hand_speed_bound).
kind: system
name: two_link_sea_throw
description: Two-link SEA arm with PT2 motors, max hand speed at a free release time
robot: {urdf: robots/two_link_planar.urdf, gravity: [0.0, 0.0, -9.81]}
actuation:
  - joint: shoulder
    actuator: {model: pt2, velocity_max: 3.0, inertia: 0.1, kp: 40.0, kd: 2.8}
    series: {model: linear, stiffness: 100.0, deflection_max: 0.3}
  - joint: elbow
    actuator: {model: pt2, velocity_max: 3.0, inertia: 0.1, kp: 40.0, kd: 2.8}
    series: {model: linear, stiffness: 10.0, deflection_max: 0.3}
phases:
  - duration: {final_time_min: 0.2, final_time_max: 1.0}
cost:
  - {term: final_frame_speed, frame: hand}
# The robot's limits apply by default under every transcription; this file opts out of the URDF's
# position, velocity (10 rad/s) and effort limits, said here and in result.json details.robot_limits: the
# closed-form checks of tests/test_two_link_sea_throw.py exceed them by design (locked elbow, velocity
# source: the shoulder at 12 rad/s; no deflection limits: hand 18.9 m/s).
# With them (--set "constraints={}") the throw reaches 8.827 m/s, the elbow at its 10 rad/s limit
# (measured: 1711 iterations, the between-node refinement 8.7e-4 short of its 1e-4 tolerance after 6 rounds).
constraints: {use_robot_limits: false, use_joint_limits: false}
transcription:
  method: collocation
  # resonant: each command by the linear-case law of eq. 10 at its joint's omega (the zero start is a
  # stationary point of a speed objective)
  collocation: {method: hermite_simpson, intervals: 150, initial_guess: resonant}
