name: cx_node_headon_s89314090
description: 'Counterexample (controller the nodes run): head-on obstacle at 1.98 m/s from 180 deg, aimed
  -0.04 m off, conflict at 3.3 s. The theorem''s assumptions hold (starts outside A, obstacle within
  V_o,max / psi_dot_o,max / a_o,max, robot speed in [V_r,min, V_r,max]), yet the robot enters T at t
  = 3.70 s (rho_min 0.006 m). Class: avoidable; with ideal actuators the law stays out of T. Found by
  campaign seed 1 (encounter seed 89314090).'
duration: 30.0
control_rate: 50.0
seed: 89314090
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
  speed: 1.9846941567700933
  start:
    x: 7.896079750069291
    y: -0.043485725194460784
    heading: -3.141592653589793
    speed: 1.9846941567700933
params:
  r: 0.5
  tau_safe: 0.5
  beta: 6.3
  omega: 1.75
  k: 1.0
  v_r_min: 0.2
  v_r_max: 0.5
  v_o_max: 2.0
  psi_dot_o_max: 0.5
  a_r_max: 3.5
  a_o_max: 0.0
  u_tr_max: 1.0
controller:
  engagement: hysteresis
  engage_ttc: 8.0
  release_ttc: 16.0
  release_hold: 1.0
  side_rule: hold
  side_fade: 0.3
  speed_policy: max
  turn_rate_limit: 4.0
  perception_timeout: 0.3
  odometry_timeout: 0.3
tracking:
  k_heading: 3.0
  k_speed: 1.5
