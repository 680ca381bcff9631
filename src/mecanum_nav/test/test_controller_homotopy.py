"""The K-candidate MPC (homotopy_candidates > 1): with K = 1 it is the paper's controller; with
K = 3 it solves warm starts in other topologies near obstacles, applies the best feasible one,
keeps its side through an encounter (hysteresis), and passes a slow obstacle the single-start
IPOPT reference trails for ever."""
import numpy as np
import pytest

from mecanum_nav import homotopy
from mecanum_nav.controller.mpc import MpcController
from mecanum_nav.controller.settings import ControllerSettings
from mecanum_nav.obstacles import ObstacleState
from mecanum_nav.navigation.modes import Mode
from mecanum_nav.offline.simulator import ClosedLoopSimulator, simulate
from mecanum_nav.runlog import compute_metrics
from mecanum_nav.scenario import load_scenario


def test_one_candidate_is_the_papers_controller():
    controller = MpcController(ControllerSettings())
    result = controller.step([0.0, 1.0, 0.0], [2.0, 1.0, 0.0],
                             [ObstacleState(x=0.8, y=1.0, radius=0.1)])
    assert result.candidates == [] and result.topology == ''


def test_candidates_are_solved_only_near_obstacles():
    controller = MpcController(ControllerSettings(homotopy_candidates=3, homotopy_trigger_m=0.5))
    far = controller.step([0.0, 1.0, 0.0], [2.0, 1.0, 0.0],
                          [ObstacleState(x=2.0, y=2.4, radius=0.1)])
    assert far.candidates == [] and far.topology == ''


def test_alternatives_in_turn_one_per_step_none_on_the_cold_start():
    controller = MpcController(ControllerSettings(homotopy_candidates=3))
    # a person standing on the line (a mover: the candidates are topologies around movers)
    obstacle = [ObstacleState(x=0.8, y=1.0, radius=0.1, id=7, is_static=False)]
    first = controller.step([0.0, 1.0, 0.0], [2.0, 1.0, 0.0], obstacle)
    assert len(first.candidates) == 1      # the cold start solves the own plan only
    seen, state = set(), np.array([0.0, 1.0, 0.0])
    # (a new topology's first solve may stop at the alternatives' working-set limit: 'failed')
    for _ in range(10):
        result = controller.step(state, [2.0, 1.0, 0.0], obstacle)
        assert len(result.candidates) == 2   # the own plan and one alternative
        assert result.iterations >= 2
        seen.update(label for label, _, _, _ in result.candidates)
        applied = [c for c in result.candidates if c[0] == result.topology][0]
        assert applied[2], 'the applied candidate is feasible'
        state = result.X[1]
    # Both sides of the obstacle and waiting were looked at (labels: side, obstacle id).
    assert {'left 7', 'right 7'} <= seen
    assert len(result.candidates) == 2


def test_ipopt_single_start_trails_a_slow_obstacle_the_candidates_pass_it():
    # The paper's platform: instant velocity changes (no wheel-rate rows). Under a 60 rad/s^2
    # wheel-rate limit the single start happens to pass this obstacle too (8.2 s).
    scenario = load_scenario('slow_obstacle_ahead')
    # The single start also without the escape with foresight (whose warm start on the first
    # step, where the cold guess runs into the obstacle, already leads past it).
    single = compute_metrics(simulate(scenario, homotopy_candidates=1, solver='ipopt',
                                      max_wheel_accel=0.0, escape_lookahead_s=0.0), scenario)
    multi = compute_metrics(simulate(scenario, homotopy_candidates=3, solver='ipopt',
                                     max_wheel_accel=0.0), scenario)
    assert multi['reached'] and multi['collisions'] == 0
    assert multi['min_clearance_m'] >= scenario.controller.d_safe - 0.005
    assert single['time_to_goal_s'] is None or single['time_to_goal_s'] > 30.0
    assert multi['time_to_goal_s'] < 12.0


@pytest.mark.parametrize('name', ['slow_obstacle_ahead', 'head_on', 'two_crossers'])
def test_production_backend_with_candidates_reaches_safely_without_chattering(name):
    scenario = load_scenario(name)
    labels = []

    simulator = ClosedLoopSimulator(scenario, homotopy_candidates=3, commands=True)
    log = simulator.run()
    metrics = compute_metrics(log, scenario)
    # the pass itself: until the navigator first reports the goal reached (then it holds, and
    # yields to the obstacle arriving at the goal)
    for command in simulator.commands:
        if command.mode == Mode.GOAL_REACHED:
            break
        if command.result is not None and command.result.topology:
            labels.append(command.result.topology)
    assert metrics['reached'] and metrics['collisions'] == 0, metrics
    assert metrics['min_clearance_m'] >= scenario.controller.d_safe - 0.005
    assert labels, 'an obstacle came near the plan: candidates were solved'
    # Per obstacle, the side it is passed on changes at most once (left <-> right; waiting aside).
    for obstacle in {label.split()[1] for label in labels}:
        sides = [label.split()[0] for label in labels if label.split()[1] == obstacle
                 and not label.startswith('wait')]
        switches = sum(1 for a, b in zip(sides, sides[1:]) if a != b)
        assert switches <= 1, (obstacle, sides)


def test_settings_validate_candidate_fields():
    with pytest.raises(ValueError, match='homotopy_candidates'):
        ControllerSettings(homotopy_candidates=0).validate()
    with pytest.raises(ValueError, match='homotopy_hysteresis'):
        ControllerSettings(homotopy_hysteresis=-0.1).validate()
    assert np.isfinite(ControllerSettings(homotopy_candidates=8).validate().homotopy_trigger_m)


PAPER_SCENARIOS = ('setpoint_free', 'setpoint_moving', 'setpoint_static', 'square_free',
                   'square_static', 'square_static_moving')


@pytest.mark.parametrize('name', PAPER_SCENARIOS)
def test_paper_scenarios_with_path_layer_and_candidates_still_reach_safely(name):
    """The paper's scenarios run the paper's controller; with the path layer (set-point ones: the
    square ones track their own path) and K = 3 they still reach their goals safely."""
    scenario = load_scenario(name)
    simulator = ClosedLoopSimulator(scenario, use_path_layer=scenario.is_setpoint,
                                    homotopy_candidates=3)
    metrics = compute_metrics(simulator.run(), scenario)
    assert metrics['reached'] and metrics['collisions'] == 0, metrics
    if scenario.obstacles_at(0.0):
        assert metrics['min_clearance_m'] >= scenario.controller.d_safe - 0.005
    if name == 'setpoint_free':
        # no detour where the straight line to the goal is free: one straight piece
        plan = simulator.path_layer.status.plan
        assert len(plan.path.pieces) == 1 and plan.message.startswith('straight line')


def _pass(y, x_from=-0.6, x_to=0.6, n=21):
    """A plan along y from x_from to x_to (past a mover standing at the origin if |y| is small)."""
    return np.column_stack([np.linspace(x_from, x_to, n), np.full(n, y), np.zeros(n)])


def test_topology_switches_count_a_real_back_and_forth_and_no_label_artefacts():
    controller = MpcController(ControllerSettings(homotopy_candidates=3))
    rows = np.array([[0.0, 0.0, 0.0, 0.0, 0.1]])     # a mover standing at the origin, id 11
    d = np.array([1.0, 0.0])

    def applied(X):
        controller._count_switch(X, rows, [0], [11], d)
        return controller.topology_switches

    # Passing it left (y = +0.3, swept ~ -2.3 rad), right, left: two switches.
    assert [applied(_pass(y)) for y in (0.3, -0.3, 0.3)] == [0, 1, 2]
    controller.reset()
    assert applied(_pass(0.3)) == 0
    # Label artefacts between a left pass and a right one: a plan that stops 0.45 m short of the
    # mover 5 cm to its right (side_of: RIGHT), and creeping 1 cm back and forth 0.3 m to its
    # right (side_of: RIGHT, then LEFT) have no committed side: only the real right pass counts.
    artefacts = [_pass(-0.05, -1.0, -0.45), _pass(-0.3, 0.0, 0.01), _pass(-0.3, 0.01, 0.0)]
    assert [homotopy.side_of(X, rows[0], 0.1, d) for X in artefacts] == [
        homotopy.RIGHT, homotopy.RIGHT, homotopy.LEFT]
    assert [applied(X) for X in artefacts] == [0, 0, 0]
    assert applied(_pass(-0.3)) == 1
    # The mover leaves the threat set (nothing within homotopy_trigger_m: the step forgets the
    # sides), and is passed on the other side when it comes back: a new encounter, no switch.
    far = [ObstacleState(x=2.0, y=2.4, radius=0.1, id=11, is_static=False)]
    controller.step([0.0, 1.0, 0.0], [2.0, 1.0, 0.0], far)
    assert applied(_pass(0.3)) == 1
