name: near_miss_crossing
description: 'A near miss that needs no manoeuvre: an obstacle at 1 m/s crosses from
  the left at right angles and passes 1.5 m ahead of the robot virtual target.'
duration: 24.0
control_rate: 50.0
seed: 5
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
  - 14.600000000000001
  - 0.0
  speed: 0.4
obstacle:
  model: constant_velocity
  speed: 1.0
  start:
    x: 1.6999999999999997
    y: 8.0
    heading: -1.5707963267948966
    speed: 1.0
