name: harm_zigzag_close_start
description: 'Known harm of the threat controller (campaign seed 3, zig-zag encounter
  seed 1908166042): a zig-zagging obstacle at 1.16 m/s from 148 deg, 3 s to the conflict.
  No avoidance stays out of T (rho_min 0.88 m); the threat controller enters it.'
duration: 30.0
control_rate: 50.0
seed: 1908166042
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
  speed: 1.161330071437823
  base_heading: -2.587670624914277
  amplitude: 0.5
  half_period: 3.0
  turn_rate: 0.5
  start:
    x: 3.7889318823574243
    y: 2.482513439927165
    heading: -2.587670624914277
    speed: 1.161330071437823
