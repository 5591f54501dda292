name: parked_exactly_on_path
description: >
  A parked obstacle stands exactly on the robot's straight path (psi = lambda exactly, LOS rate
  0): no side is better than the other, so the side is decided by rule -- starboard (the robot
  turns right and passes with the obstacle on its left), not by rounding.
duration: 30.0
control_rate: 50.0
seed: 4
robot:
  start: {x: 0.0, y: 0.0, yaw: 0.0, speed: 0.4}
trajectory:
  type: line
  start: [0.0, 0.0]
  end: [17.0, 0.0]
  speed: 0.4
obstacle:
  model: constant_velocity
  start: {x: 5.0, y: 0.0, heading: 0.0}
  speed: 0.0
