# MPC-DCBF controller settings (mecanum_nav.controller.ControllerSettings), the paper's values.
# Load with ControllerSettings.from_dict(yaml.safe_load(open(...))); mpc_dcbf_node reads the same
# keys as private parameters. Units in brackets.
# The robot's own numbers are not here: robot_radius, wheel_radius, half_wheelbase, half_track
# max_wheel_speed and max_wheel_accel default to the robot description (mecanum_base
# config/robot.yaml), base_rate_hz to base_node's rate_hz (mecanum_base config/base.yaml), which
# the base reads too. Writing one here overrides it for the controller only.
Ts: 0.1                    # [s] sampling time of the model and the control loop (10 Hz)
N: 20                      # [steps] prediction horizon (2 s)
cbf_horizon: null          # [steps] D-CBF constraints on k = 0..cbf_horizon-1; null = N
gamma: 0.1                 # [-] D-CBF decay, h(x_{k+1}) >= (1 - gamma) h(x_k), in [0, 1] (paper)
d_safe: 0.03               # [m] safety distance (paper)
v_max: 0.26                # [m/s] bound on |v_long| and |v_lat| (paper)
omega_max: 1.8             # [rad/s] bound on |omega| (paper)
input_set: both            # box (paper: |v_long|, |v_lat| <= v_max, |omega| <= omega_max) | wheels
                           #   (Mecanum wheel-speed polytope: |v_long| + |v_lat| + (lx + ly)|omega|
                           #   <= wheel_radius * max_wheel_speed) | both (intersection)
max_velocity_inflation: 0.10  # [m] cap of the radius growth r + min(velocity_std k Ts, this) over
                           #   the horizon (velocity_std: std of the obstacle's velocity estimate)
homotopy_candidates: 1     # [-] K warm starts in distinct topologies near obstacles (1 = the paper's controller)
homotopy_trigger_m: 1.0    # [m] extra candidates only while an obstacle's surface comes this close to the plan
homotopy_hysteresis: 0.2   # [-] keep the last topology while it costs <= (1 + this) x the cheapest
Q: [1000.0, 900.0, 10.0]   # [1/m^2, 1/m^2, 1/rad^2] pose error weights x, y, theta (paper Q_tr)
R: [0.20, 0.20, 0.15]      # [s^2/m^2, s^2/m^2, s^2/rad^2] input weights v_long, v_lat, omega
                           #   (paper R_tr: 0.20 linear velocity, 0.15 angular; see README)
Q_terminal: [1000.0, 900.0, 10.0]  # [as Q] pose error weights at the end of the horizon
slack_weight: 1.0e+6       # [1/m^4] quadratic weight of each D-CBF slack
slack_linear_weight: 1.0e+6  # [1/m^2] linear weight of each D-CBF slack (exact penalty)
arena_slack_weight: 1.0e+6 # [1/m^2 and 1/m] quadratic and linear weight of the arena slack
relaxation: slack          # slack | decay (adds the decay rates w_k of Zeng, Li, Sreenath 2021)
P_w: 1000.0                # [-] weight of (w_k - 1)^2 (relaxation: decay)
arena: [-0.5, 2.5, -0.5, 2.5]  # [m] robot-centre bounds x_min, x_max, y_min, y_max (3 x 3 m)
max_obstacles: 8           # [-] obstacle slots of the built problem (nearest obstacles used)
controller: mpc-dcbf       # mpc-dcbf | mpc-dc (h >= 0) | mpc (no safety constraint)
solver: qpoases            # qpoases | daqp (SCP-QP, production) | ipopt (reference NLP)
max_iterations: 1          # [-] QP solves per step while inputs still move (SCP back-ends; 1 =
                           #   real-time iteration); up to twice as many while the plan violates
                           #   the D-CBF; at least 2 on a cold start
scp_proximal_weight: 1.0   # [-] Levenberg-Marquardt damping: proximal weight = this * H_ii + floor
scp_proximal_floor: 1.0    # [s^2/m^2, s^2/rad^2] absolute part of the proximal weight
scp_trust_region_v: 0.26   # [m/s] trust region of one SCP iteration on v_long, v_lat
scp_trust_region_omega: 0.2  # [rad/s] trust region of one SCP iteration on omega
scp_step_tolerance: 0.02   # [m/s, rad/s] SCP re-linearises while an input moves more than this
cbf_tolerance: 1.0e-4      # [m^2] nonlinear D-CBF violation tolerated (0.15 mm at the safety
                           #   circle); smaller slack reads 0
active_tolerance: 1.0e-4   # [m^2] a D-CBF constraint within this of equality counts as active
solver_max_iter: null      # [-] solver iteration limit (null = solver default, IPOPT 500)
solver_time_limit: null    # [s] wall-time limit of one IPOPT solve (null = none)
qp_time_limit: 0.05        # [s] CPU-time limit of one SCP solve (qpoases, daqp): a later plan is
                           #   discarded, the shifted previous plan applied (overrun, counted);
                           #   null = none
