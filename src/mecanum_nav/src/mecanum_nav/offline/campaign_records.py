"""The campaign record of one run, shared by the offline and the graph loop (one definition, so
both loops' rates mean the same), and how family counts scale to a requested total."""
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


def is_margin_violation(min_clearance_m, d_safe_m) -> bool:
    """Minimum clearance below d_safe - MARGIN_VIOLATION_TOLERANCE_M (False without obstacles)."""
    return bool(min_clearance_m is not None
                and min_clearance_m < d_safe_m - MARGIN_VIOLATION_TOLERANCE_M)


__all__ = ['MARGIN_VIOLATION_TOLERANCE_M', 'METRICS_KEPT', 'is_margin_violation',
           'record_from_metrics', 'scaled_counts']
