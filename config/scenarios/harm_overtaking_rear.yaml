name: harm_overtaking_rear
description: 'Harm of the threat controller before side_memory (tuning campaign seed 11,
  overtaking encounter seed 770192057): an obstacle overtakes from behind. No avoidance
  stays out of T (rho_min 0.60 m); released and re-engaged, the robot picked the other side
  and stood in the obstacle''s way (rho_min 0.25 m). With side_memory (default 5 s) it keeps
  its side: rho_min 1.19 m; rear_angle 0.4 rad also keeps it out.'
duration: 30.0
control_rate: 50.0
seed: 770192057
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
  speed: 0.6917613262731566
  start:
    x: -2.521412405703251
    y: -0.6023015361826691
    heading: -0.0
    speed: 0.6917613262731566
