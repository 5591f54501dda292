name: paper_scenario_1_noisy
description: >
  Paper Scenario 1 seen through a realistic camera: Gaussian noise on all three measurements,
  a 60 ms transport delay and 5 % dropped frames (the paper's "sensor noise and time-delays").
duration: 20.0
control_rate: 50.0
seed: 11
robot:
  start: {x: -3.0, y: -0.8, yaw: 0.588, speed: 0.0}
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
perception:
  los_noise_std: 0.01
  los_rate_noise_std: 0.02
  loom_noise_std: 0.05
  delay: 0.06
  dropout: 0.05
