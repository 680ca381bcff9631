"""Campaign runner and report: Wilson intervals by hand, spec checks, a real local pool of two spawn
processes running real closed loops, resume after a partial run, Ctrl-C, --compare, and that a
reused controller gives exactly the run a fresh one gives (the replay command reproduces a case)."""
import dataclasses
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml

from mecanum_nav.offline.campaign import (CONTROLLERS, SpecError, build_cases, check_spec,
                                          run_campaign, run_case)
from mecanum_nav.offline.campaign_records import scaled_counts
from mecanum_nav.offline.campaign_report import summarise_group, wilson_interval
from mecanum_nav.offline.simulator import ClosedLoopSimulator
from mecanum_nav.runlog import compute_metrics
from mecanum_nav.scenario import load_scenario, scenario_from_dict

SHORT_SPEC = {
    'name': 'short', 'seed': 4,
    'defaults': {'duration_s': 6.0},
    'families': {'random_setpoint': {'count': 2}, 'head_on': {'count': 2, 'lateral_offset_m': 0.0},
                 'noisy_lag': {'count': 1}, 'tracking_crossers': {'count': 1}},
}


def spec(**changes):
    return check_spec(dict(SHORT_SPEC, **changes))


# ------------------------------------------------------------------------------ Wilson interval

def test_wilson_interval_against_hand_computed_values():
    # z = 1.96, n = 10: z^2 = 3.8416, z^2/n = 0.38416, denominator 1 + z^2/n = 1.38416,
    # z / denominator = 1.416021.
    # 0 of 10: centre = (0 + z^2/(2n)) / 1.38416 = 0.19208 / 1.38416 = 0.138770;
    #   half = 1.416021 * sqrt(0 + z^2/(4 n^2)) = 1.416021 * sqrt(0.009604) = 0.138770
    #   -> [0, 0.277540].
    assert wilson_interval(0, 10, z=1.96) == pytest.approx((0.0, 0.277540), abs=1e-6)
    # 5 of 10: centre = (0.5 + 0.19208) / 1.38416 = 0.5;
    #   half = 1.416021 * sqrt(0.025 + 0.009604) = 1.416021 * 0.186022 = 0.263413
    #   -> [0.236587, 0.763413].
    assert wilson_interval(5, 10, z=1.96) == pytest.approx((0.236587, 0.763413), abs=1e-5)
    # 10 of 10: the mirror image of 0 of 10 -> [0.722460, 1].
    assert wilson_interval(10, 10, z=1.96) == pytest.approx((0.722460, 1.0), abs=1e-6)
    assert wilson_interval(0, 0) == (0.0, 1.0)
    with pytest.raises(ValueError):
        wilson_interval(11, 10)


def test_group_rates_count_collisions_and_margin_violations():
    def record(collisions, violation, reached, ttg):
        return {'collisions': collisions, 'margin_violation': violation, 'reached': reached,
                'time_to_goal_s': ttg, 'final_position_error_m': 0.01, 'min_clearance_m': 0.1,
                'slack_active_steps': 1, 'fallback_steps': 0, 'infeasible_steps': 0,
                'mean_abs_linear_velocity_m_s': 0.2, 'mean_abs_angular_velocity_rad_s': 0.1,
                'solve_times_ms': [1.0, 2.0, 3.0]}
    group = summarise_group([record(1, True, False, None)] + [record(0, False, True, 4.0)] * 4
                            + [record(0, True, True, 6.0)] * 5)
    assert group['runs'] == 10 and group['collision_runs'] == 1
    assert group['collision_rate']['value'] == pytest.approx(0.1)
    assert group['margin_violation_rate']['count'] == 6
    assert group['reached_rate']['value'] == pytest.approx(0.9)
    assert group['time_to_goal_median_s'] == pytest.approx(6.0)  # 4 x 4 s and 5 x 6 s
    assert group['solve_time_max_ms'] == pytest.approx(3.0)
    assert group['slack_runs'] == 10
    assert group['error_runs'] == 0
    # failures: the collision (also a violation, not reached) + the 5 violations = 6 of 10
    assert group['failure_rate']['count'] == 6


def test_errors_are_failures_in_every_rate_never_left_out():
    def record(**fields):
        base = {'collisions': 0, 'margin_violation': False, 'reached': True,
                'time_to_goal_s': 5.0, 'final_position_error_m': 0.01, 'min_clearance_m': 0.1,
                'slack_active_steps': 0, 'fallback_steps': 0, 'infeasible_steps': 0,
                'mean_abs_linear_velocity_m_s': 0.2, 'mean_abs_angular_velocity_rad_s': 0.1,
                'solve_times_ms': [1.0], 'arena_excursions': 0, 'arena_excursion_max_m': 0.0}
        base.update(fields)
        return base
    error = {'case_id': 'x', 'error': 'ValueError: boom'}
    group = summarise_group([record()] * 6 + [record(arena_excursions=2,
                                                     arena_excursion_max_m=0.04)] + [error] * 3)
    # 10 runs: 3 errors (not reached, failures), 1 arena excursion (a failure), 6 clean
    assert group['runs'] == 10 and group['error_runs'] == 3
    assert group['error_rate']['value'] == pytest.approx(0.3)
    assert group['reached_rate']['value'] == pytest.approx(0.7)
    assert group['failure_rate']['count'] == 4
    assert group['arena_excursion_rate']['count'] == 1
    assert group['arena_excursion_max_m'] == pytest.approx(0.04)
    assert group['collision_rate']['value'] == 0.0
    # unsafe steps and collisions nobody labelled: summed over the runs (errors have none)
    labelled = summarise_group([record(unsafe_steps=3), record(unsafe_steps=2, collisions=1),
                                record(collisions=1, unlabelled_collisions=1), error])
    assert (labelled['unsafe_steps'], labelled['unlabelled_collisions']) == (5, 1)
    assert labelled['collision_runs'] == 2 and labelled['runs'] == 4


# ------------------------------------------------------------------------------------------ spec

def test_counts_scale_in_proportion():
    assert scaled_counts({'a': 60, 'b': 30, 'c': 30}, 12) == {'a': 6, 'b': 3, 'c': 3}
    assert sum(scaled_counts({'a': 1, 'b': 1, 'c': 1}, 4).values()) == 4


def test_spec_errors_name_the_field():
    with pytest.raises(SpecError, match='familes: unknown key'):
        check_spec({'familes': {}})
    with pytest.raises(ValueError, match='families.crowd: unknown family'):
        check_spec({'families': {'crowd': {'count': 1}}})
    with pytest.raises(ValueError, match='controller'):
        build_cases(check_spec({'controller': {'v_maximum': 1.0},
                                'families': {'head_on': {'count': 1}}}))


def test_compare_makes_one_case_per_controller_on_the_same_scenario():
    cases = build_cases(spec(), compare=True)
    assert len(cases) == 3 * 6
    first = [c for c in cases if c.scenario_name == 'head_on_0000']
    assert [c.controller for c in first] == list(CONTROLLERS)
    assert len({c.scenario_yaml for c in first}) == 1


def test_the_shipped_default_spec_has_at_least_200_valid_scenarios():
    here = os.path.dirname(os.path.abspath(__file__))
    from mecanum_nav.offline.campaign import load_spec
    assert load_spec('default')['name'] == 'default'  # a shipped spec by name
    cases = build_cases(load_spec(os.path.join(here, '..', 'campaigns', 'default.yaml')))
    assert len(cases) >= 200
    from mecanum_nav.offline.families import FAMILIES
    families = {c.family for c in cases}
    assert families == set(FAMILIES)   # every family
    assert {'fast_crossers', 'cornering', 'clutter'} <= families
    # short scenarios (plus the dwell after arrival), but clutter's detours take longer
    assert all(yaml.safe_load(c.scenario_yaml)['duration'] <= (48.0 if c.family == 'clutter'
                                                               else 20.0) for c in cases)


# ------------------------------------------------------------------------------- running cases

def test_a_reused_controller_reproduces_the_fresh_run_of_the_written_file(tmp_path):
    cases = build_cases(spec())
    records = [run_case(case.task()) for case in cases[:4]]  # one thread: controller reused
    for case, record in zip(cases[:4], records):
        assert record['error'] is None
        path = tmp_path / (case.scenario_name + '.yaml')
        path.write_text(case.scenario_yaml)
        scenario = load_scenario(str(path))
        fresh = compute_metrics(ClosedLoopSimulator(scenario).run(), scenario)
        for key in ('reached', 'time_to_goal_s', 'final_position_error_m', 'min_clearance_m',
                    'collisions', 'slack_active_steps', 'control_steps'):
            assert record[key] == fresh[key], key


def test_local_pool_writes_results_report_and_a_rerun_skips_finished_cases(tmp_path):
    out = str(tmp_path / 'campaign')
    first = run_campaign(spec(), out, workers=2, progress=False)
    assert first['ran'] == 6 and first['skipped'] == 0 and not first['interrupted']
    assert sorted(os.listdir(os.path.join(out, 'results'))) == sorted(
        c.case_id + '.json' for c in build_cases(spec()))
    assert len(os.listdir(os.path.join(out, 'scenarios'))) == 6
    for name in ('summary.json', 'report.md', 'clearance_hist.png', 'time_to_goal_hist.png',
                 'failures_scatter.png'):
        assert os.path.getsize(os.path.join(out, name)) > 0, name
    summary = json.load(open(os.path.join(out, 'summary.json')))
    assert summary['overall']['mpc-dcbf']['runs'] == 6
    assert set(summary['families']['mpc-dcbf']) == {'random_setpoint', 'head_on', 'noisy_lag',
                                                    'tracking_crossers'}
    worst = summary['worst_cases']['mpc-dcbf']
    assert len(worst) == 6 and worst[0]['replay'].startswith('rosrun mecanum_nav simulate ')
    assert len({r['pid'] for r in first['results']}) >= 1
    assert all(r['pid'] != os.getpid() for r in first['results'])

    second = run_campaign(spec(), out, workers=2, progress=False)
    assert second['ran'] == 0 and second['skipped'] == 6
    os.remove(os.path.join(out, 'results', 'head_on_0001.json'))
    third = run_campaign(spec(), out, workers=1, progress=False)
    assert third['ran'] == 1 and third['skipped'] == 5
    # Another seed makes other scenarios: nothing of the old results counts as finished.
    fourth = run_campaign(spec(seed=5), out, count=2, workers=1, progress=False, report=False)
    assert fourth['skipped'] == 0 and fourth['ran'] == 2


def test_compare_runs_the_three_controllers_and_unconstrained_mpc_hits_head_on_obstacles(tmp_path):
    head_on = spec(families={'head_on': {'count': 2, 'lateral_offset_m': 0.0,
                                         'obstacle_speed_m_s': 0.1}})
    out = str(tmp_path / 'compare')
    outcome = run_campaign(head_on, out, workers=2, compare=True, progress=False)
    overall = outcome['summary']['overall']
    assert set(overall) == set(CONTROLLERS)
    assert overall['mpc-dcbf']['collision_runs'] == 0
    assert overall['mpc']['collision_runs'] == 2
    assert 'Controllers side by side' in open(os.path.join(out, 'report.md')).read()


def _campaign_command(*args):
    return [sys.executable, '-m', 'mecanum_nav.offline.campaign'] + list(args)


def test_cli_rejects_a_bad_spec_with_exit_code_2(tmp_path):
    path = tmp_path / 'bad.yaml'
    path.write_text('families: {head_on: {count: 1, speed: 2}}\n')
    done = subprocess.run(_campaign_command(str(path)), capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    assert 'families.head_on.speed: unknown key' in done.stderr


def test_ctrl_c_keeps_finished_results_and_the_rerun_finishes_the_rest(tmp_path):
    path = tmp_path / 'spec.yaml'
    total = 12  # 0.5 - 1 s each: the interrupt (after the second result) lands long before the end
    path.write_text(yaml.safe_dump(dict(SHORT_SPEC, families={'random_setpoint': {'count': total}},
                                        defaults={'duration_s': 10.0})))
    out = tmp_path / 'out'
    process = subprocess.Popen(_campaign_command(str(path), '--workers', '1', '--out', str(out)),
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    results = out / 'results'
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline and len(list(results.glob('*.json'))) < 2:
        time.sleep(0.05)
    process.send_signal(signal.SIGINT)
    stdout, stderr = process.communicate(timeout=60)
    assert process.returncode == 130, stdout + stderr[-2000:]
    kept = len(list(results.glob('*.json')))
    assert 2 <= kept < total
    summary = json.load(open(out / 'summary.json'))
    assert summary['interrupted'] and summary['finished_cases'] == kept
    done = subprocess.run(_campaign_command(str(path), '--workers', '2', '--out', str(out),
                                            '--quiet'),
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert '(%d run now, %d from earlier)' % (total - kept, kept) in done.stdout
    assert len(list(results.glob('*.json'))) == total


def test_a_prebuilt_controller_with_other_settings_is_refused():
    from mecanum_nav.controller.mpc import MpcController
    scenario = load_scenario('setpoint_free')
    other = MpcController(scenario.controller.replace(gamma=0.3, v_max=0.2))
    with pytest.raises(ValueError, match=r'prebuilt_controller: .*\(gamma, v_max differ\)'):
        ClosedLoopSimulator(scenario, prebuilt_controller=other)


def _commands_of(scenario, controller):
    simulator = ClosedLoopSimulator(scenario, prebuilt_controller=controller, commands=True)
    simulator.run()
    return np.array([command.twist for command in simulator.commands])


def test_a_reused_controller_commands_what_a_fresh_one_does():
    """A campaign reuses one controller from case to case; the run must not depend on what the
    controller solved before (qpOASES keeps its working set in the solver instance, so a reset
    renews the instances): the second run of a case on the same controller commands, bit for
    bit, what the first did."""
    from mecanum_nav.controller.mpc import MpcController
    scenario = dataclasses.replace(load_scenario('two_crossers'), duration=4.0)
    controller = MpcController(scenario.controller)
    first = _commands_of(scenario, controller)
    second = _commands_of(scenario, controller)
    assert first.shape == second.shape and len(first) == 40   # Ts 0.1 s
    assert np.abs(first).max() > 0.1          # it moved
    np.testing.assert_array_equal(first, second)


def test_an_unknown_spec_name_lists_the_shipped_ones():
    from mecanum_nav.offline.campaign import load_spec
    with pytest.raises(SpecError, match=r'nonesuch: no such file .*shipped: .*default'):
        load_spec('nonesuch')


def test_a_failing_case_or_worker_becomes_an_error_record_and_is_retried_later(tmp_path):
    import concurrent.futures
    from mecanum_nav.offline.campaign import _result_or_error, read_finished
    case = build_cases(spec())[0]
    broken = dict(case.task(), scenario_yaml='start: [0.0, 0.0]\n')
    record = run_case(broken)
    assert record['error'].startswith('ValueError: start: expected 3 numbers')
    crashed = concurrent.futures.Future()
    crashed.set_exception(RuntimeError('worker process died'))
    lost = _result_or_error(crashed, case.task())
    assert lost['case_id'] == case.case_id
    assert lost['error'] == 'worker failed: RuntimeError: worker process died'
    os.makedirs(tmp_path / 'results')
    with open(tmp_path / 'results' / (case.case_id + '.json'), 'w') as stream:
        json.dump(dict(lost, case_sha=case.sha), stream)
    assert read_finished(str(tmp_path), [case]) == {}  # an error is not a finished case


def test_mode_both_runs_each_goal_in_the_shipped_and_the_paper_mode_side_by_side(tmp_path):
    both = spec(mode='both')
    cases = build_cases(both)
    shipped = [c for c in cases if c.mode == 'shipped']
    paper = [c for c in cases if c.mode == 'paper']
    assert len(shipped) == len(paper) == len(build_cases(spec()))
    assert all(c.scenario_name.endswith('__paper') for c in paper)
    for case in cases:
        scenario = scenario_from_dict(yaml.safe_load(case.scenario_yaml))
        if scenario.is_setpoint:   # a goal: the path layer and K = 3, or the paper's controller
            assert scenario.uses_planner == (case.mode == 'shipped')
            assert scenario.controller.homotopy_candidates == (3 if case.mode == 'shipped' else 1)
    with pytest.raises(SpecError, match='^mode'):
        spec(mode='clicked')
    outcome = run_campaign(both, str(tmp_path / 'out'), count=2, workers=1, progress=False)
    overall = outcome['summary']['overall']
    assert set(overall) == {'mpc-dcbf', 'mpc-dcbf (paper mode)'}
    assert all(group['runs'] == 2 for group in overall.values())
    report = (tmp_path / 'out' / 'report.md').read_text()
    assert 'mpc-dcbf (paper mode)' in report
    # the modes as columns of one per-family table: a row per family, a cell per mode
    table = report[report.index('## Modes side by side, per family'):].split('\n\n')[1]
    rows = table.splitlines()
    assert 'mpc-dcbf: reached' in rows[0] and 'mpc-dcbf (paper mode): reached' in rows[0]
    families = set(outcome['summary']['families']['mpc-dcbf'])
    assert {row.split(' | ')[0].lstrip('| ') for row in rows[2:]} == {'**all**'} | families
    for row in rows[2:]:
        assert row.count(' / ') == 6   # reached / collisions / margin / time, twice
