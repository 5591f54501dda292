name: harm_random_rear_fast
description: 'Known harm of the threat controller (campaign seed 1, random encounter seed
  517147052): a random-walk obstacle from the right, accelerating to 1.37 m/s (almost 3 V_r,max),
  is passed behind (side -1); as it catches up from behind the robot keeps turning back to
  the escape heading, |psi - lambda| 107-115 deg, its beam toward the obstacle, which closes
  on it (rho_min 0.20 m). No avoidance stays out of T (rho_min 1.96 m); rear_angle 0.8 keeps
  it out (0.96 m).'
duration: 30.0
control_rate: 50.0
seed: 517147052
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
  model: random
  speed_min: 0.7499865401991584
  speed_max: 1.499973080398317
  turn_rate: 0.5
  accel: 0.5
  segment: 2.0
  seed: 517147052
  start:
    x: 2.5858339955316505
    y: -5.86719947368105
    heading: 1.5916534381675114
    speed: 0.7499865401991584
