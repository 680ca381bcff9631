# Default Monte-Carlo safety campaign (make campaign): 335 scenarios over every family.
# Schema: README section "Campaigns". A parameter is one value or [low, high] (uniform).
name: default
seed: 1                          # campaign seed: same seed -> identical scenario files
arena: [-0.5, 2.5, -0.5, 2.5]    # [m] robot-centre bounds of every scenario (the paper's arena)
controller:                      # ControllerSettings overrides for every scenario (paper values)
  v_max: 0.26                    # [m/s]
  omega_max: 1.8                 # [rad/s]
  d_safe: 0.03                   # [m]
  gamma: 0.1                     # [-]
  solver: qpoases
mode: shipped                    # a goal gets what mpc_dcbf gives a clicked goal (path layer,
                                 # three candidates); paper | both (campaign --mode / --paper)
plant:                           # plant imperfections of every family (a family's own win)
  integration: exact             # closed-form arcs: model error as on a robot
  localisation: marvelmind       # the navigator sees simulated Marvelmind samples through the
                                 # bridge's EKF and the tracker (as in sim.launch); ideal = truth
defaults:                        # family parameters every family starts from
  duration_s: 15.0               # [s] simulated time of each scenario (plus dwell_s)
  dwell_s: 3.0                   # [s] keep simulating after arrival (a ram after it counts)
  goal_tolerance_m: 0.05         # [m]
  goal_tolerance_deg: 5.0        # [deg]
families:
  random_setpoint:               # 0-3 static obstacles near the route, 0-2 crossing obstacles
    count: 60
  head_on:                       # one obstacle walking down the route towards the robot
    count: 30
  overtaking:                    # one slow obstacle ahead on the route, same direction
    count: 30
  pincer:                        # two obstacles converging on one point of the route
    count: 30
  dense_clutter:                 # 4-7 small static obstacles anywhere, 0-1 crossing
    count: 30
  tracking_crossers:             # line or L-shaped path at 0.1-0.2 m/s, 1-2 crossing obstacles
    count: 30
  clutter:                       # 10-30 small statics (half against the walls), 0-5 crossing,
    count: 30                    # start and goal by the walls, always a way through
    duration_s: 45.0             # [s] long detours round the furniture
  fast_crossers:                 # 1-2 obstacles crossing the route at 0.3-1.0 m/s (faster
    count: 30                    # than the robot's 0.26 m/s: the barrier can be infeasible)
  cornering:                     # start in a corner pocket, goal along a wall; 1-2 obstacles
    count: 30                    # drive diagonally into the corner at 0.1-0.25 m/s
  noisy_lag:                     # random set-point tasks with Marvelmind-like noise and lag
    count: 35
    plant:
      localisation: ideal        # raw noise straight into the navigator (no EKF): harsher
      position_noise_std_m: [0.005, 0.03]         # [m]
      heading_noise_std_rad: [0.0, 0.03]          # [rad]
      obstacle_position_noise_std_m: [0.0, 0.02]  # [m]
      actuator_time_constant_s: [0.02, 0.15]      # [s]
