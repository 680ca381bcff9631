# mission_monitor parameters (private, ~name): the only place their defaults are stored
# (mecanum_nav.node_settings.MissionMonitorSettings declares type, unit and range).
scenario: square_static_moving   # shipped scenario name or path
out: ''                          # report folder ('' = ~/.ros/mecanum_nav/reports/SCENARIO-TIME)
rate_hz: 0.0                     # ground-truth sampling [Hz]; 0 = 1 / Ts
progress_period_s: 5.0           # progress line every [s]
time_limit_s: 0.0                # give up after this mission time [s]; 0 = the scenario's duration
goal_tolerance_m: 0.0            # [m]; 0 = max(scenario's, ground_truth_tolerance_m)
goal_tolerance_rad: 0.0          # [rad]; 0 = max(scenario's, ground_truth_tolerance_rad)
# The live controller stops within its own tolerance of the Marvelmind estimate (noise ~2 cm,
# single-hedgehog heading from motion): judged on ground truth the goal counts within these.
ground_truth_tolerance_m: 0.10   # [m]
ground_truth_tolerance_rad: 0.25 # [rad]
settle_s: 0.5                    # within the tolerance this long = reached [s]
min_duration_s: 0.0              # not done before this mission time [s] (parked-robot scenarios)
clearance_tolerance_m: 0.02      # success needs ground-truth clearance >= d_safe - this [m]
write_plots: true                # PNG figures in the report
shutdown_when_done: true         # end the launch when done (mission_monitor is a required node)
