# loom_avoid_ros on a Clearpath Jackal J100 (ROS 2 Jazzy), with Vive trackers standing in for a
# monocular camera, as in the paper's experiments.
#
#   ros2 launch loom_avoid_ros robot.launch.py namespace:=j100_0001
#   ros2 run loom_avoid_ros avoidance --ros-args -r __ns:=/j100_0001 \
#       -r odom:=platform/odom/filtered --params-file <share>/config/jackal.yaml
#
# The sections are keyed "/**/<node>" so that they match the nodes in any namespace
# (a plain "avoidance:" key only matches a node at the root, /avoidance).
#
# Frames (REP-103 / REP-105). The avoidance node accepts a perception message whose
# header.frame_id is either its odometry's header.frame_id (a world-frame LOS angle lambda) or
# its odometry's child_frame_id (a bearing relative to the robot's heading; it then adds the
# odometry's yaw). Only psi - lambda enters the law, and the LOS rate is frame-free, so:
#   * here: los_frame body + body_frame_id base_link, and the avoidance node's odom remapped to
#     the J100's wheel/IMU odometry platform/odom/filtered (frame odom, child base_link). The
#     trackers' world frame and the robot's odom frame never have to be aligned; the robot's
#     tracker must give the robot's heading (mount it with its x axis along base_link x).
#   * alternative: los_frame world, and the avoidance node's odom remapped to the robot
#     tracker's nav_msgs/Odometry (vive_ros2), so lambda and the odometry share the trackers'
#     frame. The mission (trajectory) is then in the trackers' frame too.
# With wheel odometry the mission is in the odom frame (platform/odom/filtered).
#
# Clocks: perception is stamped with the trackers' clock, odometry and the staleness checks
# use the robot's; run the tracker driver on the robot or keep both machines synchronised
# (chrony), or perception_timeout / odometry_timeout will stop the robot.

/**/perception_emulator:
  ros__parameters:
    # Tracker input profile. Default: libsurvive_ros2 through a /tf -> PoseStamped relay
    # (config/trackers/libsurvive.yaml; the driver publishes poses only on /tf). Pass
    # config/trackers/vive_ros2.yaml as a second params file for vive_ros2. docs/trackers.md
    # says what each driver publishes and what to run.
    robot_input_type: pose
    obstacle_input_type: pose
    tracker_qos: sensor_data        # best effort: receives from reliable and best-effort drivers
    pairing: latest                 # two independent streams: pair by nearest stamp
    max_pair_age: 0.05              # [s] largest robot/obstacle stamp difference of a pair
    velocity_time_constant: 0.1     # [s] low-pass of velocities differentiated from poses
    # Output frame: bearing relative to the robot's heading, frame_id = odometry child frame.
    los_frame: body
    body_frame_id: base_link
    # An ideal camera: no noise, no delay, no dropout, unlimited range, all-round view.
    los_noise_std: 0.0
    los_rate_noise_std: 0.0
    loom_noise_std: 0.0
    delay: 0.0
    dropout: 0.0
    max_range: 0.0                  # 0 = unlimited
    fov: 6.283185307179586          # 2 pi
    camera_yaw: 0.0
    seed: 0
    diagnostics_period: 1.0         # [s] <namespace>/diagnostics: input/output rates, rejections
    tilt_limit: 30.0                # [deg] a tracker pose tilted more than this warns

/**/avoidance:
  ros__parameters:
    # --- the law: the paper's experiment (Section VI); all four sufficient conditions hold
    # (check: python -m loom_avoid_ros check-params config/jackal.yaml).
    beta: 6.3                       # [rad/s] avoidance-set design parameter
    omega: 1.75                     # [m] conflict-region outer range
    k: 1.0                          # loom gain
    r: 0.5                          # [m] safety distance
    tau_safe: 0.5                   # [s] minimum time-to-collision
    v_o_max: 2.0                    # [m/s] obstacle maximum speed (assumed)
    psi_dot_o_max: 0.5              # [rad/s] obstacle maximum turn rate (assumed)
    a_o_max: 0.0                    # [m/s^2] obstacle maximum acceleration (eq. kgain: <= 0.0027)
    v_r_min: 0.2                    # [m/s] robot speed range V_r; J100 limit |v| <= 2.0 m/s
    v_r_max: 0.5
    # a_r,max bounds |dV_r/dt| both ways (the paper's assumption on the robot's acceleration);
    # eq. accel_bound needs a_r,max < beta^2 omega / (gamma pi) = 3.514 m/s^2 with these gains.
    # The J100 speeds up at <= 2.0 m/s^2 but BRAKES at up to 4.0 m/s^2 (diff_4wd.yaml:
    # linear.x.max_deceleration -4.0), so the platform alone does not keep |dV_r/dt| <= 3.5.
    # What keeps it there: this node slews its own speed command by a_r_max dt per period
    # (tracking and flee speeds): the J100 passes a 3.5 m/s^2 slow-down and caps speed-up at 2.0.
    # Not covered: a stop (perception/odometry timeout, e-stop), a twist_mux override or the
    # controller's cmd_vel timeout brakes at up to 4.0 m/s^2 > 3.514 -- the theorem's
    # acceleration assumption does not hold during those stops (from <= 0.5 m/s: >= 0.125 s).
    # Simulate the platform's limiter with robot.limits.profile: jackal_j100 in a scenario.
    a_r_max: 3.5                    # [m/s^2] assumed bound, below the 3.514 of eq. accel_bound
    u_tr_max: 1.0                   # [rad/s] tracking turn-rate authority
    allow_unproven_gains: false     # refuse gains that violate the theorem's conditions
    # --- the robot: Clearpath j100 limits |v| <= 2.0 m/s, |w| <= 4.0 rad/s, linear accel
    # 2.0 m/s^2, linear decel 4.0 m/s^2, angular accel/decel 4.0 rad/s^2, controller at 50 Hz.
    # diff_4wd.yaml also sets preserve_turning_radius: true, but the Jazzy diff_drive_controller
    # declares no such parameter (it is ignored): v and w are limited independently, so a
    # saturated turn command keeps the speed (the scenario profile jackal_j100; a controller
    # that does keep the radius is jackal_j100_coupled).
    turn_rate_limit: 4.0            # [rad/s] |u| saturation = the J100's |w| limit
    # --- commands: geometry_msgs/TwistStamped on cmd_vel (into twist_mux), 50 Hz, stamped
    # with the node clock (the Jazzy diff_drive_controller drops commands older than 0.5 s).
    control_rate: 50.0              # [Hz]
    cmd_vel_type: twist_stamped     # or twist for other robots / older stacks
    cmd_frame_id: base_link
    input_qos: sensor_data
    # --- controller layer (not the paper's; the node's defaults, written out): the threat
    # controller. Engage only for a predicted near pass (distance-free: the slowest obstacle
    # consistent with l, lambda_dot and the robot's own speed misses by < threat_miss, or the
    # pass's smallest TTC 2|lambda_dot|/(l^2 + lambda_dot^2) < threat_ttc), steer to the escape
    # heading that widens the miss / passes behind a crossing obstacle / turns to starboard at
    # psi = lambda; V_r,min while still moving across the LOS to the other side, V_r,max once
    # moving to the escape side (speed_policy: widen); with several obstacles the heading also
    # respects every other threat. The controller used before (loom hysteresis, the law's u_ca):
    #   engagement: hysteresis, engage_ttc: 8.0, release_ttc: 16.0, release_hold: 1.0,
    #   side_rule: hold, side_fade: 0.3, speed_policy: max
    engagement: threat
    engage_ttc: 5.0                 # [s] threat: closest approach at most this far ahead
    release_ttc: 10.0               # [s] threat: release when it is further ahead
    release_hold: 0.5               # [s]
    side_rule: escape
    side_fade: 0.3                  # [rad] (hold only)
    speed_policy: widen
    threat_miss: 0.5                # [m]
    threat_ttc: 2.5                 # [s]
    release_margin: 1.3
    side_rate: 0.01                 # [rad/s]
    side_angle: 0.1
    side_flip_rate: 0.1             # [rad/s]
    escape_angle: 0.3               # [rad]
    escape_gain: 4.0                # [1/s]
    threat_filter: 0.0              # [s]
    engage_hold: 0.0                # [s]
    escape_cone: 0.0                # [rad]
    rear_angle: 0.0                 # [rad] obstacle behind: left this far off straight away
    side_memory: 5.0                # [s] re-engaged this soon after a release: side kept
    perception_timeout: 0.3         # [s] engaged and no perception -> stop
    odometry_timeout: 0.3           # [s] platform/odom/filtered is 50 Hz
    accel_time_constant: 0.1        # [s] low-pass of d(speed)/dt from wheel odometry (noisy)
    accel_min_dt: 0.005             # [s] bunched odometry messages are not differentiated
    max_future_stamp: 0.5           # [s] inputs stamped further ahead of the clock: rejected
    # --- field safety (docs/robot.md): the node starts DISARMED; arm it with
    #   ros2 service call /j100_0001/avoidance/arm std_srvs/srv/SetBool "{data: true}"
    start_armed: false
    # With trackers the perception stream is continuous: no perception for perception_timeout
    # stops the robot, engaged or not (set false for a camera with a limited field of view).
    perception_required: true
    estop_required: true            # diagnostics WARN while no e-stop publisher is connected
    stop_at_goal: true              # end of the path: stop (mission complete), no orbiting
    goal_tolerance: 0.3             # [m]
    freeze_mission_clock: true      # after a stop the target resumes from where it waited
    idle_zero_commands: 10          # disarmed / complete: 10 zeros (0.2 s), then silent
    hardware_id: ''                 # '' = the namespace, e.g. /j100_0001
    # --- path following
    k_heading: 3.0
    k_speed: 1.5
    # --- the mission: a nav_msgs/Path on mission/path (in the odometry's frame,
    # here odom; a path in another frame is rejected), followed at trajectory.speed. Until one
    # arrives the node commands zero (armed) or stays quiet (disarmed).
    trajectory:
      type: path
      speed: 0.3                    # [m/s], within [v_r_min, v_r_max]
