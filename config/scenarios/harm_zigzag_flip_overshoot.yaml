name: harm_zigzag_flip_overshoot
description: 'Known harm of the threat controller (campaign seed 1, zig-zag encounter seed
  4144599270): a zig-zagging obstacle at 1.89 m/s nearly head-on, aimed 0.76 m off. The robot
  turns to starboard; when the obstacle swings at its half period (t = 3 s) lambda_dot passes
  -0.1 rad/s against the held side, the side flips and the robot turns 146 deg through straight
  away; the 4 rad/s^2 turn-rate acceleration limit carries it 40 deg past the new escape heading
  toward the LOS (|psi - lambda| 71 deg) across the obstacle course (rho_min 0.12 m). No avoidance
  stays out of T (rho_min 1.49 m). The top-level (camera) seed is the encounter seed mod 2^31;
  the camera is ideal.'
duration: 30.0
control_rate: 50.0
seed: 1997115622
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
  model: zigzag
  speed: 1.8865412024238954
  base_heading: 3.1174233808647287
  amplitude: 0.5
  half_period: 3.0
  turn_rate: 0.5
  start:
    x: 10.223656472319325
    y: 0.5595079840553026
    heading: 3.1174233808647287
    speed: 1.8865412024238954
