# Parameters of base_node, loaded by the launch files into all three nodes of this package
# (sim_base and motor_driver accept and ignore base_node's keys). The geometry and wheel limits
# (wheel_radius_m, half_wheelbase_m, half_track_m, max_wheel_speed_rad_s, max_wheel_accel_rad_s2)
# are not here: they are the robot description, config/robot.yaml, which the controller reads
# too. A private parameter of the same name still overrides one for a single node.

# base_node
rate_hz: 50.0                   # Hz, /wheel_cmd publication rate
cmd_vel_timeout: 0.25           # s, no /cmd_vel for this long -> wheels 0
max_feedback_gap_s: 0.5         # s, /wheel_states gaps longer than this are not integrated
odom_frame: odom
base_frame: base_link
publish_tf: true                # tf odom -> base_link
# Odometry covariance growth model
position_variance_per_m: 1.0e-4     # m^2 per m travelled, added to var(x) and var(y)
yaw_variance_per_rad: 4.0e-4        # rad^2 per rad turned
yaw_variance_per_m: 1.0e-4          # rad^2 per m travelled
linear_velocity_variance: 1.0e-4    # (m/s)^2, reported vx, vy
angular_velocity_variance: 4.0e-4   # (rad/s)^2, reported wz
