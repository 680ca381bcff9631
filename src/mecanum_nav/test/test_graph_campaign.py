"""Graph campaign without ROS: mission_monitor's report -> the campaign record (the same code and
values as the offline record of the same log), the graph vs offline comparison on hand-made
records with hand-computed Wilson intervals, the deterministic sample, port reservation, and
error records for a launch that times out (its whole process group stopped) or fails."""
import json
import os
import socket
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml

from mecanum_nav.offline import graph_campaign
from mecanum_nav.offline.campaign import build_cases, case_metrics, check_spec
from mecanum_nav.offline.campaign_records import METRICS_KEPT, is_margin_violation
from mecanum_nav.offline.campaign_report import (compare_loops, graph_markdown, graph_section,
                                                 reached_within)
from mecanum_nav.offline.graph_campaign import (GraphOptions, died_nodes, graph_record,
                                                graph_task, reserved_port, rosout_counts,
                                                run_graph_case, select_sample)
from mecanum_nav.runlog import RunLog, compute_metrics
from mecanum_nav.scenario import scenario_from_dict

SPEC = check_spec({'name': 'graph_unit', 'seed': 2, 'defaults': {'duration_s': 6.0},
                   'families': {'random_setpoint': {'count': 6}, 'head_on': {'count': 3},
                                'pincer': {'count': 1}}})


def _scenario(case):
    return scenario_from_dict(yaml.safe_load(case.scenario_yaml), default_name=case.scenario_name)


def _synthetic_log(scenario):
    """12 rows driving from the start to the goal, one obstacle passing close (clearance dips to
    0.02 m < d_safe - 5 mm), a fallback on one step, the last row a pose-only row."""
    rows = 12
    t = 0.1 * np.arange(rows)
    start, goal = np.asarray(scenario.start), np.asarray(scenario.final_pose())
    x = start + (goal - start) * np.linspace(0.0, 1.0, rows)[:, None]
    u = np.column_stack([np.linspace(0.26, 0.0, rows), np.full(rows, -0.1),
                         np.linspace(0.5, 0.0, rows)])
    u[-1] = 0.0
    radius = 0.1
    gap = scenario.controller.robot_radius + radius + np.array(
        [0.5, 0.3, 0.1, 0.02, 0.05, 0.2, 0.4, 0.6, 0.8, 1.0, 1.0, 1.0])
    obstacles = np.zeros((rows, 1, 3))
    obstacles[:, 0, 0] = x[:, 0] + gap
    obstacles[:, 0, 1] = x[:, 1]
    obstacles[:, 0, 2] = radius
    control = np.ones(rows, dtype=bool)
    control[-1] = False
    fallback = [None] * rows
    fallback[4] = 'shifted plan'
    return RunLog(t=t, x=x, u=u, x_ref=np.tile(goal, (rows, 1)), obstacles=obstacles,
                  solve_time=np.linspace(0.001, 0.012, rows), slack=np.where(t > 0.5, 1e-3, 0.0),
                  control_step=control, fallback=fallback, obstacle_ids=[11],
                  wall_time=t / 2.0, scenario_name=scenario.name, controller='mpc-dcbf',
                  solver='qpoases', Ts=0.1, robot_radius=scenario.controller.robot_radius,
                  d_safe=scenario.controller.d_safe)


# ------------------------------------------------------------------------------------ the mapping

def test_graph_record_of_a_monitor_report_equals_the_offline_record_of_the_same_log(tmp_path):
    case = build_cases(SPEC)[0]
    scenario = _scenario(case)
    log = _synthetic_log(scenario)
    offline = case_metrics(log, scenario, {'none': 9, 'slack-later': 2})
    # What mission_monitor leaves behind: metrics.json (through JSON), run_log.npz, mission.json.
    metrics = json.loads(json.dumps(compute_metrics(log, scenario)))
    log.save_npz(str(tmp_path / 'run_log.npz'))
    with np.load(str(tmp_path / 'run_log.npz')) as data:
        run_log = {key: data[key] for key in data.files}
    mission = {'outcome': 'reached', 'success': False, 'goal_tolerance_m': 0.1,
               'goal_tolerance_rad': 0.25, 'safety_counts': {'slack-later': 2, 'none': 9},
               'obstacle_tracking': {'samples': 0}, 'mission_start_s': 12.0}
    graph = graph_record(metrics, mission, scenario, run_log)
    assert set(offline) <= set(graph)
    for key, value in offline.items():
        assert graph[key] == value, key
    # By hand: the clearance dips to 0.02 m (< 0.03 - 0.005): a margin violation, no contact.
    assert graph['min_clearance_m'] == pytest.approx(0.02)
    assert graph['margin_violation'] and graph['collisions'] == 0
    assert graph['fallback_steps'] == 1 and graph['control_steps'] == 11
    # Inputs of the 11 control steps: |(v_long, v_lat)| and |omega| averaged.
    u = run_log['u'][:11]
    assert graph['mean_abs_linear_velocity_m_s'] == pytest.approx(
        np.mean(np.hypot(u[:, 0], u[:, 1])), abs=1e-6)
    assert graph['mean_abs_angular_velocity_rad_s'] == pytest.approx(np.mean(u[:, 2]), abs=1e-6)
    assert graph['solve_times_ms'] == pytest.approx(list(np.linspace(1.0, 12.0, 12)[:11]))
    assert graph['safety_counts'] == {'none': 9, 'slack-later': 2}
    # Graph-only fields.
    assert graph['goal_tolerance_m'] == 0.1 and graph['goal_tolerance_rad'] == 0.25
    assert graph['outcome'] == 'reached' and graph['mission_success'] is False
    assert graph['real_time_factor'] == pytest.approx(2.0)   # wall_time = t / 2
    # Every key the offline record keeps from compute_metrics has the name metrics.json uses.
    assert set(METRICS_KEPT) <= set(metrics)

    without_log = graph_record(metrics, mission, scenario, None)
    assert without_log['mean_abs_linear_velocity_m_s'] is None
    assert without_log['solve_times_ms'] == [] and without_log['real_time_factor'] is None
    assert without_log['reached'] == offline['reached']


def test_margin_violation_rule():
    assert is_margin_violation(0.024, 0.03) and not is_margin_violation(0.025, 0.03)
    assert not is_margin_violation(None, 0.03)


# ------------------------------------------------------------------------------- the comparison

def _record(case_id, family, reached=True, collisions=0, clearance=0.1, error=0.01,
            heading_deg=1.0, ttg=5.0, **extra):
    record = {'case_id': case_id, 'family': family, 'controller': 'mpc-dcbf', 'error': None,
              'reached': reached, 'collisions': collisions, 'min_clearance_m': clearance,
              'margin_violation': is_margin_violation(clearance, 0.03),
              'final_position_error_m': error, 'final_heading_error_deg': heading_deg,
              'time_to_goal_s': ttg if reached else None}
    record.update(extra)
    return record


def _graph(case_id, family, stale=0, clock=2.0, **kwargs):
    return _record(case_id, family, goal_tolerance_m=0.1, goal_tolerance_rad=0.25,
                   run_dir='/runs/' + case_id, wall_time_s=30.0, simulated_time_s=6.0,
                   speed=2.0, real_time_factor=clock, stale_input_messages=stale, **kwargs)


OFFLINE = [
    _record('a0', 'head_on', clearance=0.05, ttg=4.0),
    _record('a1', 'head_on', clearance=0.02, ttg=4.0),          # margin violation offline only
    # Not at the scenario's 5 cm but within the monitor's 10 cm / 0.25 rad: reached here.
    _record('a2', 'head_on', reached=False, error=0.07, heading_deg=3.0),
    _record('a3', 'head_on'),
    _record('b0', 'pincer', ttg=6.0),
    _record('b1', 'pincer', ttg=6.0),
]
GRAPH = [
    _graph('a0', 'head_on', clearance=0.05, ttg=5.0),
    _graph('a1', 'head_on', clearance=0.03, ttg=5.0),
    _graph('a2', 'head_on', ttg=5.0),
    dict(_graph('a3', 'head_on'), error='timeout: the mission did not end within 99 s'),
    _graph('b0', 'pincer', reached=False, collisions=1, clearance=-0.01, error=0.3, stale=3),
    _graph('b1', 'pincer', ttg=7.0, stale=2, clock=1.8),    # starved: stale input, slow clock
    _graph('b2', 'pincer'),                                       # no offline twin
]


def _interval(rate):
    return rate['count'], rate['value'], rate['low'], rate['high']


def test_graph_vs_offline_rates_with_hand_computed_wilson_intervals():
    # Wilson 95 %, z = 1.959964, z^2 = 3.841459. n = 5: z^2/n = 0.768292, denominator
    # 1 + z^2/n = 1.768292, z / denominator = 1.108391.
    #   4 of 5: centre = (0.8 + 0.384146) / 1.768292 = 0.669655,
    #           half = 1.108391 * sqrt(0.16 / 5 + 3.841459 / 100) = 0.294121 -> [0.375535, 0.963776]
    #   1 of 5: the mirror image -> [0.036224, 0.624465]
    #   5 of 5: centre = 1.384146 / 1.768292 = 0.782759, half = 1.108391 * sqrt(0.038415)
    #           = 0.217241 -> [0.565518, 1]; 0 of 5 -> [0, 0.434482]
    # n = 2, 1 of 2: z^2/n = 1.920729, centre 0.5, half = z / 2.920729 * sqrt(0.125 + 0.240182)
    #           = 0.405469 -> [0.094531, 0.905469]
    comparison = compare_loops(GRAPH, OFFLINE)['mpc-dcbf']
    overall = comparison['overall']
    assert overall['cases'] == 5 and overall['graph_errors'] == 1
    assert _interval(overall['reached']['offline']) == pytest.approx((5, 1.0, 0.565518, 1.0),
                                                                     abs=1e-6)
    assert _interval(overall['reached']['graph']) == pytest.approx((4, 0.8, 0.375535, 0.963776),
                                                                   abs=1e-6)
    assert _interval(overall['collision']['offline']) == pytest.approx((0, 0.0, 0.0, 0.434482),
                                                                       abs=1e-6)
    assert _interval(overall['collision']['graph']) == pytest.approx((1, 0.2, 0.036224, 0.624465),
                                                                     abs=1e-6)
    for loop in ('offline', 'graph'):   # a1 offline, b0 in the graph
        assert _interval(overall['margin_violation'][loop]) == pytest.approx(
            (1, 0.2, 0.036224, 0.624465), abs=1e-6)
    assert overall['reached']['differs'] == 1 and overall['collision']['differs'] == 1
    assert overall['margin_violation']['differs'] == 2
    assert overall['outcome_differs'] == 2                       # a1 and b0
    # Each loop's own times to goal of the runs it reached: offline 4, 4, 6, 6; graph 5, 5, 5, 7.
    assert overall['time_to_goal_median_s'] == {'offline': 5.0, 'graph': 5.0}

    head_on, pincer = comparison['families']['head_on'], comparison['families']['pincer']
    assert head_on['cases'] == 3 and head_on['graph_errors'] == 1
    assert head_on['reached']['graph']['count'] == head_on['reached']['offline']['count'] == 3
    assert head_on['outcome_differs'] == 1
    assert pincer['cases'] == 2 and pincer['graph_errors'] == 0
    assert _interval(pincer['reached']['graph']) == pytest.approx((1, 0.5, 0.094531, 0.905469),
                                                                  abs=1e-6)
    assert comparison['unpaired'] == ['b2']
    assert comparison['error_cases'] == [{'case_id': 'a3', 'error': GRAPH[3]['error']}]
    differing = {d['case_id']: d for d in comparison['differing_cases']}
    assert set(differing) == {'a1', 'b0'}
    assert differing['a1']['offline'] == 'reached, margin violation'
    assert differing['a1']['graph'] == 'reached'
    assert differing['b0']['graph'] == 'not reached, collision, margin violation'
    assert differing['b0']['run_dir'] == '/runs/b0'
    assert differing['b0']['starved'] == '3 stale inputs' and differing['a1']['starved'] is None


def test_reached_at_the_graph_tolerance():
    assert reached_within({'final_position_error_m': 0.07, 'final_heading_error_deg': 14.0},
                          0.1, 0.25)
    assert not reached_within({'final_position_error_m': 0.07, 'final_heading_error_deg': 15.0},
                              0.1, 0.25)   # 15 deg = 0.2618 rad
    assert not reached_within({'final_position_error_m': None, 'final_heading_error_deg': 1.0},
                              0.1, 0.25)


def test_the_report_section_has_the_comparison_table_and_the_time_per_case():
    graph = {'records': GRAPH, 'options': GraphOptions(sample=7).to_dict(), 'ran': 6,
             'executor': 'local pool of 2 processes', 'sample_cases': 7, 'wall_time_s': 90.0}
    section = graph_section(graph, OFFLINE)
    assert section['error_cases'] == 1 and section['finished_cases'] == 7
    assert section['timing']['per_case_s'] == pytest.approx(15.0)   # 90 s over 6 cases run now
    assert section['timing']['case_wall_median_s'] == pytest.approx(30.0)
    assert section['timing']['stale_input_cases'] == 2     # b0, b1
    assert section['timing']['slow_clock_cases'] == 1      # b1: 1.8x of 2x
    text = '\n'.join(graph_markdown(section))
    assert '## Graph vs offline' in text
    assert 'Time per case: 15.0 s of wall time per case over the 6 cases run now' in text
    assert 'Starved graph runs: 2 cases logged a stale input' in text
    assert '| 0.100 / -0.010 | 0.010 / 0.300 | 3 stale inputs | `/runs/b0` |' in text
    assert ('| **all** | 5 | 1 | 100.0 % [56.6, 100.0] | 80.0 % [37.6, 96.4] | 0.0 % [0.0, 43.4] '
            '| 20.0 % [3.6, 62.4] | 20.0 % [3.6, 62.4] | 20.0 % [3.6, 62.4] | 5.0 / 5.0 | 2 |'
            in text)
    assert '| b0 | pincer | reached | not reached, collision, margin violation |' in text
    assert '- a3: timeout: the mission did not end within 99 s' in text
    assert 'without an offline result (not compared): b2' in text


# ------------------------------------------------------------------------------------ the sample

def test_the_sample_spreads_over_the_families_lowest_indices_first_and_is_deterministic():
    cases = build_cases(SPEC)
    sample = select_sample(cases, 5)
    # 6 / 3 / 1 cases scaled to 5: 3, 1.5, 0.5 -> 3, 2 (largest remainder, ties by order), 0.
    assert [c.case_id for c in sample] == ['random_setpoint_0000', 'random_setpoint_0001',
                                           'random_setpoint_0002', 'head_on_0000', 'head_on_0001']
    assert [c.case_id for c in select_sample(build_cases(SPEC), 5)] == [c.case_id for c in sample]
    assert len(select_sample(cases, 100)) == len(cases)
    compared = select_sample(build_cases(SPEC, compare=True), 6)
    assert [(c.scenario_name, c.controller) for c in compared[:3]] == [
        ('random_setpoint_0000', 'mpc-dcbf'), ('random_setpoint_0000', 'mpc-dc'),
        ('random_setpoint_0000', 'mpc')]


def test_a_graph_task_carries_its_seed_timeout_and_a_sha_of_its_settings(tmp_path):
    case = build_cases(SPEC)[0]
    task = graph_task(case, str(tmp_path), GraphOptions(speed=2.0))
    plant_seed = yaml.safe_load(case.scenario_yaml)['plant']['seed']
    assert task['seed'] == plant_seed % 2 ** 31
    # the scenario runs duration_s 6 s + the default dwell_s 3 s after arrival
    assert task['timeout_s'] == pytest.approx(90.0 + 3.0 * (6.0 + 3.0) / 2.0)
    assert task['run_dir'] == str(tmp_path / 'graph' / 'runs' / case.case_id)
    assert graph_task(case, str(tmp_path), GraphOptions(speed=2.0, timeout_s=5))['graph_sha'] \
        == task['graph_sha']
    assert graph_task(case, str(tmp_path), GraphOptions(speed=3.0))['graph_sha'] \
        != task['graph_sha']
    command = graph_campaign.launch_command(11400, task, '/x/scenario.yaml', '/x/report')
    assert command[:3] == ['roslaunch', '-p', '11400'] and command[3].endswith('launch/sim.launch')
    assert {'rviz:=false', 'write_plots:=false', 'speed:=2.0', 'out:=/x/report',
            'controller_overrides:={controller: mpc-dcbf}'} <= set(command)
    env = graph_campaign.launch_environment(11400, '/x', base={'ROS_NAMESPACE': 'a', 'PATH': 'p'})
    assert env == {'PATH': 'p', 'ROS_MASTER_URI': 'http://localhost:11400',
                   'ROS_LOG_DIR': '/x/ros_log', 'ROS_HOME': '/x/ros_home'}


# ------------------------------------------------------------------------------ ports and errors

def test_reserved_ports_never_collide_and_skip_a_port_in_use(tmp_path):
    busy = socket.socket()
    busy.bind(('', 0))
    busy.listen(1)
    port = busy.getsockname()[1]
    try:
        with reserved_port((port, port + 1), lock_dir=str(tmp_path)) as first:
            assert first == port + 1   # the listening one is skipped
            with pytest.raises(graph_campaign.GraphCaseError, match='no free ROS master port'):
                with reserved_port((port, port + 1), lock_dir=str(tmp_path)):
                    pass
        with reserved_port((port + 1, port + 1), lock_dir=str(tmp_path)) as again:
            assert again == port + 1   # released at the end of the block
    finally:
        busy.close()


def _gone(pid, within_s=5.0):
    """The process has ended (a zombie counts: its parent is gone, init reaps it) within
    ``within_s`` (a SIGKILL takes effect asynchronously)."""
    deadline = time.monotonic() + within_s
    while True:
        try:
            with open('/proc/%d/stat' % pid) as stream:
                if stream.read().rsplit(')', 1)[1].split()[0] == 'Z':
                    return True
        except OSError:
            return True
        if time.monotonic() > deadline:
            return False
        time.sleep(0.05)


def _failing_task(tmp_path, timeout_s):
    case = build_cases(SPEC)[0]
    return dict(graph_task(case, str(tmp_path), GraphOptions(timeout_s=timeout_s)))


def test_a_launch_that_times_out_is_stopped_with_its_group_and_becomes_an_error(tmp_path,
                                                                                  monkeypatch):
    marker = tmp_path / 'child.pid'
    # A launch whose child ignores SIGINT: only the group's SIGKILL ends it.
    script = ("trap '' INT; (trap '' INT; echo $BASHPID > %s; exec sleep 60) & wait" % marker)
    monkeypatch.setattr(graph_campaign, 'launch_command',
                        lambda *args: ['bash', '-c', script])
    monkeypatch.setattr(graph_campaign, 'SHUTDOWN_GRACE_S', 1.0)
    started = time.monotonic()
    record = run_graph_case(_failing_task(tmp_path, 1.0))
    assert time.monotonic() - started < 20
    assert record['error'].startswith('timeout: the mission did not end within 1 s')
    assert record['case_id'] == 'random_setpoint_0000' and record['loop'] == 'graph'
    assert _gone(int(marker.read_text()))


def test_nodes_in_sessions_of_their_own_are_stopped_too(tmp_path, monkeypatch):
    """roslaunch starts every node with setsid: a signal to its group misses them. The run's
    ROS_LOG_DIR in their command line finds them; one that ignores SIGINT gets SIGKILL."""
    marker = tmp_path / 'node.pid'

    def launch(port, task, scenario_file, report_dir):
        node_log = os.path.join(os.path.dirname(report_dir), 'ros_log', 'n', 'node.log')
        node = ('import signal, time; signal.signal(signal.SIGINT, signal.SIG_IGN); '
                'time.sleep(60)')
        return ['bash', '-c', 'setsid %s -c "%s" __log:=%s & echo $! > %s; sleep 60'
                % (sys.executable, node, node_log, marker)]
    monkeypatch.setattr(graph_campaign, 'launch_command', launch)
    monkeypatch.setattr(graph_campaign, 'SHUTDOWN_GRACE_S', 1.0)
    record = run_graph_case(_failing_task(tmp_path, 2.0))
    assert record['error'].startswith('timeout:')
    node = int(marker.read_text())
    assert _gone(node)
    assert graph_campaign.launched_processes(record['run_dir']) == []


def test_a_terminated_pool_worker_stops_its_launch(tmp_path):
    """A local pool terminates its workers on Ctrl-C (SIGTERM): the launch must not outlive
    the worker (it runs in a session of its own, out of reach of the terminal's Ctrl-C)."""
    marker = tmp_path / 'child.pid'
    code = '\n'.join([
        'import sys',
        'from mecanum_nav.offline import graph_campaign as g',
        "g.launch_command = lambda *a: ['bash', '-c', 'echo $$ > %s; exec sleep 60']" % marker,
        'task = dict(%r)' % (_failing_task(tmp_path, 60.0),),
        'g.run_graph_case(task)',
        "sys.exit('run_graph_case returned')"])
    worker = subprocess.Popen([sys.executable, '-c', code])
    deadline = time.monotonic() + 30
    while not (marker.exists() and marker.read_text().strip()) and time.monotonic() < deadline:
        time.sleep(0.05)
    child = int(marker.read_text())
    worker.terminate()
    assert worker.wait(30) == 128 + 15
    assert _gone(child)


def test_a_launch_without_a_report_or_with_a_dead_node_becomes_an_error(tmp_path, monkeypatch):
    monkeypatch.setattr(graph_campaign, 'launch_command',
                        lambda *args: ['bash', '-c', 'echo cannot start; exit 3'])
    record = run_graph_case(_failing_task(tmp_path / 'a', 30.0))
    assert record['error'].startswith('launch failed: roslaunch exited with code 3 without a '
                                      'mission report')
    assert 'cannot start' in record['error']

    def launch_with_report(port, task, scenario_file, report_dir):
        os.makedirs(report_dir)
        for name in ('metrics.json', 'mission.json'):
            open(os.path.join(report_dir, name), 'w').write('{}')
        return ['echo', '[mpc_dcbf-8] process has died [pid 12, exit code -11, cmd ...]']
    monkeypatch.setattr(graph_campaign, 'launch_command', launch_with_report)
    record = run_graph_case(_failing_task(tmp_path / 'b', 30.0))
    assert record['error'].startswith('launch failed: mpc_dcbf (exit code -11) died')


def test_log_parsers():
    text = ('[mission_monitor-9] process has finished cleanly\n'
            '[hedge_bridge-5] process has died [pid 7, exit code 1, cmd x]\n')
    assert died_nodes(text) == [{'node': 'hedge_bridge', 'exit_code': 1}]


def test_rosout_counts_only_the_mission(tmp_path):
    latest = tmp_path / 'latest'
    latest.mkdir()
    (latest / 'rosout.log').write_text(
        "10.5 ERROR /mpc_dcbf [n.py:1(f)] [topics: ] mpc_dcbf: Haven't received /obstacles\n"
        "20.0 WARN /hedge_bridge [b.py:9(g)] [topics: ] rejected outlier\n"
        "21.0 ERROR /mpc_dcbf [n.py:1(f)] [topics: ] mpc_dcbf: Haven't received /robot/odometry\n"
        "22.0 INFO /mpc_dcbf [n.py:1(f)] [topics: ] fine\n")
    assert rosout_counts(str(tmp_path), since_s=20.0) == {
        'warnings': {'/hedge_bridge': 1}, 'errors': {'/mpc_dcbf': 1}, 'stale_input_messages': 1}
    assert rosout_counts(str(tmp_path))['stale_input_messages'] == 2


def test_graph_options_need_graph_and_sane_values():
    def status(*args):
        return subprocess.run([sys.executable, '-m', 'mecanum_nav.offline.campaign', 'default']
                              + list(args), capture_output=True, text=True, timeout=60)
    done = status('--graph-sample', '3')
    assert done.returncode == 2 and '--graph-sample needs --graph' in done.stderr
    done = status('--graph', '--graph-speed', '0')
    assert done.returncode == 2 and '--graph-speed: expected a number in [0.1, 10]' in done.stderr
