"""The campaign on a real Dask cluster: a ``dask-scheduler`` and two ``dask-worker`` processes on
127.0.0.1 (the commands a multi-machine set-up uses), driven through the ``--scheduler ADDRESS``
path of the ``campaign`` command; the results must equal those of the local pool."""
import json
import os
import subprocess
import sys

import pytest

from mecanum_nav.offline.campaign import (check_spec, run, run_campaign, start_local_dask_cluster,
                                          stop_processes)

SPEC = {'name': 'dask', 'seed': 9, 'defaults': {'duration_s': 5.0},
        'families': {'random_setpoint': {'count': 2}, 'pincer': {'count': 2}}}


@pytest.fixture(scope='module')
def scheduler(tmp_path_factory):
    address, processes = start_local_dask_cluster(2, str(tmp_path_factory.mktemp('dask')))
    yield address
    stop_processes(processes)


def test_scheduler_path_runs_the_campaign_on_two_worker_processes(scheduler, tmp_path):
    import yaml
    spec_path = tmp_path / 'spec.yaml'
    spec_path.write_text(yaml.safe_dump(SPEC))
    out = tmp_path / 'dask_out'
    # As make campaign runs it: the module as __main__, so the task must go by reference.
    done = subprocess.run([sys.executable, '-m', 'mecanum_nav.offline.campaign', str(spec_path),
                           '--scheduler', scheduler, '--out', str(out), '--quiet'],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-3000:]
    assert 'on Dask scheduler %s (2 workers, 2 threads)' % scheduler in done.stdout
    records = [json.load(open(out / 'results' / name))
               for name in sorted(os.listdir(out / 'results'))]
    assert len(records) == 4 and all(r['error'] is None for r in records)
    assert all(r['pid'] != os.getpid() for r in records)  # computed by the Dask workers
    summary = json.load(open(out / 'summary.json'))
    assert summary['overall']['mpc-dcbf']['runs'] == 4

    local = run_campaign(check_spec(SPEC), str(tmp_path / 'local_out'), workers=1,
                         progress=False, report=False)
    by_case = {r['case_id']: r for r in local['results']}
    for record in records:
        twin = by_case[record['case_id']]
        for key in ('reached', 'time_to_goal_s', 'min_clearance_m', 'final_position_error_m',
                    'collisions'):
            assert record[key] == twin[key], (record['case_id'], key)

    # A re-run through the scheduler finds every case finished and submits nothing.
    rerun = run_campaign(check_spec(SPEC), str(out), scheduler=scheduler, progress=False,
                         report=False)
    assert rerun['ran'] == 0 and rerun['skipped'] == 4
    # The in-process entry point takes the same path.
    assert run([str(spec_path), '--scheduler', scheduler, '--out', str(tmp_path / 'again'),
                '--quiet', '--count', '2']) == 0
    assert len(os.listdir(tmp_path / 'again' / 'results')) == 2
