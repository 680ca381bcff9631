"""Run logs and metrics of one closed-loop run (offline simulator or live), numpy only.

``RunLog`` holds one row per control step (plus, from the simulator, a final row with the pose
after the last input); ``RunLogRecorder`` builds one row at a time. ``compute_metrics`` turns a log
into the metrics of issue 3 (the fields of ``metrics.json``, documented in the package README,
section "Reports/metrics"); ``save_run`` writes ``metrics.json`` and ``run_log.npz``, which
``RunLog.load_npz`` reads back. The figures are drawn by the offline layer
(``mecanum_nav.offline.report``), from a log in memory or from a saved ``run_log.npz``.
"""
import json
import math
import os
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Sequence

import numpy as np

from mecanum_base.robot import robot_description
from mecanum_nav.model import angle_difference

SLACK_ACTIVE_THRESHOLD = 1e-6  # slack above this counts as a relaxed barrier constraint
DEFAULT_D_SAFE_M = 0.03
METRICS_FILE = 'metrics.json'
RUN_LOG_FILE = 'run_log.npz'
# What run_log.npz holds besides obstacle_ids, obstacle_static and fallback ('' for none).
REQUIRED_FIELDS = ('t', 'x', 'u', 'x_ref', 'obstacles')
ARRAY_FIELDS = REQUIRED_FIELDS + ('cost', 'h', 'solve_time', 'slack', 'success', 'x_measured',
                                  'active', 'wall_time', 'control_step', 'substep_clearance',
                                  'substep_excursion', 'overrun')
ARENA_EXCURSION_TOLERANCE_M = 0.001  # farther than this outside the arena counts as an excursion
META_FIELDS = ('scenario_name', 'controller', 'solver', 'Ts', 'robot_radius', 'd_safe')


@dataclass
class RunLog:
    """Time series of one run. T rows, M obstacles (a column per obstacle id, NaN while unseen).

    Required: ``t`` (T,) [s], ``x`` (T, 3) true pose, ``u`` (T, 3) applied input, ``x_ref`` (T, 3)
    reference pose, ``obstacles`` (T, M, 3) obstacle x [m], y [m], radius [m]. The controller
    fields are NaN (or True for ``success``) where unknown. ``control_step`` is False for rows
    that only record a pose (the simulator's final row). ``substep_clearance`` (T, M) [m]: the
    smallest physical clearance over the plant's sub-steps between this row and the next (NaN:
    not recorded, e.g. a live run); ``substep_excursion`` (T,) [m]: the largest distance outside
    the arena over them (NaN: not recorded). The metrics take the worse of these and the row.
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    x_ref: np.ndarray
    obstacles: np.ndarray
    cost: Optional[np.ndarray] = None
    h: Optional[np.ndarray] = None
    solve_time: Optional[np.ndarray] = None
    slack: Optional[np.ndarray] = None
    success: Optional[np.ndarray] = None
    overrun: Optional[np.ndarray] = None
    """(T,) bool: the step's QP solve overran qp_time_limit (StepResult.overrun); False where
    unknown."""
    x_measured: Optional[np.ndarray] = None
    active: Optional[np.ndarray] = None
    wall_time: Optional[np.ndarray] = None
    control_step: Optional[np.ndarray] = None
    substep_clearance: Optional[np.ndarray] = None
    substep_excursion: Optional[np.ndarray] = None
    fallback: Optional[List[Optional[str]]] = None
    safety: Optional[List[Optional[str]]] = None
    """Per row: the safety mechanism that acted on its command (StepResult.safety, e.g.
    'unsafe'; None: not known)."""
    obstacle_ids: Optional[List[int]] = None
    obstacle_static: Optional[List[bool]] = None
    topology_switches: Optional[int] = None
    """Side changes of the navigator during the run (``Navigator.topology_switches``); None when
    the source does not count them."""
    escapes: Optional[int] = None
    """Control steps whose applied plan was the controller's escape with foresight
    (``StepResult.escape``); None when the source does not report it."""
    scenario_name: str = ''
    controller: str = ''
    solver: str = ''
    Ts: float = float('nan')
    robot_radius: float = field(default_factory=lambda: robot_description().radius_m)
    """Robot radius of the barrier and clearance metrics [m]; default: the robot description."""
    d_safe: float = DEFAULT_D_SAFE_M

    def __post_init__(self):
        self.t = np.asarray(self.t, dtype=float).reshape(-1)
        rows = self.t.shape[0]
        if rows == 0:
            raise ValueError('t: a run log needs at least one row')
        for name in ('x', 'u', 'x_ref'):
            value = np.asarray(getattr(self, name), dtype=float)
            if value.shape != (rows, 3):
                raise ValueError('%s: expected shape (%d, 3), got %s' % (name, rows, value.shape))
            setattr(self, name, value)
        obstacles = np.asarray(self.obstacles, dtype=float)
        if obstacles.size == 0:
            obstacles = obstacles.reshape(rows, 0, 3)
        if obstacles.ndim != 3 or obstacles.shape[0] != rows or obstacles.shape[2] != 3:
            raise ValueError('obstacles: expected shape (%d, M, 3), got %s' % (rows, obstacles.shape))
        self.obstacles = obstacles
        count = obstacles.shape[1]
        self.cost = self._column('cost', self.cost, rows, np.nan)
        self.solve_time = self._column('solve_time', self.solve_time, rows, np.nan)
        self.slack = self._column('slack', self.slack, rows, 0.0)
        self.wall_time = self._column('wall_time', self.wall_time, rows, np.nan)
        self.success = self._column('success', self.success, rows, True, dtype=bool)
        self.overrun = self._column('overrun', self.overrun, rows, False, dtype=bool)
        self.control_step = self._column('control_step', self.control_step, rows, True, dtype=bool)
        self.substep_excursion = self._column('substep_excursion', self.substep_excursion, rows,
                                              np.nan)
        self.substep_clearance = np.full((rows, count), np.nan) if self.substep_clearance is None \
            else self._matrix('substep_clearance', self.substep_clearance, rows, count, float)
        self.h = barrier_values(self.x, self.obstacles, self.robot_radius, self.d_safe) \
            if self.h is None else self._matrix('h', self.h, rows, count, float)
        self.active = np.zeros((rows, count), dtype=bool) if self.active is None \
            else self._matrix('active', self.active, rows, count, bool)
        if self.x_measured is None:
            self.x_measured = self.x.copy()
        self.x_measured = self._matrix('x_measured', self.x_measured, rows, 3, float)
        if self.fallback is None:
            self.fallback = [None] * rows
        if self.safety is None:
            self.safety = [None] * rows
        if len(self.fallback) != rows or len(self.safety) != rows:
            raise ValueError('fallback/safety: expected %d entries' % rows)
        if self.obstacle_ids is None:
            self.obstacle_ids = list(range(count))
        if self.obstacle_static is None:
            self.obstacle_static = [False] * count
        if len(self.obstacle_ids) != count or len(self.obstacle_static) != count:
            raise ValueError('obstacle_ids/obstacle_static: expected %d entries' % count)

    @staticmethod
    def _column(name, value, rows, fill, dtype=float):
        if value is None:
            return np.full(rows, fill, dtype=dtype)
        value = np.asarray(value, dtype=dtype).reshape(-1)
        if value.shape != (rows,):
            raise ValueError('%s: expected %d values, got %d' % (name, rows, value.shape[0]))
        return value

    @staticmethod
    def _matrix(name, value, rows, cols, dtype):
        value = np.asarray(value, dtype=dtype)
        if value.size == 0 and rows * cols == 0:
            return value.reshape(rows, cols)
        if value.shape != (rows, cols):
            raise ValueError('%s: expected shape (%d, %d), got %s' % (name, rows, cols, value.shape))
        return value

    @property
    def num_obstacles(self):
        return self.obstacles.shape[1]

    def clearance(self):
        """Physical clearance (T, M) [m]: centre distance minus robot and obstacle radius."""
        return physical_clearance(self.x, self.obstacles, self.robot_radius)

    def worst_clearance(self):
        """Clearance (T, M) [m] of each row or, where smaller, of the sub-steps after it."""
        return np.fmin(self.clearance(), self.substep_clearance)

    def arena_excursion(self, arena):
        """Per row (T,) [m]: how far the robot centre is outside the arena (x_min, x_max,
        y_min, y_max) at the row or, where farther, over the sub-steps after it (0 inside)."""
        return np.fmax(arena_excursion(self.x, arena), self.substep_excursion)

    def save_npz(self, path):
        """Every field, so that ``load_npz`` gives the same log back."""
        arrays = {name: getattr(self, name) for name in ARRAY_FIELDS}
        arrays.update({name: np.array(getattr(self, name)) for name in META_FIELDS})
        np.savez_compressed(path, obstacle_ids=np.array(self.obstacle_ids, dtype=int),
                            obstacle_static=np.array(self.obstacle_static, dtype=bool),
                            fallback=np.array([f or '' for f in self.fallback], dtype=str),
                            safety=np.array([f or '' for f in self.safety], dtype=str),
                            **arrays)

    @classmethod
    def load_npz(cls, path) -> 'RunLog':
        """The log ``save_npz`` wrote; fields missing from an older file get their defaults."""
        with np.load(path, allow_pickle=False) as data:
            saved = {name: data[name] for name in data.files}
        missing = [name for name in REQUIRED_FIELDS if name not in saved]
        if missing:
            raise ValueError('%s: not a run log (no %s)' % (path, ', '.join(missing)))
        fields = {name: saved[name] for name in ARRAY_FIELDS if name in saved}
        fields.update({name: saved[name].item() for name in META_FIELDS if name in saved})
        if 'obstacle_ids' in saved:
            fields['obstacle_ids'] = [int(i) for i in saved['obstacle_ids']]
        if 'obstacle_static' in saved:
            fields['obstacle_static'] = [bool(s) for s in saved['obstacle_static']]
        for name in ('fallback', 'safety'):
            if name in saved:
                fields[name] = [f or None for f in saved[name].tolist()]
        return cls(**fields)


def arena_excursion(x, arena):
    """Distance [m] of each pose (K, >= 2) outside the robot-centre arena, 0 inside."""
    x = np.asarray(x, dtype=float).reshape(-1, np.shape(x)[-1])
    x_min, x_max, y_min, y_max = arena
    outside = np.stack([x_min - x[:, 0], x[:, 0] - x_max, y_min - x[:, 1], x[:, 1] - y_max])
    return np.maximum(np.max(outside, axis=0), 0.0)


def physical_clearance(x, obstacles, robot_radius):
    x = np.asarray(x, dtype=float)
    distance = np.hypot(obstacles[:, :, 0] - x[:, None, 0], obstacles[:, :, 1] - x[:, None, 1])
    return distance - robot_radius - obstacles[:, :, 2]


def barrier_values(x, obstacles, robot_radius, d_safe):
    """h = ||p - o||^2 - (r + r_obs + d_safe)^2 per row and obstacle (T, M)."""
    x = np.asarray(x, dtype=float)
    squared = (obstacles[:, :, 0] - x[:, None, 0]) ** 2 + (obstacles[:, :, 1] - x[:, None, 1]) ** 2
    return squared - (robot_radius + obstacles[:, :, 2] + d_safe) ** 2


class RunLogRecorder:
    """Collects rows one step at a time (simulator, mission monitor) and builds the ``RunLog``.

    Obstacles are matched by id, so obstacles may appear or vanish during a live run: each id gets
    a column, NaN in rows where it was not present.
    """

    def __init__(self, scenario_name='', controller='', solver='', Ts=float('nan'),
                 robot_radius=None, d_safe=DEFAULT_D_SAFE_M):
        if robot_radius is None:
            robot_radius = robot_description().radius_m
        self.meta = dict(scenario_name=scenario_name, controller=controller, solver=solver, Ts=Ts,
                         robot_radius=robot_radius, d_safe=d_safe)
        self.rows = []
        self.obstacle_columns: Dict[int, int] = {}
        self.obstacle_static: List[bool] = []

    def __len__(self):
        return len(self.rows)

    def append(self, t, x, u, x_ref, obstacles: Sequence = (), result=None, x_measured=None,
               cost=float('nan'), solve_time=float('nan'), slack=0.0, success=True, overrun=False,
               wall_time=float('nan'), control_step=True, constrained=None, fallback=None,
               safety=None):
        """One row. ``obstacles``: ObstacleState-like objects (x, y, radius, id, is_static).
        ``result``: a controller StepResult; when given it supplies cost, solve time, slack,
        success, per-obstacle activity and fallback. ``constrained``: the obstacles the result's
        columns refer to (matched by id) when they are not ``obstacles`` in order. Without a
        result, ``fallback`` names the fallback the controller reported for this step (None:
        none); ``safety`` names the safety mechanism that acted on the command
        (ControllerStatus.safety; default: the result's; None: unknown)."""
        columns = []
        for obstacle in obstacles:
            if obstacle.id not in self.obstacle_columns:
                self.obstacle_columns[obstacle.id] = len(self.obstacle_columns)
                self.obstacle_static.append(bool(getattr(obstacle, 'is_static', False)))
            columns.append((self.obstacle_columns[obstacle.id], obstacle))
        active = {}
        escape = None
        if result is not None:
            escape = bool(getattr(result, 'escape', False))
            cost, solve_time = float(result.cost), float(result.solve_time)
            slack, success = float(result.max_slack), bool(result.success)
            overrun = bool(getattr(result, 'overrun', False))
            fallback = result.fallback
            safety = result.safety if safety is None else safety
            flags = np.asarray(result.active, dtype=bool).reshape(-1)
            if constrained is None:
                for (column, _), flag in zip(columns, flags):
                    active[column] = bool(flag)
            else:
                for obstacle, flag in zip(constrained, flags):
                    if obstacle.id in self.obstacle_columns:
                        active[self.obstacle_columns[obstacle.id]] = bool(flag)
        self.rows.append(dict(
            t=float(t), x=np.array(x, dtype=float).reshape(3), u=np.array(u, dtype=float).reshape(3),
            x_ref=np.array(x_ref, dtype=float).reshape(3),
            x_measured=np.array(x if x_measured is None else x_measured, dtype=float).reshape(3),
            obstacles={c: (o.x, o.y, o.radius) for c, o in columns}, active=active,
            cost=cost, solve_time=solve_time, slack=slack, success=success, overrun=overrun,
            wall_time=wall_time, control_step=control_step, fallback=fallback, safety=safety,
            substep={}, excursion=np.nan, escape=escape))

    def add_substeps(self, clearances, excursion):
        """The plant's sub-steps after the last row: ``clearances`` {obstacle id: smallest
        physical clearance [m]}, ``excursion`` the largest distance outside the arena [m]."""
        row = self.rows[-1]
        for obstacle_id, value in clearances.items():
            column = self.obstacle_columns.get(obstacle_id)
            if column is not None:
                row['substep'][column] = float(value)
        row['excursion'] = float(excursion)

    def append_final(self, t, x, x_ref, obstacles: Sequence = ()):
        """The pose after the last input: no control step, zero input."""
        self.append(t, x, np.zeros(3), x_ref, obstacles, control_step=False)

    def to_log(self) -> RunLog:
        rows, count = len(self.rows), len(self.obstacle_columns)
        obstacles = np.full((rows, count, 3), np.nan)
        active = np.zeros((rows, count), dtype=bool)
        substep = np.full((rows, count), np.nan)
        for i, row in enumerate(self.rows):
            for column, values in row['obstacles'].items():
                obstacles[i, column] = values
            for column, value in row['substep'].items():
                substep[i, column] = value
            for column, flag in row['active'].items():
                active[i, column] = flag
        ids = sorted(self.obstacle_columns, key=self.obstacle_columns.get)
        escapes = [row['escape'] for row in self.rows if row['escape'] is not None]

        def stack(key, dtype=float):
            return np.array([row[key] for row in self.rows], dtype=dtype)

        return RunLog(t=stack('t'), x=stack('x'), u=stack('u'), x_ref=stack('x_ref'),
                      obstacles=obstacles, cost=stack('cost'), solve_time=stack('solve_time'),
                      slack=stack('slack'), success=stack('success', bool),
                      overrun=stack('overrun', bool),
                      x_measured=stack('x_measured'), active=active, wall_time=stack('wall_time'),
                      control_step=stack('control_step', bool), substep_clearance=substep,
                      substep_excursion=stack('excursion'),
                      fallback=[row['fallback'] for row in self.rows],
                      safety=[row['safety'] for row in self.rows], obstacle_ids=ids,
                      obstacle_static=list(self.obstacle_static),
                      escapes=int(sum(escapes)) if escapes else None, **self.meta)


# --------------------------------------------------------------------------------------- metrics

def _finite_or_none(value, digits=6):
    if value is None:
        return None
    value = float(value)
    return round(value, digits) if math.isfinite(value) else None


def goal_tracking(log: RunLog, scenario):
    """Per-row position and heading error to the final pose, and whether the row is 'at goal'."""
    final = np.asarray(scenario.final_pose(), dtype=float)
    position_error = np.hypot(log.x[:, 0] - final[0], log.x[:, 1] - final[1])
    heading_error = np.abs(angle_difference(log.x[:, 2], final[2]))
    reference_end = 0.0 if scenario.is_setpoint else scenario.reference().duration()
    at_goal = ((log.t >= reference_end - 1e-9) & (position_error <= scenario.goal_tolerance_m)
               & (heading_error <= scenario.goal_tolerance_rad))
    return position_error, heading_error, at_goal


def control_smoothness(u, robot_radius):
    """RMS of the input change per step [m/s], with omega scaled to a rim speed by robot_radius
    so the three channels share one unit."""
    u = np.asarray(u, dtype=float)
    if u.shape[0] < 2:
        return 0.0
    scaled = u * np.array([1.0, 1.0, robot_radius])
    increments = np.diff(scaled, axis=0)
    return float(np.sqrt(np.mean(np.sum(increments ** 2, axis=1))))


MAX_TOPOLOGY_SWITCHES = 2
"""A run whose navigator changed sides more often than this is flagged (``topology_chatter``)."""


def compute_metrics(log: RunLog, scenario) -> dict:
    """The metrics of one run (see the README, section "Reports/metrics", for each field)."""
    position_error, heading_error, at_goal = goal_tracking(log, scenario)
    reached = bool(at_goal[-1])
    time_to_goal = None
    if reached:
        not_at_goal = np.nonzero(~at_goal)[0]
        first = 0 if not_at_goal.size == 0 else int(not_at_goal[-1]) + 1
        time_to_goal = float(log.t[first])
    tracking = np.hypot(log.x[:, 0] - log.x_ref[:, 0], log.x[:, 1] - log.x_ref[:, 1])
    heading_tracking = angle_difference(log.x[:, 2], log.x_ref[:, 2])
    control = log.control_step
    u = log.u[control]
    clearance = log.worst_clearance()   # the plant's sub-steps too, where recorded
    d_safe = log.d_safe
    excursion = log.arena_excursion(scenario.arena)
    outside = excursion > ARENA_EXCURSION_TOLERANCE_M
    per_obstacle = []
    collisions = unlabelled = 0
    unsafe = np.array([f == 'unsafe' for f in log.safety], dtype=bool)
    pose_clearance = log.clearance()
    for j in range(log.num_obstacles):
        column = clearance[:, j]
        seen = np.isfinite(column)
        if not np.any(seen):
            continue
        contact = np.where(seen, column < 0.0, False)
        onsets = np.nonzero(contact & ~np.concatenate(([False], contact[:-1])))[0]
        collisions += int(onsets.size)
        for i in onsets:
            # The command in effect when contact began: the onset row's own (contact during
            # the plant's sub-steps after it) or, when its pose is already in contact, the one
            # before.
            step = i - 1 if pose_clearance[i, j] < 0.0 and i > 0 else i
            unlabelled += int(not unsafe[step])
        index = int(np.nanargmin(column))
        per_obstacle.append({'id': int(log.obstacle_ids[j]), 'static': bool(log.obstacle_static[j]),
                             'min_clearance_m': _finite_or_none(column[index]),
                             'time_of_min_clearance_s': _finite_or_none(log.t[index]),
                             'active_steps': int(np.sum(log.active[:, j] & control))})
    with np.errstate(invalid='ignore'):
        collision_steps = int(np.sum(np.any(np.nan_to_num(clearance, nan=1.0) < 0.0, axis=1))) \
            if log.num_obstacles else 0
    min_clearance = min((o['min_clearance_m'] for o in per_obstacle), default=None)
    solve_ms = log.solve_time[control] * 1e3
    solve_ms = solve_ms[np.isfinite(solve_ms)]

    def solve_stat(function):
        return _finite_or_none(function(solve_ms), 4) if solve_ms.size else None

    return {
        'scenario': log.scenario_name or scenario.name,
        'controller': log.controller,
        'solver': log.solver,
        'reached': reached,
        'time_to_goal_s': _finite_or_none(time_to_goal, 3),
        'final_position_error_m': _finite_or_none(position_error[-1]),
        'final_heading_error_rad': _finite_or_none(heading_error[-1]),
        'final_heading_error_deg': _finite_or_none(math.degrees(heading_error[-1]), 4),
        'rms_tracking_error_m': _finite_or_none(np.sqrt(np.mean(tracking ** 2))),
        'rms_heading_tracking_error_rad': _finite_or_none(np.sqrt(np.mean(heading_tracking ** 2))),
        'min_clearance_m': min_clearance,
        'min_margin_to_d_safe_m': None if min_clearance is None else _finite_or_none(
            min_clearance - d_safe),
        'd_safe_m': d_safe,
        'robot_radius_m': log.robot_radius,
        'collisions': collisions,
        'unlabelled_collisions': unlabelled,
        'collision_steps': collision_steps,
        'arena_excursion_max_m': _finite_or_none(np.max(excursion)),
        'arena_excursions': int(np.sum(outside[1:] & ~outside[:-1]) + (1 if outside[0] else 0)),
        'slack_active_steps': int(np.sum(log.slack[control] > SLACK_ACTIVE_THRESHOLD)),
        'max_slack': _finite_or_none(np.max(log.slack[control]) if np.any(control) else 0.0),
        'infeasible_steps': int(np.sum(~log.success[control])),
        'fallback_steps': int(sum(1 for f, c in zip(log.fallback, control) if c and f)),
        'qp_overruns': int(np.sum(log.overrun[control])),
        'unsafe_steps': int(np.sum(unsafe & control)),
        'escape_steps': log.escapes,
        'solve_time_mean_ms': solve_stat(np.mean),
        'solve_time_p50_ms': solve_stat(lambda a: np.percentile(a, 50)),
        'solve_time_p95_ms': solve_stat(lambda a: np.percentile(a, 95)),
        'solve_time_max_ms': solve_stat(np.max),
        'control_smoothness_m_s': _finite_or_none(control_smoothness(u, log.robot_radius)),
        'input_std': {name: _finite_or_none(np.std(u[:, i]) if u.size else 0.0)
                      for i, name in enumerate(('v_long_m_s', 'v_lat_m_s', 'omega_rad_s'))},
        'max_abs_input': {name: _finite_or_none(np.max(np.abs(u[:, i])) if u.size else 0.0)
                          for i, name in enumerate(('v_long_m_s', 'v_lat_m_s', 'omega_rad_s'))},
        'control_steps': int(np.sum(control)),
        'topology_switches': log.topology_switches,
        'topology_chatter': None if log.topology_switches is None else
        bool(log.topology_switches > MAX_TOPOLOGY_SWITCHES),
        'simulated_time_s': _finite_or_none(log.t[-1], 3),
        'obstacles': per_obstacle,
    }


def save_run(log: RunLog, scenario, out_dir, run_log=True) -> dict:
    """Write ``metrics.json`` and, with run_log, ``run_log.npz`` into out_dir (created if
    missing); return the metrics."""
    os.makedirs(out_dir, exist_ok=True)
    metrics = compute_metrics(log, scenario)
    with open(os.path.join(out_dir, METRICS_FILE), 'w') as stream:
        json.dump(metrics, stream, indent=2)
        stream.write('\n')
    if run_log:
        log.save_npz(os.path.join(out_dir, RUN_LOG_FILE))
    return metrics
