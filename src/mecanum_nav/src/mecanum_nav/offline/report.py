"""The paper's figures and the written report of one closed-loop run (offline simulator or live).

The run log and its metrics are the core's (``mecanum_nav.runlog``); ``write_report`` saves them
(``metrics.json``, ``run_log.npz``) and draws the figures as PNG with matplotlib's headless Agg
backend. ``comparison_table`` writes a Markdown table like the paper's Table III for several
controllers on one scenario. As a command,

    python3 -m mecanum_nav.offline.report RUN_DIR --scenario NAME_OR_PATH

draws the figures of a saved ``RUN_DIR/run_log.npz`` into RUN_DIR (mission_monitor runs it in its
own process, so the node never loads matplotlib).
"""
import argparse
import json
import math
import os
import sys
from typing import Sequence

import numpy as np

from mecanum_nav.model import angle_difference
from mecanum_nav.runlog import RUN_LOG_FILE, RunLog, save_run

FIGURES = ('path.png', 'states.png', 'inputs.png', 'cost.png', 'barrier.png')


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


def _arena_figure(plt, arena):
    """A path figure's (figure, axes) with the arena (robot-centre bounds) drawn dotted."""
    from matplotlib.patches import Rectangle
    figure, axes = plt.subplots(figsize=(10, 7))
    x_min, x_max, y_min, y_max = arena
    axes.add_patch(Rectangle((x_min, y_min), x_max - x_min, y_max - y_min, fill=False,
                             linestyle=':', color='grey', label='arena (robot centre bounds)'))
    return figure, axes


def _finish_arena_figure(axes, arena, title):
    """Equal aspect, the arena plus 0.4 m on every side, axis labels [m], the title, a grid and
    the legend beside the plot."""
    x_min, x_max, y_min, y_max = arena
    axes.set_aspect('equal')
    axes.set_xlim(x_min - 0.4, x_max + 0.4)
    axes.set_ylim(y_min - 0.4, y_max + 0.4)
    axes.set_xlabel('x [m]')
    axes.set_ylabel('y [m]')
    axes.set_title(title, fontsize=10)
    axes.grid(True, alpha=0.3)
    axes.legend(loc='upper left', bbox_to_anchor=(1.02, 1.0), fontsize=8)


def plot_path(log: RunLog, scenario, path):
    plt = _pyplot()
    from matplotlib.patches import Circle
    figure, axes = _arena_figure(plt, scenario.arena)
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
    _finish_arena_figure(axes, scenario.arena,
                         '%s, %s: path\n(moving obstacles and robot outline at closest approach)'
                         % (scenario.name, log.controller))
    figure.tight_layout()
    figure.savefig(path, dpi=100)
    plt.close(figure)


def plot_fleet_paths(logs, scenario, path):
    """A fleet run (``offline.fleet``): every robot's path, start, goal and final outline, the
    static obstacles and the movers' tracks. ``logs``: robot name -> RunLog."""
    plt = _pyplot()
    from matplotlib.patches import Circle
    figure, axes = _arena_figure(plt, scenario.arena)
    colours = plt.rcParams['axes.prop_cycle'].by_key()['color']
    for k, robot in enumerate(scenario.robots):
        log = logs[robot.name]
        colour = colours[k % len(colours)]
        axes.plot(log.x[:, 0], log.x[:, 1], '-', color=colour, lw=2,
                  label='%s (hedgehog %d)' % (robot.name, robot.address))
        axes.plot(*log.x[0, :2], 'o', color=colour)
        final = robot.scenario.final_pose()
        axes.plot(final[0], final[1], '*', ms=12, color=colour)
        axes.add_patch(Circle(log.x[-1, :2], log.robot_radius, fill=False, color=colour,
                              alpha=0.6))
    for obstacle in scenario.static_obstacles:
        axes.add_patch(Circle((obstacle.x, obstacle.y), obstacle.radius, color='black',
                              alpha=0.6))
    if scenario.moving_obstacles:
        log = logs[scenario.robots[0].name]
        for j in range(log.num_obstacles):
            if log.obstacle_static[j]:
                continue
            track = log.obstacles[:, j]
            seen = np.isfinite(track[:, 0])
            axes.plot(track[seen, 0], track[seen, 1], ':', color='tab:orange', lw=1)
    _finish_arena_figure(axes, scenario.arena,
                         '%s: %d robots (o start, * goal, outline at the end; movers dotted)'
                         % (scenario.name, len(scenario.robots)))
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
    """Write ``metrics.json``, ``run_log.npz`` and the figures (PNG) into out_dir; return metrics."""
    metrics = save_run(log, scenario, out_dir)
    write_figures(log, scenario, out_dir)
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


# ------------------------------------------------------------------------------------ command

def main(argv=None):
    """Draw the figures of a saved run log; exit status 0, or 2 with the reason on stderr."""
    parser = argparse.ArgumentParser(
        prog='python3 -m mecanum_nav.offline.report',
        description='Draw the figures of a saved run log (RUN_DIR/%s) into RUN_DIR.' % RUN_LOG_FILE)
    parser.add_argument('run_dir', help='folder holding %s (written by write_report or save_run)'
                                        % RUN_LOG_FILE)
    parser.add_argument('--scenario', required=True,
                        help='the scenario the run followed: shipped name or YAML path')
    args = parser.parse_args(sys.argv[1:] if argv is None else list(argv))
    from mecanum_nav.scenario import load_scenario
    try:
        scenario = load_scenario(args.scenario)
        log = RunLog.load_npz(os.path.join(args.run_dir, RUN_LOG_FILE))
    except (OSError, ValueError, KeyError) as error:
        sys.stderr.write('mecanum_nav.offline.report: %s\n' % error)
        return 2
    write_figures(log, scenario, args.run_dir)
    return 0


if __name__ == '__main__':
    sys.exit(main())
