# Geometry and limits of the paper's platform (aluminium frame 340 x 320 x 230 mm, four 80 mm
# Mecanum wheels, rollers in X seen from above). The frame size is from the paper; the wheel
# size and axle positions are this project's choice for such a frame: measure your robot and
# override them here. Loaded into base_node, sim_base and motor_driver (same names everywhere);
# the rest of this file is base_node's, which the other two nodes accept and ignore.
wheel_radius_m: 0.04            # m, Mecanum wheel radius (80 mm diameter)
half_wheelbase_m: 0.115         # m, lx: robot centre to front/rear axle (230 mm wheelbase)
half_track_m: 0.135             # m, ly: robot centre to left/right wheel contact (270 mm track)
max_wheel_speed_rad_s: 20.0     # rad/s, fastest wheel (0.8 m/s at the rim); all wheels scale together above it
max_wheel_accel_rad_s2: 0.0     # rad/s^2, wheel acceleration limit in base_node; 0 = off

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
