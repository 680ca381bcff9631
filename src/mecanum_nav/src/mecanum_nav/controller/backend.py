"""Shared pieces of the MPC-DCBF optimisation problem for every solver back-end: the layout of the
CasADi parameter vector (everything that may change between steps without a rebuild), the
decision and constraint layouts, symbolic kinematics, barrier and cost, the numeric cost and D-CBF
residuals, and the base and solution classes of a back-end. qp.py and nlp.py build on this module;
solvers.py, which imports both, chooses one.

Parameter vector p (one CasADi symbol, filled by pack_parameters):
    x0 (3) | x_ref (N+1, 3) row-major, heading already unwrapped | per obstacle slot j:
    (o_x, o_y, v_x, v_y, r_obs, enabled, velocity_std) (7 M) | gamma_eff | robot_radius + d_safe |
    Q (3) | R (3) | Q_terminal (3) | slack_weight | slack_linear_weight | arena_slack_weight |
    arena (x_min, x_max, y_min, y_max) | P_w | SCP proximal weight and floor |
    max_velocity_inflation | wheel rim-speed limit and lever lx + ly | previous input u_{-1}
    (v_long, v_lat, omega: the command applied last) | wheel rim-speed rate limit per step
"""
import casadi as ca
import numpy as np

from mecanum_base.kinematics import WHEEL_SIGNS
from mecanum_nav.model import step_heading


class COL(object):
    """Named columns of an obstacle row, the controller's obstacle data (one row per slot, in the
    parameter vector and in numpy): centre, constant velocity, radius, whether the slot is
    enabled (1) or switched off (0), and the standard deviation of its velocity estimate."""
    X, Y, VX, VY, RADIUS, ENABLED, VELOCITY_STD = range(7)
    POSITION = slice(X, Y + 1)
    VELOCITY = slice(VX, VY + 1)


OBSTACLE_FIELDS = 7  # the columns of COL


class ParameterLayout(object):
    """Offsets of each block of the parameter vector for a horizon N and M obstacle slots."""

    def __init__(self, N, M):
        self.N, self.M = int(N), int(M)
        sizes = [('x0', 3), ('x_ref', 3 * (self.N + 1)), ('obstacles', OBSTACLE_FIELDS * self.M),
                 ('gamma', 1), ('inflation', 1), ('Q', 3), ('R', 3), ('Q_terminal', 3),
                 ('slack_weight', 1), ('slack_linear_weight', 1), ('arena_slack_weight', 1),
                 ('arena', 4), ('P_w', 1), ('proximal', 2), ('max_inflation', 1),
                 ('wheels', 2), ('previous_input', 3), ('wheel_rate', 1)]
        self.slices = {}
        offset = 0
        for name, size in sizes:
            self.slices[name] = slice(offset, offset + size)
            offset += size
        self.size = offset

    def split(self, p):
        """Dictionary of the symbolic blocks of p (x_ref as (N+1) x 3, obstacles as M x 7)."""
        parts = {name: p[s] for name, s in self.slices.items()}
        parts['x_ref'] = ca.reshape(parts['x_ref'], 3, self.N + 1).T
        parts['obstacles'] = ca.reshape(parts['obstacles'], OBSTACLE_FIELDS, self.M).T
        return parts


class DecisionLayout(object):
    """Named slices of a back-end's decision vector, in this order:
    states X (3 (N+1), NLP only) | inputs U (3 N, row-major per step) | slack of the D-CBF rows at
    k = 0 (M) | slack of the rows at k >= 1 (M) | arena slack (1) | decay rates w (K M, row-major
    per step, 'decay' only). The applied step has its own slack so that a slack needed later in
    the horizon never relaxes the step that is executed."""

    def __init__(self, N, K, M, decay, states=False):
        self.N, self.K, self.M = int(N), int(K), int(M)
        sizes = [('states', 3 * (self.N + 1) if states else 0), ('inputs', 3 * self.N),
                 ('slack_now', self.M), ('slack_later', self.M), ('arena_slack', 1),
                 ('decay', self.K * self.M if decay else 0)]
        offset = 0
        for name, size in sizes:
            setattr(self, name, slice(offset, offset + size))
            offset += size
        self.size = offset
        self.slacks = slice(self.slack_now.start, self.slack_later.stop)
        self.relaxations = slice(self.slack_now.start, self.size)  # every variable >= 0
        self.arena_slack_index = self.arena_slack.start

    @property
    def num_inputs(self):
        return self.inputs.stop - self.inputs.start

    @property
    def num_decay(self):
        return self.decay.stop - self.decay.start

    def input_index(self, k, component):
        """Index of input component (0 v_long, 1 v_lat, 2 omega) of step k."""
        return self.inputs.start + 3 * k + component

    def slack_index(self, k, j):
        """Index of the slack relaxing the D-CBF row of step k and slot j."""
        return (self.slack_now if k == 0 else self.slack_later).start + j

    def decay_index(self, k, j):
        """Index of the decay rate w of step k and slot j ('decay' only)."""
        return self.decay.start + k * self.M + j


class ConstraintLayout(object):
    """Row blocks of the SCP-QP's linear constraints: D-CBF rows (row k M + j for step k < K and
    slot j), the arena rows (+x, -x, +y, -y of the centre for each step k = 1..N), then with the
    wheel polytope four two-sided wheel rows (FL, FR, RL, RR) per step k = 0..N-1, then with the
    wheel-speed rate limit four two-sided rate rows |W (u_k - u_{k-1})| <= limit per step
    k = 0..N-1 (u_{-1} the previous input, a parameter)."""

    ARENA_SIDES = 4
    WHEELS = 4

    def __init__(self, N, K, M, wheels=False, rate=False):
        self.N, self.K, self.M = int(N), int(K), int(M)
        self.dcbf = slice(0, self.K * self.M)
        self.arena = slice(self.dcbf.stop, self.dcbf.stop + self.ARENA_SIDES * self.N)
        self.wheels = slice(self.arena.stop,
                            self.arena.stop + (self.WHEELS * self.N if wheels else 0))
        self.rate = slice(self.wheels.stop,
                          self.wheels.stop + (self.WHEELS * self.N if rate else 0))
        self.size = self.rate.stop

    def wheel_row(self, k, wheel):
        return self.wheels.start + self.WHEELS * k + wheel

    def rate_row(self, k, wheel):
        """Row of wheel ``wheel``'s speed change from step k - 1 to step k (k = 0: from the
        previous input)."""
        return self.rate.start + self.WHEELS * k + wheel

    def dcbf_row(self, k, j):
        return self.dcbf.start + k * self.M + j

    def arena_row(self, k, side):
        """Row of arena side (0 x_min, 1 x_max, 2 y_min, 3 y_max) at step k = 1..N."""
        return self.arena.start + self.ARENA_SIDES * (k - 1) + side


def pack_parameters(layout, x0, x_ref, obstacle_rows, gamma_eff, settings):
    """Numeric parameter vector for the layout (numpy, one allocation)."""
    p = np.empty(layout.size)
    sl = layout.slices
    p[sl['x0']] = x0
    p[sl['x_ref']] = np.asarray(x_ref, dtype=float).reshape(-1)
    p[sl['obstacles']] = np.asarray(obstacle_rows, dtype=float).reshape(-1)
    p[sl['gamma']] = gamma_eff
    p[sl['inflation']] = settings.robot_radius + settings.d_safe
    p[sl['Q']] = settings.Q
    p[sl['R']] = settings.R
    p[sl['Q_terminal']] = settings.Q_terminal
    p[sl['slack_weight']] = settings.slack_weight
    p[sl['slack_linear_weight']] = settings.slack_linear_weight
    p[sl['arena_slack_weight']] = settings.arena_slack_weight
    p[sl['arena']] = settings.arena
    p[sl['P_w']] = settings.P_w
    p[sl['proximal']] = (settings.scp_proximal_weight, settings.scp_proximal_floor)
    p[sl['max_inflation']] = settings.max_velocity_inflation
    p[sl['wheels']] = (settings.rim_speed_limit, settings.wheel_lever)
    p[sl['previous_input']] = 0.0   # set per step (MpcController.step's previous_input)
    p[sl['wheel_rate']] = settings.wheel_rate_limit if settings.uses_wheel_rate_limit else 0.0
    return p


def wheel_coefficients(lever):
    """The coefficients of (v_long, v_lat, omega) in each wheel's rim speed r w_i (FL, FR, RL,
    RR) for the lever lx + ly (a CasADi symbol or a number): mecanum_base.kinematics.WHEEL_SIGNS,
    the rows of the wheel polytope and of the rate limit in both back-ends."""
    return [(s_long, s_lat, s_omega * lever) for s_long, s_lat, s_omega in WHEEL_SIGNS]


def wheel_rim_speeds(u, lever):
    """The four rim speeds W u of an input u (3-vector, CasADi or numpy) [m/s]."""
    return [c[0] * u[0] + c[1] * u[1] + c[2] * u[2] for c in wheel_coefficients(lever)]


def planar_step(px, py, theta, v_long, v_lat, omega, Ts, c, s):
    """The kinematic step (``model.rollout``) on scalars (CasADi or float) with c, s = cos, sin
    of the step heading ``model.step_heading(theta, omega, Ts)`` given (shared with the Jacobian
    of a condensed rollout): (px, py, theta) one step later."""
    return (px + Ts * (c * v_long - s * v_lat), py + Ts * (s * v_long + c * v_lat),
            theta + Ts * omega)


def symbolic_step(x, u, Ts):
    """The kinematic step on CasADi symbols: the one step of both back-ends (NLP dynamics, QP
    nominal rollout, rollout check)."""
    phi = step_heading(x[2], u[2], Ts)
    c, s = ca.cos(phi), ca.sin(phi)
    return ca.vertcat(*planar_step(x[0], x[1], x[2], u[0], u[1], u[2], Ts, c, s))


def symbolic_radius(obstacle, k, Ts, inflation, max_inflation):
    """Safety radius of the obstacle row at prediction step k: robot radius + d_safe + r_obs,
    grown by min(velocity_std k Ts, max_inflation) (barrier.predicted_safety_radii)."""
    growth = obstacle[COL.VELOCITY_STD] * (k * Ts)
    return inflation + obstacle[COL.RADIUS] + (ca.fmin(growth, max_inflation) if k else 0)


def symbolic_offset(px, py, obstacle, k, Ts):
    """(p - o(k)) of the robot centre from the obstacle row's constant-velocity prediction at
    step k: the barrier's argument, and half its position gradient."""
    return (px - (obstacle[COL.X] + k * Ts * obstacle[COL.VX]),
            py - (obstacle[COL.Y] + k * Ts * obstacle[COL.VY]))


def symbolic_barrier(px, py, obstacle, k, Ts, inflation, max_inflation):
    """h = ||p - o(k)||^2 - r(k)^2 of the obstacle row at step k (barrier.barrier on symbols):
    the one barrier definition of both back-ends (NLP constraints, QP linearisation, rollout
    check)."""
    dx, dy = symbolic_offset(px, py, obstacle, k, Ts)
    radius = symbolic_radius(obstacle, k, Ts, inflation, max_inflation)
    return dx * dx + dy * dy - radius * radius


def dcbf_expression(h_next, h_now, gamma, decay=1):
    """The D-CBF residual h(x_{k+1}) - w (1 - gamma) h(x_k) (barrier.dcbf_residual on
    symbols); >= 0 where the condition holds."""
    return h_next - decay * (1 - gamma) * h_now


def tracking_cost(X, U, parts, N):
    """0.5 sum_{k<N} (e_k' Q e_k + u_k' R u_k) + 0.5 e_N' Q_terminal e_N (paper eq. 5 plus a
    terminal weight). X is a list of N+1 state 3-vectors, U a list of N input 3-vectors."""
    Q, R, Qf = parts['Q'], parts['R'], parts['Q_terminal']
    J = 0
    for k in range(N):
        e = X[k] - parts['x_ref'][k, :].T
        J += 0.5 * ca.sum1(Q * e ** 2) + 0.5 * ca.sum1(R * U[k] ** 2)
    e = X[N] - parts['x_ref'][N, :].T
    return J + 0.5 * ca.sum1(Qf * e ** 2)


def relaxation_cost(slack, arena_slack, decay, parts):
    """Penalties of the relaxations: quadratic + linear on the D-CBF slack (exact penalty), the
    same on the arena slack, and P_w (w - 1)^2 on the decay rates."""
    J = parts['slack_weight'] * ca.sumsqr(slack) + parts['slack_linear_weight'] * ca.sum1(slack)
    J += parts['arena_slack_weight'] * (arena_slack ** 2 + arena_slack)
    if decay is not None:
        J += parts['P_w'] * ca.sumsqr(decay - 1)
    return J


def numeric_cost(X, U, x_ref, settings, slack, arena_slack=0.0, decay=None):
    """The objective above evaluated in numpy on a plan (used to report one comparable cost)."""
    e = np.asarray(X) - np.asarray(x_ref)
    e2 = e * e
    U = np.asarray(U)
    J = 0.5 * (float(np.dot(e2[:-1].sum(axis=0), settings.Q)) +
               float(np.dot((U * U).sum(axis=0), settings.R)) +
               float(np.dot(e2[-1], settings.Q_terminal)))
    return J + relaxation_penalty(settings, slack, arena_slack, decay)


def relaxation_penalty(settings, slack, arena_slack=0.0, decay=None):
    """The relaxation part of numeric_cost (slack, arena slack, decay rates)."""
    slack = np.asarray(slack, dtype=float)
    J = settings.slack_weight * float(np.dot(slack, slack)) + \
        settings.slack_linear_weight * float(slack.sum())
    J += settings.arena_slack_weight * (arena_slack ** 2 + arena_slack)
    if decay is not None:
        J += settings.P_w * float(np.sum((np.asarray(decay) - 1.0) ** 2))
    return float(J)


class BackendBase(object):
    """The interface every solver back-end declares (qp.QpBackend, nlp.NlpBackend), and what it
    fixes at construction: horizon N, CBF horizon K, obstacle slots M, Ts, the relaxation kind
    and the parameter layout; changing any of them means a new back-end.

    Lanes: a back-end may keep solver state per lane (QpBackend: one QP solver instance, with its
    working set, per homotopy topology; lane 0 solves the applied plan). keeps_lane_state says
    whether it does; the lane methods are no-ops for one that does not."""

    keeps_lane_state = False
    """True when solves on different lanes keep separate solver state (warm starts)."""

    def __init__(self, settings, num_slots):
        self.name = settings.solver
        self.N, self.M = settings.N, int(num_slots)
        self.K = settings.N if settings.cbf_horizon is None else settings.cbf_horizon
        self.Ts = settings.Ts
        self.decay = settings.relaxation == 'decay'
        self.layout = ParameterLayout(self.N, self.M)

    def solve(self, p, settings, U_guess, w_guess, lane=0):
        """Solve from the parameter vector p (pack_parameters: state, reference, obstacle slots,
        gamma, weights), warm-started at the inputs U_guess (N, 3) and decay rates w_guess (K, M),
        on ``lane``; returns a BackendSolution."""
        raise NotImplementedError

    def reset(self):
        """Forget every warm start (the next solve on each lane is a cold one)."""
        raise NotImplementedError

    def renew_solvers(self):
        """Replace every lane's solver state by a fresh instance, as a new back-end would have
        it (a cold solve of an active-set QP solver still starts from the working set its
        instance remembers; after this one it does not). No-op for a back-end without lanes."""

    def prepare_lanes(self, count):
        """Create the solver state of lanes 0 .. count-1 now, not on first use."""

    def swap_lanes(self, a, b):
        """Exchange the solver state of lanes a and b."""

    def component_times(self, repeats=200):
        """Wall time [s] of one evaluation of each compiled part of a solve ({} if none), for
        the benchmark's profile (qp.QpBackend: 'qp_data', 'rollout_check')."""
        return {}


class BackendSolution(object):
    """What a back-end returns: inputs U (N, 3), D-CBF slack per slot (M,), decay rates
    (K, M) or None, arena slack, whether it converged, its status text, iterations."""

    __slots__ = ('U', 'slack', 'decay', 'arena_slack', 'success', 'status', 'iterations',
                 'solver_time', 'X', 'residual', 'barrier', 'tracking_cost', 'overrun')

    def __init__(self, U, slack, decay, arena_slack, success, status, iterations, solver_time):
        self.U, self.slack, self.decay, self.arena_slack = U, slack, decay, arena_slack
        self.success, self.status, self.iterations = success, status, iterations
        self.solver_time = solver_time
        # Exact rollout, D-CBF residuals and barrier values per slot, and the tracking part of
        # the cost on that rollout, if already computed.
        self.X = self.residual = self.barrier = self.tracking_cost = None
        # The solve ended past settings.qp_time_limit (then success is False: not applied).
        self.overrun = False


def slot_residuals(X, obstacle_rows, inflation, gamma_eff, Ts, horizon, decay=None,
                   return_barrier=False, max_inflation=0.0):
    """Nonlinear D-CBF residuals r[k, j] = h_j(x_{k+1}) - w (1 - gamma) h_j(x_k), k < horizon,
    of the plan X (N+1, 3) for every obstacle slot row; +inf for switched-off slots. With
    return_barrier also h (N+1, M) along the plan."""
    from mecanum_nav.barrier import barrier_along, dcbf_residual, predicted_safety_radii
    rows = np.asarray(obstacle_rows, dtype=float).reshape(-1, OBSTACLE_FIELDS)
    if rows.shape[0] == 0:
        r, h = np.zeros((horizon, 0)), np.zeros((X.shape[0], 0))
    else:
        radii = predicted_safety_radii(inflation + rows[:, COL.RADIUS], rows[:, COL.VELOCITY_STD],
                                       Ts, X.shape[0], max_inflation)
        h = barrier_along(X, rows[:, COL.POSITION], rows[:, COL.VELOCITY], radii, Ts)
        r = dcbf_residual(h, gamma_eff, decay=decay, horizon=horizon)
        r = np.where(rows[None, :, COL.ENABLED] > 0.5, r, np.inf)
    return (r, h) if return_barrier else r
