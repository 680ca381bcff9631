"""INTEGRATION TEST (real roslaunch, about a minute): a 2-case graph campaign (``campaign
--graph``) on a local pool of one worker: both cases run through the whole node graph of
``launch/sim.launch`` on a ROS master of their own, become campaign records with sane values, and
the report compares them with the offline loop. A re-run skips both (no launch)."""
import json
import os
import shutil
import time

import pytest

from mecanum_nav.offline.campaign import check_spec, run_campaign
from mecanum_nav.offline.graph_campaign import GraphOptions

# Short set-point tasks (0.6-0.8 m, 6 s): one static obstacle near the route, one head-on mover.
SPEC = {'name': 'graph_it', 'seed': 3, 'defaults': {'duration_s': 6.0},
        'families': {'random_setpoint': {'count': 1, 'static_obstacles': 1, 'moving_obstacles': 0,
                                         'travel_m': [0.6, 0.8]},
                     'head_on': {'count': 1, 'travel_m': [0.6, 0.8]}}}


@pytest.mark.integration
@pytest.mark.skipif(shutil.which('roslaunch') is None, reason='needs the sourced workspace')
def test_two_cases_through_the_node_graph_are_compared_with_the_offline_loop(tmp_path):
    out = str(tmp_path / 'campaign')
    started = time.monotonic()
    outcome = run_campaign(check_spec(SPEC), out, workers=1, progress=False,
                           graph=GraphOptions(sample=2, speed=2.0))
    elapsed = time.monotonic() - started
    assert not outcome['interrupted']
    graph = outcome['graph']
    assert graph['sample_cases'] == 2 and graph['ran'] == 2
    records = {r['case_id']: r for r in graph['records']}
    assert sorted(records) == ['head_on_0000', 'random_setpoint_0000']
    for case_id, record in records.items():
        assert record['error'] is None, record['error']
        with open(os.path.join(out, 'graph', 'results', case_id + '.json')) as stream:
            assert json.load(stream) == record
        assert record['loop'] == 'graph' and record['launch_exit_code'] == 0
        assert isinstance(record['reached'], bool)
        assert 1.0 < record['simulated_time_s'] <= 6.5
        assert record['control_steps'] >= 10
        assert record['min_clearance_m'] is not None and -0.5 < record['min_clearance_m'] < 3.0
        assert record['goal_tolerance_m'] == pytest.approx(0.1)
        assert 0.0 <= record['mean_abs_linear_velocity_m_s'] <= 0.4
        assert record['solve_times_ms'] and record['real_time_factor'] > 0.5
        assert record['num_static'] + record['num_moving'] == 1
        # Its own master and logs.
        assert 11400 <= record['master_port'] <= 11999
        assert os.path.isfile(os.path.join(record['run_dir'], 'ros_log', 'latest', 'rosout.log'))
        assert os.path.isfile(os.path.join(record['run_dir'], 'scenario.yaml'))
    with open(os.path.join(out, 'summary.json')) as stream:
        section = json.load(stream)['graph_vs_offline']
    overall = section['controllers']['mpc-dcbf']['overall']
    assert overall['cases'] == 2 and overall['graph_errors'] == 0
    assert section['timing']['per_case_s'] > 0
    with open(os.path.join(out, 'report.md')) as stream:
        report = stream.read()
    assert '## Graph vs offline' in report and '| **all** | 2 | 0 |' in report
    assert 'Time per case:' in report
    print('2-case graph campaign: %.1f s wall in all, %.1f s per graph case'
          % (elapsed, section['timing']['per_case_s']))

    again = run_campaign(check_spec(SPEC), out, workers=1, progress=False,
                         graph=GraphOptions(sample=2, speed=2.0))
    assert again['graph']['ran'] == 0 and again['graph']['skipped'] == 2 and again['ran'] == 0
