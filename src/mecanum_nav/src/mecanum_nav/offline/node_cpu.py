"""CPU share of the robot-side nodes in sim.launch at real time (``make bench``,
``bash scripts/node_cpu.sh``).

Starts sim.launch headless (no RViz, no plots, no rosbag) on a master of its own, for each case:
the paper's square scenario (``square_static_moving``, its own controller settings) and a clicked
goal among four moving obstacles (``CLICKED_GOAL_SCENARIO``: no ``controller:`` or ``planner:``
section, so the node runs what a goal clicked in RViz gets: the path layer and three homotopy
candidates). Once every robot-side node (ROBOT_NODES: what runs on the robot's computer) is up,
and the mission has started (the controller has built its solvers), it waits ``warmup_s`` and reads
each node's CPU time (utime + stime of /proc/<pid>/stat, all threads) at the start and the end
of a ``window_s`` wall-time window: the node's share of one core is its CPU time over the
window's wall time. The simulator's own nodes (sim_base, sim_hedgehogs, sim_obstacles,
mission_monitor, rosmaster, roslaunch) are listed apart: on the robot they do not exist.
Prints a table per case and writes a JSON list (one row per case, per-node percentages).
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

from mecanum_nav.offline.graph_campaign import (launch_environment, launched_processes,
                                                reserved_port, sim_launch_path, stop_launch)

ROBOT_NODES = ('hedge_bridge', 'base_node', 'obstacle_tracker', 'mpc_dcbf')
"""The nodes of navigation.launch: what runs on the robot's computer [node names]."""
SIM_NODES = ('sim_base', 'sim_hedgehogs', 'sim_obstacles', 'mission_monitor')
ROBOT_TARGET_PERCENT = 15.0
"""Issue target: the robot-side nodes together within this share of one core [%]."""

CLICKED_GOAL_SCENARIO = """\
# node_cpu: a clicked goal among four moving obstacles (no controller: or planner: section, so
# mpc_dcbf runs what a goal clicked in RViz gets: the path layer and three homotopy candidates).
name: clicked_goal_four_movers
start: [0.0, 0.0, 0.0]
goal: [2.0, 2.0, 0.0]
arena: [-0.5, 2.5, -0.5, 2.5]
duration: 60.0
moving_obstacles:
  - {address: 11, radius: 0.10, start: [0.4, 1.2], velocity: [0.10, -0.10], bounce: true,
     bounds: [-0.4, 2.4, -0.4, 2.4]}
  - {address: 12, radius: 0.10, start: [1.7, 1.1], velocity: [-0.12, 0.0], bounce: true,
     bounds: [-0.4, 2.4, -0.4, 2.4]}
  - {address: 13, radius: 0.10, start: [1.6, 2.3], velocity: [0.0, -0.10], bounce: true,
     bounds: [-0.4, 2.4, -0.4, 2.4]}
  - {address: 14, radius: 0.10, start: [0.9, 0.2], velocity: [0.0, 0.08], bounce: true,
     bounds: [-0.4, 2.4, -0.4, 2.4]}
"""


def node_name(cmdline):
    """The ROS node name of a process from its command line (``__name:=...``), or None."""
    for arg in cmdline:
        if arg.startswith('__name:='):
            return arg[len('__name:='):]
    return None


def _cmdline(pid):
    with open('/proc/%d/cmdline' % pid, 'rb') as stream:
        return [a.decode(errors='replace') for a in stream.read().split(b'\0') if a]


def cpu_seconds(pid):
    """utime + stime of a process (all its threads) [s], from /proc/<pid>/stat."""
    with open('/proc/%d/stat' % pid) as stream:
        fields = stream.read().rsplit(')', 1)[1].split()
    # fields[0] is the state (field 3 of proc(5)): utime and stime are fields 14 and 15.
    return (int(fields[11]) + int(fields[12])) / float(os.sysconf('SC_CLK_TCK'))


def node_processes(run_dir):
    """{node name: pid} of the launch's processes that are ROS nodes (rosmaster and roslaunch
    under their own names)."""
    found = {}
    for pid in launched_processes(run_dir):
        try:
            cmdline = _cmdline(pid)
        except OSError:
            continue
        name = node_name(cmdline)
        if name is None:
            name = 'rosmaster' if any('rosmaster' in a for a in cmdline[:2]) else None
        if name is not None:
            found[name] = pid
    return found


MISSION_START_MARK = 'mission starts in'
"""sim_obstacles' log line once the robot's localisation and controller are up (the controller
has built its solvers): the window starts after it, so no start-up work is counted."""


def mission_started(run_dir):
    """True once sim_obstacles logged MISSION_START_MARK (rosout.log of the run's ROS_LOG_DIR)."""
    log_root = os.path.join(run_dir, 'ros_log')
    for folder, _dirs, files in os.walk(log_root):
        for name in files:
            if name.startswith('rosout.log'):
                try:
                    with open(os.path.join(folder, name), errors='replace') as stream:
                        if MISSION_START_MARK in stream.read():
                            return True
                except OSError:
                    continue
    return False


def wait_until_running(process, run_dir, timeout_s=180.0):
    """{node: pid} once every robot-side node runs and the mission started; raises otherwise."""
    deadline = time.monotonic() + timeout_s
    nodes = {}
    while time.monotonic() < deadline and process.poll() is None:
        nodes = node_processes(run_dir)
        if all(n in nodes for n in ROBOT_NODES) and mission_started(run_dir):
            return nodes
        time.sleep(0.5)
    missing = [n for n in ROBOT_NODES if n not in nodes]
    raise RuntimeError('sim.launch did not %s within %.0f s (log: %s)' % (
        'start ' + ', '.join(missing) if missing else 'start the mission', timeout_s,
        os.path.join(run_dir, 'launch.log')))


def measure_case(name, scenario, window_s, warmup_s, speed=1.0, work_dir=None):
    """One sim.launch run: per-node share of one core [%] over the window. Returns a row."""
    run_dir = tempfile.mkdtemp(prefix='node_cpu-%s-' % name, dir=work_dir)
    if scenario.lstrip().startswith('#') or '\n' in scenario:
        path = os.path.join(run_dir, 'scenario.yaml')
        with open(path, 'w') as stream:
            stream.write(scenario)
        scenario = path
    report_dir = os.path.join(run_dir, 'report')
    with reserved_port() as port:
        command = ['roslaunch', '-p', str(port), sim_launch_path(), 'scenario:=%s' % scenario,
                   'rviz:=false', 'record:=false', 'write_plots:=false',
                   'shutdown_when_done:=false', 'speed:=%r' % float(speed),
                   'time_limit:=%r' % float(warmup_s + window_s + 60.0), 'out:=%s' % report_dir]
        with open(os.path.join(run_dir, 'launch.log'), 'wb') as log:
            process = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT,
                                       stdin=subprocess.DEVNULL, cwd=run_dir,
                                       env=launch_environment(port, run_dir),
                                       start_new_session=True)
            try:
                wait_until_running(process, run_dir)
                time.sleep(warmup_s)
                nodes = node_processes(run_dir)
                start = {n: cpu_seconds(pid) for n, pid in nodes.items()}
                t0 = time.monotonic()
                time.sleep(window_s)
                end = {}
                for n, pid in nodes.items():
                    try:
                        end[n] = cpu_seconds(pid)
                    except OSError:
                        pass
                wall = time.monotonic() - t0
            finally:
                stop_launch(process, run_dir)
    died = [n for n in ROBOT_NODES if n not in end]
    if died:
        raise RuntimeError('%s ended during the window (log: %s)' % (
            ', '.join(died), os.path.join(run_dir, 'launch.log')))
    share = {n: round(100.0 * (end[n] - start[n]) / wall, 2) for n in end}
    robot = round(sum(share[n] for n in ROBOT_NODES), 2)
    return {'kind': 'node_cpu', 'case': name, 'scenario': scenario, 'window_s': round(wall, 2),
            'warmup_s': warmup_s, 'speed': speed, 'percent_of_core': share,
            'robot_nodes_percent': robot, 'target_percent': ROBOT_TARGET_PERCENT,
            'met': robot <= ROBOT_TARGET_PERCENT, 'load_average': os.getloadavg()[0]}


def format_rows(rows):
    lines = []
    for row in rows:
        lines.append('%s (%s, %.0f s window at %.1fx, load %.2f):' % (
            row['case'], os.path.basename(row['scenario']), row['window_s'], row['speed'],
            row['load_average']))
        share = row['percent_of_core']
        for n in ROBOT_NODES:
            lines.append('  %-18s %6.2f %% of one core' % (n, share.get(n, 0.0)))
        lines.append('  %-18s %6.2f %%  (target <= %.0f %%: %s)' % (
            'robot-side total', row['robot_nodes_percent'], row['target_percent'],
            'ok' if row['met'] else 'MISSED'))
        others = ', '.join('%s %.1f %%' % (n, share[n]) for n in sorted(share)
                           if n not in ROBOT_NODES)
        lines.append('  simulator side     %s' % others)
    return '\n'.join(lines)


CASES = {'square': 'square_static_moving', 'clicked_goal': CLICKED_GOAL_SCENARIO}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--cases', default=','.join(CASES),
                        help='comma-separated cases (default: %s)' % ','.join(CASES))
    parser.add_argument('--window', type=float, default=30.0,
                        help='s of wall time over which CPU time is read (default 30)')
    parser.add_argument('--warmup', type=float, default=2.0,
                        help='s after the mission start before the window (default 2)')
    parser.add_argument('--out', default=os.path.join('bench', 'node_cpu.json'),
                        help='JSON output file (default bench/node_cpu.json)')
    args = parser.parse_args(argv)
    names = [c for c in args.cases.split(',') if c]
    unknown = [c for c in names if c not in CASES]
    if unknown:
        parser.error('unknown case(s) %s; known: %s' % (unknown, ', '.join(CASES)))
    if args.window <= 0 or args.warmup < 0:
        parser.error('--window must be > 0 and --warmup >= 0 [s]')
    rows = []
    for name in names:
        print('  node_cpu %s: sim.launch at real time, %.0f s warm-up, %.0f s window ...'
              % (name, args.warmup, args.window), flush=True)
        rows.append(measure_case(name, CASES[name], args.window, args.warmup))
    print(format_rows(rows))
    out_dir = os.path.dirname(os.path.abspath(args.out))
    os.makedirs(out_dir, exist_ok=True)
    with open(args.out, 'w') as stream:
        json.dump(rows, stream, indent=1)
    print('wrote %s' % args.out)
    return 0


if __name__ == '__main__':
    sys.exit(main())
