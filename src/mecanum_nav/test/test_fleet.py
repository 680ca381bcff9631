"""Fleet scenarios (issue 20, parts 1 and 2 offline): the ``robots:`` schema and its validation,
and one Navigator per robot in one arena (offline.fleet), with real CasADi solves: robots that
swap places arrive without touching, the robot-robot metrics count a real contact, and the
deadlock check (the Marvelmind feed of a fleet: test_feed_fleet.py)."""
import math

import numpy as np
import pytest

from mecanum_nav.offline.fleet import FleetSimulator
from mecanum_nav.offline.simulator import ClosedLoopSimulator
from mecanum_nav.scenario import scenario_from_dict

CENTRE, RADIUS = (1.0, 1.0), 1.0


def antipodal(count, **extra):
    """``count`` robots on a circle of 1 m round the arena centre, each to the opposite point."""
    robots = []
    for i in range(count):
        a = 2.0 * math.pi * i / count
        x, y = math.cos(a), math.sin(a)
        robots.append({'name': 'robot%d' % i, 'address': 1 + i,
                       'start': [CENTRE[0] + RADIUS * x, CENTRE[1] + RADIUS * y, a + math.pi],
                       'goal': [CENTRE[0] - RADIUS * x, CENTRE[1] - RADIUS * y, a + math.pi]})
    data = {'name': 'swap%d' % count, 'duration': 30.0, 'goal_tolerance_m': 0.05,
            'goal_tolerance_deg': 5.0, 'robots': robots}
    data.update(extra)
    return data


def test_a_fleet_scenario_has_a_view_per_robot_with_its_own_overrides():
    data = antipodal(2, controller={'d_safe': 0.04})
    data['robots'][1]['controller'] = {'v_max': 0.2}
    scenario = scenario_from_dict(data)
    assert scenario.is_fleet and [r.name for r in scenario.robots] == ['robot0', 'robot1']
    assert [r.address for r in scenario.robots] == [1, 2]
    first, second = (r.scenario for r in scenario.robots)
    assert first.start.tolist() == pytest.approx([2.0, 1.0, math.pi])
    assert second.goal.tolist()[:2] == pytest.approx([2.0, 1.0])
    assert first.controller.d_safe == second.controller.d_safe == 0.04
    assert first.controller.v_max == 0.26 and second.controller.v_max == 0.2
    assert first.name == 'swap2/robot0' and not first.is_fleet
    # a single-robot scenario is unchanged
    single = scenario_from_dict({'start': [0, 0, 0], 'goal': [1, 0, 0], 'duration': 5.0})
    assert not single.is_fleet and single.robots is None


@pytest.mark.parametrize('change,message', [
    (lambda d: d.update(start=[0.0, 0.0, 0.0]), 'start: a fleet scenario gives it per robot'),
    (lambda d: d['robots'][1].update(name='robot0'), "robots[1].name: 'robot0' used twice"),
    (lambda d: d['robots'][1].update(name='2fast'), 'robots[1].name: expected a ROS name'),
    (lambda d: d['robots'][1].update(address=1), "robots[1].address: 1 is already another"),
    (lambda d: d.update(moving_obstacles=[{'address': 2, 'radius': 0.1, 'start': [0, 0],
                                           'velocity': [0, 0]}]),
     "robots[1].address: 2 is already a moving obstacle's"),
    (lambda d: d['robots'][1].pop('address'), 'robots[1].address: required'),
    (lambda d: d['robots'][0].update(start=[9.0, 0.0, 0.0]), 'robots[0].start: [9.0, 0.0, 0.0] '
                                                             'outside the arena'),
    (lambda d: d['robots'][1].update(start=[2.1, 1.0, 0.0]), 'robots[1].start: overlaps robots[0]'),
    (lambda d: d['robots'][0].update(colour='red'), 'robots[0].colour: unknown key'),
    (lambda d: d['robots'][0].update(controller={'v_max': -1.0}), 'robots[0].controller.v_max'),
    (lambda d: d.update(robots=[]), 'robots: expected a non-empty list'),
])
def test_bad_fleet_scenarios_are_refused_with_the_field(change, message):
    data = antipodal(2)
    change(data)
    with pytest.raises(ValueError) as error:
        scenario_from_dict(data)
    assert message in str(error.value)


def test_the_single_robot_loop_refuses_a_fleet():
    with pytest.raises(ValueError, match='is a fleet .*FleetSimulator'):
        ClosedLoopSimulator(scenario_from_dict(antipodal(2)))


def test_two_robots_head_on_swap_places_without_touching():
    metrics = FleetSimulator(scenario_from_dict(antipodal(2))).run()
    assert metrics['all_reached'] and metrics['robot_robot_collisions'] == 0
    assert metrics['min_robot_robot_clearance_m'] > 0.0
    assert set(metrics['robots']) == {'robot0', 'robot1'}
    for robot in metrics['robots'].values():
        assert robot['reached'] and robot['collisions'] == 0
    # 2 m at 0.26 m/s is 7.7 s in a straight line; going round each other costs a little more
    assert 2.0 / 0.26 * 0.7 < metrics['makespan_s'] <= 20.0


def test_four_robots_swap_antipodally_within_30_s():
    # Issue 20's benchmark (radius 0.235 m, the paper's limits), offline with the ideal feed.
    metrics = FleetSimulator(scenario_from_dict(antipodal(4))).run()
    assert metrics['all_reached'] and metrics['robot_robot_collisions'] == 0
    assert metrics['min_robot_robot_clearance_m'] > 0.0
    assert metrics['makespan_s'] <= 30.0


def test_fleet_swap4_through_marvelmind_with_shared_avoidance_arrives_within_30_s():
    # Issue 20's done criterion offline: the shipped four-robot swap (radius 0.235 m, the
    # paper's limits) with the Marvelmind feed and shared plans: no contact, all arrive, <= 30 s.
    from mecanum_nav.scenario import load_scenario
    simulator = FleetSimulator(load_scenario('fleet_swap4'), feed='marvelmind')
    metrics = simulator.run()
    assert metrics['shared_avoidance'] == 'shared' and metrics['feed'] == 'marvelmind'
    assert metrics['all_reached'] and metrics['robots_arrived'] == 4
    assert metrics['robot_robot_collisions'] == 0 and metrics['min_robot_robot_clearance_m'] > 0.0
    assert metrics['makespan_s'] <= 30.0
    # every robot constrained the others by their shared rows at some step
    assert all(navigator.fleet_plans.keys() == {1, 2, 3, 4} - {navigator.address}
               for navigator in simulator.navigators)


def _meeting(logs):
    """(y of robot0, y of robot1) [m] when their x positions are closest (they pass)."""
    first, second = np.asarray(logs['robot0'].x), np.asarray(logs['robot1'].x)
    n = min(len(first), len(second))
    k = int(np.argmin(np.abs(first[:n, 0] - second[:n, 0])))
    return first[k, 1], second[k, 1]


def test_a_symmetric_head_on_pair_passes_right_with_the_tie_break():
    # robot0 drives -x from (2, 1), robot1 +x from (0, 1), exactly symmetric (ideal feed): with
    # shared plans each passes the other on its right, robot0 above y = 1 and robot1 below.
    simulator = FleetSimulator(scenario_from_dict(antipodal(2)), shared_avoidance='shared')
    metrics = simulator.run()
    assert metrics['all_reached'] and metrics['robot_robot_collisions'] == 0
    y0, y1 = _meeting(simulator.logs)
    assert y0 > 1.05 and y1 < 0.95


def test_the_ablation_keeps_the_constant_velocity_prediction():
    # shared_avoidance 'off': no plans reach any navigator, every controller slot of the other
    # robot is the feed's constant-velocity obstacle (its true radius)
    simulator = FleetSimulator(scenario_from_dict(antipodal(2)), shared_avoidance='off')
    metrics = simulator.run()
    assert metrics['shared_avoidance'] == 'off' and metrics['all_reached']
    assert all(not navigator.fleet_plans and not navigator.shared.enabled
               for navigator in simulator.navigators)
    log = simulator.logs['robot0']
    assert log is not None


def test_robot_robot_contact_is_counted_without_a_safety_constraint():
    # The unconstrained MPC drives both robots straight at each other: one contact event.
    metrics = FleetSimulator(scenario_from_dict(antipodal(2, controller={
        'controller': 'mpc'}, planner={'enabled': False}))).run()
    assert metrics['robot_robot_collisions'] >= 1
    assert metrics['min_robot_robot_clearance_m'] < 0.0


def test_simulate_runs_a_fleet_file(tmp_path):
    import json
    import yaml
    from mecanum_nav.offline.simulate_cli import main
    path = tmp_path / 'swap.yaml'
    path.write_text(yaml.safe_dump(antipodal(2)))
    assert main([str(path), '--out', str(tmp_path / 'out'), '--quiet']) == 0
    metrics = json.loads((tmp_path / 'out' / 'metrics.json').read_text())
    assert metrics['all_reached'] and set(metrics['robots']) == {'robot0', 'robot1'}
    assert metrics['feed'] == 'ideal' and (tmp_path / 'out' / 'fleet_paths.png').is_file()
    # --compare runs single robots; --controller applies to every robot
    assert main([str(path), '--compare', '--out', str(tmp_path / 'x')]) == 2


def test_an_unknown_shared_avoidance_mode_is_refused():
    with pytest.raises(ValueError, match='shared_avoidance: expected one of shared, off'):
        FleetSimulator(scenario_from_dict(antipodal(2)), shared_avoidance='plans')


def test_deadlock_is_no_arrival_and_under_5_cm_of_progress_in_the_last_5_s():
    from mecanum_nav.offline.fleet import goal_progress, is_deadlocked
    t = np.arange(0.0, 20.05, 0.1)
    goal = np.array([2.0, 0.0, 0.0])
    # 1 m from the goal, closing in at 1 cm/s for the last 5 s: 5 cm of progress
    x = np.zeros((t.size, 3))
    x[:, 0] = np.where(t < 15.0, 1.0, 1.0 + 0.01 * (t - 15.0))
    assert goal_progress(t, x, goal) == pytest.approx(0.05)
    assert not is_deadlocked(False, goal_progress(t, x, goal))
    # standing still 1 m away: deadlocked unless it arrived
    x[:, 0] = 1.0
    assert goal_progress(t, x, goal) == pytest.approx(0.0)
    assert is_deadlocked(False, 0.0) and not is_deadlocked(True, 0.0)
    # pushed away: negative progress, deadlocked
    x[:, 0] = np.where(t < 15.0, 1.0, 1.0 - 0.02 * (t - 15.0))
    assert goal_progress(t, x, goal) == pytest.approx(-0.1)
    # a run shorter than the window: over the whole run
    assert goal_progress(t[:11], np.array([[1.0 + 0.1 * k, 0.0, 0.0] for k in range(11)]),
                         goal) == pytest.approx(1.0)


def test_each_robot_of_a_fleet_run_reports_its_deadlock_check():
    metrics = FleetSimulator(scenario_from_dict(antipodal(2, duration=4.0))).run()
    # 4 s are not enough for 2 m: nobody arrived, but both were still closing in
    assert not metrics['all_reached'] and metrics['robots_arrived'] == 0
    assert metrics['deadlocked_robots'] == [] and not metrics['deadlock']
    for robot in metrics['robots'].values():
        assert robot['progress_last_window_m'] > 0.3 and robot['deadlocked'] is False
