"""Campaign report: rates with Wilson confidence intervals, the paper's table columns, worst cases.

``summarise`` turns the per-case records of ``campaign.run_case`` into ``summary.json`` (per
controller, overall and per family; every field in the package README, section "Campaigns");
``write_campaign_report`` also writes ``report.md`` and three figures (matplotlib, Agg):
``clearance_hist.png``, ``time_to_goal_hist.png`` and ``failures_scatter.png``.
"""
import json
import math
import os
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

WILSON_Z_95 = 1.959963984540054  # two-sided 95 % normal quantile
WORST_CASES = 10


def wilson_interval(successes: int, trials: int, z: float = WILSON_Z_95) -> Tuple[float, float]:
    """Wilson score interval of a binomial proportion; (0, 1) with no trials.

    Unlike the normal approximation it stays inside [0, 1] and is not empty at 0 of n, which is
    the case that matters for a collision rate.
    """
    if trials <= 0:
        return 0.0, 1.0
    if not 0 <= successes <= trials:
        raise ValueError('successes: expected 0..%d, got %r' % (trials, successes))
    p = successes / trials
    z2 = z * z
    denominator = 1.0 + z2 / trials
    centre = (p + z2 / (2.0 * trials)) / denominator
    half = z / denominator * math.sqrt(p * (1.0 - p) / trials + z2 / (4.0 * trials * trials))
    return max(0.0, centre - half), min(1.0, centre + half)


def _rate(count, runs):
    low, high = wilson_interval(count, runs)
    return {'count': int(count), 'value': round(count / runs, 6) if runs else None,
            'low': round(low, 6), 'high': round(high, 6)}


def _percentiles(values, *qs):
    values = np.asarray([v for v in values if v is not None and math.isfinite(v)], dtype=float)
    return [round(float(np.percentile(values, q)), 4) if values.size else None for q in qs]


def _mean(values):
    values = [v for v in values if v is not None and math.isfinite(v)]
    return round(float(np.mean(values)), 6) if values else None


def is_failure(record) -> bool:
    """A case worth looking at: a collision, a margin violation or the goal not reached."""
    return bool(record.get('collisions') or record.get('margin_violation')
                or not record.get('reached'))


def severity_key(record):
    """Sort key, worst first: collisions, then the smallest clearance, then not reached."""
    clearance = record.get('min_clearance_m')
    return (-(record.get('collisions') or 0), math.inf if clearance is None else clearance,
            bool(record.get('reached')), record.get('final_position_error_m') or 0.0)


def summarise_group(records: Sequence[dict]) -> dict:
    """The campaign figures of one group of finished (error-free) case records."""
    runs = len(records)
    reached = [r for r in records if r['reached']]
    solve = [t for r in records for t in r.get('solve_times_ms', [])]
    safety = {}
    for record in records:
        for name, count in record.get('safety_counts', {}).items():
            safety[name] = safety.get(name, 0) + count
    ttg_median, ttg_p95 = _percentiles([r['time_to_goal_s'] for r in reached], 50, 95)
    err_median, err_p95, err_max = _percentiles(
        [r['final_position_error_m'] for r in records], 50, 95, 100)
    solve_p50, solve_p95, solve_max = _percentiles(solve, 50, 95, 100)
    clearance = [r['min_clearance_m'] for r in records if r['min_clearance_m'] is not None]
    return {
        'runs': runs,
        'collision_runs': sum(1 for r in records if r['collisions']),
        'collision_rate': _rate(sum(1 for r in records if r['collisions']), runs),
        'margin_violation_rate': _rate(sum(1 for r in records if r['margin_violation']), runs),
        'reached_rate': _rate(len(reached), runs),
        'time_to_goal_median_s': ttg_median,
        'time_to_goal_p95_s': ttg_p95,
        'final_position_error_median_m': err_median,
        'final_position_error_p95_m': err_p95,
        'final_position_error_max_m': err_max,
        'min_clearance_min_m': round(min(clearance), 6) if clearance else None,
        'min_clearance_median_m': _percentiles(clearance, 50)[0],
        'solve_time_p50_ms': solve_p50,
        'solve_time_p95_ms': solve_p95,
        'solve_time_max_ms': solve_max,
        'slack_runs': sum(1 for r in records if r['slack_active_steps']),
        'slack_steps': sum(r['slack_active_steps'] for r in records),
        'fallback_runs': sum(1 for r in records if r['fallback_steps']),
        'fallback_steps': sum(r['fallback_steps'] for r in records),
        'infeasible_steps': sum(r['infeasible_steps'] for r in records),
        'safety_steps': dict(sorted(safety.items())),
        'table_i_ii': {
            'positional_error_at_goal_mean_m': _mean([r['final_position_error_m']
                                                      for r in records]),
            'mean_abs_linear_velocity_m_s': _mean([r['mean_abs_linear_velocity_m_s']
                                                   for r in records]),
            'mean_abs_angular_velocity_rad_s': _mean([r['mean_abs_angular_velocity_rad_s']
                                                      for r in records]),
            'time_to_goal_mean_s': _mean([r['time_to_goal_s'] for r in reached]),
        },
    }


def replay_command(out_dir, record) -> str:
    """The command that re-runs one case with its figures."""
    out_dir = os.path.abspath(out_dir)  # the command works from any directory
    scenario = os.path.join(out_dir, 'scenarios', record['scenario_name'] + '.yaml')
    return 'rosrun mecanum_nav simulate %s --controller %s --out %s' % (
        scenario, record['controller'], os.path.join(out_dir, 'replay', record['case_id']))


def summarise(records: Sequence[dict], out_dir: str, spec: Optional[dict] = None,
              expected_cases: Optional[int] = None, interrupted: bool = False) -> dict:
    """summary.json content: per controller, ``overall`` and per ``families``; the worst ten."""
    ok = [r for r in records if not r.get('error')]
    controllers = sorted({r['controller'] for r in records})
    summary = {
        'campaign': (spec or {}).get('name', ''), 'seed': (spec or {}).get('seed'),
        'expected_cases': expected_cases, 'finished_cases': len(records),
        'error_cases': [{'case_id': r['case_id'], 'error': r['error']}
                        for r in records if r.get('error')],
        'interrupted': interrupted,
        'margin_violation_definition': 'min clearance < d_safe - 0.005 m',
        'overall': {}, 'families': {}, 'worst_cases': {},
    }
    for controller in controllers:
        mine = [r for r in ok if r['controller'] == controller]
        summary['overall'][controller] = summarise_group(mine)
        summary['families'][controller] = {
            family: summarise_group([r for r in mine if r['family'] == family])
            for family in sorted({r['family'] for r in mine})}
        worst = sorted(mine, key=severity_key)[:WORST_CASES]
        summary['worst_cases'][controller] = [{
            'case_id': r['case_id'], 'family': r['family'], 'collisions': r['collisions'],
            'min_clearance_m': r['min_clearance_m'], 'reached': r['reached'],
            'final_position_error_m': r['final_position_error_m'],
            'replay': replay_command(out_dir, r)} for r in worst]
    return summary


# --------------------------------------------------------------------------------------- Markdown

def _pct(rate):
    if rate['value'] is None:
        return 'n/a'
    return '%.1f %% [%.1f, %.1f]' % (100 * rate['value'], 100 * rate['low'], 100 * rate['high'])


def _num(value, fmt='%.3f'):
    return 'n/a' if value is None else fmt % value


def _group_rows(label, group):
    t = group['table_i_ii']
    safety = ('| %s | %d | %s | %s | %s | %s / %s | %s / %s / %s | %d / %d | %d / %d |'
              % (label, group['runs'], _pct(group['collision_rate']),
                 _pct(group['margin_violation_rate']), _pct(group['reached_rate']),
                 _num(group['time_to_goal_median_s'], '%.1f'),
                 _num(group['time_to_goal_p95_s'], '%.1f'),
                 _num(group['solve_time_p50_ms'], '%.2f'), _num(group['solve_time_p95_ms'], '%.2f'),
                 _num(group['solve_time_max_ms'], '%.1f'), group['slack_runs'],
                 group['slack_steps'], group['fallback_runs'], group['fallback_steps']))
    paper = ('| %s | %s | %s | %s | %s | %s |'
             % (label, _num(t['positional_error_at_goal_mean_m'], '%.4f'),
                _num(group['final_position_error_median_m'], '%.4f'),
                _num(t['mean_abs_linear_velocity_m_s'], '%.4f'),
                _num(t['mean_abs_angular_velocity_rad_s'], '%.4f'),
                _num(t['time_to_goal_mean_s'], '%.2f')))
    return safety, paper


SAFETY_HEADER = ('| Group | Runs | Collision rate [95 % CI] | Margin violation rate [95 % CI] | '
                 'Reached [95 % CI] | Time to goal median / p95 [s] | '
                 'Solve p50 / p95 / max [ms] | Slack runs / steps | Fallback runs / steps |\n'
                 '|---|---|---|---|---|---|---|---|---|')
PAPER_HEADER = ('| Group | Positional error at goal, mean [m] | median [m] | '
                'Mean abs linear velocity [m/s] | Mean abs angular velocity [rad/s] | '
                'Time to goal, mean [s] |\n|---|---|---|---|---|---|')


def report_markdown(summary: dict) -> str:
    lines = ['# Campaign %s' % summary['campaign'], '',
             'Seed %s; %d of %s cases finished%s; %d errors. Rates with Wilson 95 %% confidence '
             'intervals. Collision: physical clearance < 0 at some step. Margin violation: %s. '
             'Time to goal over the runs that reached it.'
             % (summary['seed'], summary['finished_cases'], summary['expected_cases'],
                ' (interrupted: re-run the same command to finish)' if summary['interrupted']
                else '', len(summary['error_cases']), summary['margin_violation_definition']), '']
    for controller, overall in summary['overall'].items():
        families = summary['families'][controller]
        rows = [_group_rows('**all**', overall)] + [_group_rows(name, group)
                                                    for name, group in families.items()]
        lines += ['## %s' % controller, '', '### Safety and liveness', '', SAFETY_HEADER]
        lines += [safety for safety, _ in rows]
        lines += ['', '### Paper Table I/II columns (mean over runs)', '', PAPER_HEADER]
        lines += [paper for _, paper in rows]
        lines += ['', '### Worst %d cases' % WORST_CASES, '',
                  '| Case | Family | Collisions | Min clearance [m] | Reached | Replay |',
                  '|---|---|---|---|---|---|']
        for w in summary['worst_cases'][controller]:
            lines.append('| %s | %s | %d | %s | %s | `%s` |' % (
                w['case_id'], w['family'], w['collisions'], _num(w['min_clearance_m'], '%.4f'),
                'yes' if w['reached'] else 'no', w['replay']))
        lines.append('')
    if len(summary['overall']) > 1:
        lines += ['## Controllers side by side (paper Table III at scale)', '', SAFETY_HEADER]
        lines += [_group_rows(name, group)[0] for name, group in summary['overall'].items()]
        lines.append('')
    if summary['error_cases']:
        lines += ['## Errors', ''] + ['- %s: %s' % (e['case_id'], e['error'])
                                      for e in summary['error_cases']] + ['']
    lines += ['Figures: `clearance_hist.png`, `time_to_goal_hist.png`, `failures_scatter.png`.', '']
    return '\n'.join(lines)


# ---------------------------------------------------------------------------------------- figures

def _pyplot():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def write_figures(records: Sequence[dict], out_dir: str, arena=None):
    plt = _pyplot()
    ok = [r for r in records if not r.get('error')]
    controllers = sorted({r['controller'] for r in ok})
    d_safe = next((r['d_safe_m'] for r in ok), None)
    def shared_bins(values):
        # One set of bin edges for every controller, so their bars compare.
        return np.histogram_bin_edges(values, bins=40) if values else 40

    figure, axis = plt.subplots(figsize=(8, 4))
    bins = shared_bins([r['min_clearance_m'] for r in ok if r['min_clearance_m'] is not None])
    for controller in controllers:
        values = [r['min_clearance_m'] for r in ok
                  if r['controller'] == controller and r['min_clearance_m'] is not None]
        if values:
            axis.hist(values, bins=bins, alpha=0.5,
                      label='%s (%d runs)' % (controller, len(values)))
    axis.axvline(0.0, color='red', lw=1, label='contact (clearance 0)')
    if d_safe is not None:
        axis.axvline(d_safe, color='orange', ls='--', lw=1, label='d_safe')
    axis.set_xlabel('minimum clearance of a run [m]')
    axis.set_ylabel('runs')
    axis.set_title('Minimum clearance per run (runs with obstacles)')
    axis.grid(True, alpha=0.3)
    axis.legend(fontsize=8)
    figure.tight_layout()
    figure.savefig(os.path.join(out_dir, 'clearance_hist.png'), dpi=100)
    plt.close(figure)

    figure, axis = plt.subplots(figsize=(8, 4))
    bins = shared_bins([r['time_to_goal_s'] for r in ok if r['reached']])
    for controller in controllers:
        values = [r['time_to_goal_s'] for r in ok if r['controller'] == controller and r['reached']]
        if values:
            axis.hist(values, bins=bins, alpha=0.5,
                      label='%s (%d reached)' % (controller, len(values)))
    axis.set_xlabel('time to goal [s]')
    axis.set_ylabel('runs')
    axis.set_title('Time to goal (runs that reached it)')
    axis.grid(True, alpha=0.3)
    if controllers:
        axis.legend(fontsize=8)
    figure.tight_layout()
    figure.savefig(os.path.join(out_dir, 'time_to_goal_hist.png'), dpi=100)
    plt.close(figure)

    from matplotlib.patches import Rectangle
    figure, axis = plt.subplots(figsize=(7, 7))
    if arena is not None:
        axis.add_patch(Rectangle((arena[0], arena[2]), arena[1] - arena[0], arena[3] - arena[2],
                                 fill=False, ls=':', color='grey'))
    kinds = (('collision', 'tab:red', lambda r: r['collisions']),
             ('margin violation', 'tab:orange', lambda r: not r['collisions']
              and r['margin_violation']),
             ('not reached', 'tab:blue', lambda r: not r['collisions'] and not r['margin_violation']
              and not r['reached']))
    for label, colour, test in kinds:
        chosen = [r for r in ok if test(r)]
        for r in chosen:
            axis.plot([r['start'][0], r['goal'][0]], [r['start'][1], r['goal'][1]], '-',
                      color=colour, alpha=0.25, lw=0.8)
        if chosen:
            axis.plot([r['start'][0] for r in chosen], [r['start'][1] for r in chosen], 'o',
                      color=colour, ms=4, label='%s: start (%d)' % (label, len(chosen)))
            axis.plot([r['goal'][0] for r in chosen], [r['goal'][1] for r in chosen], '*',
                      color=colour, ms=7, label='%s: goal' % label)
    axis.set_aspect('equal')
    axis.set_xlabel('x [m]')
    axis.set_ylabel('y [m]')
    axis.set_title('Failures: start (o) and goal (*) of each failed run, all controllers')
    axis.grid(True, alpha=0.3)
    if any(is_failure(r) for r in ok):
        axis.legend(fontsize=7, loc='upper left', bbox_to_anchor=(1.0, 1.0))
    else:
        axis.text(0.5, 0.5, 'no failures', transform=axis.transAxes, ha='center')
    figure.tight_layout()
    figure.savefig(os.path.join(out_dir, 'failures_scatter.png'), dpi=100)
    plt.close(figure)


def write_campaign_report(records: List[dict], out_dir: str, spec: Optional[dict] = None,
                          expected_cases: Optional[int] = None, interrupted=False) -> Dict:
    """Write summary.json, report.md and the figures into ``out_dir``; returns the summary."""
    os.makedirs(out_dir, exist_ok=True)
    summary = summarise(records, out_dir, spec, expected_cases, interrupted)
    with open(os.path.join(out_dir, 'summary.json'), 'w') as stream:
        json.dump(summary, stream, indent=2)
        stream.write('\n')
    with open(os.path.join(out_dir, 'report.md'), 'w') as stream:
        stream.write(report_markdown(summary))
    write_figures(records, out_dir, arena=(spec or {}).get('arena'))
    return summary
