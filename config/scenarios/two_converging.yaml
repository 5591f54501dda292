name: two_converging
description: >
  Two obstacles converge on the robot's path from ahead-left and ahead-right at 0.45 m/s,
  both aimed at its virtual target at 10 s (x = 4 m): whichever side the robot dodges to, one
  of them is there.
duration: 22.0
control_rate: 50.0
seed: 13
robot:
  start: {x: 0.0, y: 0.0, yaw: 0.0, speed: 0.4}
trajectory:
  type: line
  start: [0.0, 0.0]
  end: [12.0, 0.0]
  speed: 0.4
obstacles:
  - name: left
    model: constant_velocity
    start: {x: 6.0, y: 4.0, heading: -2.0344, speed: 0.447}
    speed: 0.447
  - name: right
    model: constant_velocity
    start: {x: 6.0, y: -4.0, heading: 2.0344, speed: 0.447}
    speed: 0.447
