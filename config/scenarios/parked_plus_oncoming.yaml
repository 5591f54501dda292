name: parked_plus_oncoming
description: >
  A parked obstacle stands 0.1 m beside the robot's straight path at x = 5 m, and a second one
  comes down the path at 0.8 m/s, 0.5 m to its right, reaching the parked one about a second
  after the robot does: the robot dodges the first into the second one's way.
duration: 26.0
control_rate: 50.0
seed: 14
robot:
  start: {x: 0.0, y: 0.0, yaw: 0.0, speed: 0.4}
trajectory:
  type: waypoints
  points: [[0.0, 0.0], [6.0, 0.0], [12.0, 0.0]]
  speed: 0.4
obstacles:
  - name: parked
    model: constant_velocity
    start: {x: 5.0, y: 0.1, heading: 0.0}
    speed: 0.0
  - name: oncoming
    model: constant_velocity
    start: {x: 16.0, y: -0.5, heading: 3.14159, speed: 0.8}
    speed: 0.8
