# sim_obstacles (scenario player) parameters (private, ~name): the only place their defaults are
# stored (mecanum_nav.node_settings.SimObstaclesSettings declares type, unit and range).
scenario: square_static_moving   # shipped scenario name or path
rate_hz: 20.0                    # ground truth on /sim/obstacle_odometry [Hz]
start_delay_s: 1.0               # /mission/start this long after the first /robot/odometry [s]
frame_id: map                    # frame of the ground truth
wait_for_robot: true             # start only after /robot/odometry
wait_for_controller: true        # ... and after mpc_dcbf reports ready (a status not 'stopped')
