# Haddadin et al. 2011, Table 1 case B: PT1 motor + SEA, analytical (switching function eq. 11).
# Link and spring as case A (M = 1 kg m^2, K_J = 100 N m/rad, omega = 10 rad/s). The paper prints no
# motor values: B = 0.1 kg m^2 and K_P = 2 N m s/rad give a velocity time constant B/K_P = 50 ms,
# large enough to shift the switching times visibly against case A (the lag of Fig. 4).
kind: elastic_joint
name: haddadin_2011_case_b
description: PT1 velocity-controlled motor, linear spring, max link speed at t_f = 4 pi/omega
link: {inertia: 1.0}
motor: {model: pt1, velocity_max: 1.0, inertia: 0.1, kp: 2.0}
joint: {model: linear, stiffness: 100.0}
horizon: {half_periods: 4}
formulation: collocation
collocation: {method: hermite_simpson, intervals: 400}
switching:
  motor: {arcs: 4, first: min}
  durations: [0.27, 0.314, 0.314, 0.36]
  steps_per_arc: 40
