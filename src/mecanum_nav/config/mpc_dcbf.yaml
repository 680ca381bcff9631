# mpc_dcbf_node parameters (private, ~name): the only place their defaults are stored
# (mecanum_nav.node_settings.MpcDcbfSettings declares type, unit and range). Controller settings
# (Ts, N, gamma, d_safe, weights, limits, solver) come from the scenario (~scenario) or from
# ~controller_config / ~controller, then ~controller_overrides; see README "Nodes" and "Tuning".
scenario: ''                   # scenario name or path ('' = goals from RViz / ~path)
controller_config: ''          # YAML file of ControllerSettings fields ('' = the core's defaults)
controller: {}                 # ControllerSettings fields over controller_config
controller_overrides: {}       # ControllerSettings fields applied last
control_rate_hz: 0.0           # timer rate [Hz]; 0 = 1 / Ts (the prediction assumes one step per Ts)
odometry_timeout_s: 0.15       # older /robot/odometry -> zero command + ERROR [s]
obstacles_timeout_s: 0.5       # older /obstacles -> hold the pose with the last obstacles, movers grown [s] (tracker at 10 Hz)
obstacles_grace_s: 1.0         # ... for this long more, then the hold reports ERROR [s]
require_obstacles: true        # false: run without an obstacle_tracker (no obstacles known)
silent_obstacle_timeout_s: 2.0  # an obstacle's last fix older than this (hedgehog silent) and its disc within reach: hold, "obstacle silent" [s]
require_every_obstacle_seen: true  # hold while a configured obstacle hedgehog has never reported (ObstacleArray.never_reported)
stale_growth_speed_m_s: 0.5    # stale /obstacles: a mover's disc at its last position grows by max(this, its speed) x age [m/s]
stale_growth_max_m: 1.0        # ... at most by this [m]
heading_cone_sigmas: 3.0       # heading uncertain: translate only if safe for every heading within k yaw std [-]
goal_tolerance_m: 0.05         # goal reached within this distance [m] (a scenario's own tolerance if larger)
goal_tolerance_rad: 0.1        # ... and this heading error [rad]
frame_id: map                  # frame of odometry, obstacles, goals and published paths
wait_for_mission_start: false  # true (sim.launch): a scenario's reference starts at /mission/start
path_speed_m_s: 0.2            # speed along a nav_msgs/Path received on ~path [m/s]
robot_uncertainty_sigmas: 2.0  # obstacle radius += min(k * sigma_max(robot pose covariance), cap) [-]
max_robot_inflation_m: 0.05    # cap of that inflation [m]
max_yaw_std_rad: 0.1745        # yaw std of /robot/odometry above this: hold the pose, "heading uncertain" [rad] (10 deg)
heading_acquisition: true      # heading uncertain and a goal to go to: short straight moves so the estimator sees the heading
heading_acquisition_speed_m_s: 0.1     # forward speed of such a move [m/s]
heading_acquisition_distance_m: 0.4    # length of one move [m] (the bridge needs motion_min_distance_m = 0.3)
heading_acquisition_attempts: 2        # moves tried before holding with "no heading after N acquisition moves" [-]
goal_leave_distance_m: 0.15    # after arrival, pushed farther than this off the goal: drive back to it [m]
goal_taken_s: 1.0              # an obstacle's safety circle covers the goal this long: mode stalled, "goal taken" [s]
stall_timeout_s: 15.0          # goals without the path layer: no progress this long -> mode stalled [s]
progress_min_m: 0.05           # ... less progress toward the goal than this counts as none [m]
goal_homotopy_candidates: 3    # K homotopy candidates (controller homotopy_candidates) for goals from RViz [-]; 1 = the paper's controller
path_layer: {enabled: true}    # goals from RViz: plan around static obstacles (README "Path layer"; keys of config/path_layer.yaml)
publish_markers: true          # ~markers for RViz (only built while someone subscribes)
marker_rate_hz: 5.0            # ~markers at most this often [Hz] (0 = every control step)
prediction_marker_every: 4     # draw every k-th predicted obstacle position [-]
dynamic_reconfigure: true      # live tuning server on ~ (gamma, d_safe, weights, limits)
robot_address: 0               # the robot's hedgehog address in a fleet: its plan on /fleet/plan_<address> (0 = no fleet: no plan)
fleet_addresses: []            # the other fleet robots' addresses: their plans from /fleet/plan_<address> (README "Shared avoidance")
shared_avoidance: true         # fleet robots with fresh plans: predicted by their plans, reciprocal share of the barrier; false = constant velocity, full responsibility (the ablation)
plan_timeout_s: 0.3            # an other robot's plan older than this is stale: full responsibility [s] (3 control periods)
robot_share: 0.5               # the robot's share of a robot-robot barrier [-] (at least (R_i + d_safe) / (R_i + R_j + d_safe))
plan_age_growth_m_s: 0.2       # a robot may depart from its last plan this fast: shared row radius += share x this x age [m/s]
tie_break_offset_m: 0.05       # head-on: the other robot's row moves this far to the left, so all pass right [m] (0 = none)
tie_break_angle_rad: 0.35      # ... for encounters closer to head-on than this [rad] (20 deg)
reciprocal_min_speed_m_s: 0.05  # the share only with a robot whose plan moves at least this fast; one planning to stand: full responsibility [m/s] (0 = always)
