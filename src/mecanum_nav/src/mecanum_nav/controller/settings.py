"""Settings of the MPC-DCBF controller: every weight, limit and structural choice in one dataclass,
validated once (ControllerSettings.validate) before a problem is built. Imports no CasADi, so
scenario files and parameter readers can use it without loading the solvers.

The robot's own numbers (``robot_radius`` and the wheel geometry of the wheel-speed polytope) are
not written here: their defaults are the robot description, mecanum_base ``config/robot.yaml``
(``mecanum_base.robot``), which the base reads too. Setting one explicitly (a scenario's
``controller:`` block, ``~controller`` or ``~controller_overrides``) still overrides it for this
controller only, e.g. to study another robot offline."""
import dataclasses
import math
from dataclasses import dataclass, field
from typing import Optional, Tuple

import numpy as np

from mecanum_base.kinematics import WHEEL_SIGNS
from mecanum_base.robot import robot_description
from mecanum_base.settings import BaseNodeSettings

CONTROLLERS = ('mpc-dcbf', 'mpc-dc', 'mpc')
RELAXATIONS = ('slack', 'decay')
INPUT_SETS = ('box', 'wheels', 'both')
DEFAULT_SOLVER = 'qpoases'
QP_SOLVERS = ('qpoases', 'daqp')   # SCP-QP back-end (controller/qp.py)
NLP_SOLVERS = ('ipopt',)          # NLP reference back-end (controller/nlp.py)
SOLVERS = QP_SOLVERS + NLP_SOLVERS
# Fields whose change needs a new CasADi problem; every other field is a parameter of the built one.
STRUCTURAL_FIELDS = ('Ts', 'N', 'cbf_horizon', 'max_obstacles', 'solver', 'relaxation',
                     'solver_max_iter', 'solver_time_limit', 'input_set', 'uses_wheel_rate_limit')
# (uses_wheel_rate_limit is a property: the rate rows exist or not; their value is a parameter.)
# WHEEL_SIGNS (mecanum_base.kinematics): signs of (v_long, v_lat, (lx + ly) omega) in each
# wheel's rim speed r w_i, FL, FR, RL, RR: the one definition of the wheel polytope's and the rate
# rows' coefficients, in both back-ends (backend.wheel_coefficients) and in numpy (wheel_rows).
LIMIT_MARGIN = 1.0e-6
"""Relative margin of the MPC's wheel polytope and wheel-speed rate rows below the base's limits,
so that rounding on the way to the base (twist -> float64 message -> inverse kinematics) never
makes a certified command exceed base_node's ``saturate`` or ``limit_acceleration`` bound (a plan
on the polytope's face read 20.000000000000004 rad/s at the base without it) [-]."""


def _from_robot(name):
    """A field whose default is the robot description's ``name``, read when settings are built."""
    return field(default_factory=lambda: getattr(robot_description(), name))


def _base_rate_hz():
    """base_node's /wheel_cmd rate, the default of mecanum_base config/base.yaml [Hz]."""
    return float(BaseNodeSettings.defaults()['rate_hz'])


def _as_vector(value, n, name, positive=False, nonnegative=False):
    arr = np.asarray(value, dtype=float).reshape(-1) if np.ndim(value) else None
    if arr is None or arr.shape != (n,):
        raise ValueError('%s must be %d numbers, got %r' % (name, n, value))
    if not np.all(np.isfinite(arr)):
        raise ValueError('%s must be finite, got %r' % (name, value))
    if positive and np.any(arr <= 0):
        raise ValueError('%s must be > 0, got %r' % (name, value))
    if nonnegative and np.any(arr < 0):
        raise ValueError('%s must be >= 0, got %r' % (name, value))
    return tuple(float(v) for v in arr)


def _check_number(name, value, low=None, high=None, low_open=False, integer=False):
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError('%s must be a number, got %r' % (name, value))
    if integer and int(value) != value:
        raise ValueError('%s must be an integer, got %r' % (name, value))
    if not math.isfinite(value):
        raise ValueError('%s must be finite, got %r' % (name, value))
    if low is not None and (value <= low if low_open else value < low):
        raise ValueError('%s = %r out of range: must be %s %r%s' % (
            name, value, '>' if low_open else '>=', low,
            '' if high is None else ' and <= %r' % high))
    if high is not None and value > high:
        raise ValueError('%s = %r out of range: must be <= %r' % (name, value, high))


@dataclass
class ControllerSettings:
    """Every tunable of the MPC-DCBF controller (SI units)."""
    Ts: float = 0.1
    """Sampling time of the prediction model and the control loop [s]."""
    N: int = 20
    """Prediction horizon [steps]."""
    cbf_horizon: Optional[int] = None
    """Number of horizon steps k = 0..cbf_horizon-1 with a D-CBF constraint; None = N."""
    gamma: float = 0.1
    """D-CBF decay rate gamma in [0, 1] of h(x_{k+1}) >= (1 - gamma) h(x_k) [-]."""
    d_safe: float = 0.03
    """Safety distance added to the robot and obstacle radii [m]."""
    robot_radius: float = _from_robot('radius_m')
    """Radius of the circle enclosing the robot [m]; default: the robot description's radius_m
    (mecanum_base config/robot.yaml)."""
    v_max: float = 0.26
    """Bound on |v_long| and |v_lat| [m/s]."""
    omega_max: float = 1.8
    """Bound on |omega| [rad/s]."""
    input_set: str = 'both'
    """Inputs the MPC may command: 'box' (the paper: |v_long|, |v_lat| <= v_max, |omega| <=
    omega_max), 'wheels' (the Mecanum wheel-speed polytope |v_long| + |v_lat| + (lx + ly) |omega|
    <= wheel_radius * max_wheel_speed, i.e. every wheel within its limit, so the base never
    rescales a command) or 'both' (their intersection)."""
    wheel_radius: float = _from_robot('wheel_radius_m')
    """Mecanum wheel radius r [m]; default: the robot description's wheel_radius_m."""
    half_wheelbase: float = _from_robot('half_wheelbase_m')
    """lx, robot centre to the front/rear axle [m]; default: the robot description's
    half_wheelbase_m."""
    half_track: float = _from_robot('half_track_m')
    """ly, robot centre to the left/right wheel contact line [m]; default: the robot
    description's half_track_m."""
    max_wheel_speed: float = _from_robot('max_wheel_speed_rad_s')
    """Fastest wheel speed the base executes unscaled [rad/s]; default: the robot description's
    max_wheel_speed_rad_s (the base's saturation limit)."""
    max_wheel_accel: float = _from_robot('max_wheel_accel_rad_s2')
    """Wheel acceleration limit of the base [rad/s^2]; default: the robot description's
    max_wheel_accel_rad_s2 (base_node's limit_acceleration). When > 0 the MPC constrains every
    wheel's speed change between consecutive inputs, |W (u_k - u_{k-1})| <= r max_wheel_accel /
    base_rate_hz for k = 0..N-1 (u_{-1} the previously applied command), i.e. to what the base
    passes within ONE of its ticks: the base then executes every certified input as the step the
    model holds for Ts, never ramps it. 0 = no rate rows (and no base limit)."""
    base_rate_hz: float = field(default_factory=_base_rate_hz)
    """base_node's tick rate [Hz], the dt of the rate rows (1 / base_rate_hz); default:
    rate_hz of mecanum_base config/base.yaml, which base_node reads."""
    qp_time_limit: Optional[float] = None
    """Time limit of one SCP solve (QP back-ends; each homotopy candidate's solve has its own)
    [s], in CPU time of the solving thread (time the thread waits for a core is not counted, but a
    slower or cache-starved machine still spends more of it); a real-time guard of the deployed
    node, so config/controller.yaml (robot.launch, sim.launch without a scenario) sets 0.05 s =
    Ts / 2, while the default here, and so scenarios and offline runs, has none: an offline
    result must not depend on the speed of the machine it ran on. A solve that ends
    past it is an overrun: its plan is discarded and the step falls back to the shifted previous
    plan (StepResult.overrun, counted). Checked after each QP of the SCP loop (CasADi's qpOASES
    and daqp interfaces offer no effective time limit of their own); a cold solve (after reset():
    no previous plan to shift) is not limited. None = no limit."""
    max_velocity_inflation: float = 0.10
    """Cap of the growth of an obstacle's radius over the horizon: at prediction step k the
    controller uses r + min(velocity_std * k * Ts, max_velocity_inflation) [m]."""
    Q: Tuple[float, float, float] = (1000.0, 900.0, 10.0)
    """Stage weights on the pose error (x [1/m^2], y [1/m^2], theta [1/rad^2]) (paper Q_tr)."""
    R: Tuple[float, float, float] = (0.20, 0.20, 0.15)
    """Stage weights on (v_long, v_lat [s^2/m^2], omega [s^2/rad^2]); from the paper's R_tr, see
    README (linear velocity weight on both linear components, angular weight on omega)."""
    Q_terminal: Tuple[float, float, float] = (1000.0, 900.0, 10.0)
    """Weights on the pose error at the end of the horizon (same units as Q)."""
    slack_weight: float = 1.0e6
    """Quadratic weight on each D-CBF slack [1/m^4]."""
    slack_linear_weight: float = 1.0e6
    """Linear weight on each D-CBF slack [1/m^2]; large enough to be an exact penalty."""
    arena_slack_weight: float = 1.0e6
    """Quadratic and linear weight on the arena-bound slack [1/m^2, 1/m]."""
    relaxation: str = 'slack'
    """'slack' (slack only) or 'decay' (slack plus the decay-rate relaxation w_k, CDC 2021)."""
    P_w: float = 1.0e3
    """Weight of (w_k - 1)^2 in the decay-rate relaxation [-]."""
    arena: Tuple[float, float, float, float] = (-0.5, 2.5, -0.5, 2.5)
    """Bounds on the robot centre (x_min, x_max, y_min, y_max) [m]."""
    max_obstacles: int = 8
    """Number of obstacle slots in the built problem (the nearest ones are used) [-]."""
    controller: str = 'mpc-dcbf'
    """'mpc-dcbf', 'mpc-dc' (h >= 0, gamma = 1) or 'mpc' (no safety constraint)."""
    solver: str = DEFAULT_SOLVER
    """Back-end: a QP solver of the SCP path ('qpoases', 'daqp') or 'ipopt'."""
    max_iterations: int = 1
    """SCP iterations (QP solves) per step of the QP back-ends while the inputs still move (1 =
    real-time iteration: the warm start converges over the steps); a plan violating the nonlinear
    D-CBF gets up to as many again; at least 2 on a cold start (heuristic initial plan) [-]."""
    scp_step_tolerance: float = 0.02
    """SCP stops when no input moved more than this from the linearisation point [m/s, rad/s]."""
    scp_proximal_weight: float = 1.0
    """Levenberg-Marquardt damping of the SCP QPs: each input gets the proximal weight
    rho_i = scp_proximal_weight * H_ii + scp_proximal_floor on (U_i - U_bar_i)^2 (a trust region
    around the linearisation point; no effect on the converged solution) [-]."""
    scp_proximal_floor: float = 1.0
    """Absolute part of the proximal weight [s^2/m^2, s^2/rad^2]."""
    scp_trust_region_v: float = 0.26
    """Trust region of one SCP iteration on v_long and v_lat around the linearisation point [m/s]."""
    scp_trust_region_omega: float = 0.2
    """Trust region of one SCP iteration on omega around the linearisation point [rad/s]."""
    cbf_tolerance: float = 1.0e-4
    """Nonlinear D-CBF violation tolerated on the returned plan beyond k = 0 (SCP linearisation
    error; 1e-4 m^2 is 0.15 mm at the safety circle); smaller slack reads 0 [m^2]."""
    active_tolerance: float = 1.0e-4
    """A D-CBF constraint within this of equality counts as active [m^2]."""
    homotopy_candidates: int = 1
    """K: warm starts solved per step when obstacles are near the plan: the plan's own (the
    shifted previous plan) plus up to K - 1 in other topologies (pass the nearest obstacles on
    the other side, or wait); the best feasible plan is applied (mecanum_nav.homotopy). 1 = the
    paper's controller [-]."""
    homotopy_trigger_m: float = 1.0
    """The extra candidates are solved only while an obstacle's predicted surface comes within this
    of the plan (centre of the robot to the obstacle's edge) [m]."""
    homotopy_hysteresis: float = 0.2
    """The topology applied last is kept while it is feasible and costs at most (1 + this) times
    the cheapest candidate, so the robot does not chatter between sides [-]."""
    escape_lookahead_s: float = 3.5
    """Lookahead of the escape with foresight (mecanum_nav.escape): when a moving obstacle would
    capture the current plan (then standing still) within this, the controller seeds an escape
    along the direction that leaves the most time to capture, inside the arena unless leaving it
    buys time (a person beats a painted line); at least the horizon N Ts plus one step is used;
    0 = no escape [s]."""
    solver_max_iter: Optional[int] = None
    """Iteration limit passed to the solver (None = solver default; IPOPT 500) [-]."""
    solver_time_limit: Optional[float] = None
    """Wall-time limit of one IPOPT solve (None = none) [s]."""

    def __post_init__(self):
        for name in ('Q', 'R', 'Q_terminal', 'arena'):
            value = getattr(self, name)
            if isinstance(value, (list, np.ndarray)):
                setattr(self, name, tuple(float(v) for v in np.asarray(value).reshape(-1)))

    def validate(self):
        """Raise ValueError naming the first inconsistent field; return self."""
        _check_number('Ts', self.Ts, 0.0, 10.0, low_open=True)
        _check_number('N', self.N, 1, 500, integer=True)
        if self.cbf_horizon is not None:
            _check_number('cbf_horizon', self.cbf_horizon, 1, self.N, integer=True)
        _check_number('gamma', self.gamma, 0.0, 1.0)
        _check_number('d_safe', self.d_safe, 0.0)
        _check_number('robot_radius', self.robot_radius, 0.0)
        _check_number('v_max', self.v_max, 0.0, low_open=True)
        _check_number('omega_max', self.omega_max, 0.0, low_open=True)
        if self.input_set not in INPUT_SETS:
            raise ValueError('input_set must be one of %s, got %r' % (INPUT_SETS, self.input_set))
        for name in ('wheel_radius', 'half_wheelbase', 'half_track', 'max_wheel_speed'):
            _check_number(name, getattr(self, name), 0.0, low_open=True)
        _check_number('max_wheel_accel', self.max_wheel_accel, 0.0)
        _check_number('base_rate_hz', self.base_rate_hz, 1.0, 1000.0)
        if self.qp_time_limit is not None:
            _check_number('qp_time_limit', self.qp_time_limit, 0.0, 10.0, low_open=True)
        _check_number('max_velocity_inflation', self.max_velocity_inflation, 0.0)
        _check_number('homotopy_candidates', self.homotopy_candidates, 1, 8, integer=True)
        _check_number('homotopy_trigger_m', self.homotopy_trigger_m, 0.0)
        _check_number('homotopy_hysteresis', self.homotopy_hysteresis, 0.0)
        _check_number('escape_lookahead_s', self.escape_lookahead_s, 0.0, 60.0)
        self.Q = _as_vector(self.Q, 3, 'Q', nonnegative=True)
        self.R = _as_vector(self.R, 3, 'R', positive=True)
        self.Q_terminal = _as_vector(self.Q_terminal, 3, 'Q_terminal', nonnegative=True)
        for name in ('slack_weight', 'slack_linear_weight', 'arena_slack_weight', 'P_w'):
            _check_number(name, getattr(self, name), 0.0, low_open=True)
        if self.relaxation not in RELAXATIONS:
            raise ValueError('relaxation must be one of %s, got %r' % (RELAXATIONS, self.relaxation))
        self.arena = _as_vector(self.arena, 4, 'arena')
        if not (self.arena[0] < self.arena[1] and self.arena[2] < self.arena[3]):
            raise ValueError('arena must be (x_min, x_max, y_min, y_max) with x_min < x_max and '
                             'y_min < y_max, got %r' % (self.arena,))
        _check_number('max_obstacles', self.max_obstacles, 0, 64, integer=True)
        if self.controller not in CONTROLLERS:
            raise ValueError('controller must be one of %s, got %r' % (CONTROLLERS, self.controller))
        if self.solver not in SOLVERS:
            raise ValueError('solver must be one of %s, got %r' % (SOLVERS, self.solver))
        _check_number('max_iterations', self.max_iterations, 1, 50, integer=True)
        _check_number('scp_step_tolerance', self.scp_step_tolerance, 0.0, low_open=True)
        _check_number('scp_proximal_weight', self.scp_proximal_weight, 0.0)
        _check_number('scp_proximal_floor', self.scp_proximal_floor, 0.0)
        _check_number('scp_trust_region_v', self.scp_trust_region_v, 0.0, low_open=True)
        _check_number('scp_trust_region_omega', self.scp_trust_region_omega, 0.0, low_open=True)
        _check_number('cbf_tolerance', self.cbf_tolerance, 0.0, low_open=True)
        _check_number('active_tolerance', self.active_tolerance, 0.0)
        if self.solver_max_iter is not None:
            _check_number('solver_max_iter', self.solver_max_iter, 1, integer=True)
        if self.solver_time_limit is not None:
            _check_number('solver_time_limit', self.solver_time_limit, 0.0, low_open=True)
        self.N = int(self.N)
        self.max_obstacles = int(self.max_obstacles)
        return self

    @property
    def horizon_cbf(self):
        """The CBF horizon with None resolved to N [steps]."""
        return self.N if self.cbf_horizon is None else int(self.cbf_horizon)

    @property
    def wheel_lever(self):
        """lx + ly: how much omega adds to a wheel's rim speed [m]."""
        return self.half_wheelbase + self.half_track

    @property
    def rim_speed_limit(self):
        """wheel_radius * max_wheel_speed less LIMIT_MARGIN: the bound of each wheel's |v_long +-
        v_lat +- (lx + ly) omega| [m/s]."""
        return self.wheel_radius * self.max_wheel_speed * (1.0 - LIMIT_MARGIN)

    @property
    def input_bounds(self):
        """Per-component bounds (v_long, v_lat, omega) of the input set's bounding box: the box,
        the polytope's own box (rim limit, rim limit, rim limit / (lx + ly)), or the smaller."""
        box = (self.v_max, self.v_max, self.omega_max)
        rim = self.rim_speed_limit
        wheels = (rim, rim, rim / self.wheel_lever)
        if self.input_set == 'box':
            return box
        if self.input_set == 'wheels':
            return wheels
        return tuple(min(a, b) for a, b in zip(box, wheels))

    @property
    def uses_wheel_polytope(self):
        return self.input_set in ('wheels', 'both')

    def wheel_rows(self):
        """The polytope as four two-sided rows: |W u| <= rim_speed_limit, with W (4, 3) the
        inverse kinematics of mecanum_base times r (wheels FL, FR, RL, RR; WHEEL_SIGNS)."""
        return np.array(WHEEL_SIGNS) * np.array([1.0, 1.0, self.wheel_lever])

    @property
    def uses_wheel_rate_limit(self):
        """The problem has the wheel-speed rate rows (max_wheel_accel > 0)."""
        return self.max_wheel_accel > 0.0

    @property
    def wheel_rate_limit(self):
        """Largest change of a wheel's rim speed r w_i between consecutive inputs [m/s]:
        r max_wheel_accel / base_rate_hz (what base_node passes in one tick), less LIMIT_MARGIN;
        inf without the limit."""
        if not self.uses_wheel_rate_limit:
            return math.inf
        return self.wheel_radius * self.max_wheel_accel / self.base_rate_hz * (1.0 - LIMIT_MARGIN)

    def rate_limited(self, U, previous):
        """U (T, 3) with each input's change from the one before (``previous`` (3,) for row 0)
        scaled by one factor in (0, 1] so that no wheel's rim speed changes by more than
        wheel_rate_limit, row by row (base_node's limit_acceleration in the body twist: the twist
        moves along the straight line toward the row). Each row is a convex combination of its
        predecessor and the given row, so a U and previous inside the (convex) input set stay
        inside it. U itself without the limit."""
        U = np.array(U, dtype=float).reshape(-1, 3)
        if not self.uses_wheel_rate_limit:
            return U
        limit, W = self.wheel_rate_limit, self.wheel_rows()
        last = np.asarray(previous, dtype=float).reshape(3)
        for k in range(U.shape[0]):
            delta = U[k] - last
            largest = float(np.max(np.abs(W @ delta)))
            if largest > limit:
                U[k] = last + delta * (limit / largest)
            last = U[k]
        return U

    def feasible_guess(self, U, previous):
        """A linearisation point inside every hard input constraint of the problem: U (T, 3)
        fitted into the input set (box, and polytope when used), then rate limited from ``previous``
        (itself fitted into the input set: a command outside it, e.g. the base still ramping
        from a command the controller did not certify, is replaced by its in-set scaling). With
        it the QP's zero step satisfies the box, polytope and rate rows, and the D-CBF and arena
        rows have slacks: every QP is feasible. Returns (U, previous) as used."""
        U = self.fit_inputs(U)
        previous = self.fit_input(np.asarray(previous, dtype=float).reshape(3))
        return self.rate_limited(U, previous), previous

    def fit_input(self, u):
        """u (3,) scaled by one factor in (0, 1] (direction kept) into the input set."""
        return self.fit_inputs(u)[0]

    def fit_inputs(self, U):
        """Every row of U (T, 3) scaled by its own factor in (0, 1] (direction kept) into the
        input set: the box bounds, and the wheel-speed polytope when it is used."""
        U = np.asarray(U, dtype=float).reshape(-1, 3)
        magnitude = np.abs(U)
        with np.errstate(divide='ignore', invalid='ignore'):
            factors = np.where(magnitude > 0, np.asarray(self.input_bounds) / magnitude, np.inf)
            factor = np.min(factors, axis=1)
            if self.uses_wheel_polytope:
                rim = np.abs(U @ self.wheel_rows().T)
                factor = np.minimum(factor, np.min(np.where(
                    rim > 0, self.rim_speed_limit / rim, np.inf), axis=1))
        return U * np.minimum(1.0, factor)[:, None]

    @classmethod
    def from_dict(cls, d):
        """Settings from a mapping (e.g. YAML); unknown keys raise ValueError naming them."""
        if d is None:
            d = {}
        if not isinstance(d, dict):
            raise ValueError('controller settings must be a mapping, got %r' % (d,))
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise ValueError('unknown controller setting(s) %s; known: %s' % (unknown, sorted(known)))
        return cls(**d).validate()

    def to_dict(self):
        """Plain-Python dictionary (lists for vectors), the inverse of from_dict."""
        out = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            out[f.name] = list(value) if isinstance(value, tuple) else value
        return out

    def replace(self, **changes):
        """A validated copy with some fields changed."""
        known = {f.name for f in dataclasses.fields(self)}
        unknown = sorted(set(changes) - known)
        if unknown:
            raise ValueError('unknown controller setting(s) %s' % unknown)
        return dataclasses.replace(self, **changes).validate()


__all__ = ['ControllerSettings', 'CONTROLLERS', 'RELAXATIONS', 'INPUT_SETS', 'DEFAULT_SOLVER', 'QP_SOLVERS',
           'NLP_SOLVERS', 'SOLVERS', 'STRUCTURAL_FIELDS', 'WHEEL_SIGNS', 'LIMIT_MARGIN']
