# Haddadin et al. 2011, Figs. 7-8: the speed gain q_dot(t_f)/theta_dot_d of case H (QA-joint, PT2 motor
# with torque feedback and a bounded torque) with one strike-out/throw cycle, over a grid of commanded
# motor velocities x stiffness presets sigma. Each point is the switching-time NLP (arcs theta_dot_min,
# theta_dot_max, free launch time in [0.1, 0.8] s, |phi| <= sigma at every RK4 node) at a fixed preset,
# the best of several starts: the NLP is non-convex (the throw can be short, or long enough that the
# torque-limited motor keeps pumping), and one start misses the best cycle at some points.
# Starts: 0 is the file's durations [0.15, 0.3] s, 1-2 the reproduction's former [0.1, 0.2] and
# [0.25, 0.25], 3-11 the generic multi-start's arc durations (multistart.only=k: a flat Dirichlet draw
# of the 0.45 s split between the two arcs, seed 0). Many starts end infeasible or in a poorer cycle:
# on 3 probe points, 3 of 12 starts succeeded at sigma = 6 deg, 65 deg/s, each in a different optimum. sweep.md counts per point the starts that
# reached the best objective (-q_dot(t_f)) within 1e-6.
# `springocp reproduce haddadin_2011` runs this file through the same sweep engine.
name: haddadin_2011_figs7_8
description: Case H one-cycle throw at fixed presets, motor velocity x preset sigma; objective -q_dot(t_f)
sweep:
  problem: ../haddadin_2011_case_h.yaml
  set:
    formulation: switching_times
    horizon.final_time: null
    horizon.final_time_min: 0.1
    horizon.final_time_max: 0.8
    switching.stiffness: null
    switching.motor: [min, max]
    switching.durations: [0.15, 0.3]
    solver.max_iter: 500        # a start that has not converged by then is abandoned (3000 cost 50 s)
  grid:
    joint.sigma: radians(3, 6, 9, 12, 15)                       # preset [deg]
    motor.velocity_max: radians(20, 30, 45, 65, 80, 100, 130)   # commanded motor velocity [deg/s]
  mode: product
  starts:
    - {}
    - {switching.durations: [0.1, 0.2]}
    - {switching.durations: [0.25, 0.25]}
    - {multistart.only: 3}
    - {multistart.only: 4}
    - {multistart.only: 5}
    - {multistart.only: 6}
    - {multistart.only: 7}
    - {multistart.only: 8}
    - {multistart.only: 9}
    - {multistart.only: 10}
    - {multistart.only: 11}
  metrics: [speed_gain, link_velocity_final, final_time, deflection_max_reached]
