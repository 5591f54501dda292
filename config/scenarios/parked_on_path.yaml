name: parked_on_path
description: >
  A parked obstacle stands 0.1 m beside the robot's straight path: the robot approaches it at
  mission speed, avoids it and rejoins the path.
duration: 30.0
control_rate: 50.0
seed: 4
robot:
  start: {x: 0.0, y: 0.0, yaw: 0.0, speed: 0.4}
trajectory:
  type: waypoints
  points: [[0.0, 0.0], [6.0, 0.0], [12.0, 0.0]]
  speed: 0.4
obstacle:
  model: constant_velocity
  start: {x: 5.0, y: 0.1, heading: 0.0}
  speed: 0.0
