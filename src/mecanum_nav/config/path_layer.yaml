# Path layer (README "Path layer"): global path around the static obstacles for the MPC-DCBF.
# The single source of the defaults of mecanum_nav.planning.settings.PathLayerSettings.
enabled: false                 # [-] plan a path around static obstacles instead of a bare set-point
clearance_margin_m: 0.05       # [m] planned clearance beyond robot_radius + d_safe
line_of_sight: true            # [-] the MPC tracks the farthest path point in free line of sight
                               #   (the bare goal once in sight), then the path beyond it at v_max;
                               #   false: the progress reference at speed_fraction
sight_margin_m: 0.02           # [m] clearance beyond robot_radius + d_safe a line of sight keeps
speed_fraction: 0.8            # [-] reference speed along the path as a fraction of v_max
heading: goal                  # [-] 'goal' (hold the goal heading) or 'tangent' (face along the path)
tangent_blend_m: 0.3           # [m] 'tangent': turn to the goal heading over this last stretch
goal_tolerance_m: 0.05         # [m] replan when the goal moves more than this
goal_heading_tolerance_rad: 0.05  # [rad] replan when the goal heading changes more than this
obstacle_tolerance_m: 0.05     # [m] replan when a static obstacle moves or grows more than this
off_path_distance_m: 0.5       # [m] replan when the robot is farther than this from the path
progress_min_m: 0.05           # [m] less progress toward the goal than this counts as none
stall_time_s: 5.0              # [s] no progress this long: replan from where the robot is
stall_timeout_s: 15.0          # [s] no progress this long: state 'stalled'
topology_hysteresis: 0.2       # [-] statics changed: a path round the other side of an obstacle
                               #   replaces a still-clear current path only if 20 % shorter
parked_obstacle_speed_m_s: 0.05  # [m/s] at a stall replan, moving obstacles slower than this count as static
reached_tolerance_m: 0.05      # [m] within this of the goal the layer is 'reached' (no stall watch)
window_back_m: 0.3             # [m] robot projection searched this far behind the last one
window_ahead_m: 0.5            # [m] ... and this far ahead (plus what the reference ran since)
