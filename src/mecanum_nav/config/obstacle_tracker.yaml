# obstacle_tracker parameters (private, ~name). Units in the names; see README "Nodes".
publish_rate_hz: 10.0          # /obstacles publication rate [Hz]
frame_id: map                  # frame of /obstacles and of the accepted hedgehog estimates
track_timeout_s: 1.0           # a track whose last fix is older than this is silent: a grown disc [s]
silent_growth_speed_m_s: 0.5   # a silent disc grows by max(this, its speed) x age of the last fix [m/s]
silent_growth_max_m: 1.0       # ... at most by this [m]
inflation_sigmas: 2.0          # effective_radius = radius + min(k * sigma_max, max_inflation_m) [-]
max_inflation_m: 0.15          # cap of the inflation [m]: only guards a diverged covariance; above
                               # what consistent tracks reach in the scenarios (~6 cm), so it is not hit
# robot_radius_m (reach rule) defaults to the robot description, mecanum_base config/robot.yaml
reach_m: 0.0                   # leave out obstacles whose clearance exceeds this [m]; 0 = keep all
reach_horizon_s: 2.0           # an obstacle's speed times this is added to reach_m [s]
max_obstacles: 0               # keep only the nearest N; 0 = all (the navigator gives the controller's slots to the most threatening)
use_robot_position: true       # order / filter by distance from /robot/odometry
robot_timeout_s: 0.5           # robot position older than this is not used for ordering [s]
show_raw_fixes: true           # draw the raw hedge_pos_ang fixes in ~markers
raw_fix_window_s: 2.0          # raw fixes drawn for this long [s]
robot_address: 5               # the robot's hedgehog address (its raw fixes are drawn differently)
scenario: ''                   # scenario name or file whose obstacles are added ('' = none)
# Moving obstacles: hedgehog addresses and their physical radii [m] (parallel lists). A scenario
# (~scenario) adds its moving obstacles' addresses and radii and its static obstacles.
obstacle_addresses: []
obstacle_radii_m: []
obstacle_radius_default_m: 0.10
# Static obstacles: list of {x, y, radius} in metres, map frame.
static_obstacles: []
