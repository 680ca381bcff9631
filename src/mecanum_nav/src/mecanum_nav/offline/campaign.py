"""The ``campaign`` tool: many randomised scenarios through the offline closed loop, locally or on
Dask.

    rosrun mecanum_nav campaign SPEC.yaml [--count N] [--workers W] [--scheduler ADDRESS]
                                [--out DIR] [--seed S] [--compare] [--bench-scaling]
                                [--graph [--graph-sample N] [--graph-speed X]
                                 [--graph-timeout S]] [--shared-avoidance shared|off|both]

A campaign spec (YAML, README section "Campaigns") names scenario families
(``mecanum_nav.offline.families``), their counts and parameter ranges, controller settings and plant
imperfections. Every scenario is written to ``<out>/scenarios/<case>.yaml`` (replay one with
``rosrun mecanum_nav simulate FILE``), run by ``ClosedLoopSimulator`` (a fleet case, a ``robots:``
scenario of the ``fleet_*`` families, by ``offline.fleet.FleetSimulator`` with the campaign's
feed), and its result written to ``<out>/results/<case>.json`` as soon as it arrives, so an
interrupted campaign keeps what finished and a re-run with the same ``--out`` skips those cases (a
result counts only if its scenario file and controller are byte-identical: its ``case_sha``
matches). A fleet case runs with the spec's ``shared_avoidance`` ('shared', the default, 'off'
or 'both': every fleet case twice, the 'off' twin's case id ending in '__sa_off';
``offline.fleet.SHARED_AVOIDANCE_MODES``). At the end (also after Ctrl-C) ``campaign_report`` writes ``summary.json``,
``report.md`` and the figures.

Execution: a local pool of W processes (``ProcessPoolExecutor``, spawn context: CasADi is never
forked), or with ``--scheduler tcp://host:8786`` an existing Dask distributed cluster. Each worker
process (or thread) builds one controller per settings and reuses it for every single-robot case
(a fleet case builds its robots' controllers afresh: ``_simulate_fleet_case``).

With ``--graph`` a deterministic sample of the cases then runs on the same executor through the
whole ROS node graph (``graph_campaign``: ``sim.launch`` on a ROS master of its own per case),
each record in ``<out>/graph/results/``, and the report compares the two loops case by case.
"""
import argparse
import concurrent.futures
import hashlib
import importlib
import json
import multiprocessing
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from typing import Dict, List, Optional

import yaml

from mecanum_nav.offline.campaign_records import (fleet_record_from_metrics, record_from_metrics,
                                                  scaled_counts)

CONTROLLERS = ('mpc-dcbf', 'mpc-dc', 'mpc')
SPEC_KEYS = ('name', 'description', 'seed', 'arena', 'controller', 'plant', 'defaults',
             'families', 'mode', 'shared_avoidance')
SPEC_MODES = ('shipped', 'paper', 'both')   # families.MODES, or both side by side
SPEC_SHARED_AVOIDANCE = ('shared', 'off', 'both')  # fleet.SHARED_AVOIDANCE_MODES, or both
CASE_FIELDS = ('case_id', 'scenario_name', 'family', 'index', 'controller', 'mode', 'case_sha')
MAX_CACHED_CONTROLLERS = 8  # per worker thread; a campaign uses one per --compare controller
INTERRUPTED_EXIT_CODE = 130


class SpecError(ValueError):
    """A campaign spec is malformed; the message starts with the offending field."""


@dataclass
class Case:
    """One run: a generated scenario (its YAML text) with one controller formulation."""

    case_id: str
    scenario_name: str
    family: str
    index: int
    controller: str
    scenario_yaml: str
    mode: str = 'shipped'
    """'shipped' (a goal gets the path layer and the candidates, as a clicked goal) or 'paper'
    (the paper's controller); ``families.generate_scenario``."""
    fleet_robots: Optional[int] = None
    """The number of robots of a fleet case (a ``robots:`` scenario, run by
    ``offline.fleet``); None for a single robot."""
    shared_avoidance: Optional[str] = None
    """A fleet case's ``offline.fleet.SHARED_AVOIDANCE_MODES`` entry; None for a single
    robot."""

    @property
    def is_fleet(self) -> bool:
        return self.fleet_robots is not None

    @property
    def sha(self) -> str:
        text = '%s\n%s\n%s' % (self.case_id, self.controller, self.scenario_yaml)
        if self.shared_avoidance not in (None, 'shared'):
            text += '\nshared_avoidance %s' % self.shared_avoidance
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def task(self) -> dict:
        """What a worker needs (plain data, cheap to pickle to a remote Dask worker)."""
        task = {'case_id': self.case_id, 'scenario_name': self.scenario_name,
                'family': self.family, 'index': self.index, 'controller': self.controller,
                'mode': self.mode, 'scenario_yaml': self.scenario_yaml, 'case_sha': self.sha}
        if self.is_fleet:
            task['fleet_robots'] = self.fleet_robots
            task['shared_avoidance'] = self.shared_avoidance
        return task


# ------------------------------------------------------------------------------------------ spec

def campaign_dir() -> str:
    """Directory of the shipped campaign specs (``mecanum_nav/campaigns/``)."""
    here = os.path.dirname(os.path.abspath(__file__))
    return os.path.normpath(os.path.join(here, '..', '..', '..', 'campaigns'))


def spec_path(name: str) -> str:
    """A spec given by path, or by the name of a shipped spec (``default``)."""
    if os.path.isfile(name):
        return name
    candidate = os.path.join(campaign_dir(), name if name.endswith('.yaml') else name + '.yaml')
    if os.path.isfile(candidate):
        return candidate
    shipped = sorted(n[:-5] for n in os.listdir(campaign_dir()) if n.endswith('.yaml')) \
        if os.path.isdir(campaign_dir()) else []
    raise SpecError('%s: no such file and no shipped campaign of that name (shipped: %s)'
                    % (name, ', '.join(shipped) or 'none'))


def load_spec(name_or_path: str) -> dict:
    """Read a campaign spec file (or shipped spec name); ``SpecError`` names the first bad field."""
    path = spec_path(name_or_path)
    try:
        with open(path) as stream:
            spec = yaml.safe_load(stream)
    except (OSError, yaml.YAMLError) as error:
        raise SpecError('%s: %s' % (path, error)) from None
    return check_spec(spec, default_name=os.path.splitext(os.path.basename(path))[0])


def check_spec(spec, default_name='campaign') -> dict:
    """Validate a spec mapping and fill in name and seed; returns a new mapping."""
    from mecanum_nav.offline.families import family_parameters
    from mecanum_nav.scenario import DEFAULT_ARENA
    if not isinstance(spec, dict):
        raise SpecError('spec: expected a mapping at the top level, got %r' % (spec,))
    for key in spec:
        if key not in SPEC_KEYS:
            raise SpecError('%s: unknown key (allowed: %s)' % (key, ', '.join(SPEC_KEYS)))
    spec = dict(spec)
    spec.setdefault('name', default_name)
    spec.setdefault('seed', 0)
    spec.setdefault('mode', 'shipped')
    if spec['mode'] not in SPEC_MODES:
        raise SpecError('mode: expected one of %s, got %r' % (', '.join(SPEC_MODES), spec['mode']))
    spec.setdefault('shared_avoidance', 'shared')
    if spec['shared_avoidance'] not in SPEC_SHARED_AVOIDANCE:
        raise SpecError('shared_avoidance: expected one of %s, got %r'
                        % (', '.join(SPEC_SHARED_AVOIDANCE), spec['shared_avoidance']))
    if not isinstance(spec['seed'], int) or isinstance(spec['seed'], bool) or spec['seed'] < 0:
        raise SpecError('seed: expected an integer >= 0, got %r' % (spec['seed'],))
    spec['arena'] = list(spec.get('arena') or DEFAULT_ARENA)
    for key in ('controller', 'plant', 'defaults'):
        spec[key] = spec.get(key) or {}
        if not isinstance(spec[key], dict):
            raise SpecError('%s: expected a mapping, got %r' % (key, spec[key]))
    families = spec.get('families')
    if not isinstance(families, dict) or not families:
        raise SpecError('families: expected a mapping of family name -> parameters')
    for family, overrides in families.items():
        family_parameters(family, _family_overrides(spec, overrides or {}))
    return spec


def _family_overrides(spec, overrides):
    merged = dict(spec['defaults'])
    merged.update(overrides)
    merged['plant'] = dict(spec['plant'], **(spec['defaults'].get('plant') or {}),
                           **(overrides.get('plant') or {}))
    return merged



def build_cases(spec: dict, count: Optional[int] = None, compare: bool = False) -> List[Case]:
    """Every (scenario, controller) case of the campaign, scenarios generated from the seed."""
    from mecanum_nav.offline.families import case_name, family_parameters, generate_scenario
    params = {family: family_parameters(family, _family_overrides(spec, overrides or {}))
              for family, overrides in spec['families'].items()}
    counts = {family: p['count'] for family, p in params.items()}
    if count is not None:
        counts = scaled_counts(counts, count)
    controllers = CONTROLLERS if compare else (None,)
    modes = ('shipped', 'paper') if spec.get('mode', 'shipped') == 'both' else \
        (spec.get('mode', 'shipped'),)
    shared = spec.get('shared_avoidance', 'shared')
    shared_modes = ('shared', 'off') if shared == 'both' else (shared,)
    cases = []
    for family, p in params.items():
        for index in range(counts[family]):
            for mode in modes:
                data = generate_scenario(family, index, p, spec['seed'],
                                         controller=spec['controller'], arena=spec['arena'],
                                         mode=mode)
                text = scenario_yaml(data)
                # a paper-mode scenario is another file (no path layer, one candidate)
                name = case_name(family, index) + ('' if mode == 'shipped' else '__paper')
                fleet = bool(data.get('robots'))
                for controller in controllers:
                    chosen = controller or data['controller']['controller']
                    case_id = name if controller is None else '%s__%s' % (name, controller)
                    for shared in (shared_modes if fleet else (None,)):
                        cases.append(Case(
                            case_id=case_id + ('__sa_off' if shared == 'off' else ''),
                            scenario_name=name, family=family, index=index,
                            controller=chosen, scenario_yaml=text, mode=mode,
                            fleet_robots=len(data['robots']) if fleet else None,
                            shared_avoidance=shared))
    return cases


def scenario_yaml(data: dict) -> str:
    """The scenario file text: a comment line, then the mapping in its generated key order."""
    return ('# Generated by the mecanum_nav campaign tool; replay: rosrun mecanum_nav simulate '
            'THIS_FILE\n' + yaml.safe_dump(data, sort_keys=False, default_flow_style=None,
                                           width=100))


# -------------------------------------------------------------------------------------- a worker

_WORKER_STATE = threading.local()


def _controller_for(settings):
    """This thread's controller for ``settings``, built on first use (CasADi build once)."""
    from mecanum_nav.controller.mpc import MpcController
    cache = getattr(_WORKER_STATE, 'controllers', None)
    if cache is None:
        cache = _WORKER_STATE.controllers = {}
    key = json.dumps(settings.to_dict(), sort_keys=True)
    if key not in cache:
        if len(cache) >= MAX_CACHED_CONTROLLERS:
            cache.pop(next(iter(cache)))
        cache[key] = MpcController(settings)
    return cache[key]


def run_case(task: dict) -> dict:
    """Run one case (a ``Case.task()``) and return its result record (plain JSON data).

    Never raises for a failing scenario: the exception text goes into ``error``, so one bad case
    does not end a campaign of thousands.
    """
    started = time.perf_counter()
    record = {key: task[key] for key in CASE_FIELDS}
    if task.get('fleet_robots') is not None:
        record['fleet_robots'] = task['fleet_robots']   # also in an error record
        record['shared_avoidance'] = task.get('shared_avoidance') or 'shared'
    record.update(host=socket.gethostname(), pid=os.getpid(), error=None)
    try:
        record.update(_simulate_case(task))
    except Exception as error:  # recorded and reported, never silently dropped
        record['error'] = '%s: %s' % (type(error).__name__, error)
    record['wall_time_s'] = round(time.perf_counter() - started, 4)
    return record


def _simulate_case(task):
    from mecanum_nav.offline.simulator import ClosedLoopSimulator
    from mecanum_nav.scenario import scenario_from_dict
    scenario = scenario_from_dict(yaml.safe_load(task['scenario_yaml']),
                                  default_name=task['scenario_name'])
    if scenario.is_fleet:
        return _simulate_fleet_case(task, scenario)
    settings = scenario.controller.replace(controller=task['controller'])
    safety_counts = {}

    def count_safety(t, t_end, result, pose):
        safety = getattr(result, 'safety', 'none') or 'none'
        safety_counts[safety] = safety_counts.get(safety, 0) + 1

    simulator = ClosedLoopSimulator(scenario, progress=count_safety,
                                    prebuilt_controller=_controller_for(settings),
                                    controller=task['controller'])
    log = simulator.run()
    return case_metrics(log, scenario, safety_counts)


def _simulate_fleet_case(task, scenario):
    """A fleet case through ``offline.fleet.FleetSimulator`` (its feed: the scenario's
    plant.localisation, the campaign's), with fresh controllers: a reset ``MpcController``
    keeps its QP solver instances (their working sets), so a reused one starts from other
    round-off than a fresh one, and robots interacting with each other carry a 1e-19
    difference to another outcome (measured: fleet_crossing_0042 of the fleet spec touched
    with reused controllers, not with fresh ones); fresh, a case is what its replay
    (``simulate``) gives. After the first build in a process, a build takes about 25 ms."""
    from mecanum_nav.offline.fleet import FleetSimulator
    simulator = FleetSimulator(scenario, controller=task['controller'],
                               shared_avoidance=task.get('shared_avoidance') or 'shared')
    metrics = simulator.run()
    return fleet_record_from_metrics(metrics, scenario, simulator.logs)


# The fields of ``compute_metrics`` a campaign record keeps (offline and graph loops alike).

def case_metrics(log, scenario, safety_counts=None) -> dict:
    """The campaign's per-case record: ``compute_metrics`` plus the paper's Table I/II velocity
    means, margin violation, start/goal and the per-step solve times."""
    from mecanum_nav.runlog import compute_metrics
    return record_from_metrics(compute_metrics(log, scenario), scenario,
                               log.u[log.control_step], log.solve_time[log.control_step],
                               safety_counts)


def _result_or_error(future, task):
    """The worker's record, or an error record when the worker itself failed (a crashed process,
    a lost Dask worker): run_case never raises, so this is the executor's failure."""
    try:
        return future.result()
    except Exception as error:  # recorded per case; the campaign goes on with the others
        record = {key: task[key] for key in ('case_id', 'scenario_name', 'family', 'index',
                                             'controller', 'mode', 'case_sha', 'loop', 'graph_sha')
                  if key in task}
        record.update(host=None, pid=None, wall_time_s=None,
                      error='worker failed: %s: %s' % (type(error).__name__, error))
        return record


OFFLINE_TASK = ('mecanum_nav.offline.campaign', 'run_case')
GRAPH_TASK = ('mecanum_nav.offline.graph_campaign', 'run_graph_case')


def _task_function(task_function=OFFLINE_TASK):
    """The worker function (module, name) from the imported module, also when this file runs as
    ``__main__`` (``python3 -m``): pickle then sends a reference that the workers import, not the
    function by value (with this module's thread-local state, which cannot be pickled)."""
    module, name = task_function
    return getattr(importlib.import_module(module), name)


def _ignore_sigint():
    # Ctrl-C in a terminal reaches the whole process group: the parent alone decides what stops,
    # so a worker in the middle of a case does not die with a half-written traceback.
    signal.signal(signal.SIGINT, signal.SIG_IGN)


# ------------------------------------------------------------------------------------- executors

class LocalPool(object):
    """W worker processes on this machine (spawn: a fresh interpreter, CasADi never forked)."""

    def __init__(self, workers: int):
        self.workers = workers
        self.executor = concurrent.futures.ProcessPoolExecutor(
            max_workers=workers, mp_context=multiprocessing.get_context('spawn'),
            initializer=_ignore_sigint)

    def run(self, tasks, task_function=OFFLINE_TASK):
        """Yields result records as they finish."""
        function = _task_function(task_function)
        futures = {self.executor.submit(function, task): task for task in tasks}
        for future in concurrent.futures.as_completed(futures):
            yield _result_or_error(future, futures[future])

    def describe(self):
        return 'local pool of %d process%s' % (self.workers, '' if self.workers == 1 else 'es')

    def close(self, interrupted=False):
        if interrupted:
            # The running cases would finish first otherwise, and nothing of theirs is kept.
            # (_processes is the executor's own table of its workers; shutdown empties it.)
            workers = list((getattr(self.executor, '_processes', None) or {}).values())
            self.executor.shutdown(wait=False, cancel_futures=True)
            for process in workers:
                process.terminate()
        self.executor.shutdown(wait=True)


class DaskCluster(object):
    """An existing Dask distributed scheduler (``tcp://host:8786``) and its workers."""

    def __init__(self, address: str, timeout_s: float = 30.0):
        from distributed import Client
        self.address = address
        self.client = Client(address, timeout=timeout_s)
        self.futures = []

    def run(self, tasks, task_function=OFFLINE_TASK):
        from distributed import as_completed
        # One key per loop, case and scenario text (and graph settings): the scheduler never
        # mixes up two cases.
        function = _task_function(task_function)
        by_key = {'%s-%s-%s' % ('graph' if task_function == GRAPH_TASK else 'campaign',
                                task['case_id'], task.get('graph_sha', task['case_sha'])): task
                  for task in tasks}
        self.futures = [self.client.submit(function, task, pure=False, key=key)
                        for key, task in by_key.items()]
        for future in as_completed(self.futures):
            yield _result_or_error(future, by_key[future.key])

    def describe(self):
        workers = self.client.scheduler_info().get('workers', {})
        threads = sum(w.get('nthreads', 0) for w in workers.values())
        return 'Dask scheduler %s (%d workers, %d threads)' % (self.address, len(workers), threads)

    def close(self, interrupted=False):
        if interrupted and self.futures:
            self.client.cancel(self.futures)
        self.client.close()


def start_local_dask_cluster(workers: int, directory: str, timeout_s: float = 60.0):
    """A real Dask scheduler and ``workers`` single-threaded worker processes on 127.0.0.1, started
    with the same commands as on a cluster (``dask-scheduler``, ``dask-worker``); returns
    (address, processes). Stop it with ``stop_processes(processes)``."""
    scheduler_file = os.path.join(directory, 'scheduler.json')
    if os.path.exists(scheduler_file):
        os.remove(scheduler_file)
    log = open(os.path.join(directory, 'dask.log'), 'ab')
    common = {'stdout': log, 'stderr': subprocess.STDOUT, 'start_new_session': True}
    processes = [subprocess.Popen(
        [_dask_command('dask-scheduler'), '--host', '127.0.0.1', '--port', '0', '--no-dashboard',
         '--scheduler-file', scheduler_file], **common)]
    try:
        deadline = time.monotonic() + timeout_s
        while not os.path.exists(scheduler_file):
            if time.monotonic() > deadline or processes[0].poll() is not None:
                raise RuntimeError('dask-scheduler did not start (see %s)' % log.name)
            time.sleep(0.1)
        time.sleep(0.2)  # the file is written in one go, but let the writer close it
        with open(scheduler_file) as stream:
            address = json.load(stream)['address']
        processes.append(subprocess.Popen(
            [_dask_command('dask-worker'), address, '--nworkers', str(workers), '--nthreads', '1',
             '--no-dashboard', '--host', '127.0.0.1', '--local-directory', directory], **common))
        from distributed import Client
        with Client(address, timeout=timeout_s) as client:
            client.wait_for_workers(workers, timeout=timeout_s)
    except BaseException:
        stop_processes(processes)
        raise
    return address, processes


def _dask_command(name):
    # Next to this interpreter first: the workers must run the Python that has the workspace.
    candidate = os.path.join(os.path.dirname(sys.executable), name)
    return candidate if os.path.exists(candidate) else (shutil.which(name) or name)


def stop_processes(processes, timeout_s=10.0):
    """SIGTERM each process (and its session: dask-worker's nannies), then SIGKILL stragglers."""
    for process in processes:
        if process.poll() is None:
            try:
                os.killpg(process.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
    for process in processes:
        try:
            process.wait(timeout_s)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait()


# ------------------------------------------------------------------------------------ a campaign

def result_path(out_dir, case_id):
    return os.path.join(out_dir, 'results', case_id + '.json')


def read_finished(out_dir, cases: List[Case]) -> Dict[str, dict]:
    """Results in ``<out>/results`` for exactly these cases (same ``case_sha``, no error)."""
    finished = {}
    for case in cases:
        try:
            with open(result_path(out_dir, case.case_id)) as stream:
                record = json.load(stream)
        except (OSError, ValueError):
            continue
        if record.get('case_sha') == case.sha and not record.get('error'):
            finished[case.case_id] = record
    return finished


def _write_json(path, data):
    # Write then rename, so a Ctrl-C mid-write never leaves a half result that reads as finished.
    temporary = path + '.tmp'
    with open(temporary, 'w') as stream:
        json.dump(data, stream, indent=1)
        stream.write('\n')
    os.replace(temporary, path)


def write_scenarios(out_dir, cases: List[Case]):
    directory = os.path.join(out_dir, 'scenarios')
    os.makedirs(directory, exist_ok=True)
    for case in cases:
        path = os.path.join(directory, case.scenario_name + '.yaml')
        if not os.path.exists(path) or open(path).read() != case.scenario_yaml:
            with open(path, 'w') as stream:
                stream.write(case.scenario_yaml)


def graph_candidates(cases: List[Case]) -> List[Case]:
    """The cases the ``--graph`` sample is drawn from: sim.launch runs one robot, so a fleet
    case stays offline."""
    return [case for case in cases if not case.is_fleet]


def run_campaign(spec: dict, out_dir: str, count=None, workers=1, scheduler=None, compare=False,
                 progress=True, report=True, graph=None) -> dict:
    """Generate, run (skipping finished cases), write results and the report; returns a dict
    with ``results`` (every finished record), ``ran``, ``skipped``, ``interrupted``,
    ``wall_time_s`` (of the offline phase) and ``executor``.

    ``graph`` (``graph_campaign.GraphOptions``): then also run a sample of the cases through the
    ROS node graph on the same executor, after the offline phase, each record written to
    ``<out>/graph/results/<case>.json`` (finished ones are skipped the same way); the outcome's
    ``graph`` holds those records, ``ran``, ``skipped``, ``wall_time_s``, and the report gets its
    "Graph vs offline" section."""
    cases = build_cases(spec, count=count, compare=compare)
    os.makedirs(os.path.join(out_dir, 'results'), exist_ok=True)
    write_scenarios(out_dir, cases)
    with open(os.path.join(out_dir, 'spec.yaml'), 'w') as stream:
        # The effective spec (a valid spec file itself); the options that are no spec keys as a
        # comment.
        stream.write('# campaign options: --count %s%s%s\n' % (
            count, ' --compare' if compare else '',
            '' if graph is None else ' --graph --graph-sample %d --graph-speed %g' % (
                graph.sample, graph.speed)))
        yaml.safe_dump(spec, stream, sort_keys=False)
    finished = read_finished(out_dir, cases)
    todo = [case for case in cases if case.case_id not in finished]
    results = dict(finished)
    graph_tasks, graph_results = [], {}
    if graph is not None:
        from mecanum_nav.offline import graph_campaign
        if not scheduler:
            graph_campaign.check_environment()
        graph_tasks = [graph_campaign.graph_task(case, out_dir, graph)
                       for case in graph_campaign.select_sample(graph_candidates(cases),
                                                                graph.sample)]
        os.makedirs(os.path.join(out_dir, 'graph', 'results'), exist_ok=True)
        graph_results = graph_campaign.read_finished_graph(out_dir, graph_tasks)
    graph_skipped = len(graph_results)
    graph_todo = [task for task in graph_tasks if task['case_id'] not in graph_results]
    started = time.perf_counter()
    graph_started = None
    executor = None
    executor_label = 'none (every case had finished before)'
    interrupted = False
    try:
        if todo or graph_todo:
            executor = DaskCluster(scheduler) if scheduler else LocalPool(max(1, int(workers)))
            executor_label = executor.describe()
        _run_phase(executor, [case.task() for case in todo], OFFLINE_TASK, results,
                   lambda case_id: result_path(out_dir, case_id), len(cases),
                   'campaign %s: %d cases, %d already finished, running %d on %s' % (
                       spec['name'], len(cases), len(finished), len(todo), executor_label),
                   spec['name'], progress)
        offline_wall = time.perf_counter() - started
        if graph is not None:
            graph_started = time.perf_counter()
            _run_phase(executor, graph_todo, GRAPH_TASK, graph_results,
                       lambda case_id: graph_campaign.graph_result_path(out_dir, case_id),
                       len(graph_tasks),
                       'graph loop: %d sampled cases, %d already finished, running %d through '
                       'sim.launch at %gx on %s' % (len(graph_tasks), graph_skipped,
                                                    len(graph_todo), graph.speed,
                                                    executor_label),
                       spec['name'] + ' graph', progress)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        if executor is not None:
            executor.close(interrupted=interrupted)
    now = time.perf_counter()
    if graph_started is None:
        offline_wall = now - started
    outcome = {'results': [results[c.case_id] for c in cases if c.case_id in results],
               'cases': len(cases), 'ran': len(results) - len(finished), 'skipped': len(finished),
               'interrupted': interrupted, 'wall_time_s': offline_wall, 'executor': executor_label}
    if graph is not None:
        outcome['graph'] = {
            'records': [graph_results[t['case_id']] for t in graph_tasks
                        if t['case_id'] in graph_results],
            'sample_cases': len(graph_tasks), 'ran': len(graph_results) - graph_skipped,
            'skipped': graph_skipped, 'options': graph.to_dict(), 'executor': executor_label,
            'wall_time_s': 0.0 if graph_started is None else now - graph_started}
    if report:
        from mecanum_nav.offline.campaign_report import write_campaign_report
        outcome['summary'] = write_campaign_report(outcome['results'], out_dir, spec,
                                                   expected_cases=len(cases),
                                                   interrupted=interrupted,
                                                   graph=outcome.get('graph'))
    return outcome


def _run_phase(executor, tasks, task_function, results, path_of, total, headline, label,
               progress):
    """Run ``tasks`` on ``executor``, writing each record (``path_of(case_id)``) as it arrives
    into ``results``; a progress bar over ``total`` cases (the finished ones already in
    ``results``) with the running counts of collisions and errors."""
    collisions = sum(1 for r in results.values() if r.get('collisions'))
    errors = 0
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=total, initial=len(results), unit='case', dynamic_ncols=True,
                   desc=label, file=sys.stderr)
        bar.set_postfix(collisions=collisions, refresh=False)
    try:
        if not tasks:
            return
        if bar is not None:
            bar.write(headline, file=sys.stderr)
        for record in executor.run(tasks, task_function):
            _write_json(path_of(record['case_id']), record)
            if record.get('error'):
                errors += 1
                if bar is not None:
                    bar.write('%s: %s' % (record['case_id'], record['error']), file=sys.stderr)
            results[record['case_id']] = record
            collisions += 1 if record.get('collisions') else 0
            if bar is not None:
                bar.set_postfix(collisions=collisions, errors=errors, refresh=False)
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()


# ------------------------------------------------------------------------------ scaling benchmark

def bench_scaling(spec, out_dir, count, worker_counts=(1, 2), dask_workers=2):
    """Wall time of the same campaign with each local worker count and through a local Dask
    scheduler with ``dask_workers`` worker processes, one after the other in one run; returns
    the rows and writes ``<out>/scaling.md`` and ``scaling.json``."""
    rows = []
    os.makedirs(out_dir, exist_ok=True)

    def measure(label, **kwargs):
        target = tempfile.mkdtemp(prefix='scaling_', dir=out_dir)
        load_before = os.getloadavg()[0]
        outcome = run_campaign(spec, target, count=count, progress=True, report=False, **kwargs)
        ok = sum(1 for r in outcome['results'] if not r.get('error'))
        rows.append({'executor': label, 'cases': outcome['cases'], 'ok': ok,
                     'wall_time_s': round(outcome['wall_time_s'], 2),
                     'cases_per_s': round(outcome['cases'] / outcome['wall_time_s'], 2),
                     'load_1min_before': round(load_before, 2),
                     'load_1min_after': round(os.getloadavg()[0], 2)})
        shutil.rmtree(target, ignore_errors=True)

    for workers in worker_counts:
        measure('local pool, %d worker%s' % (workers, '' if workers == 1 else 's'),
                workers=workers)
    directory = tempfile.mkdtemp(prefix='dask_', dir=out_dir)
    address, processes = start_local_dask_cluster(dask_workers, directory)
    try:
        measure('Dask scheduler on 127.0.0.1, %d worker processes x 1 thread' % dask_workers,
                scheduler=address)
    finally:
        stop_processes(processes)
        shutil.rmtree(directory, ignore_errors=True)
    lines = ['| Executor | Cases | Wall time [s] | Cases/s | Speed-up '
             '| Load (1 min) before / after |',
             '|---|---|---|---|---|---|']
    base = rows[0]['wall_time_s']
    for row in rows:
        lines.append('| %s | %d | %.1f | %.2f | %.2f | %.2f / %.2f |' % (
            row['executor'], row['cases'], row['wall_time_s'], row['cases_per_s'],
            base / row['wall_time_s'], row['load_1min_before'], row['load_1min_after']))
    table = '\n'.join(lines) + '\n'
    with open(os.path.join(out_dir, 'scaling.md'), 'w') as stream:
        stream.write(table)
    with open(os.path.join(out_dir, 'scaling.json'), 'w') as stream:
        json.dump({'rows': rows, 'cpu_count': os.cpu_count(), 'host': socket.gethostname()},
                  stream, indent=2)
    return rows, table


# ------------------------------------------------------------------------------------------- CLI

def _parse_args(argv):
    from mecanum_nav.offline import graph_campaign as graph
    parser = argparse.ArgumentParser(
        prog='campaign', description='Monte-Carlo safety campaign: randomised scenarios through '
                                     'the offline closed loop, with a collision-rate report.')
    parser.add_argument('spec', help='campaign spec YAML, or the name of a shipped one '
                                     '(mecanum_nav/campaigns/: default)')
    parser.add_argument('--count', type=int, help='total scenarios, spread over the families in '
                                                  'proportion to the spec counts (default: spec)')
    parser.add_argument('--workers', type=int, default=os.cpu_count() or 1,
                        help='local worker processes (default: the number of CPUs)')
    parser.add_argument('--scheduler', help='address of a running Dask scheduler, '
                                            'e.g. tcp://10.0.0.5:8786 (instead of local workers)')
    parser.add_argument('--out', help='output directory (default: campaign_results/<spec name>)')
    parser.add_argument('--seed', type=int, help='campaign seed (default: the spec seed)')
    parser.add_argument('--compare', action='store_true',
                        help='run every scenario with mpc-dcbf, mpc-dc and mpc')
    parser.add_argument('--bench-scaling', action='store_true', dest='bench_scaling',
                        help='time the campaign with 1 and 2 local workers and a local Dask '
                             'scheduler with 2 workers, side by side; writes scaling.md')
    parser.add_argument('--graph', action='store_true',
                        help='also run a sample of the cases through the whole ROS node graph '
                             '(sim.launch headless, one ROS master per case, on the same '
                             'workers) and compare it with the offline loop in the report')
    parser.add_argument('--graph-sample', type=int, dest='graph_sample', metavar='N',
                        help='cases in the graph sample, spread over the families, lowest '
                             'indices first (default: %d)' % graph.DEFAULT_SAMPLE)
    parser.add_argument('--graph-speed', type=float, dest='graph_speed', metavar='X',
                        help='real-time factor of the simulated clock of the graph runs '
                             '(default: %g)' % graph.DEFAULT_SPEED)
    parser.add_argument('--graph-timeout', type=float, dest='graph_timeout', metavar='S',
                        help='wall-clock limit of one graph case [s]; the launch is stopped and '
                             'the case becomes an error (default: %.0f + %.0f x duration / speed)'
                             % (graph.TIMEOUT_BASE_S, graph.TIMEOUT_PER_MISSION_S))
    parser.add_argument('--mode', choices=SPEC_MODES, default=None,
                        help="what a goal gets (default: the spec's mode, 'shipped'): 'shipped' "
                        "= what mpc_dcbf gives a clicked goal (path layer, three homotopy "
                        "candidates), 'paper' = the paper's controller, 'both' = both side by "
                        "side")
    parser.add_argument('--paper', action='store_true',
                        help="the paper's controller for the whole campaign (= --mode paper)")
    parser.add_argument('--feed', choices=('ideal', 'marvelmind'), default=None,
                        help="what the navigator sees in every case (default: the spec's "
                        "plant.localisation; the shipped spec: marvelmind, as in sim.launch)")
    parser.add_argument('--shared-avoidance', choices=SPEC_SHARED_AVOIDANCE, default=None,
                        dest='shared_avoidance',
                        help="fleet cases (default: the spec's shared_avoidance, 'shared'): "
                        "'shared' = plans shared, reciprocal share (mpc_dcbf's default), 'off' "
                        "= constant-velocity prediction (the ablation), 'both' = each fleet "
                        "case in both modes side by side")
    parser.add_argument('--quiet', action='store_true', help='no progress bar')
    args = parser.parse_args(argv)
    if args.paper:
        if args.mode not in (None, 'paper'):
            parser.error('--paper is --mode paper; drop one')
        args.mode = 'paper'
    for name in ('graph_sample', 'graph_speed', 'graph_timeout'):
        if getattr(args, name) is not None and not args.graph:
            parser.error('--%s needs --graph' % name.replace('_', '-'))
    if args.graph_sample is not None and args.graph_sample < 1:
        parser.error('--graph-sample: expected an integer >= 1')
    if args.graph_speed is not None and not 0.1 <= args.graph_speed <= 10.0:
        parser.error('--graph-speed: expected a number in [0.1, 10]')
    if args.graph_timeout is not None and not args.graph_timeout > 0:
        parser.error('--graph-timeout: expected a number of seconds > 0')
    if args.graph and args.bench_scaling:
        parser.error('--bench-scaling times the offline loop only; drop --graph')
    if args.count is not None and args.count < 0:
        parser.error('--count: expected an integer >= 0')
    if args.workers < 1:
        parser.error('--workers: expected an integer >= 1')
    if args.seed is not None and args.seed < 0:
        parser.error('--seed: expected an integer >= 0')
    if args.bench_scaling and args.scheduler:
        parser.error('--bench-scaling starts its own local scheduler; drop --scheduler')
    return args


def run(argv) -> int:
    args = _parse_args(argv)
    try:
        spec = load_spec(args.spec)
        if args.seed is not None:
            spec['seed'] = args.seed
        if args.mode is not None:
            spec['mode'] = args.mode
        if args.shared_avoidance is not None:
            spec['shared_avoidance'] = args.shared_avoidance
        if args.feed is not None:
            spec['plant'] = dict(spec['plant'], localisation=args.feed)
        build_cases(spec, count=args.count, compare=args.compare)  # fail here, not in a worker
    except ValueError as error:
        sys.stderr.write('campaign: %s\n' % error)
        return 2
    out_dir = args.out or os.path.join('campaign_results', spec['name'])
    if args.bench_scaling:
        _, table = bench_scaling(spec, out_dir, args.count)
        sys.stdout.write(table)
        print('wrote %s' % os.path.join(out_dir, 'scaling.md'))
        return 0
    graph = None
    if args.graph:
        from mecanum_nav.offline import graph_campaign
        graph = graph_campaign.GraphOptions(
            sample=args.graph_sample or graph_campaign.DEFAULT_SAMPLE,
            speed=args.graph_speed or graph_campaign.DEFAULT_SPEED,
            timeout_s=args.graph_timeout or 0.0)
        if not args.scheduler:
            try:
                graph_campaign.check_environment()
            except graph_campaign.GraphCaseError as error:
                sys.stderr.write('campaign: --graph: %s\n' % error)
                return 2
    outcome = run_campaign(spec, out_dir, count=args.count, workers=args.workers,
                           scheduler=args.scheduler, compare=args.compare,
                           progress=not args.quiet, graph=graph)
    summary = outcome['summary']
    print('%s: %d of %d cases finished (%d run now, %d from earlier) in %.1f s on %s'
          % (spec['name'], len(outcome['results']), outcome['cases'], outcome['ran'],
             outcome['skipped'], outcome['wall_time_s'], outcome['executor']))
    for label, group in sorted(summary['overall'].items()):
        print('  %s: %s' % (label, _one_line(group)))
    for label, modes in sorted(summary.get('fleet', {}).get('variants', {}).items()):
        for mode, groups in modes.items():
            print('  %s fleets, shared avoidance %s: %s' % (label, mode,
                                                           _fleet_line(groups['overall'])))
    missing = outcome['cases'] - len(outcome['results'])
    if graph is not None:
        section = summary['graph_vs_offline']
        timing = section['timing']
        print('graph loop: %d of %d sampled cases finished (%d run now, %d from earlier, %d '
              'errors) in %.1f s, %s s per case; %d with stale inputs, %d with a slow clock'
              % (section['finished_cases'], section['sample_cases'], outcome['graph']['ran'],
                 outcome['graph']['skipped'], section['error_cases'], timing['wall_time_s'],
                 '-' if timing['per_case_s'] is None else '%.1f' % timing['per_case_s'],
                 timing['stale_input_cases'], timing['slow_clock_cases']))
        for label, comparison in sorted(section['controllers'].items()):
            print('  %s: %s' % (label, _graph_line(comparison['overall'])))
        missing += section['sample_cases'] - section['finished_cases']
    print('wrote %s' % os.path.join(out_dir, 'report.md'))
    if outcome['interrupted']:
        print('interrupted: re-run the same command to finish the remaining %d cases' % missing)
        return INTERRUPTED_EXIT_CODE
    return 0


def _graph_line(group):
    def pair(name):
        return '%.0f / %.0f %%' % tuple(100 * (group[name][loop]['value'] or 0.0)
                                        for loop in ('offline', 'graph'))
    return ('%d cases compared: reached %s, collisions %s, margin violations %s (offline / '
            'graph); outcome differs in %d' % (group['cases'], pair('reached'),
                                               pair('collision'), pair('margin_violation'),
                                               group['outcome_differs'])) if group['cases'] \
        else 'no cases compared'


def _fleet_line(group):
    def pct(rate):
        return 'n/a' if rate['value'] is None else '%.1f %%' % (100 * rate['value'])
    return ('%d cases, %d robots: robot-robot collisions in %d (%s), deadlocks in %d (%s), '
            'robots arrived %s, makespan mean / max %s / %s s, min robot-robot clearance %s m'
            % (group['cases'], group['robots'], group['robot_robot_collision_rate']['count'],
               pct(group['robot_robot_collision_rate']), group['deadlock_rate']['count'],
               pct(group['deadlock_rate']), pct(group['robots_arrived_rate']),
               '-' if group['makespan_mean_s'] is None else '%.1f' % group['makespan_mean_s'],
               '-' if group['makespan_max_s'] is None else '%.1f' % group['makespan_max_s'],
               '-' if group['min_robot_robot_clearance_min_m'] is None
               else '%.3f' % group['min_robot_robot_clearance_min_m']))


def _one_line(group):
    rate, failures = group['collision_rate'], group['failure_rate']
    return ('%d runs, failures %d (%.1f %%, 95 %% CI %.1f-%.1f %%; errors %d), collisions %d '
            '(%.1f %%, 95 %% CI %.1f-%.1f %%), margin violations %.1f %%, arena excursions %d, '
            'reached %.1f %%'
            % (group['runs'], failures['count'], 100 * failures['value'], 100 * failures['low'],
               100 * failures['high'], group['error_runs'], group['collision_runs'],
               100 * rate['value'], 100 * rate['low'], 100 * rate['high'],
               100 * group['margin_violation_rate']['value'],
               group['arena_excursion_rate']['count'], 100 * group['reached_rate']['value'])) \
        if group['runs'] else 'no runs'


def main(argv=None):
    """Entry point; with argv None (the executable) it exits with the status, else returns it."""
    status = run(sys.argv[1:] if argv is None else list(argv))
    if argv is None:
        sys.exit(status)
    return status


if __name__ == '__main__':
    main()
