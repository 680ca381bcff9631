"""Graph campaigns (``campaign --graph``): a sample of a campaign's cases through the whole ROS node
graph, for comparison with the offline closed loop on the same scenario files.

Each case writes its scenario file into its own run folder and runs ``launch/sim.launch``
headless (``rviz:=false write_plots:=false``, Marvelmind-like noise seeded from the scenario's
``plant.seed``, the simulated clock ``speed`` times real time) with ``roslaunch -p PORT`` on a
ROS master of its own: ``ROS_MASTER_URI``, ``ROS_LOG_DIR`` and ``ROS_HOME`` are set for the child
only, and the port is reserved through a lock file, so no two cases (of this campaign or of
another one on the same machine) share a master. mission_monitor ends the launch when the mission
is done and leaves ``metrics.json``, ``mission.json`` and ``run_log.npz`` in the run folder;
``graph_record`` turns them into the per-case record the offline campaign writes. A launch that
outlives its wall-clock timeout is stopped with everything it started (roslaunch's process group
and each node's own session: SIGINT, then SIGKILL); that, a launch that ends without a report, or
a node that dies during the mission is an error record, never a missing one.

No rospy import: roslaunch is a child process. ``run_graph_case`` is what a campaign worker (local
process or Dask worker) runs; ``select_sample`` and ``graph_task`` are called by
``campaign.run_campaign``.
"""
import contextlib
import fcntl
import hashlib
import json
import math
import os
import random
import re
import shutil
import signal
import socket
import subprocess
import tempfile
import threading
import time
from collections import OrderedDict
from dataclasses import asdict, dataclass
from typing import List

import numpy as np
import yaml

DEFAULT_SAMPLE = 20
DEFAULT_SPEED = 2.0
# ROS master ports: below Linux's ephemeral range (32768-60999), so no node's own socket (they bind
# port 0) takes one between the check and the master's start; above roscore's 11311.
PORT_RANGE = (11400, 11999)
PORT_LOCK_DIR = os.path.join(tempfile.gettempdir(), 'mecanum_nav_graph_ports')
# Automatic wall-clock timeout of a case: start-up and shut-down of ~10 nodes (10-20 s on a loaded
# 2-core machine) with room, plus the mission at the requested speed with room for a slow clock.
TIMEOUT_BASE_S = 90.0
TIMEOUT_PER_MISSION_S = 3.0
SHUTDOWN_GRACE_S = 10.0   # after SIGINT, before SIGKILL (a node busy in a CasADi build ends late)
LOG_TAIL_LINES = 15
CASE_KEYS = ('case_id', 'scenario_name', 'family', 'index', 'controller', 'mode', 'case_sha')
DIED = re.compile(r'\[([A-Za-z0-9_]+)-\d+\] process has died \[pid \d+, exit code (-?\d+)')
ROSOUT_LINE = re.compile(r'^(\d+\.\d+) (WARN|ERROR|FATAL) (/\S+) ')
STALE_MARK = "Haven't received"


class GraphCaseError(RuntimeError):
    """One graph case did not produce a mission report; the message says why and where the log
    is."""


@dataclass
class GraphOptions:
    """How the sampled cases run through the node graph."""

    sample: int = DEFAULT_SAMPLE   # cases, spread over the families (select_sample)
    speed: float = DEFAULT_SPEED   # real-time factor of the simulated clock (sim.launch speed)
    timeout_s: float = 0.0         # wall-clock limit per case [s]; 0 = automatic (case_timeout_s)
    noise: bool = True             # Marvelmind-like noise, dropouts and outliers (sim.launch noise)

    def to_dict(self):
        return asdict(self)


# ------------------------------------------------------------------------------------ the sample

def select_sample(cases: List, count: int) -> List:
    """``count`` cases spread over the families in proportion to their number of cases (largest
    remainder, as ``--count`` spreads scenarios), the lowest scenario indices of each family
    first (with ``--compare`` the controllers of one scenario come together); in campaign order.
    Deterministic: the same campaign and count always give the same sample."""
    from mecanum_nav.offline.campaign_records import scaled_counts
    by_family = OrderedDict()
    for case in cases:
        by_family.setdefault(case.family, []).append(case)
    counts = scaled_counts({family: len(group) for family, group in by_family.items()},
                           min(max(0, int(count)), len(cases)))
    chosen = {case.case_id for family, group in by_family.items()
              for case in group[:counts[family]]}
    return [case for case in cases if case.case_id in chosen]


def case_timeout_s(duration_s: float, speed: float) -> float:
    """Automatic wall-clock limit of one case [s]."""
    return TIMEOUT_BASE_S + TIMEOUT_PER_MISSION_S * duration_s / speed


def run_dir_of(out_dir, case_id):
    return os.path.join(out_dir, 'graph', 'runs', case_id)


def graph_result_path(out_dir, case_id):
    return os.path.join(out_dir, 'graph', 'results', case_id + '.json')


def graph_task(case, out_dir, options: GraphOptions) -> dict:
    """What a worker needs to run ``case`` through the graph (plain data)."""
    data = yaml.safe_load(case.scenario_yaml)
    seed = int((data.get('plant') or {}).get('seed', 0)) % (2 ** 31)
    duration = float(data['duration'])
    task = case.task()
    task.update(loop='graph', run_dir=os.path.abspath(run_dir_of(out_dir, case.case_id)),
                seed=seed, speed=float(options.speed), noise=bool(options.noise),
                duration_s=duration,
                timeout_s=float(options.timeout_s or case_timeout_s(duration, options.speed)))
    # What makes two graph runs of one case the same run (the timeout does not change it).
    settings = json.dumps({'speed': task['speed'], 'noise': task['noise'], 'seed': seed},
                          sort_keys=True)
    task['graph_sha'] = hashlib.sha256(('%s\n%s' % (case.sha, settings)).encode()).hexdigest()[:16]
    return task


def scenario_task(scenario_file, run_dir, seed=0, speed=DEFAULT_SPEED, noise=True,
                  timeout_s=0.0) -> dict:
    """A graph task (``run_graph_case``) for any scenario file, outside a campaign (the parity
    test of offline against the graph runs shipped scenarios so)."""
    with open(scenario_file) as stream:
        text = stream.read()
    data = yaml.safe_load(text)
    name = str(data.get('name') or os.path.splitext(os.path.basename(scenario_file))[0])
    duration = float(data['duration'])
    return {'case_id': name, 'scenario_name': name, 'family': 'scenario', 'index': 0,
            'controller': str((data.get('controller') or {}).get('controller', 'mpc-dcbf')),
            'mode': 'shipped', 'case_sha': hashlib.sha256(text.encode()).hexdigest()[:16],
            'scenario_yaml': text, 'loop': 'graph', 'run_dir': os.path.abspath(run_dir),
            'seed': int(seed), 'speed': float(speed), 'noise': bool(noise),
            'duration_s': duration, 'graph_sha': '',
            'timeout_s': float(timeout_s or case_timeout_s(duration, speed))}


def read_mission(record) -> dict:
    """mission.json of a finished graph run (``record['run_dir']``), or {}."""
    try:
        with open(os.path.join(record['run_dir'], 'report', 'mission.json')) as stream:
            return json.load(stream)
    except (OSError, TypeError, ValueError):
        return {}


def read_finished_graph(out_dir, tasks) -> dict:
    """Graph results in ``<out>/graph/results`` for exactly these tasks (same ``graph_sha``, no
    error): a re-run skips them."""
    finished = {}
    for task in tasks:
        try:
            with open(graph_result_path(out_dir, task['case_id'])) as stream:
                record = json.load(stream)
        except (OSError, ValueError):
            continue
        if record.get('graph_sha') == task['graph_sha'] and not record.get('error'):
            finished[task['case_id']] = record
    return finished


# ----------------------------------------------------------------------------------- the launch

def workspace_dir():
    """The catkin workspace this package is built in (``launch/`` lives at its top)."""
    here = os.path.dirname(os.path.abspath(__file__))
    return os.path.normpath(os.path.join(here, '..', '..', '..', '..', '..'))


def sim_launch_path():
    path = os.path.join(workspace_dir(), 'launch', 'sim.launch')
    if not os.path.isfile(path):
        raise GraphCaseError('sim.launch not found at %s (the graph loop needs the workspace '
                             'source tree)' % path)
    return path


def check_environment():
    """Fail before any case runs when the graph loop cannot work here."""
    sim_launch_path()
    if shutil.which('roslaunch') is None:
        raise GraphCaseError('roslaunch not on PATH: source devel/setup.bash of the workspace')


def _port_is_free(port):
    # As rosmaster binds (SO_REUSEADDR): a port left in TIME_WAIT by an earlier master is free,
    # one somebody listens on is not.
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind(('', port))
        except OSError:
            return False
    return True


def _lock_dir():
    try:
        os.makedirs(PORT_LOCK_DIR, exist_ok=True)
        if os.stat(PORT_LOCK_DIR).st_uid == os.getuid():
            os.chmod(PORT_LOCK_DIR, 0o1777)   # other users' campaigns share the reservations
    except OSError:
        pass
    return PORT_LOCK_DIR


@contextlib.contextmanager
def reserved_port(port_range=PORT_RANGE, lock_dir=None):
    """A TCP port for a ROS master, held (``flock`` on ``<lock_dir>/<port>.lock``) until the block
    ends and free when it starts. Locks are per open file, so threads of one Dask worker and
    processes of any campaign on the machine exclude each other; a dead holder's lock is gone."""
    lock_dir = lock_dir or _lock_dir()
    low, high = port_range
    ports = list(range(low, high + 1))
    first = random.Random('%d-%d-%d' % (os.getpid(), threading.get_ident(),
                                        time.monotonic_ns())).randrange(len(ports))
    for port in ports[first:] + ports[:first]:
        try:
            fd = os.open(os.path.join(lock_dir, '%d.lock' % port), os.O_RDWR | os.O_CREAT, 0o666)
        except OSError:
            continue   # another user's file we may not open: theirs
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            continue
        try:
            if not _port_is_free(port):
                continue
            yield port
            return
        finally:
            fcntl.flock(fd, fcntl.LOCK_UN)
            os.close(fd)
    raise GraphCaseError('no free ROS master port in %d-%d' % port_range)


def launch_environment(port, run_dir, base=None) -> dict:
    """The child's environment: its own master, log folder and ROS home."""
    env = dict(os.environ if base is None else base)
    env.pop('ROS_NAMESPACE', None)
    env.update(ROS_MASTER_URI='http://localhost:%d' % port,
               ROS_LOG_DIR=os.path.join(run_dir, 'ros_log'),
               ROS_HOME=os.path.join(run_dir, 'ros_home'))
    return env


def launch_command(port, task, scenario_file, report_dir) -> List[str]:
    return ['roslaunch', '-p', str(port), sim_launch_path(),
            'scenario:=%s' % scenario_file, 'rviz:=false', 'record:=false',
            'write_plots:=false', 'shutdown_when_done:=true',
            'speed:=%r' % float(task['speed']), 'seed:=%d' % task['seed'],
            'noise:=%s' % ('true' if task['noise'] else 'false'), 'out:=%s' % report_dir,
            'controller_overrides:={controller: %s}' % task['controller']]


def launched_processes(run_dir) -> List[int]:
    """Processes started for this run's launch: roslaunch starts the master and every node in a
    session of its own (out of reach of a signal to its group) with ``__log:=<ROS_LOG_DIR>/...``
    on the command line, and ROS_LOG_DIR is this run's folder, which no other run shares."""
    mark = (os.path.join(run_dir, 'ros_log') + os.sep).encode()
    pids = []
    for entry in os.listdir('/proc'):
        if not entry.isdigit():
            continue
        try:
            with open('/proc/%s/cmdline' % entry, 'rb') as stream:
                if mark in stream.read():
                    pids.append(int(entry))
        except OSError:
            continue   # gone meanwhile
    return pids


def _signal_all(process, run_dir, sig):
    if process.poll() is None:   # not reaped: the group id is still roslaunch's
        try:
            os.killpg(process.pid, sig)
        except ProcessLookupError:
            pass
    for pid in launched_processes(run_dir):
        try:
            os.kill(pid, sig)
        except ProcessLookupError:
            pass


def stop_launch(process, run_dir, grace_s=None):
    """Stop a launch and everything it started: SIGINT to roslaunch's group and to each node
    (``launched_processes``: all shut down side by side, not one after the other as roslaunch
    does), SIGKILL to what is left after ``grace_s`` (default SHUTDOWN_GRACE_S). Also after a
    normal end, for stragglers. Returns roslaunch's exit code."""
    grace_s = SHUTDOWN_GRACE_S if grace_s is None else grace_s
    if process.poll() is None or launched_processes(run_dir):
        _signal_all(process, run_dir, signal.SIGINT)
        deadline = time.monotonic() + grace_s
        while time.monotonic() < deadline and (process.poll() is None
                                               or launched_processes(run_dir)):
            time.sleep(0.2)
        _signal_all(process, run_dir, signal.SIGKILL)
    return process.wait()


def _tail(path, lines=LOG_TAIL_LINES):
    try:
        with open(path, errors='replace') as stream:
            text = stream.read()
    except OSError:
        return ''
    text = re.sub(r'\x1b\[[0-9;]*m', '', text)
    return '\n'.join(text.splitlines()[-lines:])


def died_nodes(launch_log_text) -> List[dict]:
    """Nodes roslaunch reports as died with their exit codes (mission_monitor's clean end at the
    finish is no death: roslaunch reports it as 'finished cleanly')."""
    return [{'node': name, 'exit_code': int(code)}
            for name, code in DIED.findall(launch_log_text)]


def rosout_counts(ros_log_dir, since_s=None) -> dict:
    """WARN / ERROR / FATAL lines per node in the run's rosout.log stamped at or after ``since_s``
    (the mission start: start-up waits are no finding), and how many of them say an input went
    stale (``Haven't received ...``, throttled): a starved graph shows there first."""
    counts = {'warnings': {}, 'errors': {}, 'stale_input_messages': 0}
    path = os.path.join(ros_log_dir, 'latest', 'rosout.log')
    try:
        with open(path, errors='replace') as stream:
            for line in stream:
                match = ROSOUT_LINE.match(line)
                if match is None:
                    continue
                stamp, level, node = match.groups()
                if since_s is not None and float(stamp) < since_s:
                    continue
                key = 'warnings' if level == 'WARN' else 'errors'
                counts[key][node] = counts[key].get(node, 0) + 1
                if STALE_MARK in line:
                    counts['stale_input_messages'] += 1
    except OSError:
        pass
    return counts


# ------------------------------------------------------------------------------ a worker's case

def run_graph_case(task: dict) -> dict:
    """Run one graph case (a ``graph_task``) and return its record; never raises for a failing
    case (the reason goes into ``error``)."""
    started = time.perf_counter()
    record = {key: task[key] for key in CASE_KEYS}
    record.update(loop='graph', graph_sha=task['graph_sha'], host=socket.gethostname(),
                  pid=os.getpid(), error=None, run_dir=None)
    restore = _stop_on_sigterm()
    try:
        run_dir = _prepare_run_dir(task)
        record['run_dir'] = run_dir
        record.update(_launch_case(task, run_dir))
    except GraphCaseError as error:
        record['error'] = str(error)
    except Exception as error:  # recorded and reported, never silently dropped
        record['error'] = '%s: %s' % (type(error).__name__, error)
    finally:
        restore()
    record['wall_time_s'] = round(time.perf_counter() - started, 3)
    return record


def _stop_on_sigterm():
    """A local pool terminates its workers on Ctrl-C: turn SIGTERM into SystemExit while a case
    runs, so the launch is stopped (``finally``) instead of being orphaned. Only in a main thread
    (a pool process); Dask worker threads cannot set handlers. Returns the undo function."""
    if threading.current_thread() is not threading.main_thread():
        return lambda: None

    def terminate(signum, _frame):
        signal.signal(signal.SIGTERM, signal.SIG_IGN)   # a second one must not cut the clean-up
        raise SystemExit(128 + signum)

    previous = signal.signal(signal.SIGTERM, terminate)
    return lambda: signal.signal(signal.SIGTERM, previous)


def _prepare_run_dir(task):
    run_dir = task['run_dir']
    try:
        if os.path.isdir(run_dir):
            shutil.rmtree(run_dir)   # no report of an earlier run may be read as this one's
        os.makedirs(run_dir)
    except OSError:
        # A Dask worker on another machine cannot write the submitter's folder: a local one.
        run_dir = tempfile.mkdtemp(prefix='graph_%s_' % task['case_id'])
    return run_dir


def _launch_case(task, run_dir) -> dict:
    scenario_file = os.path.join(run_dir, 'scenario.yaml')
    with open(scenario_file, 'w') as stream:
        stream.write(task['scenario_yaml'])
    report_dir = os.path.join(run_dir, 'report')
    log_path = os.path.join(run_dir, 'launch.log')
    timed_out = False
    with reserved_port() as port:
        env = launch_environment(port, run_dir)
        command = launch_command(port, task, scenario_file, report_dir)
        with open(log_path, 'wb') as log:
            launched = time.perf_counter()
            process = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT,
                                       stdin=subprocess.DEVNULL, env=env, cwd=run_dir,
                                       start_new_session=True)
            try:
                exit_code = process.wait(task['timeout_s'])
            except subprocess.TimeoutExpired:
                timed_out = True
            finally:
                # Timed out, interrupted (SystemExit) or done: nothing of the launch outlives it.
                exit_code = stop_launch(process, run_dir)
            launch_wall = time.perf_counter() - launched
    where = '(log: %s)' % log_path
    if timed_out:
        raise GraphCaseError('timeout: the mission did not end within %.0f s of wall time; the '
                             'launch was stopped %s' % (task['timeout_s'], where))
    try:
        with open(os.path.join(report_dir, 'metrics.json')) as stream:
            metrics = json.load(stream)
        with open(os.path.join(report_dir, 'mission.json')) as stream:
            mission = json.load(stream)
    except (OSError, ValueError) as error:
        raise GraphCaseError('launch failed: roslaunch exited with code %d without a mission '
                             'report (%s) %s; last lines:\n%s'
                             % (exit_code, error, where, _tail(log_path))) from None
    with open(log_path, errors='replace') as stream:
        died = died_nodes(stream.read())
    if died:
        raise GraphCaseError('launch failed: %s died during the mission %s' % (
            ', '.join('%s (exit code %d)' % (d['node'], d['exit_code']) for d in died), where))
    from mecanum_nav.scenario import scenario_from_dict
    scenario = scenario_from_dict(yaml.safe_load(task['scenario_yaml']),
                                  default_name=task['scenario_name'])
    run_log = None
    npz = os.path.join(report_dir, 'run_log.npz')
    if os.path.isfile(npz):
        with np.load(npz) as data:
            run_log = {key: data[key] for key in data.files}
    record = graph_record(metrics, mission, scenario, run_log)
    record.update(launch_exit_code=exit_code, master_port=port, speed=task['speed'],
                  seed=task['seed'], noise=task['noise'], launch_wall_time_s=round(launch_wall, 3),
                  **rosout_counts(os.path.join(run_dir, 'ros_log'),
                                  mission.get('mission_start_s')))
    return record


# ------------------------------------------------------------------------------------ the mapping

def graph_record(metrics: dict, mission: dict, scenario, run_log=None) -> dict:
    """The campaign record of one graph run, from mission_monitor's ``metrics.json`` and
    ``mission.json`` (and ``run_log.npz``'s arrays, for the inputs and per-step solve times).

    Every offline field keeps its meaning (``campaign_records.record_from_metrics``, the same code):
    ``metrics.json`` is ``compute_metrics`` over the monitor's ground-truth log. Differences:
    ``reached`` and ``time_to_goal_s`` are judged with the monitor's goal tolerances (kept as
    ``goal_tolerance_m`` / ``goal_tolerance_rad``: max(scenario, 0.10 m / 0.25 rad), since the
    live controller stops on the noisy estimate); solve time, slack, solver failures and
    fallbacks are the latest ``/mpc_dcbf/status`` per monitor row; ``safety_counts`` come from
    ``mission.json``. Without ``run_log`` the velocity means are None and ``solve_times_ms``
    is empty. Graph-only fields: ``outcome`` ('reached' | 'timeout'), ``mission_success``,
    ``obstacle_tracking``, ``real_time_factor`` (simulated over wall time of the mission).
    """
    from mecanum_nav.offline.campaign_records import record_from_metrics
    if run_log is not None:
        control = np.asarray(run_log['control_step'], dtype=bool)
        u = np.asarray(run_log['u'], dtype=float)[control]
        solve = np.asarray(run_log['solve_time'], dtype=float)[control]
    else:
        u, solve = np.zeros((0, 3)), np.zeros(0)
    record = record_from_metrics(metrics, scenario, u, solve, mission.get('safety_counts'))
    if run_log is None:
        record['mean_abs_linear_velocity_m_s'] = None
        record['mean_abs_angular_velocity_rad_s'] = None
    record.update(
        goal_tolerance_m=mission.get('goal_tolerance_m'),
        goal_tolerance_rad=mission.get('goal_tolerance_rad'),
        outcome=mission.get('outcome'), mission_success=mission.get('success'),
        obstacle_tracking=mission.get('obstacle_tracking'),
        real_time_factor=_real_time_factor(run_log))
    return record


def _real_time_factor(run_log):
    if run_log is None or 'wall_time' not in run_log:
        return None
    t = np.asarray(run_log['t'], dtype=float)
    wall = np.asarray(run_log['wall_time'], dtype=float)
    if t.size < 2 or not np.all(np.isfinite(wall[[0, -1]])) or wall[-1] <= wall[0]:
        return None
    value = float((t[-1] - t[0]) / (wall[-1] - wall[0]))
    return round(value, 3) if math.isfinite(value) else None
