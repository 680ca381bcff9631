# The robot description: the one place the physical robot is written down. The base (base_node,
# sim_base, motor_driver), the controller (ControllerSettings robot_radius and wheel polytope), the
# planner, the obstacle tracker, the RViz markers, the reports and every scenario read it through
# mecanum_base.robot.robot_description(). Measure your robot and change it here, nowhere else.
#
# The paper's platform: aluminium frame 340 x 320 x 230 mm, four 80 mm Mecanum wheels, rollers in
# X seen from above. The frame size is from the paper; the wheel size and axle positions are this
# project's choice for such a frame. Every key is required; units are in the names.
footprint_length_m: 0.34        # m, frame length along base_link x
footprint_width_m: 0.32         # m, frame width along base_link y
radius_m: 0.235                 # m, circle enclosing the frame (half diagonal 0.2335, rounded up):
                                #   the robot in every barrier, safety circle and planner clearance
wheel_radius_m: 0.04            # m, Mecanum wheel radius r (80 mm diameter)
half_wheelbase_m: 0.115         # m, lx: robot centre to front/rear axle (230 mm wheelbase)
half_track_m: 0.135             # m, ly: robot centre to left/right wheel contact (270 mm track)
max_wheel_speed_rad_s: 20.0     # rad/s, fastest wheel (0.8 m/s at the rim): base_node scales all
                                #   four wheels together above it, the MPC's wheel polytope stays within
max_wheel_accel_rad_s2: 0.0     # rad/s^2, wheel acceleration limit of base_node (per tick) and of the MPC; 0 = off
