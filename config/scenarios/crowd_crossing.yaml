name: crowd_crossing
description: >
  Three people cross and walk down the robot's straight path within about five seconds of
  each other: one from the left at 0.5 m/s (at the robot's virtual target at 8 s), one from
  the right at 0.6 m/s (at 10 s), one walking down the path at 0.7 m/s, 0.3 m to its left.
duration: 24.0
control_rate: 50.0
seed: 12
robot:
  start: {x: 0.0, y: 0.0, yaw: 0.0, speed: 0.4}
trajectory:
  type: line
  start: [0.0, 0.0]
  end: [14.6, 0.0]
  speed: 0.4
obstacles:
  - name: from_left
    model: constant_velocity
    start: {x: 3.2, y: 4.0, heading: -1.5708, speed: 0.5}
    speed: 0.5
  - name: from_right
    model: constant_velocity
    start: {x: 4.4, y: -6.0, heading: 1.5708, speed: 0.6}
    speed: 0.6
  - name: oncoming
    model: constant_velocity
    start: {x: 14.0, y: 0.3, heading: 3.14159, speed: 0.7}
    speed: 0.7
