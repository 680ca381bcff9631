"""Fleet campaigns (issue 20): the shipped fleet spec, fleet cases through the campaign runner
(FleetSimulator with the campaign's feed) end to end with one worker, the fleet's record and
report figures (robot-robot collisions, deadlocks, makespan, robots arrived, min robot-robot
clearance, a row per shared-avoidance mode), and fleet cases kept out of the graph sample."""
import json
import os
from collections import Counter

import pytest
import yaml

from mecanum_nav.offline.campaign import (build_cases, check_spec, graph_candidates, load_spec,
                                          run_campaign, run_case)
from mecanum_nav.offline.campaign_report import summarise, summarise_fleet_group
from mecanum_nav.offline.families import FAMILIES, FLEET_FAMILIES

FLEET_SPEC = {
    'name': 'fleet_short', 'seed': 3,
    'plant': {'integration': 'exact', 'localisation': 'marvelmind'},
    'defaults': {'duration_s': 14.0, 'dwell_s': 1.0},
    'families': {'fleet_swap': {'count': 1, 'robots': 2, 'circle_radius_m': 0.9},
                 'fleet_crossing': {'count': 1, 'robots_per_stream': 1, 'travel_m': 1.8},
                 'fleet_random': {'count': 1, 'robots': 2, 'moving_obstacles': 1,
                                  'travel_m': [1.0, 1.4]}},
}
FLEET_COLUMNS = ('Shared avoidance', 'Robot-robot collision rate', 'Deadlock rate',
                 'Robots arrived', 'Makespan mean / max', 'Min robot-robot clearance')


def test_the_shipped_fleet_spec_has_200_cases_of_the_three_fleet_families():
    cases = build_cases(load_spec('fleet'))
    assert len(cases) >= 200
    assert set(Counter(c.family for c in cases)) == set(FLEET_FAMILIES)
    assert all(c.is_fleet and 2 <= c.fleet_robots <= 6 for c in cases)
    assert load_spec('fleet')['plant']['localisation'] == 'marvelmind'
    # the default campaign (its tables are in the README) has no fleet family
    assert set(load_spec('default')['families']) == set(FAMILIES)


def test_fleet_cases_stay_out_of_the_graph_sample():
    mixed = check_spec(dict(FLEET_SPEC, families=dict(FLEET_SPEC['families'],
                                                      head_on={'count': 2})))
    cases = build_cases(mixed)
    assert [c.family for c in graph_candidates(cases)] == ['head_on', 'head_on']
    task = cases[0].task()
    assert task['fleet_robots'] == 2 and 'fleet_robots' not in cases[-1].task()


def test_a_fleet_spec_runs_end_to_end_with_one_worker_and_reports_the_fleet(tmp_path):
    out = str(tmp_path / 'fleet')
    spec = check_spec(FLEET_SPEC)
    outcome = run_campaign(spec, out, workers=1, progress=False)
    assert outcome['ran'] == 3 and not outcome['interrupted']
    records = {r['family']: r for r in outcome['results']}
    assert set(records) == set(FLEET_FAMILIES)
    for family, record in records.items():
        assert record['error'] is None, record['error']
        assert record['feed'] == 'marvelmind' and record['shared_avoidance'] == 'shared'
        assert record['fleet_robots'] == 2 and set(record['per_robot']) == {'robot0', 'robot1'}
        assert record['robot_robot_collisions'] == 0, family
        assert record['min_robot_robot_clearance_m'] > 0.0
        # the fleet as one run in the common tables
        assert record['reached'] == (record['robots_arrived'] == 2)
        assert record['time_to_goal_s'] == record['makespan_s']
        assert record['min_clearance_m'] <= record['min_robot_robot_clearance_m']
        assert len(record['robot_starts']) == 2 and record['solve_times_ms']
    summary = json.load(open(os.path.join(out, 'summary.json')))
    fleet = summary['fleet']['variants']['mpc-dcbf']
    assert list(fleet) == ['shared']   # the spec's default mode only
    overall = fleet['shared']['overall']
    assert overall['cases'] == 3 and overall['robots'] == 6
    assert set(fleet['shared']['families']) == set(FLEET_FAMILIES)
    assert overall['robots_arrived_rate']['count'] == sum(r['robots_arrived']
                                                          for r in records.values())
    report = open(os.path.join(out, 'report.md')).read()
    assert '## Fleets: robots among robots' in report
    for column in FLEET_COLUMNS:
        assert column in report, column
    assert '| fleet_swap | shared (plans, reciprocal share) | 1 | 2 |' in report
    assert 'Deadlock: a case in which at least one robot deadlocked' in report
    # the replay command of a fleet case runs it again with simulate
    worst = summary['worst_cases']['mpc-dcbf'][0]['replay']
    assert worst.startswith('rosrun mecanum_nav simulate ') and '--controller mpc-dcbf' in worst
    scenario = yaml.safe_load(open(os.path.join(out, 'scenarios', 'fleet_swap_0000.yaml')))
    assert [r['address'] for r in scenario['robots']] == [1, 2]


def test_both_shared_avoidance_modes_make_a_twin_per_fleet_case():
    spec = check_spec(dict(FLEET_SPEC, shared_avoidance='both',
                           families=dict(FLEET_SPEC['families'], head_on={'count': 1})))
    cases = build_cases(spec)
    fleet = [c for c in cases if c.is_fleet]
    assert len(fleet) == 6 and len(cases) == 7   # the single-robot case once
    ids = sorted(c.case_id for c in fleet if c.family == 'fleet_swap')
    assert ids == ['fleet_swap_0000', 'fleet_swap_0000__sa_off']
    shared, off = sorted((c for c in fleet if c.family == 'fleet_swap'), key=lambda c: c.case_id)
    assert shared.scenario_yaml == off.scenario_yaml and shared.sha != off.sha
    assert (shared.task()['shared_avoidance'], off.task()['shared_avoidance']) == ('shared', 'off')
    single = [c for c in cases if not c.is_fleet][0]
    assert single.shared_avoidance is None and 'shared_avoidance' not in single.task()
    with pytest.raises(ValueError, match="shared_avoidance: expected one of shared, off, both"):
        check_spec(dict(FLEET_SPEC, shared_avoidance='plans'))


def test_the_report_puts_both_modes_of_a_family_side_by_side(tmp_path):
    from mecanum_nav.offline.campaign_report import (fleet_markdown, fleet_section,
                                                     replay_command, variant)
    records = [_fleet_record(shared_avoidance='shared', scenario_name='fleet_swap_x'),
               _fleet_record(case_id='fleet_swap_x__sa_off', scenario_name='fleet_swap_x',
                             robot_robot_collisions=1),
               _fleet_record(family='fleet_random', shared_avoidance='shared')]
    section = fleet_section(records)
    modes = section['variants']['mpc-dcbf']
    assert list(modes) == ['shared', 'off']
    assert modes['off']['overall']['robot_robot_collision_rate']['count'] == 1
    assert modes['shared']['overall']['cases'] == 2
    rows = [line for line in fleet_markdown(section) if line.startswith('| fleet_')]
    assert [row.split(' | ')[:2] for row in rows] == [
        ['| fleet_random', 'shared (plans, reciprocal share)'],
        ['| fleet_swap', 'shared (plans, reciprocal share)'],
        ['| fleet_swap', 'off (constant-velocity prediction)']]
    # the common tables keep the ablation apart; its replay runs it without shared avoidance
    assert variant(records[1]) == 'mpc-dcbf (shared avoidance off)'
    assert variant(records[0]) == 'mpc-dcbf'
    assert ' --shared-avoidance off ' in replay_command(str(tmp_path), records[1])
    assert '--shared-avoidance' not in replay_command(str(tmp_path), records[0])


def _fleet_record(family='fleet_swap', **fields):
    record = {'case_id': family + '_x', 'family': family, 'controller': 'mpc-dcbf',
              'mode': 'shipped', 'error': None, 'fleet_robots': 3, 'robots_arrived': 3,
              'reached': True, 'robot_robot_collisions': 0, 'deadlock': False,
              'deadlocked_robots': 0, 'makespan_s': 10.0, 'min_robot_robot_clearance_m': 0.1,
              'shared_avoidance': 'off'}
    record.update(fields)
    return record


def test_fleet_figures_by_hand():
    records = [_fleet_record(),
               _fleet_record(robot_robot_collisions=2, min_robot_robot_clearance_m=-0.01,
                             makespan_s=20.0),
               _fleet_record(reached=False, robots_arrived=1, deadlock=True, deadlocked_robots=2,
                             makespan_s=None, min_robot_robot_clearance_m=0.3),
               {'case_id': 'e', 'family': 'fleet_swap', 'controller': 'mpc-dcbf',
                'mode': 'shipped', 'fleet_robots': 3, 'error': 'RuntimeError: boom'}]
    group = summarise_fleet_group(records)
    assert (group['cases'], group['error_cases'], group['robots']) == (4, 1, 12)
    assert group['robot_robot_collision_rate']['count'] == 1
    assert group['robot_robot_collision_rate']['value'] == pytest.approx(0.25)
    assert group['deadlock_rate']['value'] == pytest.approx(0.25)
    assert group['deadlocked_robots'] == 2
    # robots arrived: 3 + 3 + 1 of 12 (the error case's 3 did not)
    assert group['robots_arrived_rate']['value'] == pytest.approx(7 / 12)
    assert group['all_arrived_rate']['count'] == 2
    assert (group['makespan_mean_s'], group['makespan_max_s']) == (15.0, 20.0)
    assert group['min_robot_robot_clearance_min_m'] == -0.01
    assert group['min_robot_robot_clearance_median_m'] == pytest.approx(0.1)
    from mecanum_nav.offline.campaign import _fleet_line
    assert _fleet_line(group) == (
        '4 cases, 12 robots: robot-robot collisions in 1 (25.0 %), deadlocks in 1 (25.0 %), '
        'robots arrived 58.3 %, makespan mean / max 15.0 / 20.0 s, min robot-robot clearance '
        '-0.010 m')


def test_a_campaign_without_fleet_cases_has_no_fleet_section(tmp_path):
    record = {'case_id': 'head_on_0000', 'scenario_name': 'head_on_0000', 'family': 'head_on',
              'controller': 'mpc-dcbf', 'mode': 'shipped', 'error': 'x'}
    assert 'fleet' not in summarise([record], str(tmp_path))


def test_a_fleet_error_record_keeps_its_robot_count():
    record = run_case({'case_id': 'bad', 'scenario_name': 'bad', 'family': 'fleet_swap',
                       'index': 0, 'controller': 'mpc-dcbf', 'mode': 'shipped',
                       'case_sha': '0', 'scenario_yaml': 'robots: 3', 'fleet_robots': 2})
    assert record['error'] and record['fleet_robots'] == 2


def test_a_fleet_case_is_what_its_replay_gives_also_when_run_again_in_one_worker():
    # Fleet cases get fresh controllers (campaign._simulate_fleet_case): a second run in the
    # same worker process, and the replay (a fresh FleetSimulator), give the same record.
    from mecanum_nav.offline.fleet import FleetSimulator
    from mecanum_nav.scenario import scenario_from_dict
    spec = check_spec(dict(FLEET_SPEC, families={'fleet_swap': {'count': 1, 'robots': 3}}))
    case = build_cases(spec)[0]
    first, second = run_case(case.task()), run_case(case.task())
    keys = ('min_robot_robot_clearance_m', 'makespan_s', 'min_clearance_m')
    assert first['error'] is None
    assert [first[k] for k in keys] == [second[k] for k in keys]
    replay = FleetSimulator(scenario_from_dict(yaml.safe_load(case.scenario_yaml))).run()
    assert replay['min_robot_robot_clearance_m'] == first['min_robot_robot_clearance_m']
    assert replay['makespan_s'] == first['makespan_s']
