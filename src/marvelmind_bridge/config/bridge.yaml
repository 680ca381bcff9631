# hedge_bridge parameters (private namespace of the node). Units in the names or comments.
robot_hedgehogs:                 # the robot's hedgehog(s); offset = mounting point in base_link, m
  - {address: 5, offset_x_m: 0.0, offset_y_m: 0.0}
topics: [hedge_pos_ang]          # driver topics to read (relative names): hedge_pos_ang, hedge_pos_a, hedge_pos
hedge_pos_address: 5             # address assumed for hedge_pos (it carries none)
latency_s: 0.05                  # emission -> receipt of a fix, s (Marvelmind: 12 ms .. 150 ms without averaging)
use_device_timestamps: true      # de-jitter receipt stamps with the device clock (never used as ROS time)
clock_sync_window_s: 5.0         # s, window of receipt - device time
clock_sync_max_delay_s: 0.15     # s, 3 samples in a row this much later than usual: device clock restarted
clock_sync_quantile: 0.2         # low quantile of receipt - device time taken as offset (0 = minimum)
clock_jump_confirmations: 3      # consecutive samples of one new consistent device clock that re-synchronise the address
clock_confirm_s: 0.15            # s, ... spanning at least this long, with no sample of the old clock meanwhile
heading_source: motion           # motion | pair_angle | imu_fusion
pair_angle_offset_deg: 0.0       # hedge_pos_ang.angle (deg) reported when base_link yaw is 0
imu_yaw_offset_rad: 0.0          # added to the hedge_imu_fusion yaw
initial_yaw: 0.0                 # rad, heading until motion makes it observable (single hedgehog)
initial_yaw_std_rad: 0.5         # rad, how much to trust initial_yaw
heading_from_motion: true        # reset a grossly wrong heading from the driven path (heading_source motion)
heading_reset_rad: 0.6           # rad, disagreement between estimate and motion heading that resets
heading_reset_confirmations: 2   # consecutive fixes that must show that disagreement
heading_reset_std_rad: 0.15      # rad, heading uncertainty after a reset
motion_window_s: 4.0             # s, window of fixes compared with dead-reckoned odometry
motion_min_distance_m: 0.3       # m, driven chord needed for a motion heading
motion_max_odometry_age_s: 0.5   # s, a fix enters the motion heading only with a twist this recent (odometry confirms the motion)
position_std_m: 0.02             # fix noise per axis, m
heading_std_rad: 0.05            # paired-angle / IMU heading noise, rad
accel_std_m_s2: 0.5              # EKF white linear acceleration noise, m/s^2
angular_accel_std_rad_s2: 1.5    # EKF white angular acceleration noise, rad/s^2
pose_process_std: [0.005, 0.005, 0.005]  # extra pose random walk (x m, y m, yaw rad per sqrt(s))
gate_chi2: 13.8155               # Mahalanobis^2 gate of a fix (chi-square 2 dof, 99.9 %)
history_s: 1.0                   # replay buffer for latency compensation, s (> latency_s)
reinit_after_rejections: 5       # consistent gated-out fixes that re-initialise the estimate
reinit_consistency_m: 0.15       # how close successive rejected fixes must be (plus max_speed_m_s * dt)
max_speed_m_s: 1.0               # fastest plausible hedgehog motion, m/s
stale_timeout_s: 1.0             # no valid fix for this long -> stale (diagnostics ERROR, no output)
arena: [-0.5, 2.5, -0.5, 2.5]    # x_min, x_max, y_min, y_max of the arena, m (map frame)
arena_margin_m: 0.5              # fixes outside arena + margin are dropped, m
timestamp_reset_after: 5         # consecutive backwards timestamps accepted as a device clock restart
odom_topic: odom                 # nav_msgs/Odometry, twist in base_link
cmd_vel_topic: cmd_vel           # used as twist when /odom is silent
odom_timeout_s: 0.5              # /odom older than this -> use /cmd_vel, s
odom_velocity_std: [0.03, 0.03, 0.05]     # v_long m/s, v_lat m/s, omega rad/s
cmd_vel_velocity_std: [0.1, 0.1, 0.2]     # same, for the commanded twist
rate_hz: 50.0                    # /robot/odometry, /robot/pose, tf rate, Hz
hedgehogs_rate_hz: 10.0          # /hedgehogs/odometry rate per track, Hz
diagnostics_rate_hz: 1.0
warn_throttle_s: 5.0             # at most one warning per rejection reason per this many s
track_other_hedgehogs: true      # constant-velocity tracks for every other address
track_accel_std_m_s2: 0.1        # CV white acceleration noise, m/s^2
track_position_std_m: 0.02       # m
track_gate_chi2: 13.8155          # Mahalanobis^2 gate of a track fix (chi-square 2 dof, 99.9 %)
track_reinit_after_rejections: 4
track_max_speed_m_s: 1.5         # m/s
track_timeout_s: 2.0             # silent track dropped after this, s
map_frame: map
odom_frame: odom
base_frame: base_link
publish_tf: true                 # tf map -> odom (needs /odom poses)
