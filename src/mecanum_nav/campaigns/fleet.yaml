# Fleet campaign (issue 20): several robots in one arena, each with its own navigator, seeing the
# others as moving obstacles (make campaign CAMPAIGN_ARGS="fleet --workers 2").
# Schema: README section "Campaigns"; the fleet families: section "Fleets (offline...)".
name: fleet
seed: 1                          # campaign seed: same seed -> identical scenario files
arena: [-0.5, 2.5, -0.5, 2.5]    # [m] robot-centre bounds of every scenario (the paper's arena)
controller:                      # ControllerSettings overrides for every robot (paper values;
  v_max: 0.26                    # [m/s]                 robot radius 0.235 m by default)
  omega_max: 1.8                 # [rad/s]
  d_safe: 0.03                   # [m]
  gamma: 0.1                     # [-]
  solver: qpoases
mode: shipped                    # every robot's goal gets what mpc_dcbf gives a clicked goal
shared_avoidance: shared         # robots share their plans (mpc_dcbf's default); off = the
                                 # constant-velocity ablation; both = every case in both modes
                                 # side by side (campaign --shared-avoidance)
plant:                           # plant imperfections of every family
  integration: exact             # closed-form arcs: model error as on a robot
  localisation: marvelmind       # one simulated Marvelmind system for every robot and mover,
                                 # each robot through its own bridge core and tracker; ideal =
                                 # ground truth (campaign --feed ideal)
defaults:
  duration_s: 30.0               # [s] simulated time of each scenario (plus dwell_s)
  dwell_s: 3.0                   # [s] keep simulating after the last robot arrived
  goal_tolerance_m: 0.05         # [m]
  goal_tolerance_deg: 5.0        # [deg]
families:
  fleet_swap:                    # 2-6 robots evenly on a circle of 0.9-1.3 m round the arena
    count: 80                    # centre, each to the antipodal point (the classic benchmark)
  fleet_crossing:                # two streams of 2 robots side by side, one along +x, one
    count: 60                    # along +y, crossing near the centre
  fleet_random:                  # 2-4 robots with random start/goal pairs (clear of one
    count: 80                    # another), 0-3 movers crossing their routes
