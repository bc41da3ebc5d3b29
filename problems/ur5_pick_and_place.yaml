# The vendored UR5 (problems/robots/ur5_robot.urdf) picking at one tool pose and placing at another,
# periodic over 3 s, with Hermite parallel springs co-designed on shoulder-lift and elbow (Schmit &
# Okada 2013), minimizing the actuator torque squared. Written as a new user would from the README: no
# hand-picked seed, no hand-set limits, spring ranges fitted to the motion (range: auto).
#
# What makes it trustworthy on a robot nobody here tuned for (issue 10):
#   - the URDF's velocity and effort limits hold on the whole motion (constraints.use_robot_limits and
#     continuous_limits, both defaults);
#   - the tool is upright at both stops (tool0's z axis pointing down: orientation [pi, 0, 0] as rpy);
#   - the optimum is the best of 4 seeded starts (multistart). Start 0 is the default IK guess: of 16
#     IK chains (the middle of the limits and random seeds) the one whose start trajectory has the least
#     rigid effort; starts 1-3 seed the IK from random joint vectors. Of 20 seeded starts
#     (tests/references/ur5_pick_and_place_best_of_20.json) 2 reach 16.96, 9 end at 21.70, 2 at 54-75 and
#     7 are infeasible; start 0 is one of the two at the best. tests/test_ur5_pick_and_place.py checks
#     that these 4 starts reach within 1 % of the best of 20;
#   - the auto spring ranges follow the optimum: the elbow's is widened 4 times on its pressed side (a
#     spring range bounds the motion; fitted once, the optimum stays at 19.60 against that bound).
kind: multibody_trajectory
name: ur5_pick_and_place
description: UR5 periodic pick-and-place, tool upright, Hermite parallel springs on shoulder-lift and elbow, min torque²
robot: {urdf: robots/ur5_robot.urdf}
horizon: 3.0
trajectory:
  intervals: 20
  quadrature_points: 4
springs:
  - {joint: shoulder_lift_joint, type: hermite, intervals: 6, curvature_weight: 0.01}
  - {joint: elbow_joint, type: hermite, intervals: 6, curvature_weight: 0.01}
constraints:
  periodic: true
  frame_stops:
    - {frame: tool0, position: [0.50, -0.25, 0.15], orientation: [3.14159265, 0.0, 0.0], window: [0.0, 0.3]}
    - {frame: tool0, position: [0.25, 0.45, 0.35], orientation: [3.14159265, 0.0, 0.0], window: [1.5, 1.8]}
multistart: {starts: 4, seed: 0}
formulation: joint
