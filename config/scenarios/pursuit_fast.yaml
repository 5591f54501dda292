name: pursuit_fast
description: >
  Known limit: an obstacle at 0.8 m/s (faster than V_r,max = 0.5 m/s) keeps turning toward the
  robot at the assumed 0.5 rad/s. The theorem's assumptions hold, yet a slower robot cannot
  outrun a pursuer that keeps pointing at it.
duration: 24.0
control_rate: 50.0
seed: 5
robot:
  start: {x: 0.0, y: 0.0, yaw: 0.0, speed: 0.4}
trajectory:
  type: line
  start: [0.0, 0.0]
  end: [14.6, 0.0]
  speed: 0.4
obstacle:
  model: pursuit
  start: {x: 6.0, y: 3.0, heading: -2.7, speed: 0.8}
  speed: 0.8
  turn_rate: 0.5
