name: crossing_left
description: >
  An obstacle crosses the robot's straight path from the left at right angles, 0.5 m/s, timed
  to meet the robot's virtual target at t = 8 s.
duration: 24.0
control_rate: 50.0
seed: 3
robot:
  start: {x: 0.0, y: 0.0, yaw: 0.0, speed: 0.4}
trajectory:
  type: line
  start: [0.0, 0.0]
  end: [14.6, 0.0]
  speed: 0.4
obstacle:
  model: constant_velocity
  start: {x: 3.2, y: 4.0, heading: -1.5708, speed: 0.5}
  speed: 0.5
