"""The ``simulate`` tool: run a scenario offline in closed loop and write the paper's figures and metrics.

    rosrun mecanum_nav simulate SCENARIO [--controller mpc-dcbf|mpc-dc|mpc] [--solver NAME]
                                [--out DIR] [--seed S] [--noise-m STD] [--lag-s TAU] [--compare]
                                [--feed ideal|marvelmind] [--shared-avoidance shared|off]

SCENARIO is a shipped name (``rosrun mecanum_nav simulate --list``) or a YAML path. With
``--compare`` the scenario runs once per controller (MPC-DCBF, MPC-DC, unconstrained MPC) and a
Markdown table like the paper's Table III is written next to the three reports. A fleet scenario
(``robots:``) runs through ``offline.fleet`` with the same options but ``--compare`` (each applies
to every robot), ``--shared-avoidance`` choosing the fleet's mode (``offline.fleet``), and writes
the fleet's ``metrics.json`` and ``fleet_paths.png``.
"""
import argparse
import dataclasses
import json
import math
import os
import sys
import time

FEEDS = ('ideal', 'marvelmind')   # offline.feed.FEEDS (not imported: --help stays light)
CONTROLLERS = ('mpc-dcbf', 'mpc-dc', 'mpc')


def _parse_args(argv):
    parser = argparse.ArgumentParser(
        prog='simulate', description='Offline closed-loop simulation of an MPC-DCBF scenario.')
    parser.add_argument('scenario', nargs='?', help='shipped scenario name or path to a YAML file')
    parser.add_argument('--controller', choices=CONTROLLERS,
                        help="safety formulation (default: the scenario's, normally mpc-dcbf)")
    parser.add_argument('--solver', help="solver back-end (default: the scenario's); one of "
                                         "mecanum_nav.controller.solvers.available_solvers()")
    parser.add_argument('--out', help='output directory (default: ./sim_results/<scenario>)')
    parser.add_argument('--seed', type=int, help='noise seed (default: the scenario plant seed)')
    parser.add_argument('--noise-m', type=float, dest='noise_m',
                        help='robot position noise standard deviation [m] (default: the scenario\'s)')
    parser.add_argument('--lag-s', type=float, dest='lag_s',
                        help='actuator first-order time constant [s] (default: the scenario\'s)')
    parser.add_argument('--feed', choices=FEEDS, default=None,
                        help="what the navigator sees (default: the scenario's "
                        "plant.localisation, 'ideal' unless it says otherwise): 'ideal' (ground "
                        "truth plus the plant's noise, the paper's figures) or 'marvelmind' ("
                        "simulated "
                        "Marvelmind samples through the bridge's and the tracker's cores, as in "
                        "sim.launch; --seed seeds its noise)")
    parser.add_argument('--mode', choices=('shipped', 'paper'), default=None,
                        help="how a goal is run (default: as the scenario file says): 'shipped' "
                        "= what mpc_dcbf gives any goal (path layer, three homotopy "
                        "candidates), 'paper' = the paper's controller (bare goal, one candidate)")
    parser.add_argument('--shared-avoidance', choices=('shared', 'off'), default=None,
                        dest='shared_avoidance',
                        help="a fleet scenario (default: shared): 'shared' = the robots share "
                        "their plans (reciprocal share, mpc_dcbf's default), 'off' = constant-"
                        "velocity prediction of the others (the ablation)")
    parser.add_argument('--compare', action='store_true',
                        help='run mpc-dcbf, mpc-dc and mpc and write comparison.md')
    parser.add_argument('--list', action='store_true', help='list the shipped scenarios and exit')
    parser.add_argument('--quiet', action='store_true', help='no progress output')
    args = parser.parse_args(argv)
    if not args.list and not args.scenario:
        parser.error('SCENARIO is required (or --list)')
    if args.compare and args.controller:
        parser.error('--compare runs every controller; do not combine it with --controller')
    return args


class Progress(object):
    """One status line on stderr, rewritten in place on a terminal, every 10 % otherwise."""

    def __init__(self, label, stream=None, quiet=False):
        self.label, self.quiet = label, quiet
        self.stream = sys.stderr if stream is None else stream
        # self.stream, not the argument: with stream None (stderr) the argument has no isatty.
        self.tty = hasattr(self.stream, 'isatty') and self.stream.isatty()
        self.next_decile = 0  # off a terminal: print when the run reaches this many tenths
        self.min_clearance = math.inf
        self.last_print = 0.0

    def __call__(self, t, t_end, result, pose):
        if self.quiet:
            return
        fraction = min(t / t_end, 1.0) if t_end > 0 else 1.0
        now = time.monotonic()
        if self.tty and now - self.last_print < 0.1 and fraction < 1.0:
            return
        # Whole tenths (with a rounding allowance): adding 0.1 to the last fraction would drift.
        decile = int(math.floor(fraction * 10.0 + 1e-9))
        if not self.tty and decile < self.next_decile:
            return
        self.next_decile = decile + 1
        self.last_print = now
        line = ('%s %3.0f%%  t = %5.1f / %.1f s  pose (%.2f, %.2f, %.2f)  solve %.1f ms%s'
                % (self.label, 100.0 * fraction, t, t_end, pose[0], pose[1], pose[2],
                   math.nan if result is None else 1e3 * result.solve_time,
                   '  [controller not running]' if result is None else
                   '' if result.success else '  [%s]' % result.status))
        self.stream.write(('\r' + line + '   ') if self.tty else line + '\n')
        self.stream.flush()

    def done(self, metrics):
        if self.quiet:
            return
        if self.tty:
            self.stream.write('\n')
        self.stream.write('%s done: reached %s, final error %.3f m / %.2f deg, min clearance %s m, '
                          'collisions %d, solve p50 %s ms\n'
                          % (self.label, metrics['reached'], metrics['final_position_error_m'],
                             metrics['final_heading_error_deg'],
                             'n/a' if metrics['min_clearance_m'] is None
                             else '%.3f' % metrics['min_clearance_m'],
                             metrics['collisions'], metrics['solve_time_p50_ms']))
        self.stream.flush()


def run_one(scenario, out_dir, controller=None, solver=None, plant=None, quiet=False,
            feed=None, seed=None):
    """Simulate once and write the report; returns the metrics dictionary (with the run's
    ``outcome``, ``mission.run_outcome``)."""
    from mecanum_nav.offline.report import write_report
    from mecanum_nav.offline.simulator import ClosedLoopSimulator
    overrides = {}
    if controller:
        overrides['controller'] = controller
    if solver:
        overrides['solver'] = solver
    simulator = ClosedLoopSimulator(scenario, plant_settings=plant, feed=feed, seed=seed,
                                    **overrides)
    settings = simulator.settings
    progress = Progress('[%s %s/%s]' % (scenario.name, settings.controller, settings.solver),
                        quiet=quiet)
    simulator.progress = progress
    log = simulator.run()
    metrics = write_report(log, simulator.judged, out_dir)
    metrics['outcome'] = simulator.outcome(metrics)
    progress.done(metrics)
    return metrics


def main(argv=None):
    """Entry point; with argv None (the executable) it exits with the status, else returns it."""
    status = run(sys.argv[1:] if argv is None else list(argv))
    if argv is None:
        sys.exit(status)
    return status


def run(argv):
    args = _parse_args(argv)
    from mecanum_nav.offline.report import write_comparison
    from mecanum_nav.scenario import load_scenario, shipped_scenarios
    if args.list:
        for name in shipped_scenarios():
            print(name)
        return 0
    try:
        scenario = load_scenario(args.scenario, mode=args.mode)
        plant = scenario.plant
        changes = {}
        if args.seed is not None:
            changes['seed'] = args.seed
        if args.noise_m is not None:
            changes['position_noise_std_m'] = args.noise_m
        if args.lag_s is not None:
            changes['actuator_time_constant_s'] = args.lag_s
        plant = dataclasses.replace(plant, **changes).validate('--seed/--noise-m/--lag-s')
        if args.solver:
            from mecanum_nav.controller.solvers import available_solvers
            if args.solver not in available_solvers():
                raise ValueError('--solver: %r is not available (available: %s)'
                                 % (args.solver, ', '.join(available_solvers())))
    except ValueError as error:
        sys.stderr.write('simulate: %s\n' % error)
        return 2
    out_dir = args.out or os.path.join('sim_results', scenario.name)
    if scenario.is_fleet:
        return run_fleet(scenario, out_dir, args, plant)
    if args.compare:
        results = []
        for controller in CONTROLLERS:
            results.append(run_one(scenario, os.path.join(out_dir, controller), controller,
                                   args.solver, plant, args.quiet, args.feed, plant.seed))
        path = write_comparison(results, scenario, out_dir)
        with open(path) as stream:
            sys.stdout.write(stream.read())
        print('wrote %s and one report per controller under %s' % (path, out_dir))
        return 0
    metrics = run_one(scenario, out_dir, args.controller, args.solver, plant, args.quiet,
                      args.feed, plant.seed)
    print(json.dumps({key: metrics[key] for key in (
        'outcome', 'reached', 'time_to_goal_s', 'final_position_error_m', 'final_heading_error_deg',
        'min_clearance_m', 'collisions', 'solve_time_p50_ms')}))
    print('wrote figures and metrics.json to %s' % out_dir)
    return 0


def run_fleet(scenario, out_dir, args, plant):
    """A fleet scenario (``robots:``): offline.fleet with the chosen feed (``--feed``, default
    the scenario's plant.localisation; ``--seed`` seeds the marvelmind feed), ``--controller``
    and ``--solver`` for every robot, ``plant`` (with --noise-m / --lag-s) for every robot's
    plant, ``--shared-avoidance`` for the fleet; writes metrics.json (the fleet's metrics) and
    fleet_paths.png."""
    if args.compare:
        sys.stderr.write('simulate: %s is a fleet scenario: --compare runs single robots '
                         '(run it once per --controller instead)\n' % scenario.name)
        return 2
    from mecanum_nav.offline.fleet import FleetSimulator
    from mecanum_nav.offline.report import plot_fleet_paths
    overrides = {}
    if args.controller:
        overrides['controller'] = args.controller
    if args.solver:
        overrides['solver'] = args.solver
    simulator = FleetSimulator(scenario, feed=args.feed, seed=plant.seed, plant_settings=plant,
                               shared_avoidance=args.shared_avoidance or 'shared', **overrides)
    if not args.quiet:
        sys.stderr.write('[%s] %d robots (%s), feed %s ...\n' % (
            scenario.name, len(scenario.robots), ', '.join(r.name for r in scenario.robots),
            simulator.feed))
    metrics = simulator.run()
    os.makedirs(out_dir, exist_ok=True)
    with open(os.path.join(out_dir, 'metrics.json'), 'w') as stream:
        json.dump(metrics, stream, indent=2)
        stream.write('\n')
    plot_fleet_paths(simulator.logs, scenario, os.path.join(out_dir, 'fleet_paths.png'))
    print(json.dumps({key: metrics[key] for key in (
        'all_reached', 'robots_arrived', 'deadlocked_robots', 'makespan_s',
        'min_robot_robot_clearance_m', 'robot_robot_collisions', 'feed',
        'shared_avoidance')}))
    print('wrote metrics.json and fleet_paths.png to %s' % out_dir)
    return 0


if __name__ == '__main__':
    main()
