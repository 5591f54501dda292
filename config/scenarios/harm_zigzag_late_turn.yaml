name: harm_zigzag_late_turn
description: 'Known harm of the threat controller (campaign seed 3, zig-zag encounter
  seed 972724694): a zig-zagging obstacle at 1.65 m/s nearly head-on, aimed 0.48 m
  off. No avoidance stays out of T (rho_min 1.84 m); the threat controller dodges
  to the side the obstacle then swings to and enters T.'
duration: 30.0
control_rate: 50.0
seed: 972724694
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
  speed: 1.6516714604117428
  base_heading: 3.068216568058187
  amplitude: 0.5
  half_period: 3.0
  turn_rate: 0.5
  start:
    x: 8.09516693733962
    y: 0.0005808083201953584
    heading: 3.068216568058187
    speed: 1.6516714604117428
