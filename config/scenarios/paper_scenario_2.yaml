# The theorem does NOT cover this scenario (summary.json: theorem_applies false, with the
# reasons in theorem_violations). Its assumptions fail twice: the obstacle speeds up at
# 1 m/s^2 (obstacle.accel) while a_o,max = 0 (Assumption 4; eq. kgain with k = 1 admits only
# a_o,max <= 0.0027 m/s^2), and the robot starts at rest, below V_r,min = 0.2 m/s
# (Assumption 1). Kept so because the paper's experiments start from rest (Scenario 1: "the
# obstacle starts moving" at 3.5 s; the robot sets off along its path), and the committed
# bags and figures are of this motion. Scenarios where the assumptions hold: crossing_left,
# head_on_fast, parked_on_path, pursuit_fast and the counterexamples in
# config/counterexamples/.
name: paper_scenario_2
description: >
  Paper, Scenario 2: an obstacle zig-zags toward the robot's path (heading swinging +/-0.7 rad
  every 2.5 s at the assumed 0.5 rad/s turn-rate bound), inducing two separate evasive
  manoeuvres (about 0.3-4.4 s and 5.9-7.5 s with the default controller) before the robot
  returns to its polynomial path.
duration: 20.0
control_rate: 50.0
seed: 2
robot:
  start: {x: -3.0, y: -0.8, yaw: 0.588, speed: 0.0}
  limits: {v_max: 2.0, w_max: 4.0, a_max: 2.0, alpha_max: 4.0}
trajectory:
  type: polynomial
  cx: [-3.0, 0.3]
  cy: [-0.8, 0.2, -0.01]
  t_end: 20.0
obstacle:
  model: zigzag
  start: {x: 0.0, y: 1.5, heading: -2.6}
  speed: 0.5
  base_heading: -2.6
  amplitude: 0.7
  half_period: 2.5
  turn_rate: 0.5
  accel: 1.0
