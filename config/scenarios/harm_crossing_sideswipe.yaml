name: harm_crossing_sideswipe
description: 'Regression (campaign seed 3, crossing encounter seed 654291794): an
  obstacle at 1.69 m/s, faster than V_r,max, crosses from the right (36 deg off the
  bow) aimed 0.89 m off the robot. Without avoidance the robot stays out of T (rho_min
  0.68 m); the hysteresis controller turns away from the LOS, runs along the obstacle
  course and is side-swiped (rho_min 0.09 m).'
duration: 30.0
control_rate: 50.0
seed: 654291794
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
  speed: 1.6868828967745981
  start:
    x: -4.64436166476594
    y: -3.589078211501973
    heading: 0.6353244524038862
    speed: 1.6868828967745981
