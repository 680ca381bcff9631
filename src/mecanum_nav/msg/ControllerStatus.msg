# Status of one MPC-DCBF control step, published by mpc_dcbf_node on ~status.

# stamp: time of the control step; frame_id: frame of the state (normally "map").
std_msgs/Header header

# What the controller is doing.
uint8 MODE_IDLE=0         # no goal or trajectory: zero command
uint8 MODE_SETPOINT=1     # driving to a goal pose
uint8 MODE_TRAJECTORY=2   # tracking a time-parameterised reference
uint8 MODE_GOAL_REACHED=3 # goal reached (or trajectory finished): zero command
uint8 MODE_STOPPED=4      # stopped for safety: stale inputs, rejected goal, solver fallback to stop
uint8 MODE_STALLED=5      # following the path layer's path without progress toward the goal for
                          # path_layer.stall_timeout_s (still trying, barrier active; see solver_status)
uint8 mode
string mode_name          # the same as text, e.g. "setpoint"

# Controller variant ("mpc-dcbf", "mpc-dc" or "mpc") and solver back-end (e.g. "osqp", "ipopt").
string controller
string solver

# Solver outcome: true when the optimisation converged and its first input was applied;
# false when the fallback (shifted previous plan or stop) was used.
bool success
string solver_status      # the back-end's status text, or the fallback reason
bool fallback_used

# Which safety mechanism acted on the applied step, most severe first: "unsafe" (neither the plan
# nor the least-violation search satisfies the applied step's barrier; the least-violating input
# is applied), "fallback-stop" / "fallback-plan" (the search's stop or escape, or the shifted
# previous plan after a failed solve), "slack-later" (slack only later in the horizon), "none".
string safety

# Wall-clock time of the solve [s].
float64 solve_time

# Optimal cost of the finite-horizon problem [-] (weights as configured).
float64 cost

# Largest slack of the D-CBF constraints over the horizon [m^2] (0 when the problem is feasible
# without relaxation).
float64 max_slack

# Smallest barrier value h = ||p - o||^2 - (r + r_obs + d_safe)^2 over all obstacles and the
# predicted horizon [m^2]; negative means inside a safety circle. +inf with no obstacles.
float64 min_barrier

# Number of obstacle constraints active (within tolerance of equality, or relaxed) in the plan.
uint32 num_active_constraints

# Number of obstacles considered in this step.
uint32 num_obstacles

# Distance from the robot to the goal or to the current reference point [m].
float64 distance_to_goal
