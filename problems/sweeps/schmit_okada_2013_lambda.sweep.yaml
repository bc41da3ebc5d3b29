# Schmit & Okada 2013, Fig. 6: the curvature weight lambda_1 of the joint-1 spring swept over four
# decades (the other springs keep lambda = 0.2), trajectory and springs re-optimized at every point.
# A larger lambda_1 makes spring 1 straighter: its curvature (1/Delta) int w''^2 dq
# (details.springs.joint1.curvature) falls monotonically, while 1/2 int ||u||^2 dt rises only slightly.
# The joint formulation (same optimum as the file's reduced one, 10x faster to build), one start per
# point: the file's initial trajectory (IK at the stops, smoothstep between).
# `springocp reproduce schmit_okada_2013` runs this file through the same sweep engine.
name: schmit_okada_2013_lambda
description: Fig. 6, curvature weight of spring 1; objective, actuator cost and the spring's curvature
sweep:
  problem: ../schmit_okada_2013_3dof.yaml
  set: {formulation: joint}
  grid:
    springs[0].curvature_weight: [0.02, 0.2, 2.0, 20.0]
  metrics: [cost_actuator, details.springs.joint1.curvature]
