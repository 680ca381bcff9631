# sim_base: the simulated base (geometry from config/robot.yaml; its max_wheel_speed_rad_s is
# also the simulated motors' hard limit).
time_constant_s: 0.05           # s, first-order lag of each wheel (0 = instant)
process_noise_std_rad_s: 0.0    # rad/s, noise on the real wheel speeds (slip: odometry drifts from truth)
encoder_noise_std_rad_s: 0.0    # rad/s, noise on the reported wheel speeds only
seed: 0                         # noise generator seed
physics_rate_hz: 100.0          # Hz of simulated time, physics steps (and /clock ticks)
publish_rate_hz: 50.0           # Hz of simulated time, /wheel_states and /sim/ground_truth
publish_clock: true             # own /clock (needs /use_sim_time true for the others to follow)
speed: 1.0                      # real-time factor: 1.0 = real time, 2.0 = twice as fast
wheel_cmd_timeout_s: 0.5        # s, no /wheel_cmd for this long -> wheels stop (like the board)
map_frame: map
base_frame: base_link
# The start pose; sim.launch sets it from the scenario's start.
initial_x: 0.0                  # m, start x in map
initial_y: 0.0                  # m, start y in map
initial_yaw: 0.0                # rad, start heading in map
