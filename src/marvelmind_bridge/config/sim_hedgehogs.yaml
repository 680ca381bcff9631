# sim_hedgehogs parameters (private namespace). Each effect can be switched off.
robot_hedgehogs:                 # mounting point(s) in base_link, m; must match hedge_bridge's
  - {address: 5, offset_x_m: 0.0, offset_y_m: 0.0}
total_rate_hz: 16.0              # system update rate, Hz, shared round-robin by all hedgehogs (TDMA)
latency_s: 0.05                  # emission -> publication, s
noise_enabled: true
noise_std_m: 0.02                # Gaussian noise per axis, m
dropouts_enabled: true
dropout_probability: 0.02        # per sample: flags bit 0 set, stale coordinates
outliers_enabled: true
outlier_probability: 0.005       # per sample: a jump of outlier_min_m .. outlier_max_m
outlier_min_m: 0.3
outlier_max_m: 1.0
seed: 0                          # random generator seed (runs are reproducible)
device_clock_start_ms: 5000      # device clock at the first slot (ms since wake-up, not ROS time)
reboot_at_s: 0.0                 # s after the first slot: the robot hedgehogs' device clock restarts (reboot); 0 = never
reboot_clock_start_ms: 300       # device clock right after that reboot, ms
hedgehog_height_m: 0.25          # z reported, m
pair_angle_enabled: false        # fill hedge_pos_ang.angle (deg) with the robot heading
pair_angle_offset_deg: 0.0       # angle reported when the robot's yaw is 0, deg
mark_other_hedgehogs: true       # flags bit 6 (data for another hedgehog) on non-robot samples
ground_truth_timeout_s: 1.0      # a hedgehog without ground truth this long leaves the TDMA cycle, s
tick_rate_hz: 200.0              # internal scheduling tick, Hz
ground_truth_topic: sim/ground_truth   # relative: in each robot's namespace with robots
obstacle_topic: /sim/obstacle_odometry
silent_topic: /sim/silent_hedgehogs   # addresses that do not report now (a scenario's silent intervals)
robots: {}                       # a fleet: {NAME: [{address, offset_x_m, offset_y_m}], ...} (sim.launch fleet:=true); {} = one robot (robot_hedgehogs)
