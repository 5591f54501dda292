name: harm_rear_spiral
description: 'Harm of the threat controller (default rear_angle 0) (tuning campaign
  seed 11, random encounter seed 3086266467): a random-walk obstacle at 0.35-0.70
  m/s comes up from behind, slightly to the left, and swerves right. No avoidance
  stays out of T (rho_min 0.83 m). Turned back to the escape heading, the robot moves
  sideways in front of it and spirals with the LOS as it passes (rho_min 0.45 m);
  with rear_angle 0.4 rad it keeps moving on, off the obstacle''s course. The top-level
  (camera) seed is the encounter seed mod 2^31, the nodes'' parameter range; the camera
  is ideal.'
duration: 30.0
control_rate: 50.0
seed: 938782819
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
  model: random
  speed_min: 0.3476777732589615
  speed_max: 0.695355546517923
  turn_rate: 0.5
  accel: 0.5
  segment: 2.0
  seed: 3086266467
  start:
    x: -2.49027677364969
    y: -0.22027616898087377
    heading: 0.17502270544685083
    speed: 0.3476777732589615
