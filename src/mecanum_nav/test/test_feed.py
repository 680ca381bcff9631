"""The offline loop fed as the robot is fed (simulated Marvelmind -> bridge core -> tracker core)
and ideally; the same navigator decides in both."""
import math

import numpy as np
import pytest

from mecanum_nav.navigation.modes import Mode, Reason
from mecanum_nav.offline.feed import IdealFeed, MarvelmindFeed, make_feed
from mecanum_nav.offline.simulator import ClosedLoopSimulator, MecanumPlant
from mecanum_nav.runlog import compute_metrics
from mecanum_nav.scenario import PlantSettings, load_scenario, scenario_from_dict

TWO_MOVERS = {
    'name': 'two_movers', 'start': [0.5, 0.5, 0.3], 'goal': [2.0, 2.0, 0.0], 'duration': 10.0,
    'static_obstacles': [{'position': [1.5, 0.5], 'radius': 0.1}],
    'moving_obstacles': [
        {'address': 11, 'radius': 0.1, 'start': [2.0, 0.0], 'velocity': [0.0, 0.1]},
        {'address': 12, 'radius': 0.15, 'start': [0.0, 2.0], 'velocity': [0.1, 0.0]}]}


def stand_still(feed, scenario, seconds):
    """The robot parked at its start for ``seconds``; returns the last observation."""
    plant = MecanumPlant(scenario.start)
    observation = None
    for k in range(int(round(seconds / 0.1))):
        t = 0.1 * k
        observation = feed.observe(t, plant, scenario)
        plant.step(np.zeros(3), 0.1, t, lambda ts, pose, twist: feed.advance(ts, pose, twist,
                                                                             scenario))
    return observation


def test_marvelmind_feed_shares_the_tdma_cycle_and_estimates_the_robot():
    scenario = scenario_from_dict(TWO_MOVERS)
    feed = MarvelmindFeed(scenario, seed=3, noise=True)
    pose, report, measured = stand_still(feed, scenario, 6.0)
    # three hedgehogs share 16 Hz: the robot's gets a third of the slots (about 32 in 6 s)
    counts = feed.ingest.counts
    robot_samples = sum(counts[k] for k in counts if k not in ('twist', 'twist_too_old'))
    assert 26 <= robot_samples <= 36, counts
    assert pose is not None and np.allclose(pose.state[:2], scenario.start[:2], atol=0.05)
    assert math.isfinite(pose.yaw_std) and pose.position_covariance[0] > 0.0
    ids = sorted(o.id for o in report.obstacles)
    assert ids == [11, 12, 1000]
    movers = {o.id: o for o in report.obstacles if not o.is_static}
    # tracked from the fixes: near the truth, moving at about 0.1 m/s, radius inflated
    truth = {o.id: o for o in scenario.obstacles_at(5.9)}
    for address, obstacle in movers.items():
        assert math.hypot(obstacle.x - truth[address].x, obstacle.y - truth[address].y) < 0.1
        # the velocity of a constant-velocity track fed 5 fixes/s of 2 cm noise: its direction
        # and rough size (the tracker grows the radius by the velocity covariance instead)
        velocity = np.array([obstacle.vx, obstacle.vy])
        assert 0.0 < float(velocity @ [truth[address].vx, truth[address].vy]) / 0.1 < 0.2
        assert obstacle.radius >= scenario.moving_obstacles[address - 11].radius
        assert obstacle.velocity_std > 0.0


def test_marvelmind_feed_without_noise_is_accurate():
    scenario = scenario_from_dict(TWO_MOVERS)
    pose, _, _ = stand_still(MarvelmindFeed(scenario, seed=0, noise=False), scenario, 3.0)
    assert np.allclose(pose.state[:2], scenario.start[:2], atol=0.01)


def test_ideal_feed_is_ground_truth():
    scenario = scenario_from_dict(TWO_MOVERS)
    pose, report, measured = stand_still(IdealFeed(PlantSettings()), scenario, 1.0)
    assert np.allclose(pose.state, scenario.start) and pose.yaw_std == 0.0
    assert [(o.id, o.x, o.y) for o in report.obstacles] == \
        [(o.id, o.x, o.y) for o in scenario.obstacles_at(0.9)]
    with pytest.raises(ValueError, match='feed'):
        make_feed('gazebo', scenario, PlantSettings())


@pytest.mark.parametrize('feed', ['ideal', 'marvelmind'])
def test_sealed_wall_is_refused_in_both_feeds_with_every_post_seen(feed):
    scenario = load_scenario('sealed_wall')
    simulator = ClosedLoopSimulator(scenario, feed=feed, commands=True)
    metrics = compute_metrics(simulator.run(), simulator.judged)
    assert simulator.outcome(metrics) == 'refused'
    last = simulator.commands[-1]
    assert (last.mode, last.reason) == (Mode.STOPPED, Reason.GOAL_REFUSED)
    assert len(last.obstacles) == 9 == scenario.num_obstacles
    assert len(last.controller_obstacles) == scenario.controller.max_obstacles == 8
    # refused at once: the robot holds its start instead of probing the wall
    assert metrics['collisions'] == 0
    assert math.hypot(*(simulator.commands[-1].state[:2] - scenario.start[:2])) < 0.1


def test_marvelmind_feed_reaches_a_paper_goal_like_the_ideal_one():
    scenario = load_scenario('setpoint_static')
    results = {}
    for feed in ('ideal', 'marvelmind'):
        simulator = ClosedLoopSimulator(scenario, feed=feed)
        metrics = compute_metrics(simulator.run(), simulator.judged)
        results[feed] = metrics
        assert simulator.outcome(metrics) == 'reached' and metrics['collisions'] == 0
    assert results['marvelmind']['min_clearance_m'] == pytest.approx(
        results['ideal']['min_clearance_m'], abs=0.03)


def test_a_silenced_hedgehog_stays_in_the_report_as_a_growing_disc():
    data = dict(TWO_MOVERS, moving_obstacles=[
        dict(TWO_MOVERS['moving_obstacles'][0], silent=[[1.0, float('inf')]]),
        TWO_MOVERS['moving_obstacles'][1]])
    scenario = scenario_from_dict(data)
    feed = MarvelmindFeed(scenario, seed=3, noise=False)
    _, report, _ = stand_still(feed, scenario, 0.3)
    assert report.never_reported == [] and len(report.obstacles) == 3
    feed = MarvelmindFeed(scenario, seed=3, noise=False)   # stand_still starts at t = 0
    _, report, _ = stand_still(feed, scenario, 4.0)
    silent = [o for o in report.obstacles if o.id == 11][0]
    fresh = [o for o in report.obstacles if o.id == 12][0]
    # no fix since about t = 1 s (its last slot before): at t = 3.9 s about 2.9 s old, still
    # at its last fix near (2.0, 0.1), grown to 0.1 + 1.0 m (the cap: 0.5 m/s * 2.9 s > 1 m)
    assert 2.8 <= silent.age <= 3.1 and fresh.age < 0.5
    assert (silent.vx, silent.vy) == (0.0, 0.0)
    assert silent.y == pytest.approx(0.1, abs=0.03)
    assert 1.1 <= silent.radius <= 1.1 + 0.15   # plus the tracker's inflation
