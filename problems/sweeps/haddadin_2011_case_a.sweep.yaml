# Haddadin et al. 2011 case A on a grid: motor velocity limit x spring stiffness (20 points, a few
# seconds on 2 cores). The analytic optimum is q_dot(t_f) = 2 k theta_dot_max at t_f = k pi / omega
# (k = 4 half periods here), so the objective (-q_dot(t_f)) is -8 theta_dot_max whatever the stiffness,
# and the final time shrinks as 1/sqrt(K): the heat map is constant along the stiffness axis.
# 40 collocation intervals instead of the file's 400: the optimum is exact at any resolution here.
name: haddadin_2011_case_a_grid
description: Case A, motor velocity limit x joint stiffness; objective -q_dot(t_f), final time and peak torque
sweep:
  problem: ../haddadin_2011_case_a.yaml
  set: {collocation.intervals: 40}
  grid:
    motor.velocity_max: linspace(0.5, 2.5, 5)
    joint.stiffness: [25, 50, 100, 200]
  mode: product
  metrics: [final_time, joint_torque_max]
