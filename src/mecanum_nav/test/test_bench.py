"""The benchmark's step profile (offline/bench.py) and the node CPU tool's /proc readers
(offline/node_cpu.py), on real controller runs and this test's own process."""
import os
import time

import pytest

from mecanum_nav.offline import bench, node_cpu


def test_step_profile_splits_the_whole_step():
    row = bench.run_case('qpoases', 10, 1, 15)
    profile = row['profile_ms']
    assert set(profile) == set(bench.PROFILE_PHASES) | {'total'}
    assert all(profile[name] >= 0.0 for name in bench.PROFILE_PHASES)
    # The phases add up to the mean step time (each rounded to 1e-4 ms).
    assert sum(profile[name] for name in bench.PROFILE_PHASES) == pytest.approx(
        profile['total'], abs=1e-3)
    assert profile['total'] == pytest.approx(row['mean_ms'], abs=1e-3)
    assert profile['qp_data'] > 0.0 and profile['rollout_check'] > 0.0
    assert profile['candidates'] == 0.0   # K = 1: no homotopy candidates
    assert 'qp_data' in bench.format_profile([row])


def test_ipopt_profile_has_no_qp_parts():
    row = bench.run_case('ipopt', 10, 1, 3)
    assert row['profile_ms']['qp_data'] == 0.0 and row['profile_ms']['rollout_check'] == 0.0
    assert row['profile_ms']['qp_solve'] > 0.0


def test_node_name_from_a_command_line():
    cmdline = ['/usr/bin/python3', '/ws/devel/lib/mecanum_nav/mpc_dcbf', '__name:=mpc_dcbf',
               '__log:=/tmp/log/mpc_dcbf-7.log']
    assert node_cpu.node_name(cmdline) == 'mpc_dcbf'
    assert node_cpu.node_name(['/usr/bin/python3', 'roslaunch']) is None


def test_cpu_seconds_of_a_process_follow_its_cpu_time():
    before, cpu_before = node_cpu.cpu_seconds(os.getpid()), time.process_time()
    deadline = time.process_time() + 0.3
    while time.process_time() < deadline:
        pass
    spent = node_cpu.cpu_seconds(os.getpid()) - before
    # /proc counts in clock ticks (10 ms): the same 0.3 s within two ticks and this process's
    # other threads.
    assert spent == pytest.approx(time.process_time() - cpu_before, abs=0.05)


def _row(solver, M, K, p50, p95, clearance=0.09):
    return {'solver': solver, 'N': 20, 'M': M, 'K': K, 'p50_ms': p50, 'p95_ms': p95,
            'cpu_p50_ms': p50, 'deadline_misses': 0, 'min_clearance_m': clearance}


def test_target_check_reads_the_issue_targets():
    rows = [_row('qpoases', 4, 1, 0.45, 1.1), _row('ipopt', 4, 1, 10.0, 12.0),
            _row('qpoases', 8, 1, 0.9, 2.0), _row('qpoases', 4, 3, 1.0, 2.6)]
    lines = bench.target_check(rows, 'qpoases')
    text = '\n'.join(lines)
    assert '[ok] p50 <= 0.5 ms' in text and '[ok] p95 <= 1.2 ms' in text
    assert '[MISSED] M = 8: p50 <= 0.8 ms' in text       # 0.9 ms
    assert '[ok] >= 20x faster than IPOPT (p50: 22.2x' in text
    assert '[MISSED] p95 <= 2.5 ms (2.600)' in text      # K = 3
