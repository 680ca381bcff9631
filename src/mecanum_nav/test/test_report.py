"""Metrics of a synthetic run log against hand-computed values, the written report files, the
saved run log and the figures drawn from it, the comparison table and the ``simulate`` command
line."""
import json
import math
import os
import stat
import subprocess
import sys

import numpy as np
import pytest
import yaml

from mecanum_nav.obstacles import ObstacleState
from mecanum_nav.offline.report import FIGURES, comparison_table, write_report
from mecanum_nav.offline.report import main as report_main
from mecanum_nav.runlog import (ARRAY_FIELDS, META_FIELDS, RunLog, RunLogRecorder, compute_metrics,
                                control_smoothness, save_run)
from mecanum_nav.scenario import scenario_from_dict
from mecanum_nav.offline.simulate_cli import main

ROBOT_RADIUS = 0.2
D_SAFE = 0.03


def setpoint_scenario():
    return scenario_from_dict({'start': [0.0, 0.0, 0.0], 'goal': [0.4, 0.0, 0.0], 'duration': 1.0},
                              default_name='synthetic')


def synthetic_log():
    """Five rows at Ts = 0.1 s along the x axis; the last is the pose-only final row.

    Static obstacle A at (0.4, 0.5), r = 0.1: clearance = |p - a| - 0.3, smallest 0.2 at t = 0.3.
    Moving obstacle B below the robot at centre distances 0.5, 0.25, 0.5, 0.28, 0.29, r = 0.1:
    clearance 0.2, -0.05, 0.2, -0.02, -0.01, i.e. two contacts (rows 1 and 3-4), three rows.
    """
    x_positions = np.array([0.0, 0.2, 0.39, 0.40, 0.41])
    x = np.column_stack([x_positions, np.zeros(5), np.zeros(5)])
    b_distance = np.array([0.5, 0.25, 0.5, 0.28, 0.29])
    obstacles = np.zeros((5, 2, 3))
    obstacles[:, 0] = (0.4, 0.5, 0.1)
    obstacles[:, 1, 0] = x_positions
    obstacles[:, 1, 1] = -b_distance
    obstacles[:, 1, 2] = 0.1
    u = np.array([[0.1, 0.0, 0.0], [0.1, 0.0, 0.0], [0.2, 0.0, 0.0], [0.2, 0.0, 1.0],
                  [0.0, 0.0, 0.0]])
    return RunLog(t=np.arange(5) * 0.1, x=x, u=u, x_ref=np.tile([0.4, 0.0, 0.0], (5, 1)),
                  obstacles=obstacles, cost=[4.0, 3.0, 2.0, 1.0, np.nan],
                  solve_time=[1e-3, 2e-3, 3e-3, 4e-3, np.nan], slack=[0.0, 1e-3, 0.0, 1e-7, 0.0],
                  success=[True, False, True, True, True],
                  control_step=[True, True, True, True, False],
                  fallback=[None, 'stop', None, None, None], obstacle_ids=[1000, 11],
                  obstacle_static=[True, False], scenario_name='synthetic', controller='mpc-dcbf',
                  solver='daqp', Ts=0.1, robot_radius=ROBOT_RADIUS, d_safe=D_SAFE)


def test_metrics_of_the_synthetic_log():
    metrics = compute_metrics(synthetic_log(), setpoint_scenario())
    assert metrics['reached'] is True
    assert metrics['time_to_goal_s'] == pytest.approx(0.2)  # error 0.01 m from row 2 on
    assert metrics['final_position_error_m'] == pytest.approx(0.01)
    assert metrics['final_heading_error_deg'] == 0.0
    # Position errors 0.4, 0.2, 0.01, 0, 0.01 -> RMS sqrt(0.2002 / 5).
    assert metrics['rms_tracking_error_m'] == pytest.approx(math.sqrt(0.2002 / 5), abs=1e-6)
    assert metrics['min_clearance_m'] == pytest.approx(-0.05)
    assert metrics['min_margin_to_d_safe_m'] == pytest.approx(-0.08)
    assert metrics['collisions'] == 2
    assert metrics['collision_steps'] == 3
    a, b = metrics['obstacles']
    assert (a['id'], a['static'], b['id'], b['static']) == (1000, True, 11, False)
    assert a['min_clearance_m'] == pytest.approx(0.2)
    assert a['time_of_min_clearance_s'] == pytest.approx(0.3)
    assert b['time_of_min_clearance_s'] == pytest.approx(0.1)
    assert metrics['slack_active_steps'] == 1  # 1e-7 is below the threshold
    assert metrics['infeasible_steps'] == 1
    assert metrics['fallback_steps'] == 1
    assert metrics['solve_time_mean_ms'] == pytest.approx(2.5)
    assert metrics['solve_time_p50_ms'] == pytest.approx(2.5)
    assert metrics['solve_time_p95_ms'] == pytest.approx(3.85)
    assert metrics['solve_time_max_ms'] == pytest.approx(4.0)
    # Input changes (omega scaled by r = 0.2): 0, 0.1, 0.2 -> RMS sqrt(0.05 / 3).
    assert metrics['control_smoothness_m_s'] == pytest.approx(math.sqrt(0.05 / 3), abs=1e-6)
    assert metrics['input_std']['v_long_m_s'] == pytest.approx(0.05)
    assert metrics['max_abs_input']['omega_rad_s'] == 1.0
    assert metrics['control_steps'] == 4
    assert metrics['simulated_time_s'] == pytest.approx(0.4)
    json.dumps(metrics)  # plain JSON types only


def test_barrier_values_are_computed_from_the_poses():
    log = synthetic_log()
    # Row 3: robot (0.4, 0), A at (0.4, 0.5): h = 0.25 - (0.2 + 0.1 + 0.03)^2.
    assert log.h[3, 0] == pytest.approx(0.25 - 0.33 ** 2)
    assert log.clearance()[1, 1] == pytest.approx(-0.05)


def test_not_reached_and_path_reference_end():
    log = synthetic_log()
    log.x[-1, 0] = 0.45
    metrics = compute_metrics(log, setpoint_scenario())
    assert metrics['reached'] is False and metrics['time_to_goal_s'] is None
    # A line of 0.4 m at 0.2 m/s ends at t = 2 s: at t <= 0.4 s the goal is not yet "reached".
    path = scenario_from_dict({'start': [0.0, 0.0, 0.0], 'duration': 5.0,
                               'path': {'type': 'line', 'start': [0.0, 0.0], 'end': [0.4, 0.0],
                                        'speed': 0.2, 'heading': 'fixed'}})
    assert compute_metrics(synthetic_log(), path)['reached'] is False


def test_heading_error_wraps():
    log = synthetic_log()
    log.x[:, 2] = math.pi - 0.01
    scenario = scenario_from_dict({'start': [0.0, 0.0, 0.0], 'goal': [0.4, 0.0, -math.pi + 0.01],
                                   'duration': 1.0})
    metrics = compute_metrics(log, scenario)
    assert metrics['final_heading_error_deg'] == pytest.approx(math.degrees(0.02), abs=1e-3)
    assert metrics['reached']


def test_smoothness_of_constant_input_is_zero():
    assert control_smoothness(np.tile([0.2, 0.1, 0.5], (10, 1)), 0.235) == 0.0
    assert control_smoothness(np.zeros((1, 3)), 0.235) == 0.0


def test_run_log_rejects_wrong_shapes():
    good = dict(t=[0.0, 0.1], x=np.zeros((2, 3)), u=np.zeros((2, 3)), x_ref=np.zeros((2, 3)),
                obstacles=np.zeros((2, 0, 3)))
    RunLog(**good)
    for field, value, message in [('x', np.zeros((2, 2)), r'^x: expected shape \(2, 3\)'),
                                  ('obstacles', np.zeros((3, 1, 3)), r'^obstacles: expected shape'),
                                  ('cost', [1.0], r'^cost: expected 2 values'),
                                  ('t', [], r'^t: a run log needs at least one row')]:
        bad = dict(good)
        bad[field] = value
        with pytest.raises(ValueError, match=message):
            RunLog(**bad)


def test_recorder_handles_obstacles_that_appear_later():
    recorder = RunLogRecorder(scenario_name='live', controller='mpc-dcbf', robot_radius=0.2)
    recorder.append(0.0, [0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [1.0, 0.0, 0.0],
                    [ObstacleState(x=1.0, y=0.0, radius=0.1, id=1000)])
    recorder.append(0.1, [0.01, 0.0, 0.0], [0.1, 0.0, 0.0], [1.0, 0.0, 0.0],
                    [ObstacleState(x=1.0, y=0.0, radius=0.1, id=1000),
                     ObstacleState(x=0.5, y=0.0, radius=0.1, id=12, is_static=False)])
    log = recorder.to_log()
    assert log.obstacle_ids == [1000, 12] and log.obstacle_static == [True, False]
    assert np.isnan(log.obstacles[0, 1]).all()
    metrics = compute_metrics(log, scenario_from_dict(
        {'start': [0.0, 0.0, 0.0], 'goal': [1.0, 0.0, 0.0], 'duration': 1.0}))
    assert metrics['obstacles'][1]['min_clearance_m'] == pytest.approx(0.49 - 0.3)
    assert metrics['min_clearance_m'] == pytest.approx(0.19)
    assert metrics['solve_time_mean_ms'] is None  # no controller data recorded


def test_write_report_copes_with_missing_obstacles_and_controller_data(tmp_path):
    recorder = RunLogRecorder(scenario_name='live')
    recorder.append(0.0, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.5, 0.0, 0.0])
    recorder.append(0.1, [0.02, 0.0, 0.0], [0.2, 0.0, 0.0], [0.5, 0.0, 0.0],
                    [ObstacleState(x=1.0, y=1.0, radius=0.1, id=11, is_static=False)])
    scenario = scenario_from_dict({'start': [0.0, 0.0, 0.0], 'goal': [0.5, 0.0, 0.0],
                                   'duration': 1.0})
    metrics = write_report(recorder.to_log(), scenario, str(tmp_path))
    assert metrics['reached'] is False and metrics['obstacles'][0]['id'] == 11
    assert all((tmp_path / name).is_file() for name in FIGURES)


def test_write_report_writes_figures_and_metrics(tmp_path):
    log, scenario = synthetic_log(), setpoint_scenario()
    metrics = write_report(log, scenario, str(tmp_path / 'out'))
    for name in FIGURES:
        with open(tmp_path / 'out' / name, 'rb') as stream:
            assert stream.read(8) == b'\x89PNG\r\n\x1a\n', name
    with open(tmp_path / 'out' / 'metrics.json') as stream:
        assert json.load(stream) == json.loads(json.dumps(metrics))
    assert (tmp_path / 'out' / 'run_log.npz').is_file()


def test_run_log_round_trips_through_npz(tmp_path):
    log = synthetic_log()
    log.save_npz(str(tmp_path / 'run_log.npz'))
    back = RunLog.load_npz(str(tmp_path / 'run_log.npz'))
    for name in ARRAY_FIELDS:
        np.testing.assert_array_equal(getattr(back, name), getattr(log, name), err_msg=name)
    for name in META_FIELDS + ('obstacle_ids', 'obstacle_static', 'fallback'):
        assert getattr(back, name) == getattr(log, name), name
    np.savez(str(tmp_path / 'other.npz'), t=np.zeros(2))
    with pytest.raises(ValueError, match=r'other.npz: not a run log \(no x, u, x_ref, obstacles\)'):
        RunLog.load_npz(str(tmp_path / 'other.npz'))


def test_report_command_draws_the_figures_of_a_saved_run(tmp_path):
    """What mission_monitor does: the core saves the run, the offline tool (its own process)
    draws the figures from run_log.npz."""
    scenario_file = tmp_path / 'synthetic.yaml'
    scenario_file.write_text(yaml.safe_dump({'start': [0.0, 0.0, 0.0], 'goal': [0.4, 0.0, 0.0],
                                             'duration': 1.0}))
    out = tmp_path / 'live'
    metrics = save_run(synthetic_log(), setpoint_scenario(), str(out))
    assert json.loads((out / 'metrics.json').read_text()) == json.loads(json.dumps(metrics))
    done = subprocess.run([sys.executable, '-m', 'mecanum_nav.offline.report', str(out),
                           '--scenario', str(scenario_file)], stderr=subprocess.PIPE,
                          universal_newlines=True)
    assert done.returncode == 0, done.stderr
    for name in FIGURES:
        with open(out / name, 'rb') as stream:
            assert stream.read(8) == b'\x89PNG\r\n\x1a\n', name
    assert report_main([str(tmp_path), '--scenario', str(scenario_file)]) == 2  # no run log


def test_save_run_without_the_run_log(tmp_path):
    save_run(synthetic_log(), setpoint_scenario(), str(tmp_path / 'out'), run_log=False)
    assert sorted(os.listdir(tmp_path / 'out')) == ['metrics.json']


def test_comparison_table_has_one_row_per_controller():
    metrics = compute_metrics(synthetic_log(), setpoint_scenario())
    other = dict(metrics, controller='mpc', min_clearance_m=None, min_margin_to_d_safe_m=None,
                 collisions=0, solve_time_mean_ms=None)
    lines = comparison_table([metrics, other]).strip().splitlines()
    assert lines[0].startswith('| Controller | Solver | Min clearance [m]')
    assert len(lines) == 4
    assert lines[2].startswith('| mpc-dcbf | daqp | -0.050 | -0.080 | 2 | no |')
    assert lines[3].startswith('| mpc | daqp | n/a | n/a | 0 | yes |')
    assert 'n/a / 3.85 / 4.00' in lines[3]


# ------------------------------------------------------------------------------------------ CLI

def test_executable_is_a_two_line_wrapper():
    path = os.path.join(os.path.dirname(__file__), '..', 'scripts', 'simulate')
    with open(path) as stream:
        lines = stream.read().splitlines()
    assert lines == ['#!/usr/bin/env python3', 'from mecanum_nav.offline.simulate_cli import main; main()']
    assert os.stat(path).st_mode & stat.S_IXUSR


def test_cli_lists_the_shipped_scenarios(capsys):
    assert main(['--list']) == 0
    assert 'square_static_moving' in capsys.readouterr().out.split()


@pytest.mark.parametrize('argv,message', [
    (['no_such_scenario'], "scenario 'no_such_scenario': no such file"),
    (['setpoint_free', '--solver', 'nonsense'], "--solver: 'nonsense' is not available"),
    (['setpoint_free', '--noise-m', '-1'], '--seed/--noise-m/--lag-s.position_noise_std_m'),
])
def test_cli_reports_bad_arguments(argv, message, capsys):
    assert main(argv) == 2
    assert message in capsys.readouterr().err


def test_cli_compare_writes_three_reports_and_the_table(tmp_path, capsys):
    # A short pass beside a small obstacle: unconstrained MPC passes inside d_safe.
    scenario_file = tmp_path / 'short.yaml'
    scenario_file.write_text(yaml.safe_dump({
        'name': 'short', 'start': [0.0, 0.0, 0.0], 'goal': [0.9, 0.0, 0.0], 'duration': 8.0,
        'static_obstacles': [{'position': [0.45, 0.3], 'radius': 0.05}],
        # the bare goal: the barrier, not the path layer, is what the three controllers differ in
        'planner': {'enabled': False}}))
    out = tmp_path / 'cmp'
    assert main([str(scenario_file), '--compare', '--out', str(out)]) == 0
    captured = capsys.readouterr()
    assert ' 10%  t = ' in captured.err and 'done: reached True' in captured.err  # progress
    table = (out / 'comparison.md').read_text()
    rows = [line for line in table.splitlines() if line.startswith('| mpc')]
    assert [row.split('|')[1].strip() for row in rows] == ['mpc-dcbf', 'mpc-dc', 'mpc']
    results = json.loads((out / 'comparison.json').read_text())
    by_name = {m['controller']: m for m in results}
    for name in ('mpc-dcbf', 'mpc-dc', 'mpc'):
        assert (out / name / 'metrics.json').is_file() and (out / name / 'path.png').is_file()
    assert by_name['mpc-dcbf']['min_clearance_m'] >= 0.03 - 0.005
    assert by_name['mpc']['min_clearance_m'] < by_name['mpc-dcbf']['min_clearance_m']
    assert all(m['reached'] for m in results)


def test_cli_single_run_with_seed_and_noise(tmp_path, capsys):
    scenario_file = tmp_path / 'tiny.yaml'
    scenario_file.write_text(yaml.safe_dump({
        'name': 'tiny', 'start': [0.0, 0.0, 0.0], 'goal': [0.3, 0.0, 0.0], 'duration': 3.0}))
    out = tmp_path / 'one'
    assert main([str(scenario_file), '--controller', 'mpc-dc', '--out', str(out), '--seed', '3',
                 '--noise-m', '0.01', '--quiet']) == 0
    metrics = json.loads((out / 'metrics.json').read_text())
    assert metrics['controller'] == 'mpc-dc'
    assert '"reached"' in capsys.readouterr().out


def test_sub_step_clearance_and_arena_excursions_count_by_hand():
    # Three rows, the robot at (0, 0), (2.55, 0), (2.4, 0) in the arena [-0.5, 2.5]^2 (the
    # scenario's default): at the rows a post of r = 0.1 at (1, 1) is far away (clearance > 1 m)
    scenario = setpoint_scenario()
    x = np.array([[0.0, 0.0, 0.0], [2.55, 0.0, 0.0], [2.4, 0.0, 0.0]])
    obstacles = np.tile([1.0, 1.0, 0.1], (3, 1, 1))
    log = RunLog(t=[0.0, 0.1, 0.2], x=x, u=np.zeros((3, 3)), x_ref=np.zeros((3, 3)),
                 obstacles=obstacles, robot_radius=ROBOT_RADIUS, d_safe=D_SAFE)
    assert compute_metrics(log, scenario)['collisions'] == 0
    assert compute_metrics(log, scenario)['arena_excursion_max_m'] == pytest.approx(0.05)
    assert compute_metrics(log, scenario)['arena_excursions'] == 1
    # the plant's sub-steps after row 0 came to -0.02 m of the post, after row 2 0.2 m outside
    log = RunLog(t=[0.0, 0.1, 0.2], x=x, u=np.zeros((3, 3)), x_ref=np.zeros((3, 3)),
                 obstacles=obstacles, robot_radius=ROBOT_RADIUS, d_safe=D_SAFE,
                 substep_clearance=[[-0.02], [np.nan], [np.nan]],
                 substep_excursion=[0.0, np.nan, 0.2])
    metrics = compute_metrics(log, scenario)
    assert metrics['collisions'] == 1 and metrics['min_clearance_m'] == pytest.approx(-0.02)
    # outside from row 1 on (0.05 m, then the sub-steps' 0.2 m): one excursion
    assert metrics['arena_excursion_max_m'] == pytest.approx(0.2)
    assert metrics['arena_excursions'] == 1


def test_the_recorder_keeps_the_sub_steps_with_the_row_before_them():
    recorder = RunLogRecorder(robot_radius=ROBOT_RADIUS, d_safe=D_SAFE)
    post = ObstacleState(x=1.0, y=0.0, radius=0.1, id=7)
    recorder.append(0.0, [0.0, 0.0, 0.0], np.zeros(3), np.zeros(3), [post])
    recorder.add_substeps({7: 0.3, 99: -1.0}, 0.01)   # 99: not in the log, ignored
    recorder.append(0.1, [0.1, 0.0, 0.0], np.zeros(3), np.zeros(3), [post])
    log = recorder.to_log()
    assert log.substep_clearance[:, 0] == pytest.approx([0.3, np.nan], nan_ok=True)
    assert log.substep_excursion == pytest.approx([0.01, np.nan], nan_ok=True)
