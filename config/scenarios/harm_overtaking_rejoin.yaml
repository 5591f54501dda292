name: harm_overtaking_rejoin
description: 'Harm of the threat controller before side_memory (campaign seed 1, overtaking
  encounter seed 960106842): an obstacle at 0.67 m/s overtakes from behind, 0.58 m to the
  left. No avoidance stays out of T (rho_min 0.58 m). The robot turns right (lambda_dot -0.046
  rad/s: side +1), its own speed-up makes the pass look clear and avoidance releases after
  0.56 s; the tracking law turns it back toward the path at V_r,min, that turn moves lambda_dot
  to +0.03 rad/s, and the re-engagement 2.4 s later picks side -1: the robot crosses in front
  of the overtaker (rho_min 0.28 m). With side_memory (default 5 s) the re-engagement keeps
  side +1 (rho_min 1.17 m).'
duration: 30.0
control_rate: 50.0
seed: 960106842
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
  model: constant_velocity
  speed: 0.6695727330975959
  start:
    x: -2.43235739758378
    y: 0.5776136168923522
    heading: -0.0
    speed: 0.6695727330975959
