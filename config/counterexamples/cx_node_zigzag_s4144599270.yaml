name: cx_node_zigzag_s4144599270
description: 'Counterexample (controller the nodes run): zig-zag obstacle at 1.89 m/s from -179 deg,
  aimed +0.76 m off, conflict at 4.5 s. The theorem''s assumptions hold (starts outside A, obstacle within
  V_o,max / psi_dot_o,max / a_o,max, robot speed in [V_r,min, V_r,max]), yet the robot enters T at t
  = 5.42 s (rho_min 0.268 m). Class: avoidable; with ideal actuators the law stays out of T. Found by
  campaign seed 1 (encounter seed 4144599270).'
duration: 30.0
control_rate: 50.0
seed: 4144599270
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
  engagement: threat
  engage_ttc: 5.0
  release_ttc: 10.0
  release_hold: 0.5
  side_rule: escape
  side_fade: 0.3
  speed_policy: widen
  turn_rate_limit: 4.0
  perception_timeout: 0.3
  odometry_timeout: 0.3
  threat_miss: 0.5
  threat_ttc: 2.5
  release_margin: 1.3
  side_rate: 0.01
  side_angle: 0.1
  side_flip_rate: 0.1
  escape_angle: 0.3
  escape_gain: 4.0
  threat_filter: 0.0
  engage_hold: 0.0
  escape_cone: 0.0
  rear_angle: 0.0
  side_memory: 5.0
tracking:
  k_heading: 3.0
  k_speed: 1.5
