"""MPC with discrete-time control barrier functions (MPC-DCBF) for the holonomic Mecanum base.

Paper eq. 5-9 plus the D-CBF constraint of eq. 15 for every obstacle slot and every step of the CBF
horizon, with moving obstacles predicted at constant velocity. One MpcController owns one solver
back-end built once (controller/qp.py, controller/nlp.py); each step() fills the parameter vector,
warm-starts from the shifted previous plan, solves, checks the returned plan against the nonlinear
barrier and returns a StepResult. When the plan needs slack on the applied step, the
least-violation search (least_violation_search: body directions with and without rotation in the
input set, against the arena and every known obstacle) runs and whichever of its input and the
plan's violates the applied step less is applied; a step that violates it is labelled 'unsafe'.
On solver failure it falls back to the shifted previous plan while that still satisfies the
barrier, else to the search's input (stop, escape, or 'unsafe' when no candidate satisfies it).

Variants (ControllerSettings.controller): 'mpc-dcbf' (the paper), 'mpc-dc' (distance constraint
h(x_k) >= 0 on the horizon, i.e. gamma = 1) and 'mpc' (no safety constraint, Table III baseline).
"""
import dataclasses
import logging
import math
import time
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from mecanum_nav.barrier import barrier, barrier_along, predicted_safety_radii
from mecanum_nav.model import end_position, rollout, step_heading, unwrap_relative
from mecanum_nav.controller.backend import (COL, OBSTACLE_FIELDS, numeric_cost, pack_parameters,
                                            planar_step, relaxation_penalty, slot_residuals)
from mecanum_nav import homotopy
from mecanum_nav.escape import EscapePlanner, better, mover_mask
from mecanum_nav.controller.settings import QP_SOLVERS, STRUCTURAL_FIELDS, ControllerSettings
from mecanum_nav.controller.solvers import make_backend
from mecanum_nav.obstacles import ObstacleState  # noqa: F401  (the type step() takes)

LOG = logging.getLogger('rosout')

HYSTERESIS_MARGIN_M = 0.01
"""The topology applied last is also kept while it costs at most what 1 cm of position error over
the horizon costs (0.5 Q_x (1 cm)^2 N) more than the cheapest: an absolute band besides the
relative ``homotopy_hysteresis``, for the near-zero costs of a robot holding or arriving."""

ESCAPE_HOLD_S = 1.0
"""[s] after an applied escape (homotopy_candidates > 1) the homotopy keeps the plan warm-started
from it (the escape's course) while that stays feasible, whatever an alternative costs: the escape
was chosen for room over its lookahead, which the tracking cost does not see, and an alternative
adopted for its cost one step later would take the robot back towards the capture it fled (a side
switch per escape)."""


@dataclass
class StepResult:
    """Outcome of one control step. M = number of obstacles passed to step()."""
    u: np.ndarray
    """Input to apply now (v_long [m/s], v_lat [m/s], omega [rad/s])."""
    X: np.ndarray
    """Predicted states (N+1, 3), exact rollout of U from the state; heading wrapped."""
    U: np.ndarray
    """Planned inputs (N, 3)."""
    cost: float
    """Objective of the returned plan (tracking + relaxation penalties) [-]."""
    slack: np.ndarray
    """Per obstacle (M,): relaxation the plan needs on its D-CBF constraints [m^2] (0 if none)."""
    max_slack: float
    h: np.ndarray
    """Barrier values along the plan (N+1, M) [m^2]."""
    min_barrier: float
    """Smallest entry of h; +inf with no obstacles [m^2]."""
    active: np.ndarray
    """Per obstacle (M,): its D-CBF constraint is active or relaxed somewhere in the horizon."""
    num_active: int
    success: bool
    """True when the solver converged (its plan is used, or the least-violation search's input
    when that violates the applied step less: see fallback); False when the solver failed and
    a fallback is used."""
    status: str
    """The back-end's status text, or the failure reason and the fallback."""
    solve_time: float
    """Wall time of the whole step() [s]."""
    cpu_time: float = 0.0
    """CPU time of this process during step() [s] (robust to other load on the machine)."""
    fallback: Optional[str] = None
    """None (the solver's plan), 'shifted-plan' (solver failed), or the least-violation search's
    input: 'stop' (standing still satisfies the applied step), 'escape' (another candidate does)
    or 'unsafe' (none does; the least-violating one is applied)."""
    safety: str = 'none'
    """Which safety mechanism acted on the applied step (ControllerStatus.safety): 'none',
    'slack-later' (slack beyond the applied step only), 'fallback-plan' (the shifted previous
    plan), 'fallback-stop' (the least-violation search's input, standing still or moving away,
    that satisfies the applied step) or 'unsafe' (the applied step violates the D-CBF: nothing
    found satisfies it)."""
    solver: str = ''
    iterations: int = 0
    """Solver iterations (QP solves for the SCP back-ends, including the re-centred ones a slack
    on the applied step triggers; IPOPT iterations for ipopt)."""
    solver_time: float = 0.0
    """Time spent inside the CasADi calls [s]."""
    decay: Optional[np.ndarray] = None
    """Decay rates w (cbf_horizon, M) of the 'decay' relaxation, else None."""
    dcbf_residual: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    """h(x_{k+1}) - w (1 - gamma) h(x_k) per CBF step and obstacle (K, M) [m^2]; +inf for
    obstacles not constrained (controller 'mpc' or beyond max_obstacles)."""
    violation: float = 0.0
    """How far the applied step violates its D-CBF condition, the worst known obstacle [m^2]
    (0: satisfied within cbf_tolerance); > 0 exactly when safety is 'unsafe'."""
    search_violation: Optional[float] = None
    """The least applied-step violation the least-violation search found [m^2], when it ran
    (the plan needed slack on the applied step, or the solver failed); None otherwise.
    The applied input is whichever of the plan's and the search's pick ranks safer
    (SearchOutcome.rank: first the violation against the physical circles of obstacles that
    stand still (contact), then against
    all, then the arena), so violation <= search_violation whenever the two tie on the still
    obstacles (always when none is violated, e.g. every mover-only encounter); only the plan's
    smaller violation against a still obstacle can keep a larger one in all."""
    topology: str = ''
    """With homotopy_candidates > 1 and an obstacle near: the applied plan's topology relative to
    the nearest one, e.g. 'left 11', 'right 11', 'wait 11', or 'escape' when the escape
    candidate is applied ('' otherwise)."""
    candidates: list = field(default_factory=list)
    """The candidates solved this step: (label, predicted states (N+1, 3) or None, feasible,
    cost); the one from the usual warm start first (when any alternative was solved), the
    escape's ('escape') last."""
    candidates_time: float = 0.0
    """Wall time of the homotopy candidates beyond their solver calls (guesses, scoring,
    choice) [s]; their solver calls are in solver_time."""
    overrun: bool = False
    """The solve of the applied plan ended past qp_time_limit: its plan was discarded and the
    fallback (the shifted previous plan while it satisfies the barrier) applied."""
    escape: bool = False
    """The applied plan is the escape with foresight (mecanum_nav.escape): the main solve was
    seeded with it (homotopy_candidates = 1) or its candidate was applied."""


class MpcController(object):
    """MPC-DCBF (or a baseline) with one solver back-end, built once."""

    def __init__(self, settings=None):
        settings = ControllerSettings() if settings is None else settings
        if not isinstance(settings, ControllerSettings):
            raise ValueError('settings must be a ControllerSettings, got %r' % (type(settings),))
        self._settings = dataclasses.replace(settings).validate()
        self._backend = make_backend(self._settings, self._settings.max_obstacles)
        self._obstacles_warned = False
        # The SCP back-ends linearise: a symmetric encounter gives them no lateral gradient.
        self._side_rule_applies = self._settings.solver in QP_SOLVERS
        self._template_settings = None
        self._prepare_lanes()
        self.reset()

    @property
    def backend(self):
        """The solver back-end (controller.backend.Backend) built for the current settings."""
        return self._backend

    @property
    def settings(self):
        """A copy of the current settings (change them with update_settings)."""
        return dataclasses.replace(self._settings)

    def reset(self, fresh_solvers=False):
        """Forget the warm start and the previous plan; with ``fresh_solvers`` also every solver
        instance's memory (BackendBase.renew_solvers), so the next run is the one a newly built
        controller would make: the offline loops reuse a controller from case to case this way,
        and a replay of a case then gives its campaign record. (The node keeps its solvers on a
        new goal: a warm working set is not a decision, only speed.)"""
        self._topology = None         # the applied plan's topology (homotopy.topology_of)
        self._committed = None        # ... with committed sides only (commit_rad): for the count
        self.topology_switches = 0    # committed sides of the applied plan changed (same_topology)
        self._candidate_plans = {}    # (side, obstacle id) -> (its last plan U, step index)
        self._candidate_step = 0
        self._candidate_lanes = {}    # (side, obstacle id) -> back-end lane
        self._escape = EscapePlanner()
        self.escapes = 0              # steps whose applied plan is the escape (StepResult.escape)
        self._escape_hold = 0         # steps the escape's course is still kept (ESCAPE_HOLD_S)
        self._holding = False         # ... in this step
        self._margin_cache = (None, {})   # (settings, {margin [mm]: settings, arena shrunk})
        self._threats = None          # (threatening mover indices, ids, direction) of this step
        self._applied_plan = (None, False)   # (X, feasible) of the candidate applied this step
        self._prev_U = None
        self._prev_decay = None
        self._fallback_shifts = 0
        self._last_u = np.zeros(3)    # the input step() returned last (previous_input default)
        if fresh_solvers:
            self._backend.renew_solvers()
        self._backend.reset()

    def update_settings(self, **changes):
        """Change settings live; only structural fields (STRUCTURAL_FIELDS) rebuild the problem."""
        new = self._settings.replace(**changes)
        rebuild = any(getattr(new, f) != getattr(self._settings, f) for f in STRUCTURAL_FIELDS)
        if rebuild:
            backend = make_backend(new, new.max_obstacles)
            same_shape = (new.N, new.horizon_cbf, new.max_obstacles) == (
                self._settings.N, self._settings.horizon_cbf, self._settings.max_obstacles)
            self._settings, self._backend = new, backend
            self._prepare_lanes()
            self._side_rule_applies = new.solver in QP_SOLVERS
            if same_shape:
                self._prev_decay = None  # the previous plan still warm-starts the new back-end
            else:
                self.reset()
        else:
            self._settings = new
            self._prepare_lanes()
        return rebuild

    def _prepare_lanes(self):
        """Build the candidates' QP solver instances now, not on their first use inside a control
        step: lane 0 for the applied plan and one per alternative topology key (see _lane_for)."""
        self._backend.prepare_lanes(1 + self._lane_capacity() + (1 if self._escape_lane() else 0))

    def _escape_lane(self):
        """The back-end lane of the escape candidate (after the alternatives' lanes), or None when
        it has none (no escape, or one candidate: the escape seeds the main solve)."""
        s = self._settings
        if s.escape_lookahead_s <= 0 or s.homotopy_candidates <= 1:
            return None
        return 1 + self._lane_capacity()

    # -- input checking -------------------------------------------------------------------------

    def _parameters(self, state, x_ref, slot_rows, gamma_eff, previous_input):
        """pack_parameters, with the settings-dependent part packed once per settings change."""
        s, layout = self._settings, self._backend.layout
        if self._template_settings is not s:
            self._template = pack_parameters(layout, state, x_ref, slot_rows, gamma_eff, s)
            self._template_settings = s
        p = self._template.copy()
        sl = layout.slices
        p[sl['x0']] = state
        p[sl['x_ref']] = x_ref.reshape(-1)
        p[sl['obstacles']] = slot_rows.reshape(-1)
        p[sl['gamma']] = gamma_eff
        p[sl['previous_input']] = previous_input
        return p

    def _check_inputs(self, state, x_ref, obstacles):
        N = self._settings.N
        state = np.asarray(state, dtype=float) if np.ndim(state) else None
        if state is None or state.shape != (3,):
            raise ValueError('state must have shape (3,) (x, y, theta), got %r' % (
                None if state is None else state.shape,))
        if not np.isfinite(state).all():
            raise ValueError('state must be finite, got %s' % state)
        x_ref = np.asarray(x_ref, dtype=float)
        if x_ref.ndim == 1 and x_ref.shape == (3,):
            x_ref = np.tile(x_ref, (N + 1, 1))
        if x_ref.shape != (N + 1, 3):
            raise ValueError('x_ref must have shape (N+1, 3) = (%d, 3), got %s' % (N + 1, x_ref.shape))
        if not np.isfinite(x_ref).all():
            raise ValueError('x_ref must be finite')
        return state, x_ref, self._checked_rows(obstacles)

    def _checked_rows(self, obstacles, name='obstacles'):
        """The obstacle rows of ``obstacles`` (None: none); ValueError naming the first bad
        field as ``name[i].field``."""
        if obstacles is None:
            obstacles = []
        rows = self._obstacle_rows(obstacles)
        if rows is not None:
            return rows
        # Something is wrong with an obstacle: find it and name it.
        rows = np.zeros((len(obstacles), OBSTACLE_FIELDS))
        for i, ob in enumerate(obstacles):
            for field_name in ('x', 'y', 'vx', 'vy', 'radius', 'velocity_std'):
                value = getattr(ob, field_name, 0.0 if field_name == 'velocity_std' else None)
                if isinstance(value, bool) or not isinstance(value, (int, float, np.integer,
                                                                      np.floating)) \
                        or not math.isfinite(value):
                    raise ValueError('%s[%d].%s must be a finite number, got %r' % (
                        name, i, field_name, value))
            if ob.radius < 0:
                raise ValueError('%s[%d].radius must be >= 0, got %r' % (name, i, ob.radius))
            velocity_std = getattr(ob, 'velocity_std', 0.0)
            if velocity_std < 0:
                raise ValueError('%s[%d].velocity_std must be >= 0, got %r'
                                 % (name, i, velocity_std))
            rows[i] = (ob.x, ob.y, ob.vx, ob.vy, ob.radius, 1.0, velocity_std)
        return rows

    @staticmethod
    def _obstacle_rows(obstacles):
        """Rows (x, y, vx, vy, radius, 1, velocity_std) of valid obstacles in one pass, or None if
        any field is not a finite number (bools included) or a radius or velocity_std is negative
        (then _check_inputs names it)."""
        try:
            values = [(ob.x, ob.y, ob.vx, ob.vy, ob.radius, 1.0, getattr(ob, 'velocity_std', 0.0))
                      for ob in obstacles]
        except AttributeError:
            return None
        if bool in {type(v) for row in values for v in row}:
            return None
        try:
            rows = np.array(values, dtype=float).reshape(len(values), OBSTACLE_FIELDS)
        except (TypeError, ValueError):
            return None
        if not np.isfinite(rows).all() or (rows[:, COL.RADIUS] < 0).any() \
                or (rows[:, COL.VELOCITY_STD] < 0).any():
            return None
        return rows

    def _slots(self, state, rows):
        """Obstacle slot rows (max_obstacles, 6) and, per given obstacle, its slot or -1. With more
        obstacles than slots, the ones with the smallest barrier value now take the slots."""
        s = self._settings
        M = s.max_obstacles
        slot_rows = np.zeros((M, OBSTACLE_FIELDS))
        slot_rows[:, COL.POSITION] = 1.0e3  # switched off, far away: linearisations stay benign
        slot_of = np.full(rows.shape[0], -1, dtype=int)
        if s.controller == 'mpc' or rows.shape[0] == 0 or M == 0:
            return slot_rows, slot_of
        if rows.shape[0] <= M:
            slot_rows[:rows.shape[0]] = rows
            return slot_rows, np.arange(rows.shape[0])
        order = np.arange(rows.shape[0])
        if rows.shape[0] > M:
            h_now = barrier(state[None, :2], rows[:, COL.POSITION],
                             s.robot_radius + s.d_safe + rows[:, COL.RADIUS])
            order = np.argsort(h_now)[:M]
            if not self._obstacles_warned:
                LOG.warning('MPC-DCBF: %d obstacles but only %d slots (max_obstacles); the %d '
                            'nearest are constrained', rows.shape[0], M, M)
                self._obstacles_warned = True
        for slot, i in enumerate(order):
            slot_rows[slot] = rows[i]
            slot_of[i] = slot
        return slot_rows, slot_of

    # -- the step -------------------------------------------------------------------------------

    def step(self, state, x_ref, obstacles=(), previous_input=None, arena_margin=0.0,
             more_obstacles=()):
        """One MPC step from state (3,) tracking x_ref (N+1, 3) among obstacles (the QP's slots
        take them, the nearest first when there are more than max_obstacles).
        ``more_obstacles``: further known obstacles outside the QP (e.g. those the navigator's
        threat ranking left out of the slots): the applied step is checked against them, and the
        least-violation search, the fallback and the escape with foresight take them into account
        as they do ``obstacles``; the StepResult's per-obstacle fields cover ``obstacles`` only.
        ``previous_input`` (3,): the command the base executes now, u_{-1} of the wheel-speed rate
        rows (None: the input this controller returned last, zero after reset()).
        ``arena_margin`` [m]: this step keeps the robot centre that far inside the arena (QP rows,
        fallback, search and escape alike), e.g. k sigma of the pose estimate, so that the true
        centre stays inside while the estimate does; at most a quarter of the arena's smaller
        side. ValueError for a negative or non-finite margin."""
        try:
            margin = float(arena_margin)
        except (TypeError, ValueError):
            margin = math.nan
        if not math.isfinite(margin) or margin < 0.0:
            raise ValueError('arena_margin must be a finite number >= 0 m, got %r'
                             % (arena_margin,))
        if margin == 0.0:
            return self._step(state, x_ref, obstacles, previous_input, more_obstacles)
        configured = self._settings
        self._settings = self._margin_settings(margin)
        try:
            return self._step(state, x_ref, obstacles, previous_input, more_obstacles)
        finally:
            self._settings = configured

    def _margin_settings(self, margin):
        """The settings with the arena shrunk by ``margin`` [m] (rounded up to 1 mm, capped at a
        quarter of the arena's smaller side), built once per margin and kept until the settings
        change."""
        s = self._settings
        if self._margin_cache[0] is not s:
            self._margin_cache = (s, {})
        key = int(math.ceil(margin * 1000.0 - 1e-9))
        shrunk = self._margin_cache[1].get(key)
        if shrunk is None:
            x_min, x_max, y_min, y_max = s.arena
            d = min(key / 1000.0, 0.25 * min(x_max - x_min, y_max - y_min))
            shrunk = dataclasses.replace(s, arena=(x_min + d, x_max - d, y_min + d, y_max - d))
            self._margin_cache[1][key] = shrunk
        return shrunk

    def _step(self, state, x_ref, obstacles, previous_input, more_obstacles=()):
        """step() with the step's settings in place."""
        t_start = time.perf_counter()
        cpu_start = time.process_time()
        s = self._settings
        N, K, M = s.N, s.horizon_cbf, s.max_obstacles
        state, x_ref, rows = self._check_inputs(state, x_ref, obstacles)
        # known: every obstacle the safety mechanisms see (the slots' candidates and the rest)
        more_rows = self._checked_rows(more_obstacles, 'more_obstacles') if more_obstacles \
            else None
        if more_rows is not None and more_rows.shape[0]:
            known = np.vstack([rows, more_rows])
            known_obstacles = list(obstacles or ()) + list(more_obstacles)
        else:
            known, known_obstacles, more_rows = rows, obstacles, None
        x_ref = x_ref.copy()
        heading = x_ref[:, 2]
        if heading[0] == heading[-1] and (heading == heading[0]).all():
            # Constant reference heading (a set-point): unwrap_relative reduces to one scalar.
            heading[:] = state[2] + _wrap_scalar(heading[0] - state[2])
        else:
            heading[:] = unwrap_relative(heading, state[2])
        slot_rows, slot_of = self._slots(state, rows)
        gamma_eff = 1.0 if s.controller == 'mpc-dc' else s.gamma
        inflation = s.robot_radius + s.d_safe
        if previous_input is None:
            previous_input = self._last_u
        previous_input = np.asarray(previous_input, dtype=float).reshape(3)
        if not np.all(np.isfinite(previous_input)):
            raise ValueError('previous_input must be 3 finite numbers, got %r' % (previous_input,))
        p = self._parameters(state, x_ref, slot_rows, gamma_eff, previous_input)
        cold_start = self._prev_U is None
        if self._prev_U is not None:
            U_guess = np.concatenate([self._prev_U[1:], self._prev_U[-1:]])
        else:
            U_guess = self._cold_guess(state, x_ref)
        if self._side_rule_applies:
            U_guess = side_rule_guess(state, x_ref, slot_rows, U_guess, s)
        escape = None
        if s.escape_lookahead_s > 0 and s.controller != 'mpc' and known.shape[0]:
            escape = self._escape.plan(state, U_guess, known, s,
                                       mover_mask(known, known_obstacles))
            if escape.U is None:
                escape = None
            elif s.homotopy_candidates == 1:
                U_guess = escape.U  # the main solve linearises along the escape
        if self._prev_decay is not None:
            w_guess = self._prev_decay
        else:
            w_guess = np.ones((K, M))
        sol = self._backend.solve(p, s, U_guess, w_guess)
        overrun = bool(sol.overrun)
        escaped = escape is not None and s.homotopy_candidates == 1 and bool(sol.success)
        candidates, topology = [], ''
        self._threats = None
        self._holding = self._escape_hold > 0   # an escape was applied within ESCAPE_HOLD_S
        self._escape_hold = max(self._escape_hold - 1, 0)
        if s.homotopy_candidates > 1 and s.controller != 'mpc' and rows.shape[0]:
            t_candidates, solver_time_main = time.perf_counter(), sol.solver_time
            sol, candidates, topology = self._homotopy(sol, p, state, x_ref, rows, obstacles,
                                                       slot_rows, gamma_eff, U_guess,
                                                       cold=cold_start)
            candidates_time = time.perf_counter() - t_candidates - (sol.solver_time
                                                                    - solver_time_main)
        else:
            candidates_time = 0.0
        if escape is not None and self._escape_lane() is not None:
            sol, escaped = self._escape_candidate(sol, escape, p, state, x_ref, known,
                                                  slot_rows, gamma_eff, candidates)
            topology = 'escape' if escaped else topology
        self.escapes += int(escaped)
        if topology and self._threats is not None:
            # The side switch count is on the plan applied (the chosen candidate or the escape)
            # when it is feasible: a plan that needs slack is an emergency, not a route, and a
            # wedged robot's slack plans flip sides while it stands still.
            X_applied, feasible = self._applied_plan
            if feasible:
                self._count_switch(X_applied, rows, *self._threats)

        fallback = None
        h_slots = None
        violation, search_violation = 0.0, None
        if sol.success:
            U, decay, arena_slack = sol.U, sol.decay, sol.arena_slack
            if sol.X is not None:
                X, r_slots, h_slots = sol.X, sol.residual, sol.barrier
            else:
                X = rollout(state, U, s.Ts)
                r_slots = slot_residuals(X, slot_rows, inflation, gamma_eff, s.Ts, K, decay,
                                         max_inflation=s.max_velocity_inflation)
            status = sol.status
            self._prev_U, self._prev_decay = U.copy(), (None if decay is None else decay.copy())
            self._fallback_shifts = 0
            if s.controller != 'mpc' and self._applied_step_violates(X, r_slots, more_rows,
                                                                     gamma_eff):
                # The plan needs slack on the applied step: is there an input that needs less?
                own, search = self._least_violation(state, U[0], known, gamma_eff,
                                                    previous_input)
                violation, search_violation = own.violation, search.violation
                if search.rank < own.rank:
                    U, X, r_slots = self._hold_input(state, search.u, slot_rows, gamma_eff)
                    decay, arena_slack, h_slots, fallback = None, 0.0, None, search.kind
                    violation = search.violation
                    self._prev_U, self._prev_decay = U.copy(), None
                    status = '%s; the applied step needs slack: least-violation search %s' % (
                        status, search.kind)
        else:
            U, X, r_slots, fallback, violation, search_violation = self._fallback(
                state, slot_rows, known, gamma_eff, previous_input)
            decay, arena_slack = None, 0.0
            status = '%s; fallback %s' % (sol.status, fallback)
            LOG.warning('MPC-DCBF solver failed (%s): using fallback %s', sol.status, fallback)

        # Per given obstacle: barrier along the plan, residuals, slack needed, activity.
        n_obs = rows.shape[0]
        slotted = slot_of >= 0
        in_order = n_obs <= M and bool(slotted.all())  # obstacle i in slot i (see _slots)
        if h_slots is not None and in_order:
            h = h_slots[:, :n_obs]  # the back-end already evaluated them along this plan
        elif h_slots is not None and np.all(slotted):
            h = h_slots[:, slot_of]
        elif n_obs:
            radii = predicted_safety_radii(inflation + rows[:, COL.RADIUS],
                                           rows[:, COL.VELOCITY_STD], s.Ts, N + 1,
                                           s.max_velocity_inflation)
            h = barrier_along(X, rows[:, COL.POSITION], rows[:, COL.VELOCITY], radii, s.Ts)
        else:
            h = np.zeros((N + 1, 0))
        if in_order and n_obs and s.controller != 'mpc' and np.isfinite(r_slots[:, :n_obs]).all():
            # Every given obstacle is constrained (all residuals finite): the general
            # expressions below reduce to one column minimum.
            residual = r_slots[:, :n_obs].copy()
            worst = residual.min(axis=0)
            slack = np.where(-worst > s.cbf_tolerance, -worst, 0.0)
            active = (worst <= s.active_tolerance) | (slack > 0)
        else:
            residual = np.full((K, n_obs), np.inf)
            residual[:, slotted] = r_slots[:, slot_of[slotted]]
            finite = np.isfinite(residual)
            needed = np.where(finite, -residual, 0.0)
            slack = np.max(needed, axis=0, initial=0.0) if n_obs else np.zeros(0)
            slack = np.where(slack > s.cbf_tolerance, slack, 0.0)
            active = (np.any(finite & (residual <= s.active_tolerance), axis=0) if n_obs
                      else np.zeros(0, dtype=bool))
            active = active | (slack > 0)
        if fallback is None and sol.tracking_cost is not None:
            # The back-end evaluated the tracking part on this plan; add the relaxation terms.
            cost = sol.tracking_cost + relaxation_penalty(s, slack, arena_slack, decay)
        else:
            cost = numeric_cost(X, U, x_ref, s, slack, arena_slack, decay)
        X_out = X.copy()
        X_out[:, 2] = _wrap_array(X_out[:, 2])
        decay_out = None
        if decay is not None:
            decay_out = np.ones((K, n_obs))
            for i in range(n_obs):
                if slot_of[i] >= 0:
                    decay_out[:, i] = decay[:, slot_of[i]]
        if fallback == 'unsafe' or violation > 0.0:
            safety = 'unsafe'
        elif fallback is not None:
            safety = 'fallback-plan' if fallback == 'shifted-plan' else 'fallback-stop'
        elif (slack > 0).any():
            safety = 'slack-later'
        else:
            safety = 'none'
        self._last_u = U[0].copy()
        return StepResult(
            u=U[0].copy(), X=X_out, U=U.copy(), cost=cost, slack=slack, safety=safety,
            max_slack=float(np.max(slack, initial=0.0)), h=h,
            min_barrier=float(np.min(h)) if h.size else math.inf, active=active,
            num_active=int(np.sum(active)), success=bool(sol.success), status=status,
            solve_time=time.perf_counter() - t_start, cpu_time=time.process_time() - cpu_start,
            fallback=fallback, solver=s.solver,
            iterations=int(sol.iterations), solver_time=float(sol.solver_time), decay=decay_out,
            dcbf_residual=residual, topology=topology, candidates=candidates,
            candidates_time=candidates_time, violation=violation,
            search_violation=search_violation, overrun=overrun, escape=escaped)

    def _escape_candidate(self, sol, escape, p, state, x_ref, rows, slot_rows, gamma_eff,
                          candidates):
        """The escape as a candidate topology of its own (homotopy_candidates > 1): solved from
        its warm start on its own lane and applied instead of ``sol`` when its solved plan leaves
        more room over the lookahead (mecanum_nav.escape.better) and it is feasible (or ``sol``
        is not either). Returns (solution to apply, escape applied)."""
        s = self._settings
        w_guess = np.ones((s.horizon_cbf, s.max_obstacles))
        candidate = self._backend.solve(p, s, escape.U, w_guess, lane=self._escape_lane())
        feasible, cost, X, violation = self._score(candidate, state, x_ref, slot_rows,
                                                   gamma_eff)
        candidates.append(('escape', X, feasible, cost))
        iterations = sol.iterations + candidate.iterations
        solver_time = sol.solver_time + candidate.solver_time
        chosen, escaped = sol, False
        if candidate.success:
            key_escape = self._escape.plan_key(state, candidate.U, rows, s)
            key_plan = self._escape.plan_key(state, sol.U, rows, s) if sol.success else \
                (-math.inf, -math.inf)
            plan_feasible, _, _, plan_violation = self._score(sol, state, x_ref, slot_rows,
                                                              gamma_eff)
            # Never with more applied-step violation than the plan from the usual warm start.
            if better(key_escape, key_plan) and (feasible or not plan_feasible and
                                                 violation <= plan_violation):
                chosen, escaped = candidate, True
                self._escape_hold = int(round(ESCAPE_HOLD_S / s.Ts))
                self._applied_plan = (X, feasible)
        chosen.iterations, chosen.solver_time = iterations, solver_time
        return chosen, escaped

    # -- homotopy candidates ----------------------------------------------------------------------

    def _score(self, sol, state, x_ref, slot_rows, gamma_eff):
        """(feasible, cost, X, violation) of a back-end solution: feasible = converged with no
        slack on the applied step and no arena slack; cost = tracking + relaxation penalties of
        its plan; violation = the slack its applied step needs [m^2] (inf: not converged)."""
        s = self._settings
        if not sol.success:
            return False, math.inf, None, math.inf
        if sol.X is not None:
            X, r = sol.X, sol.residual
        else:
            X = rollout(state, sol.U, s.Ts)
            r = slot_residuals(X, slot_rows, s.robot_radius + s.d_safe, gamma_eff, s.Ts,
                               s.horizon_cbf, sol.decay, max_inflation=s.max_velocity_inflation)
        needed = np.where(np.isfinite(r), -r, 0.0)
        slack = np.maximum(np.max(needed, axis=0, initial=0.0), 0.0)
        tracking = sol.tracking_cost if sol.tracking_cost is not None else \
            numeric_cost(X, sol.U, x_ref, s, np.zeros_like(slack))
        cost = float(tracking + relaxation_penalty(s, slack, sol.arena_slack, sol.decay))
        violation = float(np.max(needed[0], initial=0.0)) if needed.size else 0.0
        violation = violation if violation > s.cbf_tolerance else 0.0
        return violation == 0.0 and sol.arena_slack <= 1e-9, cost, X, violation

    def _lane_capacity(self):
        """Lanes (QP solver instances) for alternatives: K - 1. A topology keeps its lane while it
        stays an alternative; a new one takes over the lane of one that is gone, whose working set
        (same obstacles, another side) hot-starts it far cheaper than an empty one would."""
        extra = self._settings.homotopy_candidates - 1
        return max(extra, 0)

    def _lane_for(self, key):
        """The back-end lane (QP solver instance, 1 .. K-1) of a candidate topology: the same one
        while the topology stays a candidate, so its solver hot-starts from its own working set."""
        lanes = self._candidate_lanes
        if key not in lanes:
            used = set(lanes.values())
            free = [n for n in range(1, 1 + self._lane_capacity()) if n not in used]
            if not free:   # one alternative per step: recycle the lane held longest
                free = [lanes.pop(next(iter(lanes)))]
            lanes[key] = free[0]
        return lanes[key]

    def _adopt_alternative(self, key, X_left, sol_left, nearest_row, direction):
        """The alternative ``key`` is applied: its QP solver becomes lane 0 (it solves the
        applied topology from now on, hot-started from that topology's working set), and the
        topology just left becomes an alternative on the lane the adopted one had, with its plan
        as that alternative's warm start."""
        lane = self._candidate_lanes.pop(key, None)
        self._candidate_plans.pop(key, None)
        if lane is None or not self._backend.keeps_lane_state:
            return
        self._backend.swap_lanes(0, lane)
        side = homotopy.side_of(X_left, nearest_row, self._settings.Ts, direction) \
            if X_left is not None else homotopy.WAIT
        left_key = (side, None) if side == homotopy.WAIT else (side, 0)
        self._candidate_lanes[left_key] = lane
        if sol_left.success:
            self._candidate_plans[left_key] = (sol_left.U.copy(), self._candidate_step)

    @staticmethod
    def _topology_key(side, index, topologies):
        """The key of an alternative: its side and the rank of its obstacle among the threatening
        ones (nearest = 0), not the obstacle's id: "pass the nearest obstacle on the left" keeps
        its plan and its QP solver (hot start) when which obstacle is nearest changes."""
        if index is None:
            return (side, None)
        ranks = []
        for _, i in topologies:
            if i is not None and i not in ranks:
                ranks.append(i)
        return (side, ranks.index(index))

    def _homotopy(self, sol, p, state, x_ref, rows, obstacles, slot_rows, gamma_eff, U_guess,
                  cold=False):
        """The K-candidate step (mecanum_nav.homotopy): besides the plan from the usual warm start,
        solve one of the K - 1 alternative topologies (pass the nearest obstacles on the other
        side, or wait; in turn, one per step) and apply the better feasible plan (hysteresis on the
        topology applied last); none on the controller's own cold start. Returns (solution,
        [(label, X, feasible, cost)], chosen label); ('' and no candidates when nothing is near)."""
        s = self._settings
        X_main = sol.X if sol.success and sol.X is not None else rollout(state, U_guess, s.Ts)
        direction = homotopy.travel_direction(state, x_ref)
        # Candidates are topologies around the moving obstacles: the side of a static one is the
        # path layer's decision (a goal's planned path), not a per-step choice.
        movers = [i for i, ob in enumerate(obstacles) if not getattr(ob, 'is_static', False)]
        near = homotopy.threatening_obstacles(X_main, rows, s.Ts, s.homotopy_trigger_m,
                                              max(s.homotopy_candidates - 1, 1), among=movers)
        if not near:
            self._topology, self._committed, self._candidate_plans = None, None, {}
            return sol, [], ''
        first = near[0]
        ids = [getattr(ob, 'id', i) for i, ob in enumerate(obstacles)]
        self._threats = (near, ids, direction)
        applied = self._topology

        def label(X):
            """(label, topology) of plan X among the threatening movers."""
            if X is None:
                return 'failed', ()
            topology = homotopy.topology_of(X, rows, near, ids, s.Ts, direction, applied,
                                            reach_m=s.robot_radius + s.d_safe)
            return homotopy.topology_label(topology), topology

        feasible, cost, X, violation = self._score(sol, state, x_ref, slot_rows, gamma_eff)
        name, topology = label(X)
        pool = [homotopy.Candidate(name, feasible, cost, (sol, X), topology, violation)]
        iterations, solver_time = sol.iterations, sol.solver_time
        clearance = s.robot_radius + s.d_safe + 0.05
        bounds = np.asarray(s.input_bounds)
        w_guess = np.ones((s.horizon_cbf, s.max_obstacles))
        self._candidate_step += 1
        topologies = [] if cold else homotopy.candidate_topologies(
            X_main, rows, s.Ts, direction, s.homotopy_trigger_m, s.homotopy_candidates,
            threats=near)
        if topologies:
            # One alternative per control step, in turn: the applied plan's topology is solved
            # every step, each of the K - 1 others every (K - 1)-th (real-time cost ~ 2 QPs).
            side, i = topologies[self._candidate_step % len(topologies)]
            key = self._topology_key(side, i, topologies)
            previous = self._candidate_plans.get(key)
            if previous is not None:
                # This topology's own last plan, shifted by the steps since (real-time iteration
                # in every topology, as the applied plan gets).
                U_last, step_last = previous
                shift = min(self._candidate_step - step_last, s.N - 1)
                guess = np.concatenate([U_last[shift:], np.repeat(U_last[-1:], shift, axis=0)])
            elif side == homotopy.WAIT:
                guess = homotopy.wait_guess(state, x_ref, rows, s.Ts, bounds[0], bounds[2],
                                            clearance + 0.1)
            else:
                guess = homotopy.detour_guess(state, x_ref, rows[i], side,
                                              clearance + rows[i][COL.RADIUS], s.Ts,
                                              min(bounds[0], bounds[1]), bounds[2])
            guess = s.fit_inputs(guess)
            candidate = self._backend.solve(p, s, guess, w_guess, lane=self._lane_for(key))
            iterations += candidate.iterations
            solver_time += candidate.solver_time
            feasible, cost, X, violation = self._score(candidate, state, x_ref, slot_rows,
                                                       gamma_eff)
            if candidate.success:
                self._candidate_plans[key] = (candidate.U.copy(), self._candidate_step)
            name, topology = label(X)
            pool.append(homotopy.Candidate(name, feasible, cost, (candidate, X), topology,
                                           violation))
        alive = {self._topology_key(side, i, topologies) for side, i in topologies}
        self._candidate_plans = {k: v for k, v in self._candidate_plans.items() if k in alive}
        # after an escape its course (the plan warm-started from it) is kept: ESCAPE_HOLD_S
        chosen = homotopy.choose(pool, applied, s.homotopy_hysteresis,
                                 margin=HYSTERESIS_MARGIN_M ** 2 * 0.5 * s.Q[0] * s.N,
                                 keep_first=self._holding)
        if len(pool) > 1 and chosen is pool[1]:
            self._adopt_alternative(key, pool[0].result[1], sol, rows[first], direction)
        if chosen.topology:
            self._topology = chosen.topology
        self._applied_plan = (chosen.result[1], chosen.feasible)
        best = chosen.result[0]
        best.iterations, best.solver_time = iterations, solver_time
        return best, [(c.label, c.result[1], c.feasible, c.cost) for c in pool], chosen.label

    def _count_switch(self, X, rows, near, ids, direction):
        """Count a topology switch when the applied plan X is committed to the other side of a
        mover than the applied plans were before (``homotopy.committed_side``: it goes round it
        by COMMIT_ANGLE_RAD): a plan that ends before the encounter, or creeps beside a mover
        it is not passing, has no side, and keeps the one committed before."""
        if X is None:
            return
        s = self._settings
        committed = homotopy.topology_of(X, rows, near, ids, s.Ts, direction, self._committed,
                                         reach_m=s.robot_radius + s.d_safe,
                                         commit_rad=homotopy.COMMIT_ANGLE_RAD)
        if self._committed and committed and \
                not homotopy.same_topology(committed, self._committed):
            self.topology_switches += 1
        if committed:
            self._committed = committed

    def _cold_guess(self, state, x_ref):
        """Initial plan without a previous one: a saturated proportional controller towards the
        reference, rolled out on the model (obstacles ignored; the SCP iterations handle them).
        Much closer to the optimum than standing still, so the first solve needs few iterations."""
        s = self._settings
        U = np.zeros((s.N, 3))
        x = state.copy()
        gain = 1.0 / max(s.Ts, 0.5)  # [1/s]: reach the reference in about 0.5 s if unsaturated
        for k in range(s.N):
            err = x_ref[min(k + 1, s.N)] - x
            c, sn = math.cos(x[2]), math.sin(x[2])
            vx, vy = gain * err[0], gain * err[1]
            u = np.array([c * vx + sn * vy, -sn * vx + c * vy, gain * err[2]])
            bounds = s.input_bounds
            u = np.clip(u, [-b for b in bounds], bounds)
            if s.uses_wheel_polytope:
                u = s.fit_input(u)
            U[k] = u
            phi = step_heading(x[2], u[2], s.Ts)
            x = np.array(planar_step(x[0], x[1], x[2], u[0], u[1], u[2], s.Ts, math.cos(phi),
                                     math.sin(phi)))
        return U

    def _fallback(self, state, slot_rows, rows, gamma_eff, previous_input=None):
        """Shifted previous plan while it satisfies the nonlinear D-CBF and the arena from the
        current state; else the input least_violation_search picks among every known obstacle
        (``rows``), held for its short horizon. Returns (U, X, slot residuals, kind, applied-step
        violation [m^2], the search's least violation or None)."""
        s = self._settings
        N, K = s.N, s.horizon_cbf
        tol = s.cbf_tolerance
        if self._prev_U is not None and self._fallback_shifts < N - 1:
            U = np.vstack([self._prev_U[1:], np.zeros((1, 3))])
            X = rollout(state, U, s.Ts)
            r = slot_residuals(X, slot_rows, s.robot_radius + s.d_safe, gamma_eff, s.Ts, K,
                               max_inflation=s.max_velocity_inflation)
            # every known obstacle (the slots' rows are among them)
            r_known = slot_residuals(X, rows, s.robot_radius + s.d_safe, gamma_eff, s.Ts, K,
                                     max_inflation=s.max_velocity_inflation) if len(rows) else r
            if np.all(r_known >= -tol) and arena_violation(X[1:], s.arena) == 0.0:
                self._prev_U = U
                self._fallback_shifts += 1
                return U, X, r, 'shifted-plan', 0.0, None
        self._prev_U, self._prev_decay, self._fallback_shifts = None, None, 0
        self._backend.reset()
        search = least_violation_search(state, rows, s, gamma_eff, previous=previous_input)
        U, X, r = self._hold_input(state, search.u, slot_rows, gamma_eff)
        return U, X, r, search.kind, search.violation, search.violation

    def _applied_step_violates(self, X, r_slots, more_rows, gamma_eff):
        """The plan X's applied step needs slack on a slot's D-CBF (``r_slots``) or violates the
        one-step D-CBF of an obstacle outside the slots (``more_rows``, None: none)."""
        s = self._settings
        tol = s.cbf_tolerance
        if r_slots.size and float(np.min(r_slots[0])) < -tol:
            return True
        if more_rows is None:
            return False
        r = slot_residuals(X[:2], more_rows, s.robot_radius + s.d_safe, gamma_eff, s.Ts, 1,
                           max_inflation=s.max_velocity_inflation)
        return bool(r.size) and float(np.min(r)) < -tol

    def _hold_input(self, state, u, slot_rows, gamma_eff):
        """The plan (U, X, slot residuals) of holding u for FALLBACK_HORIZON steps, then zero."""
        s = self._settings
        U = np.zeros((s.N, 3))
        U[:FALLBACK_HORIZON] = u
        X = rollout(state, U, s.Ts)
        r = slot_residuals(X, slot_rows, s.robot_radius + s.d_safe, gamma_eff, s.Ts,
                           s.horizon_cbf, max_inflation=s.max_velocity_inflation)
        return U, X, r

    def _least_violation(self, state, u, rows, gamma_eff, previous_input=None):
        """(the input u measured as the search measures, the search's pick) against every known
        obstacle (``rows``) and the arena: least_violation_search outcomes (its candidates rate
        limited from ``previous_input``, as the base would execute them)."""
        s = self._settings
        own = least_violation_search(state, rows, s, gamma_eff, inputs=np.asarray(u)[None],
                                     previous=previous_input)
        return own, least_violation_search(state, rows, s, gamma_eff, wanted=u,
                                           previous=previous_input)


SIDE_RULE_OFFSET = 0.02
"""An encounter counts as symmetric when the line of the robot's motion relative to an obstacle it
approaches passes within this of the obstacle's centre [m]."""
SIDE_RULE_SPEED_FRACTION = 0.5
"""Sideways velocity added to the linearisation point of a symmetric encounter, as a fraction of
the linear input bound [-]."""


def side_rule_guess(state, x_ref, slot_rows, U_guess, settings):
    """The linearisation point with symmetric encounters broken deterministically ("pass on the
    right", like road traffic). When the robot's planned motion relative to an enabled obstacle
    (or, with a plan standing still relative to it, the way to the end of the reference) heads at
    the obstacle within SIDE_RULE_OFFSET of its centre, the linearised barrier has no lateral
    gradient and the SCP can only brake; then every step of the guess gets a sideways velocity
    to the side the robot already passes on, or to its right when it is dead centre. Only the
    nearest such obstacle counts; none whose safety circle holds the end of the reference. Returns U_guess itself when nothing is symmetric."""
    s = settings
    N, Ts = s.N, s.Ts
    enabled = slot_rows[:, COL.ENABLED] > 0.5
    if not enabled.any():
        return U_guess
    bounds = s.input_bounds
    reach = 2.0 * max(bounds[0], bounds[1]) * N * Ts
    horizon_time = N * Ts
    # Plain floats: only the first and last point of each path matter (numpy's per-call cost
    # on 2-vectors was most of a control step's Python time).
    x_first, y_first = float(state[0]), float(state[1])
    x_last, y_last = end_position(state, U_guess, Ts)
    goal_x, goal_y = float(x_ref[-1, 0]), float(x_ref[-1, 1])
    best = None
    for row in slot_rows[enabled].tolist():
        ox, oy, vx, vy = row[COL.X], row[COL.Y], row[COL.VX], row[COL.VY]
        end_x, end_y = ox + horizon_time * vx, oy + horizon_time * vy
        rel_x, rel_y = x_first - ox, y_first - oy
        motion_x, motion_y = (x_last - end_x) - rel_x, (y_last - end_y) - rel_y
        if math.hypot(motion_x, motion_y) < 1e-3:
            motion_x = (goal_x - x_first) - (end_x - ox)
            motion_y = (goal_y - y_first) - (end_y - oy)
        length = math.hypot(motion_x, motion_y)
        distance = math.hypot(rel_x, rel_y)
        radius = s.robot_radius + s.d_safe + row[COL.RADIUS]
        if length < 1e-6 or distance > radius + reach or \
                math.hypot(goal_x - end_x, goal_y - end_y) <= radius:
            continue  # far away, or the reference ends inside its circle: nothing to pass
        dir_x, dir_y = motion_x / length, motion_y / length
        if rel_x * dir_x + rel_y * dir_y >= 0.0:
            continue  # moving away from it
        # Signed offset of the obstacle's centre from the line of relative motion (> 0: left).
        offset = dir_x * (-rel_y) - dir_y * (-rel_x)
        if abs(offset) >= SIDE_RULE_OFFSET:
            continue
        if best is None or distance < best[0]:
            best = (distance, np.array([dir_x, dir_y]), offset)
    if best is None:
        return U_guess
    _, direction, offset = best
    X = rollout(state, U_guess, Ts)
    side = 1.0 if offset >= -1e-9 else -1.0   # obstacle on the left (or dead centre): go right
    sideways = side * np.array([direction[1], -direction[0]]) * (
        SIDE_RULE_SPEED_FRACTION * min(s.input_bounds[0], s.input_bounds[1]))
    theta = X[:-1, 2]
    c, sn = np.cos(theta), np.sin(theta)
    U = np.array(U_guess, dtype=float, copy=True)
    U[:, 0] += c * sideways[0] + sn * sideways[1]
    U[:, 1] += -sn * sideways[0] + c * sideways[1]
    bounds = np.asarray(s.input_bounds)
    U = np.clip(U, -bounds, bounds)
    if s.uses_wheel_polytope:
        U = s.fit_inputs(U)
    return U


FALLBACK_HORIZON = 5
"""Steps each fallback candidate is held and checked [steps]."""
SEARCH_DIRECTIONS = 16
"""Body directions of the least-violation search, evenly spaced [-]."""
SEARCH_TURN_FRACTION = 0.5
"""Rotation of the search's turning candidates, as a fraction of the omega bound [-]."""


def arena_violation(X, arena):
    """How far the worst state of X lies outside the arena (x_min, x_max, y_min, y_max) [m]."""
    return float(np.max(_arena_excess(np.asarray(X, dtype=float)[None], arena), initial=0.0))


def _arena_excess(X, arena):
    """Per leading index of X (C, T, >=2): the largest distance of its states from the arena
    rectangle [m] (0 inside; Euclidean beyond a corner, so a step back along either wall
    counts)."""
    x_min, x_max, y_min, y_max = arena
    dx = np.maximum(np.maximum(x_min - X[..., 0], X[..., 0] - x_max), 0.0)
    dy = np.maximum(np.maximum(y_min - X[..., 1], X[..., 1] - y_max), 0.0)
    return np.maximum(np.max(np.hypot(dx, dy), axis=-1, initial=0.0) - 1e-9, 0.0)


def fallback_candidates(state, slot_rows, settings):
    """The least-violation search's candidate inputs (body frame, each scaled into the input set,
    e.g. the wheel polytope): zero; SEARCH_DIRECTIONS body directions at full and half speed;
    per enabled obstacle straight away from it, along its tangent both ways and square to its
    velocity both ways, at full speed; every moving one also with the rotation
    +-SEARCH_TURN_FRACTION omega_max (the step's midpoint heading turns its displacement).
    Returns an array (C, 3)."""
    s = settings
    bounds = np.asarray(s.input_bounds, dtype=float)
    speed = min(bounds[0], bounds[1])
    angles = np.arange(SEARCH_DIRECTIONS) * (2.0 * math.pi / SEARCH_DIRECTIONS)
    body = [np.stack([np.cos(angles), np.sin(angles)], axis=1) * speed * f for f in (1.0, 0.5)]
    c, sn = math.cos(state[2]), math.sin(state[2])
    world = []
    rows = np.asarray(slot_rows, dtype=float).reshape(-1, OBSTACLE_FIELDS)
    for row in rows[rows[:, COL.ENABLED] > 0.5]:
        away = state[:2] - row[COL.POSITION]
        norm = math.hypot(away[0], away[1])
        if norm > 1e-9:
            away = away / norm
            world += [away, [-away[1], away[0]], [away[1], -away[0]]]
        velocity = row[COL.VELOCITY]
        norm = math.hypot(velocity[0], velocity[1])
        if norm > 1e-9:
            world += [[-velocity[1] / norm, velocity[0] / norm],
                      [velocity[1] / norm, -velocity[0] / norm]]
    world = np.asarray(world, dtype=float).reshape(-1, 2) * speed
    # World direction to body frame (R(theta)^T).
    body.append(np.stack([c * world[:, 0] + sn * world[:, 1],
                          -sn * world[:, 0] + c * world[:, 1]], axis=1))
    translations = np.concatenate(body)
    turn = SEARCH_TURN_FRACTION * bounds[2]
    candidates = [np.zeros((1, 3))]
    for omega in (0.0, turn, -turn):
        candidates.append(np.column_stack([translations, np.full(len(translations), omega)]))
    U = np.concatenate(candidates)
    return s.fit_inputs(np.clip(U, -bounds, bounds))


def _held_rollouts(state, inputs, Ts, steps):
    """States (C, steps + 1, 3) of holding each input (C, 3) for ``steps`` steps from state: the
    controller's model (model.rollout) for all candidates at once."""
    C = inputs.shape[0]
    X = np.empty((C, steps + 1, 3))
    X[:, 0] = state
    for k in range(steps):
        theta = X[:, k, 2]
        phi = step_heading(theta, inputs[:, 2], Ts)
        c, sn = np.cos(phi), np.sin(phi)
        X[:, k + 1, 0] = X[:, k, 0] + Ts * (c * inputs[:, 0] - sn * inputs[:, 1])
        X[:, k + 1, 1] = X[:, k, 1] + Ts * (sn * inputs[:, 0] + c * inputs[:, 1])
        X[:, k + 1, 2] = theta + Ts * inputs[:, 2]
    return X


def still_rows(rows):
    """(M,) bool: the obstacle rows that stand still for certain (zero velocity, zero velocity
    std: a static obstacle, or a parked one seen exactly). The least-violation search never
    brings the robot into contact with one of them first (``_held_violations``: the D-CBF of
    their physical circle, robot radius + their radius, without d_safe): a wall or a post cannot
    give way, while the prediction of a mover (worse: the growing disc of a hedgehog that went
    silent) is a belief that may be wrong. Their d_safe margin, though, gives way to a person
    walking at the robot, as the arena does."""
    rows = np.asarray(rows, dtype=float).reshape(-1, OBSTACLE_FIELDS)
    return (rows[:, COL.VX] == 0.0) & (rows[:, COL.VY] == 0.0) & (rows[:, COL.VELOCITY_STD] == 0.0)


def _held_violations(X, rows, settings, gamma_eff):
    """Per candidate (C,) of held rollouts X (C, H + 1, 3): the D-CBF violation of its first step
    (applied), of all H steps, and of its first step against the physical circles (robot radius
    + obstacle radius, no d_safe) of the obstacles that stand still (``still_rows``: contact) [m^2],
    each 0 within cbf_tolerance, against every enabled obstacle row with its constant-velocity
    prediction and grown radius. With the 'decay' relaxation w in [0, 1] is free, so the row
    h(x+) >= w (1 - gamma) h(x) needs only h(x+) >= (1 - gamma) min(h(x), 0)."""
    s = settings
    C, H = X.shape[0], X.shape[1] - 1
    rows = np.asarray(rows, dtype=float).reshape(-1, OBSTACLE_FIELDS)
    rows = rows[rows[:, COL.ENABLED] > 0.5]
    if rows.shape[0] == 0:
        return np.zeros(C), np.zeros(C), np.zeros(C)
    radii = predicted_safety_radii(s.robot_radius + s.d_safe + rows[:, COL.RADIUS],
                                   rows[:, COL.VELOCITY_STD], s.Ts, H + 1,
                                   s.max_velocity_inflation)                      # (H+1, M)
    k = np.arange(H + 1, dtype=float)[:, None, None]
    centres = rows[None, :, COL.POSITION] + k * s.Ts * rows[None, :, COL.VELOCITY]  # (H+1, M, 2)
    h = barrier(X[:, :, None, :2], centres[None], radii[None])                     # (C, H+1, M)
    previous = h[:, :-1]
    if s.relaxation == 'decay':
        previous = np.minimum(previous, 0.0)
    needed = np.maximum((1.0 - gamma_eff) * previous - h[:, 1:], 0.0)               # (C, H, M)
    applied = np.max(needed[:, 0], axis=1)
    held = np.max(needed, axis=(1, 2))
    fixed = rows[still_rows(rows)]
    if fixed.shape[0]:
        contact = s.robot_radius + fixed[:, COL.RADIUS]
        h_contact = barrier(X[:, :2, None, :2], fixed[None, None, :, COL.POSITION],
                            contact[None, None])                                   # (C, 2, S)
        before = np.minimum(h_contact[:, 0], 0.0) if s.relaxation == 'decay' else h_contact[:, 0]
        still = np.max(np.maximum((1.0 - gamma_eff) * before - h_contact[:, 1], 0.0), axis=1)
    else:
        still = np.zeros(C)
    tol = s.cbf_tolerance
    return tuple(np.where(v > tol, v, 0.0) for v in (applied, held, still))


@dataclass
class SearchOutcome:
    """The least-violation search's pick (``least_violation_search``)."""
    u: np.ndarray
    """The input (v_long, v_lat, omega) to hold [m/s, m/s, rad/s]."""
    kind: str
    """'stop' (the pick is standing still, and it satisfies the applied step), 'escape' (the pick
    is u != 0, and it satisfies the applied step) or 'unsafe' (no candidate satisfies the applied
    step's D-CBF: the least-violating). Whether the held steps are satisfied too is
    held_violation's."""
    violation: float
    """D-CBF violation of the applied step [m^2] (0: satisfied within cbf_tolerance)."""
    still_violation: float
    """The applied step's D-CBF violation against the physical circles of the obstacles that
    stand still (``still_rows``; robot radius + their radius, no d_safe: contact) [m^2]."""
    arena: float
    """How far the applied step ends outside the arena [m]."""
    held_violation: float
    """D-CBF violation over the FALLBACK_HORIZON held steps plus their arena violation."""

    @property
    def rank(self):
        """What decides between two inputs' outcomes (smaller is safer): the applied step's
        contact violation against the obstacles that stand still, its D-CBF violation against
        all, its arena excursion."""
        return self.still_violation, self.violation, self.arena


def least_violation_search(state, rows, settings, gamma_eff, inputs=None, wanted=None,
                           previous=None):
    """The best of fallback_candidates (or of ``inputs`` (C, 3)), each held for
    FALLBACK_HORIZON steps, against every enabled obstacle row (its prediction, grown radius)
    and the arena. Ranked, in this order: the applied step's D-CBF violation against the
    physical circles of the obstacles that stand still (``still_rows``; robot radius + their
    radius: standing still always satisfies it out of contact, so a mover's prediction never
    pushes the robot into a wall or a post, but it may push it inside a post's d_safe rather than
    let a person walk into it), its D-CBF violation against all (an obstacle is a person), how far the applied step ends outside the arena (the arena is a marked area: it
    gives way to an obstacle, never the other way round), the violation over the held steps
    (D-CBF [m^2] plus arena [m]), then the distance to ``wanted`` (the input the plan wanted: the
    search then changes it as little as safety needs), else the smallest speed (zero first
    whenever it is safe).
    ``previous`` (3,): the command the base executes now; with a wheel acceleration limit
    (``uses_wheel_rate_limit``) every candidate is first rate limited from it
    (``rate_feasible``), so the pick is what the base executes unchanged, and it is judged as
    such. The kind ('stop', 'escape') is the unlimited candidate's."""
    s = settings
    state = np.asarray(state, dtype=float)
    wanted_inputs = fallback_candidates(state, rows, s) if inputs is None else \
        np.asarray(inputs, dtype=float).reshape(-1, 3)
    U = wanted_inputs if previous is None else rate_feasible(wanted_inputs, previous, s)
    X = _held_rollouts(state, U, s.Ts, FALLBACK_HORIZON)
    applied, held, still = _held_violations(X, rows, s, gamma_eff)
    arena_now = _arena_excess(X[:, 1:2], s.arena)
    held = held + _arena_excess(X[:, 1:], s.arena)
    last = np.linalg.norm(U if wanted is None else U - np.asarray(wanted, dtype=float), axis=1)
    best = int(np.lexsort((last, held, arena_now, applied, still))[0])
    u = U[best].copy()
    if applied[best] > 0.0:
        kind = 'unsafe'
    else:
        kind = 'escape' if np.any(wanted_inputs[best]) else 'stop'
    return SearchOutcome(u, kind, float(applied[best]), float(still[best]),
                         float(arena_now[best]), float(held[best]))


def fallback_search(state, slot_rows, settings, gamma_eff, previous=None):
    """least_violation_search as (u, kind, applied-step violation [m^2])."""
    outcome = least_violation_search(state, slot_rows, settings, gamma_eff, previous=previous)
    return outcome.u, outcome.kind, outcome.violation


def rate_feasible(U, previous, settings):
    """Each row of U (C, 3) on its own: its change from ``previous`` (3,; first fitted into the
    input set) scaled by one factor in (0, 1] so that no wheel's rim speed changes by more than
    wheel_rate_limit (ControllerSettings.rate_limited for one step, per candidate): what
    base_node passes unchanged. U itself without the limit."""
    U = np.asarray(U, dtype=float).reshape(-1, 3)
    s = settings
    if not s.uses_wheel_rate_limit:
        return U
    last = s.fit_input(np.asarray(previous, dtype=float).reshape(3))
    delta = U - last
    largest = np.max(np.abs(delta @ s.wheel_rows().T), axis=1)
    scale = np.minimum(1.0, s.wheel_rate_limit / np.maximum(largest, 1e-300))
    return last + delta * scale[:, None]


def _wrap_array(angles):
    """model.wrap_angle for a float array (the same operations, fewer temporaries)."""
    wrapped = np.mod(angles + math.pi, 2.0 * math.pi) - math.pi
    wrapped[wrapped <= -math.pi] += 2.0 * math.pi
    return wrapped


def _wrap_scalar(angle):
    """model.wrap_angle for one float (Python's % on floats is numpy's mod: same result)."""
    wrapped = (angle + math.pi) % (2.0 * math.pi) - math.pi
    return wrapped + 2.0 * math.pi if wrapped <= -math.pi else wrapped


__all__ = ['StepResult', 'MpcController', 'fallback_search', 'fallback_candidates', 'still_rows',
           'least_violation_search', 'SearchOutcome', 'SEARCH_DIRECTIONS', 'SEARCH_TURN_FRACTION',
           'arena_violation', 'side_rule_guess', 'FALLBACK_HORIZON', 'SIDE_RULE_OFFSET',
           'SIDE_RULE_SPEED_FRACTION']
