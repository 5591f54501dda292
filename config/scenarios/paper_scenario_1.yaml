# The theorem does NOT cover this scenario (summary.json: theorem_applies false, with the
# reasons in theorem_violations). Its assumptions fail twice: the obstacle speeds up at
# 1 m/s^2 (obstacle.accel) while a_o,max = 0 (Assumption 4; eq. kgain with k = 1 admits only
# a_o,max <= 0.0027 m/s^2), and the robot starts at rest, below V_r,min = 0.2 m/s
# (Assumption 1). Kept so because the paper's experiments start from rest (Scenario 1: "the
# obstacle starts moving" at 3.5 s; the robot sets off along its path), and the committed
# bags and figures are of this motion. Scenarios where the assumptions hold: crossing_left,
# head_on_fast, parked_on_path, pursuit_fast and the counterexamples in
# config/counterexamples/.
name: paper_scenario_1
description: >
  Paper, Scenario 1: the robot follows a smooth polynomial across the arena; at t = 3.5 s a
  parked obstacle starts moving straight at it, aimed at the robot's virtual target at 7.5 s.
duration: 20.0
control_rate: 50.0
seed: 1
robot:
  start: {x: -3.0, y: -0.8, yaw: 0.588, speed: 0.0}
  limits: {v_max: 2.0, w_max: 4.0, a_max: 2.0, alpha_max: 4.0}
trajectory:
  type: polynomial
  cx: [-3.0, 0.3]
  cy: [-0.8, 0.2, -0.01]
  t_end: 20.0
obstacle:
  model: constant_velocity
  start: {x: 1.65, y: 0.14, heading: 3.14159}
  speed: 0.6
  start_time: 3.5
  accel: 1.0
