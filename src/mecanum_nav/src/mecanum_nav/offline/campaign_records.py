"""The campaign record of one run, shared by the offline and the graph loop (one definition, so
both loops' rates mean the same), the record of a fleet case (``fleet_record_from_metrics``), and
how family counts scale to a requested total."""
import math
from typing import Dict

import numpy as np

MARGIN_VIOLATION_TOLERANCE_M = 0.005  # clearance < d_safe - this counts as a margin violation

METRICS_KEPT = ('reached', 'time_to_goal_s', 'final_position_error_m', 'final_heading_error_deg',
                'rms_tracking_error_m', 'min_clearance_m', 'min_margin_to_d_safe_m', 'collisions',
                'unlabelled_collisions', 'collision_steps', 'arena_excursion_max_m',
                'arena_excursions', 'unsafe_steps',
                'slack_active_steps', 'max_slack', 'infeasible_steps',
                'fallback_steps', 'solve_time_p50_ms', 'solve_time_p95_ms', 'solve_time_max_ms',
                'control_steps', 'simulated_time_s', 'solver', 'd_safe_m', 'topology_switches',
                'topology_chatter')


def scaled_counts(counts: Dict[str, int], total: int) -> Dict[str, int]:
    """Family counts scaled to ``total`` in proportion (largest remainder; ties by order)."""
    spec_total = sum(counts.values())
    if spec_total == 0:
        return {name: 0 for name in counts}
    exact = {name: total * count / spec_total for name, count in counts.items()}
    scaled = {name: int(math.floor(value)) for name, value in exact.items()}
    order = sorted(counts, key=lambda name: -(exact[name] - scaled[name]))
    for name in order[:total - sum(scaled.values())]:
        scaled[name] += 1
    return scaled


def record_from_metrics(metrics, scenario, u, solve_time_s, safety_counts=None) -> dict:
    """A campaign record from a run's metrics (``compute_metrics``, or a ``metrics.json``), its
    scenario, the inputs (K, 3) and solve times [s] (K,) of its control steps."""
    u = np.asarray(u, dtype=float).reshape(-1, 3)
    solve_ms = np.asarray(solve_time_s, dtype=float).reshape(-1) * 1e3
    min_clearance = metrics['min_clearance_m']
    record = {key: metrics[key] for key in METRICS_KEPT}
    record['escape_steps'] = metrics.get('escape_steps')
    record.update(
        margin_violation=is_margin_violation(min_clearance, metrics['d_safe_m']),
        mean_abs_linear_velocity_m_s=round(float(np.mean(np.hypot(u[:, 0], u[:, 1]))), 6)
        if u.size else 0.0,
        mean_abs_angular_velocity_rad_s=round(float(np.mean(np.abs(u[:, 2]))), 6)
        if u.size else 0.0,
        start=[round(float(v), 4) for v in scenario.start],
        goal=[round(float(v), 4) for v in scenario.final_pose()],
        num_static=len(scenario.static_obstacles), num_moving=len(scenario.moving_obstacles),
        safety_counts=dict(sorted((safety_counts or {}).items())),
        solve_times_ms=[round(float(v), 3) for v in solve_ms if math.isfinite(v)])
    return record


FLEET_ROBOT_KEPT = ('reached', 'time_to_goal_s', 'final_position_error_m', 'min_clearance_m',
                    'collisions', 'arena_excursions', 'deadlocked', 'progress_last_window_m')


def fleet_record_from_metrics(metrics, scenario, logs) -> dict:
    """A campaign record of a fleet case from ``offline.fleet``'s metrics, its scenario and the
    robots' logs (name -> RunLog). The fields of a single robot's record hold the fleet as a
    whole, so the campaign's tables mean the same for both: reached = every robot arrived,
    time to goal = the makespan, collisions = every robot's contacts with obstacles plus the
    robot-robot contact events, min clearance = the smallest of every robot's to the obstacles
    and the robot-robot one (so a margin violation is one against an obstacle or another
    robot), final errors the largest robot's, step and solve counts summed over the robots.
    The fleet's own fields: ``fleet_robots``, ``robots_arrived``, ``deadlocked_robots`` (how
    many), ``deadlock``, ``robot_robot_collisions``, ``min_robot_robot_clearance_m``,
    ``makespan_s``, ``shared_avoidance``, ``feed`` and ``per_robot``."""
    robots = metrics['robots']
    names = [robot.name for robot in scenario.robots]
    per = [robots[name] for name in names]
    u = np.concatenate([np.asarray(logs[name].u, dtype=float)[logs[name].control_step]
                        for name in names]).reshape(-1, 3)
    solve_ms = np.concatenate([np.asarray(logs[name].solve_time, dtype=float)[
        logs[name].control_step] for name in names]) * 1e3
    safety_counts = {}
    for name in names:
        log = logs[name]
        for flag, control in zip(log.safety, log.control_step):
            if control:
                safety_counts[flag or 'none'] = safety_counts.get(flag or 'none', 0) + 1
    pair = metrics['min_robot_robot_clearance_m']
    clearances = [m['min_clearance_m'] for m in per if m['min_clearance_m'] is not None]
    if pair is not None:
        clearances.append(pair)
    margins = [m['min_margin_to_d_safe_m'] for m in per if m['min_margin_to_d_safe_m'] is not None]
    d_safe = min(m['d_safe_m'] for m in per)
    if pair is not None:
        margins.append(pair - d_safe)
    min_clearance = round(min(clearances), 6) if clearances else None

    def total(key):
        return sum(m[key] or 0 for m in per)

    def largest(key):
        values = [m[key] for m in per if m[key] is not None]
        return max(values) if values else None

    record = {
        'reached': bool(metrics['all_reached']), 'time_to_goal_s': metrics['makespan_s'],
        'final_position_error_m': largest('final_position_error_m'),
        'final_heading_error_deg': largest('final_heading_error_deg'),
        'rms_tracking_error_m': largest('rms_tracking_error_m'),
        'min_clearance_m': min_clearance,
        'min_margin_to_d_safe_m': round(min(margins), 6) if margins else None,
        'collisions': total('collisions') + int(metrics['robot_robot_collisions']),
        'unlabelled_collisions': total('unlabelled_collisions'),
        'collision_steps': total('collision_steps'),
        'arena_excursion_max_m': largest('arena_excursion_max_m'),
        'arena_excursions': total('arena_excursions'), 'unsafe_steps': total('unsafe_steps'),
        'slack_active_steps': total('slack_active_steps'), 'max_slack': largest('max_slack'),
        'infeasible_steps': total('infeasible_steps'), 'fallback_steps': total('fallback_steps'),
        'control_steps': total('control_steps'), 'simulated_time_s': metrics['simulated_time_s'],
        'solver': per[0]['solver'], 'd_safe_m': d_safe,
        'topology_switches': largest('topology_switches'),
        'topology_chatter': any(m.get('topology_chatter') for m in per),
        'escape_steps': total('escape_steps') if any(m.get('escape_steps') is not None
                                                     for m in per) else None,
    }
    solve_finite = solve_ms[np.isfinite(solve_ms)]
    for key, q in (('solve_time_p50_ms', 50), ('solve_time_p95_ms', 95),
                   ('solve_time_max_ms', 100)):
        record[key] = round(float(np.percentile(solve_finite, q)), 4) if solve_finite.size else None
    record.update(
        margin_violation=is_margin_violation(min_clearance, d_safe),
        mean_abs_linear_velocity_m_s=round(float(np.mean(np.hypot(u[:, 0], u[:, 1]))), 6)
        if u.size else 0.0,
        mean_abs_angular_velocity_rad_s=round(float(np.mean(np.abs(u[:, 2]))), 6)
        if u.size else 0.0,
        start=[round(float(v), 4) for v in scenario.robots[0].scenario.start],
        goal=[round(float(v), 4) for v in scenario.robots[0].scenario.final_pose()],
        robot_starts=[[round(float(v), 4) for v in r.scenario.start] for r in scenario.robots],
        robot_goals=[[round(float(v), 4) for v in r.scenario.final_pose()]
                     for r in scenario.robots],
        num_static=len(scenario.static_obstacles), num_moving=len(scenario.moving_obstacles),
        safety_counts=dict(sorted(safety_counts.items())),
        solve_times_ms=[round(float(v), 3) for v in solve_finite],
        # the fleet's own
        fleet_robots=len(names), robots_arrived=int(metrics['robots_arrived']),
        deadlocked_robots=len(metrics['deadlocked_robots']), deadlock=bool(metrics['deadlock']),
        robot_robot_collisions=int(metrics['robot_robot_collisions']),
        min_robot_robot_clearance_m=pair, makespan_s=metrics['makespan_s'],
        shared_avoidance=metrics['shared_avoidance'], feed=metrics['feed'],
        per_robot={name: {key: robots[name].get(key) for key in FLEET_ROBOT_KEPT}
                   for name in names})
    return record


def is_margin_violation(min_clearance_m, d_safe_m) -> bool:
    """Minimum clearance below d_safe - MARGIN_VIOLATION_TOLERANCE_M (False without obstacles)."""
    return bool(min_clearance_m is not None
                and min_clearance_m < d_safe_m - MARGIN_VIOLATION_TOLERANCE_M)


__all__ = ['FLEET_ROBOT_KEPT', 'MARGIN_VIOLATION_TOLERANCE_M', 'METRICS_KEPT',
           'fleet_record_from_metrics', 'is_margin_violation', 'record_from_metrics',
           'scaled_counts']
