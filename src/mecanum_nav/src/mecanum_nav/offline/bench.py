"""Benchmark of the MPC-DCBF solver back-ends (`make bench`, `rosrun mecanum_nav bench`).

For every horizon N, obstacle count M and back-end, one closed loop on the exact kinematics: a
set-point task (0, 0, 0) -> (2, 2, 0) in the 3 x 3 m arena among a fixed, seeded mix of static and
moving obstacles (the first M of one list of 8). Per configuration: per-step time of the whole
MpcController.step() call (mean, p50, p95, max in ms), steps over the 50 ms deadline, closed-loop
minimum physical clearance (centre distance minus both radii) and whether the goal was reached
(position error <= 2 cm, heading error <= 2 deg). Prints a table and writes a JSON list with
fields solver, N, M, mean_ms, p50_ms, p95_ms, max_ms, deadline_misses, min_clearance_m, reached
(plus the same percentiles in process CPU time, cpu_p50_ms, cpu_p95_ms, cpu_max_ms, which other
load on the machine inflates less; steps, fallbacks, mean_iterations, max_iterations (most QP
solves in one step: the re-centred iterations a slack on the applied step triggers show here),
extra_iterations (QP solves beyond the settings' max_iterations, summed over the run),
unsafe_steps (steps whose applied input violates the D-CBF: safety 'unsafe'), time_to_goal_s). Then the same
task through ``Navigator.step`` at N = 20, M = 4 (a bare goal with K = 1, and a clicked goal
with the path layer and the candidates): rows of kind 'navigator' with the navigator's own time
per step beyond the controller (overhead_p50_ms, overhead_p95_ms, overhead_max_ms). Last, rows
of kind 'scene' (``scene_case``, ``--scenes``, ``--scenes-only``): the whole offline closed loop
of a shipped scenario (default ``furnished_room``, 30 static + 5 moving obstacles) with the
step time of ``Navigator.step`` and its controller / navigator shares.
"""
import argparse
import gc
import json
import math
import os
import sys
import time

import numpy as np

from mecanum_nav.controller.solvers import available_solvers

from mecanum_nav.controller.mpc import MpcController

from mecanum_nav.controller.settings import ControllerSettings

from mecanum_nav.obstacles import ObstacleState
from mecanum_nav.model import angle_difference, step_kinematics

START = np.array([0.0, 0.0, 0.0])
GOAL = np.array([2.0, 2.0, 0.0])
DEADLINE_S = 0.05
SEED = 20240611
GOAL_TOLERANCE_M = 0.02
GOAL_TOLERANCE_RAD = math.radians(2.0)
NAVIGATOR_OVERHEAD_TARGET_MS = 0.1   # issue target: the navigator's own time per step, p50


def bench_obstacles(seed=SEED, count=8):
    """The fixed obstacle list: even indices static near the start-goal diagonal, odd ones moving
    across it at 0.05-0.12 m/s. Each obstacle's safety circle leaves the start and goal free."""
    rng = np.random.default_rng(seed)
    defaults = ControllerSettings()   # robot radius (the robot description) + d_safe
    inflation = defaults.robot_radius + defaults.d_safe
    obstacles = []
    while len(obstacles) < count:
        i = len(obstacles)
        radius = float(rng.uniform(0.05, 0.10))
        if i % 2 == 0:
            s = rng.uniform(0.3, 0.75)
            offset = rng.uniform(-0.25, 0.25)
            x, y = 2.0 * s - offset / math.sqrt(2), 2.0 * s + offset / math.sqrt(2)
            vx = vy = 0.0
        else:
            s = rng.uniform(0.25, 0.75)
            cx, cy = 2.0 * s, 2.0 * s
            speed = rng.uniform(0.05, 0.12)
            direction = rng.choice([-1.0, 1.0])
            # Starts 0.8 m off the diagonal and crosses it perpendicularly after ~7-16 s.
            nx, ny = direction / math.sqrt(2), -direction / math.sqrt(2)
            x, y = cx - 0.8 * nx, cy - 0.8 * ny
            vx, vy = speed * nx, speed * ny
        clear = True
        for p in (START[:2], GOAL[:2]):
            if math.hypot(x - p[0], y - p[1]) < inflation + radius + 0.15:
                clear = False
        for o in obstacles:
            if o.is_static and vx == 0.0 and math.hypot(x - o.x, y - o.y) < o.radius + radius + 0.1:
                clear = False
        if clear:
            obstacles.append(ObstacleState(x, y, vx, vy, radius, id=10 + i, is_static=(vx == 0.0)))
    return obstacles


def obstacles_at(obstacles, t):
    return [ObstacleState(o.x + o.vx * t, o.y + o.vy * t, o.vx, o.vy, o.radius, o.id, o.is_static)
            for o in obstacles]


def run_case(solver, N, M, steps, seed=SEED, settings_overrides=None):
    """One closed loop; returns the result row (dict)."""
    overrides = dict(settings_overrides or {})
    settings = ControllerSettings(solver=solver, N=N, max_obstacles=max(M, 1), **overrides)
    controller = MpcController(settings)
    all_obstacles = bench_obstacles(seed)[:M]
    x = START.copy()
    times, cpu_times, iterations, fallbacks, unsafe = [], [], [], 0, 0
    solver_times, candidate_times = [], []
    min_clearance = math.inf
    time_to_goal = None
    gc.collect()
    for i in range(steps):
        t = i * settings.Ts
        obs = obstacles_at(all_obstacles, t)
        for o in obs:
            min_clearance = min(min_clearance, math.hypot(x[0] - o.x, x[1] - o.y)
                                - settings.robot_radius - o.radius)
        x_ref = np.tile(GOAL, (N + 1, 1))
        res = controller.step(x, x_ref, obs)
        times.append(res.solve_time)
        cpu_times.append(res.cpu_time)
        iterations.append(res.iterations)
        solver_times.append(res.solver_time)
        candidate_times.append(res.candidates_time)
        fallbacks += res.fallback is not None
        unsafe += res.safety == 'unsafe'
        x = step_kinematics(x, res.u, settings.Ts)
        at_goal = (np.linalg.norm(x[:2] - GOAL[:2]) <= GOAL_TOLERANCE_M and
                   abs(angle_difference(x[2], GOAL[2])) <= GOAL_TOLERANCE_RAD)
        if at_goal and time_to_goal is None:
            time_to_goal = (i + 1) * settings.Ts
        if at_goal and np.linalg.norm(res.u) < 1e-3:
            break  # parked: the rest of the run would only repeat trivial solves
    for o in obstacles_at(all_obstacles, len(times) * settings.Ts):
        min_clearance = min(min_clearance, math.hypot(x[0] - o.x, x[1] - o.y)
                            - settings.robot_radius - o.radius)
    ms = 1e3 * np.asarray(times)
    reached = bool(np.linalg.norm(x[:2] - GOAL[:2]) <= GOAL_TOLERANCE_M and
                   abs(angle_difference(x[2], GOAL[2])) <= GOAL_TOLERANCE_RAD)
    return {'solver': solver, 'N': N, 'M': M, 'K': settings.homotopy_candidates,
            'mean_ms': round(float(np.mean(ms)), 4), 'p50_ms': round(float(np.percentile(ms, 50)), 4),
            'p95_ms': round(float(np.percentile(ms, 95)), 4), 'max_ms': round(float(np.max(ms)), 4),
            'deadline_misses': int(np.sum(ms > 1e3 * DEADLINE_S)),
            'min_clearance_m': round(float(min_clearance), 5), 'reached': reached,
            'cpu_p50_ms': round(float(np.percentile(1e3 * np.asarray(cpu_times), 50)), 4),
            'cpu_p95_ms': round(float(np.percentile(1e3 * np.asarray(cpu_times), 95)), 4),
            'cpu_max_ms': round(float(np.max(1e3 * np.asarray(cpu_times))), 4),
            'steps': len(times), 'fallbacks': int(fallbacks),
            'mean_iterations': round(float(np.mean(iterations)), 3),
            'max_iterations': int(np.max(iterations)),
            'extra_iterations': int(np.sum(np.maximum(np.asarray(iterations)
                                                      - settings.max_iterations, 0)))
            if solver != 'ipopt' else 0,
            'unsafe_steps': int(unsafe),
            'time_to_goal_s': time_to_goal,
            'profile_ms': step_profile(controller.backend, times, solver_times, iterations,
                                       candidate_times)}


PROFILE_PHASES = ('qp_data', 'qp_solve', 'rollout_check', 'candidates', 'glue')
"""Where a step's time goes (mean per step [ms], profile_ms of a result row): building the QP data
(the data Function), solving the QP (the conic solver inside the fused iteration; IPOPT's whole
solve for ipopt), the nonlinear rollout / D-CBF check of each solution (the post Function), the
homotopy candidates' own Python (guesses, scoring, choice; their solves are in the phases
before), and the rest of MpcController.step (input checks, slots, guesses, result)."""


def step_profile(backend, times, solver_times, iterations, candidate_times):
    """Mean time per step of each PROFILE_PHASES phase [ms] (and 'total'). The fused SCP
    iteration is one CasADi call, timed as a whole in solver_time; its data and rollout-check
    parts are the component Functions' own evaluation times (backend.component_times) times
    the QPs solved, and the QP solve is the remainder."""
    steps = max(len(times), 1)
    parts = backend.component_times()
    qps = float(np.sum(iterations)) if parts else 0.0
    data = qps * parts.get('qp_data', 0.0)
    check = qps * parts.get('rollout_check', 0.0)
    solver = float(np.sum(solver_times))
    candidates = float(np.sum(candidate_times))
    total = float(np.sum(times))
    values = {'qp_data': data, 'qp_solve': max(solver - data - check, 0.0),
              'rollout_check': check, 'candidates': candidates,
              'glue': max(total - solver - candidates, 0.0), 'total': total}
    return {name: round(1e3 * value / steps, 4) for name, value in values.items()}


def format_profile(rows):
    """The profile_ms of each row as a table (mean ms per step and share of the step)."""
    lines = ['%-8s %3s %2s %1s ' % ('solver', 'N', 'M', 'K') + ' '.join(
        '%15s' % name for name in PROFILE_PHASES) + ' %8s' % 'total']
    for r in rows:
        prof = r.get('profile_ms')
        if not prof:
            continue
        total = max(prof['total'], 1e-12)
        lines.append('%-8s %3d %2d %1d ' % (r['solver'], r['N'], r['M'], r.get('K', 1)) + ' '.join(
            '%7.3f (%4.0f%%)' % (prof[name], 100.0 * prof[name] / total)
            for name in PROFILE_PHASES) + ' %8.3f' % prof['total'])
    return '\n'.join(lines)


def navigator_case(solver, N, M, steps, seed=SEED, path_layer=False, K=1):
    """The same set-point task through ``Navigator.step`` (what mpc_dcbf and the offline loop
    call): per step, the navigator's own time beyond the controller's ``step`` (obstacle-set
    policy, staleness, mode machine, path layer, goal watch). Returns a row with kind
    'navigator'."""
    from mecanum_nav.navigation.navigator import Navigator, ObstacleReport, PoseEstimate
    from mecanum_nav.offline.simulator import navigator_settings
    settings = ControllerSettings(solver=solver, N=N, max_obstacles=max(M, 1),
                                  homotopy_candidates=K)
    navigator = Navigator(MpcController(settings), navigator_settings(
        path_layer={'enabled': bool(path_layer)}, goal_homotopy_candidates=K))
    all_obstacles = bench_obstacles(seed)[:M]
    x = START.copy()
    navigator.step(0.0, PoseEstimate(0.0, x), ObstacleReport(0.0, 0.0, all_obstacles))
    navigator.submit_goal(0.0, GOAL)
    totals, overheads, modes = [], [], set()
    gc.collect()
    for i in range(1, steps + 1):
        t = i * settings.Ts
        obs = obstacles_at(all_obstacles, t)
        start = time.perf_counter()
        command = navigator.step(t, PoseEstimate(t, x), ObstacleReport(t, t, obs))
        total = time.perf_counter() - start
        totals.append(total)
        overheads.append(total - (command.result.solve_time if command.result is not None
                                  else 0.0))
        modes.add(command.mode.label)
        x = step_kinematics(x, command.twist, settings.Ts)
    ms, over = 1e3 * np.asarray(totals), 1e3 * np.asarray(overheads)
    return {'kind': 'navigator', 'solver': solver, 'N': N, 'M': M, 'K': K,
            'path_layer': bool(path_layer), 'steps': steps,
            'step_p50_ms': round(float(np.percentile(ms, 50)), 4),
            'step_p95_ms': round(float(np.percentile(ms, 95)), 4),
            'overhead_p50_ms': round(float(np.percentile(over, 50)), 4),
            'overhead_p95_ms': round(float(np.percentile(over, 95)), 4),
            'overhead_max_ms': round(float(np.max(over)), 4),
            'reached': 'goal reached' in modes}


# --------------------------------------------------------------- scene rows (issue 19)

SCENES = ('furnished_room',)
"""Shipped scenarios benched as a whole closed loop (``--scenes``)."""
SCENE_STEP_P95_TARGET_MS = 5.0   # issue 19: a 30 + 5 obstacle room, step time p95


def scene_case(name):
    """The shipped scenario ``name``'s offline closed loop (``ClosedLoopSimulator``: the
    navigator the node runs, its default K and slots): per control step the wall time of
    ``Navigator.step`` (p50, p95, max), the controller's share (``MpcController.step``) and the
    navigator's own beyond it (obstacle policy, threat ranking, path layer), and the planner's
    time for the scenario's first plan. Returns a row with kind 'scene'."""
    from mecanum_nav.offline.simulator import ClosedLoopSimulator
    from mecanum_nav.planning.visibility import PathPlanner
    from mecanum_nav.runlog import compute_metrics
    from mecanum_nav.scenario import load_scenario
    scenario = load_scenario(name)
    simulator = ClosedLoopSimulator(scenario, commands=True)
    gc.collect()
    log = simulator.run()
    metrics = compute_metrics(log, scenario)
    step = 1e3 * np.asarray([w for w, c in zip(log.wall_time, simulator.commands)
                             if c.result is not None and np.isfinite(w)])
    solve = 1e3 * np.asarray([c.result.solve_time for c in simulator.commands
                              if c.result is not None])
    own = step - solve
    c = scenario.controller
    plan_ms = math.nan
    if scenario.uses_planner:
        planner = PathPlanner(c.arena, c.robot_radius, c.d_safe, scenario.planner.clearance_margin_m)
        begin = time.perf_counter()
        planner.plan(scenario.start, scenario.goal, scenario.static_obstacles)
        plan_ms = 1e3 * (time.perf_counter() - begin)

    def pct(values, q):
        return round(float(np.percentile(values, q)), 3)
    return {'kind': 'scene', 'scenario': name, 'solver': c.solver, 'N': c.N,
            'M': c.max_obstacles, 'K': c.homotopy_candidates,
            'static': len(scenario.static_obstacles), 'moving': len(scenario.moving_obstacles),
            'steps': int(len(step)), 'step_p50_ms': pct(step, 50), 'step_p95_ms': pct(step, 95),
            'step_max_ms': round(float(step.max()), 3), 'controller_p50_ms': pct(solve, 50),
            'controller_p95_ms': pct(solve, 95), 'navigator_p50_ms': pct(own, 50),
            'navigator_p95_ms': pct(own, 95), 'navigator_max_ms': round(float(own.max()), 3),
            'plan_ms': round(plan_ms, 3), 'reached': bool(metrics['reached']),
            'collisions': int(metrics['collisions']),
            'min_clearance_m': round(float(metrics['min_clearance_m']), 4)}


def format_scene_table(rows):
    """The scene rows as a table, with the step-time target of each."""
    head = ('scenario', 'static', 'moving', 'M', 'K', 'steps', 'p50_ms', 'p95_ms', 'max_ms',
            'ctl_p50', 'ctl_p95', 'nav_p50', 'nav_p95', 'nav_max', 'plan_ms', 'reached', 'coll',
            'clear_m', 'p95<=5ms')
    lines = ['%-16s %6s %6s %2s %1s %5s %7s %7s %7s %7s %7s %7s %7s %7s %7s %7s %4s %7s %8s' % head]
    for r in rows:
        lines.append('%-16s %6d %6d %2d %1d %5d %7.2f %7.2f %7.1f %7.2f %7.2f %7.3f %7.3f %7.2f '
                     '%7.1f %7s %4d %7.4f %8s'
                     % (r['scenario'], r['static'], r['moving'], r['M'], r['K'], r['steps'],
                        r['step_p50_ms'], r['step_p95_ms'], r['step_max_ms'],
                        r['controller_p50_ms'], r['controller_p95_ms'], r['navigator_p50_ms'],
                        r['navigator_p95_ms'], r['navigator_max_ms'], r['plan_ms'],
                        'yes' if r['reached'] else 'no', r['collisions'], r['min_clearance_m'],
                        'ok' if r['step_p95_ms'] <= SCENE_STEP_P95_TARGET_MS else 'MISSED'))
    return '\n'.join(lines)


def scene_rows(names):
    """Run and print the scene rows of ``names`` (``--scenes``); returns the rows."""
    rows = [scene_case(name) for name in names]
    if rows:
        print()
        print('closed loop of shipped scenarios (Navigator.step per control step; ctl: the '
              'controller, nav: the navigator beyond it; plan: first plan):')
        print(format_scene_table(rows))
    return rows


def format_table(rows):
    head = ('solver', 'N', 'M', 'K', 'mean_ms', 'p50_ms', 'p95_ms', 'max_ms', 'misses', 'clear_m',
            'reached', 'cpu_p50', 'cpu_p95', 'cpu_max', 'steps', 'fallb', 'iters', 'maxit',
            'extra', 'unsafe')
    lines = ['%-8s %3s %2s %1s %8s %8s %8s %8s %6s %8s %7s %8s %8s %8s %5s %5s %6s %5s %5s %6s' % head]
    for r in rows:
        lines.append('%-8s %3d %2d %1d %8.3f %8.3f %8.3f %8.3f %6d %8.4f %7s %8.3f %8.3f %8.3f %5d %5d '
                     '%6.2f %5d %5d %6d'
                     % (r['solver'], r['N'], r['M'], r.get('K', 1), r['mean_ms'], r['p50_ms'],
                        r['p95_ms'],
                        r['max_ms'], r['deadline_misses'], r['min_clearance_m'],
                        'yes' if r['reached'] else 'no', r['cpu_p50_ms'], r['cpu_p95_ms'],
                        r['cpu_max_ms'], r['steps'], r['fallbacks'], r['mean_iterations'],
                        r['max_iterations'], r['extra_iterations'], r['unsafe_steps']))
    return '\n'.join(lines)


def markdown_table(rows):
    """The result rows as a Markdown table (for the README)."""
    lines = ['| solver | N | M | K | mean ms | p50 ms | p95 ms | max ms | misses > 50 ms | min clearance m '
             '| reached | CPU p50 ms | CPU max ms | QPs/step |',
             '|---|---|---|---|---|---|---|---|---|---|---|---|---|---|']
    for r in rows:
        lines.append('| %s | %d | %d | %d | %.2f | %.2f | %.2f | %.1f | %d | %.4f | %s | %.2f | %.1f | %s |' % (
            r['solver'], r['N'], r['M'], r.get('K', 1), r['mean_ms'], r['p50_ms'], r['p95_ms'],
            r['max_ms'],
            r['deadline_misses'], r['min_clearance_m'], 'yes' if r['reached'] else 'no',
            r['cpu_p50_ms'], r['cpu_max_ms'],
            '%.2f' % r['mean_iterations'] if r['solver'] != 'ipopt' else '-'))
    return '\n'.join(lines)


TARGETS = {'p50_ms': 0.5, 'p95_ms': 1.2, 'p50_ms_M8': 0.8, 'p95_ms_K3': 2.5, 'speedup': 20.0}
"""Issue 22's targets for the production back-end at N = 20 [ms]: M = 4, K = 1 p50 and p95;
M = 8 p50; the clicked-goal configuration (K = 3) p95; and at least this many times IPOPT's p50
in the same run, with the same minimum clearance."""


def target_check(rows, production, N=20, M=4):
    """Lines stating whether the production back-end meets TARGETS at N (M = 4 and 8, K = 1 and
    each K > 1 benched)."""
    def find(solver, K=1, obstacles=M):
        for r in rows:
            if r['solver'] == solver and r['N'] == N and r['M'] == obstacles and \
                    r.get('K', 1) == K:
                return r
        return None
    lines = []
    for r in rows:
        if r['solver'] == production and r['N'] == N and r['M'] == M and r.get('K', 1) > 1:
            lines += ['targets for %s at N=%d, M=%d with K=%d candidates:' % (
                production, N, M, r['K'])] + ['  [%s] %s' % ('ok' if ok else 'MISSED', text)
                                              for text, ok in (
                ('p95 <= %.1f ms (%.3f)' % (TARGETS['p95_ms_K3'], r['p95_ms']),
                 r['p95_ms'] <= TARGETS['p95_ms_K3']),
                ('no deadline miss', r['deadline_misses'] == 0))]
    prod, ref = find(production), find('ipopt')
    if prod is None:
        return ['targets: no %s run at N=%d, M=%d' % (production, N, M)]
    checks = [('p50 <= %.1f ms (%.3f)' % (TARGETS['p50_ms'], prod['p50_ms']),
               prod['p50_ms'] <= TARGETS['p50_ms']),
              ('p95 <= %.1f ms (%.3f)' % (TARGETS['p95_ms'], prod['p95_ms']),
               prod['p95_ms'] <= TARGETS['p95_ms']),
              ('no deadline miss', prod['deadline_misses'] == 0)]
    eight = find(production, obstacles=8)
    if eight is not None:
        checks.append(('M = 8: p50 <= %.1f ms (%.3f)' % (TARGETS['p50_ms_M8'], eight['p50_ms']),
                       eight['p50_ms'] <= TARGETS['p50_ms_M8']))
    if ref is not None:
        speedup = ref['p50_ms'] / max(prod['p50_ms'], 1e-9)
        checks.append(('>= %.0fx faster than IPOPT (p50: %.1fx; CPU time p50: %.1fx)' % (
            TARGETS['speedup'], speedup, ref['cpu_p50_ms'] / max(prod['cpu_p50_ms'], 1e-9)),
            speedup >= TARGETS['speedup']))
        checks.append(('clearance >= IPOPT (%.4f vs %.4f m)' % (
            prod['min_clearance_m'], ref['min_clearance_m']),
            prod['min_clearance_m'] >= ref['min_clearance_m'] - 1e-6))
    return ['targets for %s at N=%d, M=%d:' % (production, N, M)] + [
        '  [%s] %s' % ('ok' if ok else 'MISSED', text) for text, ok in checks] + lines


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--out', default=os.path.join('bench', 'results.json'),
                        help='JSON output file (default bench/results.json)')
    parser.add_argument('--solvers', default=None,
                        help='comma-separated back-ends (default: all available: %s)'
                        % ','.join(available_solvers()))
    parser.add_argument('--horizons', default='10,20,40', help='N values (default 10,20,40)')
    parser.add_argument('--obstacles', default='1,4,8', help='M values (default 1,4,8)')
    parser.add_argument('--steps', type=int, default=200,
                        help='closed-loop steps per run (default 200 = 20 s; a run ends early once '
                        'the robot is parked at the goal)')
    parser.add_argument('--ipopt-steps', type=int, default=None,
                        help='steps for IPOPT runs (default: same as --steps)')
    parser.add_argument('--seed', type=int, default=SEED, help='obstacle seed')
    parser.add_argument('--candidates', default='3',
                        help='homotopy candidate counts K > 1 also benched for the production '
                        'back-end at N=20, M=4 (default 3, the goal default of mpc_dcbf; '
                        "'' for none)")
    parser.add_argument('--markdown', action='store_true', help='also print a Markdown table')
    parser.add_argument('--scenes', default=','.join(SCENES),
                        help="shipped scenarios benched as a whole closed loop (default %s; '' "
                        "for none)" % ','.join(SCENES))
    parser.add_argument('--scenes-only', action='store_true',
                        help='only the scene rows (no solver or navigator runs)')
    args = parser.parse_args(argv)
    try:
        solvers = args.solvers.split(',') if args.solvers else available_solvers()
        horizons = [int(v) for v in args.horizons.split(',')]
        counts = [int(v) for v in args.obstacles.split(',')]
        candidate_counts = [int(v) for v in args.candidates.split(',') if v.strip()]
    except ValueError as exc:
        parser.error(str(exc))
    unknown = [s for s in solvers if s not in available_solvers()]
    if unknown:
        parser.error('unknown solver(s) %s; available: %s' % (unknown, available_solvers()))
    scenes = [v.strip() for v in args.scenes.split(',') if v.strip()]
    if args.scenes_only:
        print(json.dumps(scene_rows(scenes), indent=1))
        return 0
    rows = []
    t0 = time.time()
    for N in horizons:
        for M in counts:
            for solver in solvers:
                steps = args.ipopt_steps if (solver == 'ipopt' and args.ipopt_steps) else args.steps
                row = run_case(solver, N, M, steps, seed=args.seed)
                rows.append(row)
                print('  %-8s N=%-3d M=%d  p50 %8.3f ms  max %8.3f ms  clearance %.4f m  %s'
                      '  (%.0f s elapsed)' % (solver, N, M, row['p50_ms'], row['max_ms'],
                                             row['min_clearance_m'],
                                             'reached' if row['reached'] else 'NOT reached',
                                             time.time() - t0), flush=True)
    for K in candidate_counts:
        if K > 1 and 20 in horizons and 4 in counts:
            row = run_case(solvers[0], 20, 4, args.steps, seed=args.seed,
                           settings_overrides={'homotopy_candidates': K})
            rows.append(row)
            print('  %-8s N=20  M=4 K=%d  p50 %8.3f ms  p95 %8.3f ms  max %8.3f ms  clearance %.4f m'
                  '  %s' % (solvers[0], K, row['p50_ms'], row['p95_ms'], row['max_ms'],
                            row['min_clearance_m'], 'reached' if row['reached'] else 'NOT reached'),
                  flush=True)
    navigator_rows = []
    if 20 in horizons and 4 in counts:
        for path_layer, K in ((False, 1), (True, max(candidate_counts or [1]))):
            row = navigator_case(solvers[0], 20, 4, args.steps, seed=args.seed,
                                 path_layer=path_layer, K=K)
            navigator_rows.append(row)
            print('  navigator %-8s N=20 M=4 K=%d path layer %-3s  step p50 %7.3f ms  overhead '
                  'beyond the controller p50 %6.3f ms  p95 %6.3f ms  max %6.3f ms'
                  % (solvers[0], K, 'on' if path_layer else 'off', row['step_p50_ms'],
                     row['overhead_p50_ms'], row['overhead_p95_ms'], row['overhead_max_ms']),
                  flush=True)
    print()
    print(format_table(rows))
    print()
    print('profile: mean ms per step (share of the step)')
    print(format_profile(rows))
    print()
    print('\n'.join(target_check(rows, solvers[0])))
    for row in navigator_rows:
        print('navigator overhead p50 <= %.1f ms beyond the solver (K = %d, path layer %s): '
              '%.3f ms %s' % (NAVIGATOR_OVERHEAD_TARGET_MS, row['K'],
                              'on' if row['path_layer'] else 'off', row['overhead_p50_ms'],
                              'ok' if row['overhead_p50_ms'] <= NAVIGATOR_OVERHEAD_TARGET_MS
                              else 'MISSED'))
    if args.markdown:
        print()
        print(markdown_table(rows))
    navigator_rows += scene_rows(scenes)
    out_dir = os.path.dirname(os.path.abspath(args.out))
    os.makedirs(out_dir, exist_ok=True)
    with open(args.out, 'w') as f:
        json.dump(rows + navigator_rows, f, indent=1)
    print('wrote %s (%d runs, %.0f s)' % (args.out, len(rows) + len(navigator_rows),
                                          time.time() - t0))
    return 0


if __name__ == '__main__':
    sys.exit(main())
