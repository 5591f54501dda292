name: harm_crossing_rear
description: 'Known harm of the threat controller (campaign seed 1, crossing encounter seed
  382004871): an obstacle at 0.65 m/s crosses from behind on the right (rel 135 deg). Avoidance
  engages, releases, and re-engages with the LOS turning fast (lambda_dot to -2 rad/s); the
  escape heading, held at 107 deg off the LOS, turns the robot with it as the obstacle passes
  behind (rho_min 0.44 m, TTC 1.44 s: entered through rho <= r). No avoidance stays out of
  T (rho_min 0.53 m); rear_angle 0.8 keeps it out (0.51 m).'
duration: 30.0
control_rate: 50.0
seed: 382004871
robot:
  start:
    x: 0.0
    y: 0.0
    yaw: 0.0
    speed: 0.4
trajectory:
  type: line
  start:
  - 0.0
  - 0.0
  end:
  - 17.0
  - 0.0
  speed: 0.4
obstacle:
  model: constant_velocity
  speed: 0.6464549448652184
  start:
    x: -1.8614863233376981
    y: -1.8870047738609206
    heading: 0.5049065179374935
    speed: 0.6464549448652184
