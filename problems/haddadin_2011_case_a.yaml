# Haddadin et al. 2011, Table 1 case A: velocity source + SEA (constant stiffness), analytical.
# The paper prints no numbers for the theory cases; M = 1 kg m^2 and K_J = 100 N m/rad give
# omega = 10 rad/s, and theta_dot_max = 1 rad/s makes q_dot(t_f) read directly as the speed gain.
# Analytic optimum at t_f = k pi / omega: q_dot(t_f) = 2 k theta_dot_max (here k = 4: 8 rad/s).
kind: elastic_joint
name: haddadin_2011_case_a
description: Velocity source driving a link through a linear spring; max link speed at t_f = 4 pi/omega
link: {inertia: 1.0}
motor: {model: velocity_source, velocity_max: 1.0}
joint: {model: linear, stiffness: 100.0}
horizon: {half_periods: 4}
formulation: collocation
collocation: {method: hermite_simpson, intervals: 400}
# For --set formulation=switching_times: the resonant rectangle of eq. 10, one arc per half period
# (initial durations deliberately off the analytic pi/omega = 0.314 s).
switching:
  motor: {arcs: 4, first: min}   # last arc at +theta_dot_max (eq. 10)
  durations: [0.25, 0.35, 0.3, 0.35]
  steps_per_arc: 40
