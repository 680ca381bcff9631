"""Run logs, metrics and the paper's figures for one closed-loop run (offline simulator or live).

``RunLog`` holds one row per control step (plus, from the simulator, a final row with the pose
after the last input). ``compute_metrics`` turns it into the metrics of issue 3 (the fields of
``metrics.json``, documented in the package README, section "Reports/metrics"); ``write_report``
also draws the figures as PNG with matplotlib's headless Agg backend. ``comparison_table`` writes
a Markdown table like the paper's Table III for several controllers on one scenario.
"""
import json
import math
import os
from dataclasses import dataclass
from typing import Dict, List, Optional, Sequence

import numpy as np

from mecanum_nav.model import angle_difference

SLACK_ACTIVE_THRESHOLD = 1e-6  # slack above this counts as a relaxed barrier constraint
DEFAULT_ROBOT_RADIUS_M = 0.235
DEFAULT_D_SAFE_M = 0.03
FIGURES = ('path.png', 'states.png', 'inputs.png', 'cost.png', 'barrier.png')


@dataclass
class RunLog:
    """Time series of one run. T rows, M obstacles (a column per obstacle id, NaN while unseen).

    Required: ``t`` (T,) [s], ``x`` (T, 3) true pose, ``u`` (T, 3) applied input, ``x_ref`` (T, 3)
    reference pose, ``obstacles`` (T, M, 3) obstacle x [m], y [m], radius [m]. The controller
    fields are NaN (or True for ``success``) where unknown. ``control_step`` is False for rows
    that only record a pose (the simulator's final row).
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
    x_measured: Optional[np.ndarray] = None
    active: Optional[np.ndarray] = None
    wall_time: Optional[np.ndarray] = None
    control_step: Optional[np.ndarray] = None
    fallback: Optional[List[Optional[str]]] = None
    obstacle_ids: Optional[List[int]] = None
    obstacle_static: Optional[List[bool]] = None
    scenario_name: str = ''
    controller: str = ''
    solver: str = ''
    Ts: float = float('nan')
    robot_radius: float = DEFAULT_ROBOT_RADIUS_M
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
        self.control_step = self._column('control_step', self.control_step, rows, True, dtype=bool)
        self.h = barrier_values(self.x, self.obstacles, self.robot_radius, self.d_safe) \
            if self.h is None else self._matrix('h', self.h, rows, count, float)
        self.active = np.zeros((rows, count), dtype=bool) if self.active is None \
            else self._matrix('active', self.active, rows, count, bool)
        if self.x_measured is None:
            self.x_measured = self.x.copy()
        self.x_measured = self._matrix('x_measured', self.x_measured, rows, 3, float)
        if self.fallback is None:
            self.fallback = [None] * rows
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

    def save_npz(self, path):
        np.savez_compressed(path, t=self.t, x=self.x, u=self.u, x_ref=self.x_ref,
                            obstacles=self.obstacles, cost=self.cost, h=self.h,
                            solve_time=self.solve_time, slack=self.slack, success=self.success,
                            x_measured=self.x_measured, active=self.active,
                            control_step=self.control_step, wall_time=self.wall_time,
                            obstacle_ids=np.array(self.obstacle_ids))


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
                 robot_radius=DEFAULT_ROBOT_RADIUS_M, d_safe=DEFAULT_D_SAFE_M):
        self.meta = dict(scenario_name=scenario_name, controller=controller, solver=solver, Ts=Ts,
                         robot_radius=robot_radius, d_safe=d_safe)
        self.rows = []
        self.obstacle_columns: Dict[int, int] = {}
        self.obstacle_static: List[bool] = []

    def __len__(self):
        return len(self.rows)

    def append(self, t, x, u, x_ref, obstacles: Sequence = (), result=None, x_measured=None,
               cost=float('nan'), solve_time=float('nan'), slack=0.0, success=True,
               wall_time=float('nan'), control_step=True, fallback=None):
        """One row. ``obstacles``: ObstacleState-like objects (x, y, radius, id, is_static).
        ``result``: a controller StepResult; when given it supplies cost, solve time, slack,
        success, per-obstacle activity and fallback. Without one, ``fallback`` names the fallback
        the controller reported for this step (None: none)."""
        columns = []
        for obstacle in obstacles:
            if obstacle.id not in self.obstacle_columns:
                self.obstacle_columns[obstacle.id] = len(self.obstacle_columns)
                self.obstacle_static.append(bool(getattr(obstacle, 'is_static', False)))
            columns.append((self.obstacle_columns[obstacle.id], obstacle))
        active = {}
        if result is not None:
            cost, solve_time = float(result.cost), float(result.solve_time)
            slack, success = float(result.max_slack), bool(result.success)
            fallback = result.fallback
            flags = np.asarray(result.active, dtype=bool).reshape(-1)
            for (column, _), flag in zip(columns, flags):
                active[column] = bool(flag)
        self.rows.append(dict(
            t=float(t), x=np.array(x, dtype=float).reshape(3), u=np.array(u, dtype=float).reshape(3),
            x_ref=np.array(x_ref, dtype=float).reshape(3),
            x_measured=np.array(x if x_measured is None else x_measured, dtype=float).reshape(3),
            obstacles={c: (o.x, o.y, o.radius) for c, o in columns}, active=active,
            cost=cost, solve_time=solve_time, slack=slack, success=success, wall_time=wall_time,
            control_step=control_step, fallback=fallback))

    def append_final(self, t, x, x_ref, obstacles: Sequence = ()):
        """The pose after the last input: no control step, zero input."""
        self.append(t, x, np.zeros(3), x_ref, obstacles, control_step=False)

    def to_log(self) -> RunLog:
        rows, count = len(self.rows), len(self.obstacle_columns)
        obstacles = np.full((rows, count, 3), np.nan)
        active = np.zeros((rows, count), dtype=bool)
        for i, row in enumerate(self.rows):
            for column, values in row['obstacles'].items():
                obstacles[i, column] = values
            for column, flag in row['active'].items():
                active[i, column] = flag
        ids = sorted(self.obstacle_columns, key=self.obstacle_columns.get)

        def stack(key, dtype=float):
            return np.array([row[key] for row in self.rows], dtype=dtype)

        return RunLog(t=stack('t'), x=stack('x'), u=stack('u'), x_ref=stack('x_ref'),
                      obstacles=obstacles, cost=stack('cost'), solve_time=stack('solve_time'),
                      slack=stack('slack'), success=stack('success', bool),
                      x_measured=stack('x_measured'), active=active, wall_time=stack('wall_time'),
                      control_step=stack('control_step', bool),
                      fallback=[row['fallback'] for row in self.rows], obstacle_ids=ids,
                      obstacle_static=list(self.obstacle_static), **self.meta)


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
    clearance = log.clearance()
    d_safe = log.d_safe
    per_obstacle = []
    collisions = 0
    for j in range(log.num_obstacles):
        column = clearance[:, j]
        seen = np.isfinite(column)
        if not np.any(seen):
            continue
        contact = np.where(seen, column < 0.0, False)
        collisions += int(np.sum(contact[1:] & ~contact[:-1]) + (1 if contact[0] else 0))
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
        'collision_steps': collision_steps,
        'slack_active_steps': int(np.sum(log.slack[control] > SLACK_ACTIVE_THRESHOLD)),
        'max_slack': _finite_or_none(np.max(log.slack[control]) if np.any(control) else 0.0),
        'infeasible_steps': int(np.sum(~log.success[control])),
        'fallback_steps': int(sum(1 for f, c in zip(log.fallback, control) if c and f)),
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
        'simulated_time_s': _finite_or_none(log.t[-1], 3),
        'obstacles': per_obstacle,
    }


# --------------------------------------------------------------------------------------- figures

def _pyplot():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def _reference_curve(scenario, log):
    if scenario.is_setpoint:
        return None
    reference = scenario.reference()
    end = reference.duration()
    times = np.linspace(0.0, end, max(200, int(end / 0.05)))
    return np.array([reference.pose_at(t) for t in times])


def plot_path(log: RunLog, scenario, path):
    plt = _pyplot()
    from matplotlib.patches import Circle, Rectangle
    figure, axes = plt.subplots(figsize=(10, 7))
    x_min, x_max, y_min, y_max = scenario.arena
    axes.add_patch(Rectangle((x_min, y_min), x_max - x_min, y_max - y_min, fill=False,
                             linestyle=':', color='grey', label='arena (robot centre bounds)'))
    curve = _reference_curve(scenario, log)
    if curve is not None:
        axes.plot(curve[:, 0], curve[:, 1], '--', color='grey', label='reference')
    axes.plot(log.x[:, 0], log.x[:, 1], '-', color='tab:blue', lw=2, label='robot path')
    axes.plot(*log.x[0, :2], 'o', color='tab:green', label='start')
    final = scenario.final_pose()
    axes.plot(final[0], final[1], '*', ms=14, color='tab:red', label='goal')
    axes.add_patch(Circle(log.x[-1, :2], log.robot_radius, fill=False, color='tab:blue', alpha=0.5))
    clearance = log.clearance()
    labelled = set()
    for j in range(log.num_obstacles):
        track = log.obstacles[:, j]
        seen = np.isfinite(track[:, 0])
        if not np.any(seen):
            continue
        closest = int(np.nanargmin(clearance[:, j]))
        centre, radius = track[closest, :2], track[closest, 2]
        static = log.obstacle_static[j]
        colour = 'black' if static else 'tab:orange'
        kind = 'static' if static else 'moving'
        if not static:
            axes.plot(track[seen, 0], track[seen, 1], ':', color=colour, lw=1,
                      label=None if 'track' in labelled else 'moving obstacle track')
            labelled.add('track')
            axes.add_patch(Circle(log.x[closest, :2], log.robot_radius, fill=False,
                                  color='tab:blue', linestyle='-.', alpha=0.6))
        axes.add_patch(Circle(centre, radius, color=colour, alpha=0.6,
                              label=None if kind in labelled else '%s obstacle' % kind))
        labelled.add(kind)
        axes.add_patch(Circle(centre, radius + log.robot_radius + log.d_safe, fill=False,
                              linestyle='--', color=colour,
                              label=None if 'safety' in labelled else 'safety circle (r + r_obs + d_safe)'))
        labelled.add('safety')
        axes.annotate('%d' % log.obstacle_ids[j], centre, ha='center', va='center', fontsize=8)
    axes.set_aspect('equal')
    axes.set_xlim(x_min - 0.4, x_max + 0.4)
    axes.set_ylim(y_min - 0.4, y_max + 0.4)
    axes.set_xlabel('x [m]')
    axes.set_ylabel('y [m]')
    axes.set_title('%s, %s: path\n(moving obstacles and robot outline at closest approach)'
                   % (scenario.name, log.controller), fontsize=10)
    axes.grid(True, alpha=0.3)
    axes.legend(loc='upper left', bbox_to_anchor=(1.02, 1.0), fontsize=8)
    figure.tight_layout()
    figure.savefig(path, dpi=100)
    plt.close(figure)


def _time_series(path, t, series, title):
    plt = _pyplot()
    figure, axes = plt.subplots(len(series), 1, figsize=(8, 2.2 * len(series)), sharex=True,
                                squeeze=False)
    for axis, (label, curves) in zip(axes[:, 0], series):
        for values, style, name in curves:
            axis.plot(t[:len(values)], values, style, label=name)
        axis.set_ylabel(label)
        axis.grid(True, alpha=0.3)
        if any(name for _, _, name in curves):
            axis.legend(fontsize=8, loc='best')
    axes[-1, 0].set_xlabel('t [s]')
    axes[0, 0].set_title(title)
    figure.tight_layout()
    figure.savefig(path, dpi=100)
    plt.close(figure)


def write_figures(log: RunLog, scenario, out_dir):
    """The paper's figures: path, states, inputs, cost, barrier values per obstacle."""
    title = '%s, %s (%s)' % (scenario.name, log.controller, log.solver)
    plot_path(log, scenario, os.path.join(out_dir, 'path.png'))
    # Unwrapped, so a turn through +-pi reads as the continuous motion it is.
    theta = np.unwrap(log.x[:, 2])
    theta_ref = theta + angle_difference(log.x_ref[:, 2], log.x[:, 2])
    _time_series(os.path.join(out_dir, 'states.png'), log.t, [
        ('x [m]', [(log.x[:, 0], '-', 'x'), (log.x_ref[:, 0], '--', 'reference')]),
        ('y [m]', [(log.x[:, 1], '-', 'y'), (log.x_ref[:, 1], '--', 'reference')]),
        ('theta [rad]', [(theta, '-', 'theta (unwrapped)'), (theta_ref, '--', 'reference')]),
    ], title + ': states')
    control = log.control_step
    t_control = log.t[control]
    u = log.u[control]
    _time_series(os.path.join(out_dir, 'inputs.png'), t_control, [
        ('v_long [m/s]', [(u[:, 0], '-', None)]),
        ('v_lat [m/s]', [(u[:, 1], '-', None)]),
        ('omega [rad/s]', [(u[:, 2], '-', None)]),
    ], title + ': inputs')
    cost = log.cost[control]
    series = [('cost', [(cost, '-', None)])]
    _time_series(os.path.join(out_dir, 'cost.png'), t_control, series, title + ': MPC cost')
    plt = _pyplot()
    figure, axis = plt.subplots(figsize=(8, 4))
    for j in range(log.num_obstacles):
        kind = 'static' if log.obstacle_static[j] else 'moving'
        axis.plot(log.t, log.h[:, j], label='obstacle %d (%s)' % (log.obstacle_ids[j], kind))
    axis.axhline(0.0, color='red', linestyle='--', lw=1, label='h = 0 (safety circle)')
    axis.set_xlabel('t [s]')
    axis.set_ylabel('h [m^2]')
    axis.set_title(title + ': barrier h = |p - o|^2 - (r + r_obs + d_safe)^2')
    finite_h = log.h[np.isfinite(log.h)]
    if finite_h.size:
        # Near h = 0 is what matters; far-away values would squash it.
        axis.set_ylim(min(-0.05, float(np.min(finite_h)) - 0.05),
                      min(float(np.max(finite_h)), 2.0) + 0.05)
    if not log.num_obstacles:
        axis.text(0.5, 0.5, 'no obstacles', transform=axis.transAxes, ha='center')
    axis.grid(True, alpha=0.3)
    axis.legend(fontsize=8)
    figure.tight_layout()
    figure.savefig(os.path.join(out_dir, 'barrier.png'), dpi=100)
    plt.close(figure)


def write_report(log: RunLog, scenario, out_dir) -> dict:
    """Write the figures (PNG), ``metrics.json`` and ``run_log.npz`` into out_dir; return metrics."""
    os.makedirs(out_dir, exist_ok=True)
    metrics = compute_metrics(log, scenario)
    write_figures(log, scenario, out_dir)
    with open(os.path.join(out_dir, 'metrics.json'), 'w') as stream:
        json.dump(metrics, stream, indent=2, sort_keys=False)
        stream.write('\n')
    log.save_npz(os.path.join(out_dir, 'run_log.npz'))
    return metrics


# ------------------------------------------------------------------------------------ comparison

def _cell(value, fmt):
    return 'n/a' if value is None else fmt % value


def comparison_table(metrics_list: Sequence[dict]) -> str:
    """Markdown table like the paper's Table III, one row per controller run."""
    lines = ['| Controller | Solver | Min clearance [m] | Margin to d_safe [m] | Collisions | '
             'Success | Time to goal [s] | Solve time mean / p95 / max [ms] | '
             'Smoothness (RMS du) [m/s] |',
             '|---|---|---|---|---|---|---|---|---|']
    for m in metrics_list:
        solve = '%s / %s / %s' % (_cell(m['solve_time_mean_ms'], '%.2f'),
                                  _cell(m['solve_time_p95_ms'], '%.2f'),
                                  _cell(m['solve_time_max_ms'], '%.2f'))
        lines.append('| %s | %s | %s | %s | %d | %s | %s | %s | %s |' % (
            m['controller'], m['solver'], _cell(m['min_clearance_m'], '%.3f'),
            _cell(m['min_margin_to_d_safe_m'], '%.3f'), m['collisions'],
            'yes' if m['reached'] and m['collisions'] == 0 else 'no',
            _cell(m['time_to_goal_s'], '%.1f'), solve, _cell(m['control_smoothness_m_s'], '%.4f')))
    return '\n'.join(lines) + '\n'


def write_comparison(metrics_list: Sequence[dict], scenario, out_dir) -> str:
    """Write ``comparison.md`` (title, table, definitions) and ``comparison.json``; returns the path."""
    os.makedirs(out_dir, exist_ok=True)
    text = ('# %s: controller comparison\n\n%s\n%s\n' % (
        scenario.name, scenario.description or '', comparison_table(metrics_list))
        + '\nSuccess = goal reached within tolerance (%.3f m, %.2f deg) with no collision. '
          'Clearance = centre distance minus robot and obstacle radius; d_safe = %.3f m. '
          'Smoothness = RMS of the per-step input change, omega scaled by the robot radius.\n'
        % (scenario.goal_tolerance_m, math.degrees(scenario.goal_tolerance_rad),
           scenario.controller.d_safe))
    path = os.path.join(out_dir, 'comparison.md')
    with open(path, 'w') as stream:
        stream.write(text)
    with open(os.path.join(out_dir, 'comparison.json'), 'w') as stream:
        json.dump(list(metrics_list), stream, indent=2)
        stream.write('\n')
    return path
