"""Campaign report: rates with Wilson confidence intervals, the paper's table columns, worst cases.

``summarise`` turns the per-case records of ``campaign.run_case`` into ``summary.json`` (per
controller, overall and per family; every field in the package README, section "Campaigns"; with
fleet cases also ``fleet``: robot-robot collisions, deadlocks, makespan, robots arrived, per
shared-avoidance mode);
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


def variant(record, shared=True) -> str:
    """The group a record is summarised in: its controller, with ' (paper mode)' for the
    paper-mode twin of a case (``campaign --mode both``): the mode is a column of the report.
    With ``shared`` a fleet case without shared avoidance (the ablation) is a group of its own,
    ' (shared avoidance off)' (the fleet section has a row per shared-avoidance mode instead)."""
    mode = record.get('mode', 'shipped')
    name = record['controller'] if mode == 'shipped' else '%s (%s mode)' % (
        record['controller'], mode)
    if shared and is_fleet_record(record) and _shared_mode(record) == 'off':
        name += ' (shared avoidance off)'
    return name


def _shared_mode(record):
    """A fleet record's shared-avoidance mode (records from before it existed: 'off')."""
    return record.get('shared_avoidance') or 'off'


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
    """A case worth looking at: an error, a collision, a margin violation, an arena excursion or
    the goal not reached."""
    return bool(record.get('error') or record.get('collisions') or record.get('margin_violation')
                or record.get('arena_excursions') or not record.get('reached'))


def severity_key(record):
    """Sort key, worst first: collisions, then the smallest clearance, then not reached."""
    clearance = record.get('min_clearance_m')
    return (-(record.get('collisions') or 0), math.inf if clearance is None else clearance,
            bool(record.get('reached')), record.get('final_position_error_m') or 0.0)


def summarise_group(records: Sequence[dict]) -> dict:
    """The campaign figures of one group of finished case records. Every rate is over all of
    them (``runs``), errors included: an error is a failure, never left out (``error_rate``;
    it counts as not reached, and in ``failure_rate``, the headline: error, collision, margin
    violation, arena excursion or not reached); the other statistics are over the error-free
    ones."""
    everything = list(records)
    runs = len(everything)
    errors = sum(1 for r in everything if r.get('error'))
    records = [r for r in everything if not r.get('error')]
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
    excursions = [r for r in records if r.get('arena_excursions')]
    return {
        'runs': runs,
        'error_runs': errors,
        'error_rate': _rate(errors, runs),
        'failure_rate': _rate(sum(1 for r in everything if is_failure(r)), runs),
        'arena_excursion_rate': _rate(len(excursions), runs),
        'arena_excursion_max_m': max((r.get('arena_excursion_max_m') or 0.0 for r in records),
                                     default=None),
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
        'escape_runs': sum(1 for r in records if r.get('escape_steps')),
        'escape_steps': sum(r.get('escape_steps') or 0 for r in records),
        'infeasible_steps': sum(r['infeasible_steps'] for r in records),
        'unsafe_steps': sum(r.get('unsafe_steps') or 0 for r in records),
        'unlabelled_collisions': sum(r.get('unlabelled_collisions') or 0 for r in records),
        'topology_chatter_runs': sum(1 for r in records if r.get('topology_chatter')),
        'topology_switches_max': max([r['topology_switches'] for r in records
                                      if r.get('topology_switches') is not None], default=None),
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
    shared = ' --shared-avoidance off' if is_fleet_record(record) and \
        _shared_mode(record) == 'off' else ''
    return 'rosrun mecanum_nav simulate %s --controller %s%s --out %s' % (
        scenario, record['controller'], shared, os.path.join(out_dir, 'replay', record['case_id']))


def summarise(records: Sequence[dict], out_dir: str, spec: Optional[dict] = None,
              expected_cases: Optional[int] = None, interrupted: bool = False,
              graph: Optional[dict] = None) -> dict:
    """summary.json content: per controller, ``overall`` and per ``families``; the worst ten;
    with ``graph`` (records, options, timing of a graph phase) also ``graph_vs_offline``."""
    ok = [r for r in records if not r.get('error')]
    controllers = sorted({variant(r) for r in records})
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
        every = [r for r in records if variant(r) == controller]   # errors counted as failures
        mine = [r for r in ok if variant(r) == controller]
        summary['overall'][controller] = summarise_group(every)
        summary['families'][controller] = {
            family: summarise_group([r for r in every if r['family'] == family])
            for family in sorted({r['family'] for r in every})}
        worst = sorted(mine, key=severity_key)[:WORST_CASES]
        summary['worst_cases'][controller] = [{
            'case_id': r['case_id'], 'family': r['family'], 'collisions': r['collisions'],
            'min_clearance_m': r['min_clearance_m'], 'reached': r['reached'],
            'final_position_error_m': r['final_position_error_m'],
            'replay': replay_command(out_dir, r)} for r in worst]
    fleet = [r for r in records if is_fleet_record(r)]
    if fleet:
        summary['fleet'] = fleet_section(fleet)
    if graph is not None:
        summary['graph_vs_offline'] = graph_section(graph, records)
    return summary


# ------------------------------------------------------------------------------------- fleets

FLEET_DEFINITIONS = {
    'case': 'a fleet case (fleet_* families) is one run of every robot in one arena; in the '
            'tables above it counts once: reached = every robot arrived, time to goal = '
            'makespan, collision = any robot touching an obstacle or another robot, min '
            'clearance = the smallest to an obstacle or between two robots (a margin '
            'violation: below d_safe - 5 mm against either)',
    'robot_robot_collision': 'a case in which two robots touched (centre distance below '
                             'the sum of their radii at a control instant or a plant sub-step)',
    'deadlock': 'a case in which at least one robot deadlocked: it did not arrive (not within '
                'its goal tolerances at the end of the run) and its distance to its goal '
                'position shrank by less than %g m over the last %g s of the run',
    'robots_arrived': 'robots within their goal tolerances at the end of the run (settled), '
                      'over every robot of every case (the robots of an error case count as '
                      'not arrived)',
    'makespan': 'when the last robot of a case arrived and stayed, over the cases in which '
                'every robot arrived',
    'min_robot_robot_clearance': 'the smallest robot-robot clearance (centre distance minus '
                                 'both radii) of a case at any plant sub-step',
    'shared_avoidance': 'how a robot knows the others: shared = each predicts every other robot '
                        'by its published plan and takes its share of the barrier (reciprocal, '
                        'head-on pairs pass right), full responsibility when the plan is stale or '
                        'stands; '
                        'off = each predicts every other robot at constant velocity from what '
                        'it sees and avoids it alone (the ablation); a row per mode',
    'reached_tolerance': "with the marvelmind feed a robot's arrival is judged on its true pose "
                         "with the mission monitor's ground-truth tolerances (max of the "
                         "scenario's and 0.10 m / 0.25 rad), as simulate judges a single robot",
}
SHARED_AVOIDANCE_LABELS = {'off': 'off (constant-velocity prediction)',
                           'shared': 'shared (plans, reciprocal share)'}


def is_fleet_record(record) -> bool:
    """A fleet case's record (``campaign_records.fleet_record_from_metrics``, or an error
    record of a fleet case)."""
    return record.get('fleet_robots') is not None


def summarise_fleet_group(records: Sequence[dict]) -> dict:
    """The fleet figures of one group of fleet case records (FLEET_DEFINITIONS): rates over
    every case of the group, errors included (an error is no collision and no deadlock, but
    its robots did not arrive), robots arrived over every robot."""
    everything = list(records)
    cases = len(everything)
    ok = [r for r in everything if not r.get('error')]
    robots = sum(int(r.get('fleet_robots') or 0) for r in everything)
    makespans = [r['makespan_s'] for r in ok if r.get('makespan_s') is not None]
    clearance = [r['min_robot_robot_clearance_m'] for r in ok
                 if r.get('min_robot_robot_clearance_m') is not None]
    return {
        'cases': cases,
        'error_cases': cases - len(ok),
        'robots': robots,
        'robot_robot_collision_rate': _rate(sum(1 for r in ok if r['robot_robot_collisions']),
                                            cases),
        'robot_robot_collisions': sum(r['robot_robot_collisions'] for r in ok),
        'deadlock_rate': _rate(sum(1 for r in ok if r['deadlock']), cases),
        'deadlocked_robots': sum(r['deadlocked_robots'] for r in ok),
        'robots_arrived_rate': _rate(sum(r['robots_arrived'] for r in ok), robots),
        'all_arrived_rate': _rate(sum(1 for r in ok if r['reached']), cases),
        'makespan_cases': len(makespans),
        'makespan_mean_s': _mean(makespans),
        'makespan_max_s': max(makespans) if makespans else None,
        'min_robot_robot_clearance_min_m': round(min(clearance), 6) if clearance else None,
        'min_robot_robot_clearance_median_m': _percentiles(clearance, 50)[0],
    }


def fleet_section(records: Sequence[dict]) -> dict:
    """summary.json's ``fleet``: the definitions, and per variant (controller, mode) and
    shared-avoidance mode the fleet figures ``overall`` and per family."""
    from mecanum_nav.offline.fleet import DEADLOCK_PROGRESS_M, DEADLOCK_WINDOW_S
    definitions = dict(FLEET_DEFINITIONS)
    definitions['deadlock'] = definitions['deadlock'] % (DEADLOCK_PROGRESS_M, DEADLOCK_WINDOW_S)
    section = {'definitions': definitions, 'deadlock_window_s': DEADLOCK_WINDOW_S,
               'deadlock_progress_m': DEADLOCK_PROGRESS_M, 'variants': {}}
    for name in sorted({variant(r, shared=False) for r in records}):
        mine = [r for r in records if variant(r, shared=False) == name]
        # shared first, then the ablation, side by side
        modes = sorted({_shared_mode(r) for r in mine}, key=lambda m: (m != 'shared', m))
        section['variants'][name] = {
            mode: {'overall': summarise_fleet_group(
                [r for r in mine if _shared_mode(r) == mode]),
                   'families': {family: summarise_fleet_group(
                       [r for r in mine if r['family'] == family and _shared_mode(r) == mode])
                       for family in sorted({r['family'] for r in mine
                                             if _shared_mode(r) == mode})}}
            for mode in modes}
    return section


FLEET_HEADER = ('| Group | Shared avoidance | Cases | Robots | Errors | '
                'Robot-robot collision rate [95 % CI] | Deadlock rate [95 % CI] | '
                'Robots arrived [95 % CI] | All robots arrived [95 % CI] | '
                'Makespan mean / max [s] | Min robot-robot clearance min / median [m] |\n'
                '|---|---|---|---|---|---|---|---|---|---|---|')


def _fleet_row(label, mode, group):
    return '| %s | %s | %d | %d | %d | %s | %s | %s | %s | %s / %s | %s / %s |' % (
        label, SHARED_AVOIDANCE_LABELS.get(mode, mode), group['cases'], group['robots'],
        group['error_cases'], _pct(group['robot_robot_collision_rate']),
        _pct(group['deadlock_rate']), _pct(group['robots_arrived_rate']),
        _pct(group['all_arrived_rate']), _num(group['makespan_mean_s'], '%.1f'),
        _num(group['makespan_max_s'], '%.1f'),
        _num(group['min_robot_robot_clearance_min_m'], '%.3f'),
        _num(group['min_robot_robot_clearance_median_m'], '%.3f'))


def fleet_markdown(section: dict) -> List[str]:
    """The report's "Fleets" section: a row per family and shared-avoidance mode."""
    d = section['definitions']
    lines = ['## Fleets: robots among robots', '']
    for label, key in (('Fleet case', 'case'), ('Robot-robot collision', 'robot_robot_collision'),
                       ('Deadlock', 'deadlock'), ('Robots arrived', 'robots_arrived'),
                       ('Makespan', 'makespan'),
                       ('Min robot-robot clearance', 'min_robot_robot_clearance'),
                       ('Shared avoidance', 'shared_avoidance'),
                       ('Arrival', 'reached_tolerance')):
        lines.append('- %s: %s.' % (label, d[key]))
    lines.append('')
    for name, modes in section['variants'].items():
        lines += ['### %s' % name, '', FLEET_HEADER]
        for mode, groups in modes.items():
            lines.append(_fleet_row('**all fleets**', mode, groups['overall']))
        families = sorted({family for groups in modes.values() for family in groups['families']})
        for family in families:   # the modes of a family side by side
            lines += [_fleet_row(family, mode, groups['families'][family])
                      for mode, groups in modes.items() if family in groups['families']]
        lines.append('')
    return lines


# ---------------------------------------------------------------------------- graph vs offline

OUTCOMES = ('reached', 'collision', 'margin_violation')
SLOW_CLOCK_FRACTION = 0.95   # a graph run whose clock ran below this share of its speed was slow
DIFFERING_CASES_LISTED = 30


def reached_within(record, tolerance_m, tolerance_rad) -> bool:
    """The run ended with its last pose within these goal tolerances (final position and heading
    error of the record)."""
    position, heading = record.get('final_position_error_m'), record.get('final_heading_error_deg')
    return bool(position is not None and heading is not None and position <= tolerance_m
                and math.radians(heading) <= tolerance_rad)


def loop_outcomes(graph, offline) -> Tuple[dict, dict]:
    """(graph, offline) outcomes of one case, judged alike: ``reached`` with the graph run's goal
    tolerances (the mission_monitor's; the offline loop stops at the scenario's tighter ones, so
    an offline run that reached its goal also counts here), ``collision`` (any contact),
    ``margin_violation`` (minimum clearance below d_safe - 5 mm)."""
    def outcome(record, reached):
        return {'reached': bool(reached), 'collision': bool(record['collisions']),
                'margin_violation': bool(record['margin_violation'])}
    tolerance_m, tolerance_rad = graph['goal_tolerance_m'], graph['goal_tolerance_rad']
    return (outcome(graph, graph['reached']),
            outcome(offline, offline['reached']
                    or reached_within(offline, tolerance_m, tolerance_rad)))


def starvation(record) -> Optional[str]:
    """Why a graph run looks starved (None: it does not): stale inputs during the mission, or a
    simulated clock below SLOW_CLOCK_FRACTION of the requested speed."""
    reasons = []
    if record.get('stale_input_messages'):
        reasons.append('%d stale inputs' % record['stale_input_messages'])
    factor, speed = record.get('real_time_factor'), record.get('speed')
    if factor is not None and speed and factor < SLOW_CLOCK_FRACTION * speed:
        reasons.append('clock at %.2fx' % factor)
    return ', '.join(reasons) or None


def _describe(outcome) -> str:
    words = ['reached' if outcome['reached'] else 'not reached']
    if outcome['collision']:
        words.append('collision')
    if outcome['margin_violation']:
        words.append('margin violation')
    return ', '.join(words)


def compare_group(pairs, graph_errors=0) -> dict:
    """Reach, collision and margin-violation rates of both loops over the same cases (``pairs`` of
    error-free (graph, offline) records), each with its Wilson 95 % interval, how many cases
    differ in each, and in any (``outcome_differs``)."""
    judged = [loop_outcomes(graph, offline) for graph, offline in pairs]
    cases = len(pairs)
    group = {'cases': cases, 'graph_errors': int(graph_errors)}
    for name in OUTCOMES:
        group[name] = {
            'offline': _rate(sum(1 for _, o in judged if o[name]), cases),
            'graph': _rate(sum(1 for g, _ in judged if g[name]), cases),
            'differs': sum(1 for g, o in judged if g[name] != o[name])}
    group['outcome_differs'] = sum(1 for g, o in judged if g != o)
    # Each loop's own time to goal (the offline one at the scenario's tighter tolerance).
    group['time_to_goal_median_s'] = {
        loop: _percentiles([pair[i]['time_to_goal_s'] for pair in pairs if pair[i]['reached']],
                           50)[0]
        for i, loop in enumerate(('graph', 'offline'))}
    return group


def compare_loops(graph_records: Sequence[dict], offline_records: Sequence[dict]) -> dict:
    """Graph vs offline per controller: ``overall`` and per family (``compare_group``), the error
    cases of either loop, and the cases whose outcome differs (with both outcomes). A graph case
    without an error-free offline twin is listed under ``unpaired``."""
    offline = {r['case_id']: r for r in offline_records}
    result = {}
    for controller in sorted({variant(r) for r in graph_records}):
        mine = [r for r in graph_records if variant(r) == controller]
        pairs, errors, unpaired = [], [], []
        for graph in mine:
            twin = offline.get(graph['case_id'])
            if graph.get('error'):
                errors.append(graph)
            elif twin is None or twin.get('error'):
                unpaired.append(graph['case_id'])
            else:
                pairs.append((graph, twin))
        families = sorted({r['family'] for r in mine})
        differing = []
        for graph, twin in pairs:
            g, o = loop_outcomes(graph, twin)
            if g != o:
                differing.append({
                    'case_id': graph['case_id'], 'family': graph['family'],
                    'offline': _describe(o), 'graph': _describe(g),
                    'min_clearance_m': {'offline': twin['min_clearance_m'],
                                        'graph': graph['min_clearance_m']},
                    'time_to_goal_s': {'offline': twin['time_to_goal_s'],
                                       'graph': graph['time_to_goal_s']},
                    'final_position_error_m': {'offline': twin['final_position_error_m'],
                                               'graph': graph['final_position_error_m']},
                    'starved': starvation(graph), 'run_dir': graph.get('run_dir')})
        result[controller] = {
            'overall': compare_group(pairs, len(errors)),
            'families': {family: compare_group([p for p in pairs if p[0]['family'] == family],
                                               sum(1 for e in errors if e['family'] == family))
                         for family in families},
            'error_cases': [{'case_id': e['case_id'], 'error': e['error']} for e in errors],
            'unpaired': unpaired,
            'differing_cases': differing}
    return result


def graph_timing(graph_records: Sequence[dict], ran: int, wall_time_s: float) -> dict:
    """Time per graph case: the phase's wall time over the cases run now (what a case costs with
    the workers running side by side), and the median / max of one case's own wall time."""
    walls = [r['wall_time_s'] for r in graph_records if r.get('wall_time_s') is not None]
    missions = [r['simulated_time_s'] for r in graph_records
                if not r.get('error') and r.get('simulated_time_s') is not None]
    median, largest = _percentiles(walls, 50, 100)
    ok = [r for r in graph_records if not r.get('error')]
    return {'cases_run': int(ran), 'wall_time_s': round(float(wall_time_s), 2),
            'per_case_s': round(wall_time_s / ran, 2) if ran else None,
            'case_wall_median_s': median, 'case_wall_max_s': largest,
            'mission_simulated_median_s': _percentiles(missions, 50)[0],
            # Signs of a starved graph (too many workers or too fast a clock for the machine).
            'stale_input_cases': sum(1 for r in ok if r.get('stale_input_messages')),
            'slow_clock_cases': sum(1 for r in ok if 'clock at' in (starvation(r) or ''))}


def graph_section(graph: dict, offline_records: Sequence[dict]) -> dict:
    """summary.json's ``graph_vs_offline``: options, timing, the comparison."""
    records = graph['records']
    return {'options': graph['options'], 'executor': graph['executor'],
            'sample_cases': graph['sample_cases'], 'finished_cases': len(records),
            'error_cases': sum(1 for r in records if r.get('error')),
            'timing': graph_timing(records, graph['ran'], graph['wall_time_s']),
            'controllers': compare_loops(records, offline_records)}


# --------------------------------------------------------------------------------------- Markdown

def _pct(rate):
    if rate['value'] is None:
        return 'n/a'
    return '%.1f %% [%.1f, %.1f]' % (100 * rate['value'], 100 * rate['low'], 100 * rate['high'])


def _num(value, fmt='%.3f'):
    return 'n/a' if value is None else fmt % value


def _group_rows(label, group):
    t = group['table_i_ii']
    safety = ('| %s | %d | %s | %s | %s | %s | %s | %s (max %s m) | %s / %s | %s / %s / %s | '
              '%d / %d | %d / %d | %d / %d | %s / %s |'
              % (label, group['runs'], _pct(group['failure_rate']), _pct(group['error_rate']),
                 _pct(group['collision_rate']),
                 _pct(group['margin_violation_rate']), _pct(group['reached_rate']),
                 _pct(group['arena_excursion_rate']),
                 _num(group['arena_excursion_max_m'], '%.3f'),
                 _num(group['time_to_goal_median_s'], '%.1f'),
                 _num(group['time_to_goal_p95_s'], '%.1f'),
                 _num(group['solve_time_p50_ms'], '%.2f'), _num(group['solve_time_p95_ms'], '%.2f'),
                 _num(group['solve_time_max_ms'], '%.1f'), group['slack_runs'],
                 group['slack_steps'], group['fallback_runs'], group['fallback_steps'],
                 group.get('unsafe_steps', 0), group.get('unlabelled_collisions', 0),
                 group.get('topology_chatter_runs', 0), _num(group.get('topology_switches_max'),
                                                             '%d')))
    paper = ('| %s | %s | %s | %s | %s | %s |'
             % (label, _num(t['positional_error_at_goal_mean_m'], '%.4f'),
                _num(group['final_position_error_median_m'], '%.4f'),
                _num(t['mean_abs_linear_velocity_m_s'], '%.4f'),
                _num(t['mean_abs_angular_velocity_rad_s'], '%.4f'),
                _num(t['time_to_goal_mean_s'], '%.2f')))
    return safety, paper


SAFETY_HEADER = ('| Group | Runs | Failures [95 % CI] | Errors [95 % CI] | '
                 'Collision rate [95 % CI] | Margin violation rate [95 % CI] | '
                 'Reached [95 % CI] | Arena excursions [95 % CI] | '
                 'Time to goal median / p95 [s] | '
                 'Solve p50 / p95 / max [ms] | Slack runs / steps | Fallback runs / steps | '
                 'Unsafe steps / collisions not labelled unsafe | '
                 'Runs switching sides > 2 times / most switches |\n'
                 '|---|---|---|---|---|---|---|---|---|---|---|---|---|---|')
PAPER_HEADER = ('| Group | Positional error at goal, mean [m] | median [m] | '
                'Mean abs linear velocity [m/s] | Mean abs angular velocity [rad/s] | '
                'Time to goal, mean [s] |\n|---|---|---|---|---|---|')


GRAPH_HEADER = ('| Group | Cases | Graph errors | Reached offline [95 % CI] | '
                'Reached graph [95 % CI] | Collision offline [95 % CI] | '
                'Collision graph [95 % CI] | Margin violation offline [95 % CI] | '
                'Margin violation graph [95 % CI] | Time to goal median offline / graph [s] | '
                'Outcome differs |\n|---|---|---|---|---|---|---|---|---|---|---|')


def _graph_row(label, group):
    ttg = group['time_to_goal_median_s']
    return '| %s | %d | %d | %s | %s | %s | %s | %s | %s | %s / %s | %d |' % (
        label, group['cases'], group['graph_errors'],
        _pct(group['reached']['offline']), _pct(group['reached']['graph']),
        _pct(group['collision']['offline']), _pct(group['collision']['graph']),
        _pct(group['margin_violation']['offline']), _pct(group['margin_violation']['graph']),
        _num(ttg['offline'], '%.1f'), _num(ttg['graph'], '%.1f'), group['outcome_differs'])


def graph_markdown(section: dict) -> List[str]:
    """The report's "Graph vs offline" section."""
    options, timing = section['options'], section['timing']
    lines = ['## Graph vs offline', '',
             '%d of %d sampled cases ran through the whole ROS node graph (`sim.launch`, one ROS '
             'master per case, simulated clock at %gx, Marvelmind-like noise %s) on %s; %d '
             'errors (timeouts, failed launches: counted, excluded from the rates). The same '
             'scenario files ran through the offline loop. Both loops are judged alike: reached '
             '= last ground-truth pose within the mission_monitor\'s goal tolerance (max of the '
             'scenario\'s and 0.10 m / 0.25 rad); collision = any contact; margin violation = '
             'minimum clearance below d_safe - 5 mm. Outcome differs: the two loops disagree on '
             'at least one of the three.'
             % (section['finished_cases'], section['sample_cases'], options['speed'],
                'on' if options['noise'] else 'off', section['executor'],
                section['error_cases']), '',
             'Time per case: %s s of wall time per case over the %d cases run now (%.0f s in '
             'all, workers side by side); one case alone takes %s s (median, max %s s) for a '
             'median mission of %s s simulated.'
             % (_num(timing['per_case_s'], '%.1f'), timing['cases_run'], timing['wall_time_s'],
                _num(timing['case_wall_median_s'], '%.1f'),
                _num(timing['case_wall_max_s'], '%.1f'),
                _num(timing['mission_simulated_median_s'], '%.1f')), '',
             'Starved graph runs: %d cases logged a stale input (`Haven\'t received ...`: the '
             'controller or base stopped the robot) during the mission, %d ran their clock below '
             '%.0f %% of the requested speed. Many of either mean the machine could not keep up: '
             'a lower `--graph-speed` or fewer `--workers` make the graph loop more like the '
             'robot.' % (timing['stale_input_cases'], timing['slow_clock_cases'],
                         100 * SLOW_CLOCK_FRACTION), '']
    for controller, comparison in section['controllers'].items():
        lines += ['### %s' % controller, '', GRAPH_HEADER,
                  _graph_row('**all**', comparison['overall'])]
        lines += [_graph_row(name, group) for name, group in comparison['families'].items()]
        lines.append('')
        differing = comparison['differing_cases']
        if differing:
            lines += ['Cases whose outcome differs (%d%s):' % (
                len(differing), ', first %d listed' % DIFFERING_CASES_LISTED
                if len(differing) > DIFFERING_CASES_LISTED else ''), '',
                '| Case | Family | Offline | Graph | Min clearance offline / graph [m] | '
                'Final position error offline / graph [m] | Graph run starved | Graph run |',
                '|---|---|---|---|---|---|---|---|']
            for d in differing[:DIFFERING_CASES_LISTED]:
                lines.append('| %s | %s | %s | %s | %s / %s | %s / %s | %s | `%s` |' % (
                    d['case_id'], d['family'], d['offline'], d['graph'],
                    _num(d['min_clearance_m']['offline'], '%.3f'),
                    _num(d['min_clearance_m']['graph'], '%.3f'),
                    _num(d['final_position_error_m']['offline'], '%.3f'),
                    _num(d['final_position_error_m']['graph'], '%.3f'), d['starved'] or 'no',
                    d['run_dir']))
            lines.append('')
        if comparison['error_cases']:
            lines += ['Graph errors:', '']
            lines += ['- %s: %s' % (e['case_id'], e['error'].splitlines()[0])
                      for e in comparison['error_cases']] + ['']
        if comparison['unpaired']:
            lines += ['Graph cases without an offline result (not compared): %s'
                      % ', '.join(comparison['unpaired']), '']
    return lines


def modes_markdown(summary: dict) -> List[str]:
    """Per family, every variant of the campaign side by side (``--mode both``: the shipped mode
    and the paper's mode as columns): reached, collision and margin-violation rates and the
    median time to goal. Nothing when the campaign ran one variant."""
    variants = list(summary['overall'])
    if len(variants) < 2:
        return []
    families = sorted({f for v in variants for f in summary['families'][v]})
    head = '| Family | ' + ' | '.join('%s: reached / collisions / margin / time [s]' % v
                                       for v in variants) + ' |'
    lines = ['## Modes side by side, per family', '', head,
             '|---|' + '---|' * len(variants)]

    def cell(group):
        if group is None:
            return '-'
        return ' / '.join(['n/a' if rate['value'] is None else '%.1f %%' % (100 * rate['value'])
                           for rate in (group['reached_rate'], group['collision_rate'],
                                        group['margin_violation_rate'])]
                          + [_num(group['time_to_goal_median_s'], '%.1f')])
    for family in ['**all**'] + families:
        groups = [summary['overall'][v] if family == '**all**' else
                  summary['families'][v].get(family) for v in variants]
        lines.append('| %s | %s |' % (family, ' | '.join(cell(g) for g in groups)))
    return lines + ['']


def report_markdown(summary: dict) -> str:
    lines = ['# Campaign %s' % summary['campaign'], '',
             'Seed %s; %d of %s cases finished%s; %d errors. Rates with Wilson 95 %% confidence '
             'intervals, over every finished case, errors included (an error is a failure and '
             'not reached). Failures: error, collision, margin violation, arena excursion or not '
             'reached. Collision: physical clearance < 0 at some control instant or plant '
             'sub-step. Margin violation: %s. Arena excursion: the robot centre more than 1 mm '
             'outside the arena. Time to goal over the runs that reached it.'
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
    lines += modes_markdown(summary)
    if 'fleet' in summary:
        lines += fleet_markdown(summary['fleet'])
    if 'graph_vs_offline' in summary:
        lines += graph_markdown(summary['graph_vs_offline'])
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
    controllers = sorted({variant(r) for r in ok})
    d_safe = next((r['d_safe_m'] for r in ok), None)
    def shared_bins(values):
        # One set of bin edges for every controller, so their bars compare.
        return np.histogram_bin_edges(values, bins=40) if values else 40

    figure, axis = plt.subplots(figsize=(8, 4))
    bins = shared_bins([r['min_clearance_m'] for r in ok if r['min_clearance_m'] is not None])
    for controller in controllers:
        values = [r['min_clearance_m'] for r in ok
                  if variant(r) == controller and r['min_clearance_m'] is not None]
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
        values = [r['time_to_goal_s'] for r in ok if variant(r) == controller and r['reached']]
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
    def routes(record):
        # every robot's start and goal of a fleet case, the one robot's otherwise
        return list(zip(record.get('robot_starts') or [record['start']],
                        record.get('robot_goals') or [record['goal']]))

    for label, colour, test in kinds:
        chosen = [r for r in ok if test(r)]
        pairs = [pair for r in chosen for pair in routes(r)]
        for start, goal in pairs:
            axis.plot([start[0], goal[0]], [start[1], goal[1]], '-',
                      color=colour, alpha=0.25, lw=0.8)
        if chosen:
            axis.plot([p[0][0] for p in pairs], [p[0][1] for p in pairs], 'o',
                      color=colour, ms=4, label='%s: start (%d)' % (label, len(chosen)))
            axis.plot([p[1][0] for p in pairs], [p[1][1] for p in pairs], '*',
                      color=colour, ms=7, label='%s: goal' % label)
    axis.set_aspect('equal')
    axis.set_xlabel('x [m]')
    axis.set_ylabel('y [m]')
    axis.set_title('Failures: start (o) and goal (*) of each failed run, all controllers')
    axis.grid(True, alpha=0.3)
    if axis.get_legend_handles_labels()[0]:
        axis.legend(fontsize=7, loc='upper left', bbox_to_anchor=(1.0, 1.0))
    elif any(is_failure(r) for r in ok):   # arena excursions only (not drawn)
        axis.text(0.5, 0.5, 'no collision, margin violation or missed goal',
                  transform=axis.transAxes, ha='center')
    else:
        axis.text(0.5, 0.5, 'no failures', transform=axis.transAxes, ha='center')
    figure.tight_layout()
    figure.savefig(os.path.join(out_dir, 'failures_scatter.png'), dpi=100)
    plt.close(figure)


def write_campaign_report(records: List[dict], out_dir: str, spec: Optional[dict] = None,
                          expected_cases: Optional[int] = None, interrupted=False,
                          graph: Optional[dict] = None) -> Dict:
    """Write summary.json, report.md and the figures into ``out_dir``; returns the summary.
    ``graph``: the graph phase of ``campaign --graph`` (``summarise``)."""
    os.makedirs(out_dir, exist_ok=True)
    summary = summarise(records, out_dir, spec, expected_cases, interrupted, graph)
    with open(os.path.join(out_dir, 'summary.json'), 'w') as stream:
        json.dump(summary, stream, indent=2)
        stream.write('\n')
    with open(os.path.join(out_dir, 'report.md'), 'w') as stream:
        stream.write(report_markdown(summary))
    write_figures(records, out_dir, arena=(spec or {}).get('arena'))
    return summary
