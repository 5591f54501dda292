name: harm_crossing_slow
description: 'Regression (campaign seed 3, crossing encounter seed 462056882): an
  obstacle at 0.55 m/s crossing from the right at 61 deg, aimed 0.75 m off. No avoidance
  stays out of T (rho_min 0.79 m); the hysteresis controller enters it (rho_min 0.21
  m).'
duration: 30.0
control_rate: 50.0
seed: 462056882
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
  speed: 0.5509279069959115
  start:
    x: 1.382383069243759
    y: -3.0775443610378677
    heading: 1.057044230514604
    speed: 0.5509279069959115
