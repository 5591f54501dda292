name: head_on_fast
description: >
  An obstacle comes straight down the robot's path at 1.5 m/s, three times the robot's top
  speed, from 15 m away. Avoided: engaging at a time-to-collision of 8 s gives the robot time
  to leave the obstacle's line (a constant-velocity obstacle does not follow it).
duration: 20.0
control_rate: 50.0
seed: 6
robot:
  start: {x: 0.0, y: 0.0, yaw: 0.0, speed: 0.4}
trajectory:
  type: line
  start: [0.0, 0.0]
  end: [12.0, 0.0]
  speed: 0.4
obstacle:
  model: constant_velocity
  start: {x: 15.2, y: 0.0, heading: 3.14159, speed: 1.5}
  speed: 1.5
