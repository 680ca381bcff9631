"""The Marvelmind feed of a fleet (issue 20): one simulated Marvelmind system for every robot and
mover (one TDMA cycle), a host per robot (its HedgeIngest takes only its own hedgehog as the
robot, its tracker reports the other robots as moving obstacles with their radii), and two robots
swapping places through it."""
import math

import numpy as np
import pytest

from mecanum_nav.offline.feed import MarvelmindFeed, MarvelmindSystem
from mecanum_nav.offline.fleet import FleetSimulator
from mecanum_nav.offline.launch_helpers import localisation_timeout_s
from mecanum_nav.offline.simulator import MecanumPlant
from mecanum_nav.scenario import scenario_from_dict

ROBOT_RADIUS = 0.235   # ControllerSettings' default


def three_robots(**extra):
    """Three parked robots (addresses 3, 7, 9, one with a larger radius) and one mover (11)."""
    data = {'name': 'three', 'duration': 10.0, 'robots': [
        {'name': 'alpha', 'address': 3, 'start': [0.0, 0.0, 0.0], 'goal': [0.0, 2.0, 0.0]},
        {'name': 'beta', 'address': 7, 'start': [2.0, 0.0, 1.0], 'goal': [2.0, 2.0, 1.0],
         'controller': {'robot_radius': 0.3}},
        {'name': 'gamma', 'address': 9, 'start': [1.0, 2.0, -1.0], 'goal': [1.0, 0.5, 0.0]}],
        'moving_obstacles': [{'address': 11, 'radius': 0.1, 'start': [1.0, 1.0],
                              'velocity': [0.0, 0.0]}]}
    data.update(extra)
    return scenario_from_dict(data)


def stand_still(system, scenario, seconds):
    """Every robot parked at its start for ``seconds``; returns each robot's last observation."""
    plants = {r.name: MecanumPlant(r.scenario.start) for r in scenario.robots}
    seen = {}
    for k in range(int(round(seconds / 0.1))):
        t = 0.1 * k
        seen = {name: system.receivers[name].observe(t, plant) for name, plant in plants.items()}
        for n in range(10):
            for plant in plants.values():
                plant.step(np.zeros(3), 0.01, t + 0.01 * n)
            system.advance(t + 0.01 * (n + 1), {name: (plant.pose, plant.applied_twist)
                                                 for name, plant in plants.items()}, scenario)
    return seen


@pytest.fixture(scope='module')
def parked():
    scenario = three_robots()
    system = MarvelmindSystem(scenario, scenario.robots, seed=4, noise=True)
    return scenario, system, stand_still(system, scenario, 6.0)


def test_one_tdma_cycle_for_every_robot_and_mover_and_the_stale_timeout_counts_them(parked):
    scenario, system, _ = parked
    # 3 robot hedgehogs + 1 mover share 16 Hz: each robot's host fuses about a quarter of the
    # slots as its robot (6 s: about 24), the rest are tracks
    for robot in scenario.robots:
        counts = system.receivers[robot.name].ingest.counts
        assert 18 <= counts['robot_fix'] <= 26, (robot.name, counts)
    assert system.hedgehog_count == 4
    expected = localisation_timeout_s(4, 16.0)    # 3 fix periods of 0.25 s: 0.75 s
    assert expected == pytest.approx(0.75)
    assert system.stale_timeout_s == pytest.approx(expected)
    for receiver in system.receivers.values():
        assert receiver.ingest.settings.stale_timeout_s == pytest.approx(expected)


def test_each_host_takes_only_its_own_hedgehog_as_the_robot(parked):
    scenario, system, seen = parked
    for robot in scenario.robots:
        receiver = system.receivers[robot.name]
        assert set(receiver.ingest.robot_offsets) == {robot.address}
        # every other hedgehog is a track, never its own
        others = {r.address for r in scenario.robots if r.name != robot.name} | {11}
        assert set(receiver.ingest.tracks.tracks) == others
        pose, _, _ = seen[robot.name]
        assert pose is not None
        assert np.allclose(pose.state[:2], robot.scenario.start[:2], atol=0.05), robot.name


def test_each_tracker_reports_the_other_robots_with_their_radii_and_addresses(parked):
    scenario, system, seen = parked
    radius = {r.address: r.scenario.controller.robot_radius for r in scenario.robots}
    assert radius == {3: ROBOT_RADIUS, 7: 0.3, 9: ROBOT_RADIUS}
    for robot in scenario.robots:
        _, report, _ = seen[robot.name]
        by_id = {o.id: o for o in report.obstacles}
        others = [r for r in scenario.robots if r.name != robot.name]
        assert set(by_id) == {r.address for r in others} | {11}
        assert report.never_reported == []
        for other in others:
            obstacle = by_id[other.address]
            assert not obstacle.is_static
            # at the other robot's start, with its radius (plus the tracker's inflation)
            assert math.hypot(obstacle.x - other.scenario.start[0],
                              obstacle.y - other.scenario.start[1]) < 0.06
            assert radius[other.address] <= obstacle.radius <= radius[other.address] + 0.1
        assert 0.1 <= by_id[11].radius < ROBOT_RADIUS
        # the tracker's own configuration: the movers and the other robots
        config = system.receivers[robot.name].tracker.config.radius_by_address
        assert config == {**{r.address: radius[r.address] for r in others}, 11: 0.1}


def test_the_single_robot_feed_is_the_same_system_with_one_host():
    scenario = scenario_from_dict({'start': [0.5, 0.5, 0.0], 'goal': [1.5, 0.5, 0.0],
                                   'duration': 5.0, 'moving_obstacles': [
                                       {'address': 11, 'radius': 0.1, 'start': [2.0, 2.0],
                                        'velocity': [0.0, 0.0]}]})
    feed = MarvelmindFeed(scenario, seed=1)
    assert list(feed.system.receivers) == [''] and feed.ingest is feed.receiver.ingest
    assert set(feed.ingest.robot_offsets) == {5}   # bridge.yaml's robot hedgehog
    assert feed.system.stale_timeout_s == pytest.approx(localisation_timeout_s(2, 16.0))


def test_two_robots_head_on_through_marvelmind_reach_their_goals_without_contact():
    scenario = scenario_from_dict({
        'name': 'head_on_pair', 'duration': 25.0, 'robots': [
            {'name': 'left', 'address': 1, 'start': [0.0, 1.0, 0.0], 'goal': [2.0, 1.0, 0.0]},
            {'name': 'right', 'address': 2, 'start': [2.0, 1.0, math.pi],
             'goal': [0.0, 1.0, math.pi]}]})
    simulator = FleetSimulator(scenario, feed='marvelmind', seed=3)
    metrics = simulator.run()
    assert metrics['feed'] == 'marvelmind' and metrics['shared_avoidance'] == 'shared'
    assert metrics['all_reached'] and metrics['robots_arrived'] == 2
    assert metrics['robot_robot_collisions'] == 0 and metrics['min_robot_robot_clearance_m'] > 0.0
    assert metrics['deadlocked_robots'] == []
    for name, robot in metrics['robots'].items():
        assert robot['reached'] and robot['collisions'] == 0, name
    # each navigator was fed the estimate of its own robot (the logged measured pose)
    for robot in scenario.robots:
        log = simulator.logs[robot.name]
        error = np.hypot(*(log.x_measured[:-1, :2] - log.x[:-1, :2]).T)
        assert np.nanmedian(error) < 0.05, robot.name
    assert metrics['makespan_s'] <= 20.0
