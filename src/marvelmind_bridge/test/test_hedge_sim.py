"""Unit tests of the simulated Marvelmind hedgehogs (TDMA, stamps, noise, latency, faults)."""
import math

import numpy as np
import pytest

from marvelmind_bridge.hedgehogs import RobotHedgehog, parse_robot_hedgehogs
from marvelmind_bridge.sim.hedge_sim import HedgehogSimulator, SimConfig

CLEAN = dict(noise_enabled=False, dropouts_enabled=False, outliers_enabled=False)


def run(sim, duration, robot=(1.0, 1.0, 0.0), obstacles=(), dt=0.005, t0=100.0):
    out = []
    for k in range(int(duration / dt) + 1):
        t = t0 + k * dt
        sim.update_robot(t, robot[0], robot[1], robot[2], 0.0, 0.0, 0.0)
        for address, (x, y) in obstacles:
            sim.update_obstacle(address, t, x, y, 0.0, 0.0)
        out += sim.step(t)
    return out


def test_tdma_rate_shared_between_hedgehogs():
    sim = HedgehogSimulator(SimConfig(**CLEAN))
    samples = run(sim, 10.0, obstacles=[(11, (0.5, 0.5)), (12, (2.0, 2.0))])
    per = {a: [s for s in samples if s.address == a] for a in (5, 11, 12)}
    for address, rows in per.items():
        # 16 Hz / 3 hedgehogs over 10 s (minus the last latency)
        assert len(rows) == pytest.approx(160 / 3, abs=2), address
    assert len(samples) == pytest.approx(160, abs=2)


def test_single_hedgehog_gets_every_slot():
    sim = HedgehogSimulator(SimConfig(total_rate_hz=8.0, **CLEAN))
    samples = run(sim, 5.0)
    assert len(samples) == pytest.approx(40, abs=1)
    gaps = np.diff([s.measured_time_s for s in samples])
    np.testing.assert_allclose(gaps, 0.125, atol=1e-9)


def test_flags_timestamps_and_latency():
    sim = HedgehogSimulator(SimConfig(latency_s=0.08, device_clock_start_ms=4242, **CLEAN))
    samples = run(sim, 2.0, obstacles=[(11, (0.5, 0.5))])
    robot = [s for s in samples if s.address == 5]
    other = [s for s in samples if s.address == 11]
    assert all(s.flags == 0x02 for s in robot)
    assert all(s.flags == 0x42 for s in other)          # bit 6: data of another hedgehog
    assert samples[0].timestamp_ms == 4242
    for s in samples:
        assert s.emit_time_s == pytest.approx(s.measured_time_s + 0.08)
        # device clock counts ms since its own start, not ROS time (t0 = 100 s here)
        assert s.timestamp_ms == 4242 + round((s.measured_time_s - 100.0) * 1000.0)
    stamps = [s.timestamp_ms for s in robot]
    assert all(b - a == 125 for a, b in zip(stamps, stamps[1:]))   # 16 Hz / 2 = 8 Hz


def test_samples_released_only_after_latency():
    sim = HedgehogSimulator(SimConfig(latency_s=0.1, **CLEAN))
    sim.update_robot(0.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0)
    assert sim.step(0.0) == []
    assert sim.step(0.05) == []
    due = sim.step(0.1)
    assert len(due) == 1 and due[0].measured_time_s == 0.0


def test_mounting_offset_applied_with_heading():
    sim = HedgehogSimulator(SimConfig(robot_hedgehogs=[RobotHedgehog(5, 0.1, 0.05)], **CLEAN))
    s = run(sim, 0.3, robot=(1.0, 2.0, math.pi / 2))[0]
    assert s.x_m == pytest.approx(1.0 - 0.05)
    assert s.y_m == pytest.approx(2.0 + 0.1)
    assert s.z_m == pytest.approx(0.25)


def test_ground_truth_extrapolated_to_slot_time():
    sim = HedgehogSimulator(SimConfig(latency_s=0.0, **CLEAN))
    sim.update_robot(0.0, 1.0, 1.0, 0.0, 0.5, -0.2, 0.0)
    sim.step(0.0)
    s = sim.step(0.0625 + 1e-9)
    assert len(s) == 1
    assert s[0].x_m == pytest.approx(1.0 + 0.5 * 0.0625)
    assert s[0].y_m == pytest.approx(1.0 - 0.2 * 0.0625)


def test_late_tick_measures_slot_before_newest_ground_truth():
    sim = HedgehogSimulator(SimConfig(latency_s=0.0, **CLEAN))
    sim.update_robot(0.0, 1.0, 1.0, 0.0, 0.5, 0.0, 0.0)
    sim.step(0.0)
    # the tick for the 0.0625 s slot comes late, after ground truth of 0.1 s arrived
    sim.update_robot(0.1, 1.05, 1.0, 0.0, 0.5, 0.0, 0.0)
    s = sim.step(0.1)
    assert len(s) == 1
    assert s[0].x_m == pytest.approx(1.0 + 0.5 * 0.0625)


def test_noise_std_and_seed_reproducibility():
    cfg = SimConfig(noise_std_m=0.02, dropouts_enabled=False, outliers_enabled=False, seed=11)
    a = run(HedgehogSimulator(cfg), 30.0)
    b = run(HedgehogSimulator(cfg), 30.0)
    assert [(s.x_m, s.y_m) for s in a] == [(s.x_m, s.y_m) for s in b]
    dx = np.array([s.x_m - 1.0 for s in a])
    assert len(dx) > 400
    assert np.std(dx) == pytest.approx(0.02, rel=0.15)
    assert abs(np.mean(dx)) < 0.005
    c = run(HedgehogSimulator(SimConfig(noise_std_m=0.02, dropouts_enabled=False,
                                        outliers_enabled=False, seed=12)), 30.0)
    assert [s.x_m for s in a] != [s.x_m for s in c]


def test_dropouts_flagged_with_stale_coordinates():
    sim = HedgehogSimulator(SimConfig(noise_enabled=False, outliers_enabled=False,
                                      dropout_probability=0.2, seed=3))
    samples = run(sim, 20.0)
    dropped = [s for s in samples if s.flags & 0x01]
    assert len(dropped) / len(samples) == pytest.approx(0.2, abs=0.06)
    assert all(s.flags == 0x03 for s in dropped)
    assert len(dropped) <= sim.counts['dropouts'] <= len(dropped) + 1   # one may be in flight


def test_outliers_jump_by_configured_magnitude():
    sim = HedgehogSimulator(SimConfig(noise_enabled=False, dropouts_enabled=False,
                                      outlier_probability=0.1, outlier_min_m=0.5,
                                      outlier_max_m=0.8, seed=5))
    samples = run(sim, 20.0)
    jumps = [math.hypot(s.x_m - 1.0, s.y_m - 1.0) for s in samples]
    big = [j for j in jumps if j > 1e-9]
    assert len(big) > 5 and len(big) <= sim.counts['outliers'] <= len(big) + 1
    assert all(0.5 - 1e-9 <= j <= 0.8 + 1e-9 for j in big)


def test_everything_switched_off_gives_exact_points():
    sim = HedgehogSimulator(SimConfig(dropout_probability=1.0, outlier_probability=1.0,
                                      **CLEAN))
    samples = run(sim, 2.0)
    assert all(s.flags == 0x02 and s.x_m == 1.0 and s.y_m == 1.0 for s in samples)


def test_pair_angle_in_degrees():
    sim = HedgehogSimulator(SimConfig(pair_angle_enabled=True, pair_angle_offset_deg=90.0,
                                      **CLEAN))
    s = run(sim, 0.2, robot=(1.0, 1.0, -math.pi / 4))[0]
    assert s.angle_deg == pytest.approx(45.0)
    sim = HedgehogSimulator(SimConfig(**CLEAN))
    assert run(sim, 0.2, robot=(1.0, 1.0, 1.0))[0].angle_deg == 0.0


def test_hedgehog_without_ground_truth_leaves_cycle():
    sim = HedgehogSimulator(SimConfig(**CLEAN))
    sim.update_obstacle(11, 0.0, 0.5, 0.5, 0.0, 0.0)
    sim.update_robot(0.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0)
    assert sim.present_addresses(0.5) == [5, 11]
    sim.update_robot(1.5, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0)
    assert sim.present_addresses(1.5) == [5]


def test_a_silenced_hedgehog_leaves_the_cycle_until_released():
    sim = HedgehogSimulator(SimConfig(**CLEAN))
    obstacles = [(11, (0.5, 0.5)), (12, (2.0, 2.0))]
    sim.set_silent([11])
    silent = run(sim, 3.0, obstacles=obstacles)
    assert sim.present_addresses(103.0) == [5, 12]
    assert {s.address for s in silent} == {5, 12}
    # the cycle is shared by two: 16 Hz / 2 over 3 s each
    assert sum(1 for s in silent if s.address == 12) == pytest.approx(24, abs=2)
    sim.set_silent([])
    back = run(sim, 1.0, obstacles=obstacles, t0=104.0)
    assert 11 in {s.address for s in back}


@pytest.mark.parametrize('field,value', [
    ('total_rate_hz', 0.0), ('latency_s', -0.1), ('noise_std_m', -1.0),
    ('dropout_probability', 1.5), ('outlier_max_m', 0.1), ('robot_hedgehogs', [])])
def test_bad_config_raises_naming_field(field, value):
    with pytest.raises(ValueError, match=field):
        HedgehogSimulator(SimConfig(**{field: value}))


def test_parse_robot_hedgehogs():
    parsed = parse_robot_hedgehogs([{'address': 5, 'offset_x_m': 0.1},
                                    {'address': 6, 'offset_x_m': -0.1, 'offset_y_m': 0.02}])
    assert parsed == [RobotHedgehog(5, 0.1, 0.0), RobotHedgehog(6, -0.1, 0.02)]
    for bad in ([], [{'offset_x_m': 0.1}], [{'address': 0}], [{'address': 5, 'offset_x_m': 9}],
                [{'address': 5}, {'address': 5}], [{'address': 5, 'offset_z_m': 0.1}], 'five'):
        with pytest.raises(ValueError):
            parse_robot_hedgehogs(bad)


FLEET = {'alpha': [RobotHedgehog(5)], 'beta': [RobotHedgehog(6, 0.1, 0.0)]}


def run_fleet(sim, duration, poses, obstacles=(), dt=0.005, t0=100.0):
    out = []
    for k in range(int(duration / dt) + 1):
        t = t0 + k * dt
        for name, (x, y, yaw) in poses.items():
            sim.update_robot(t, x, y, yaw, 0.0, 0.0, 0.0, robot=name)
        for address, (x, y) in obstacles:
            sim.update_obstacle(address, t, x, y, 0.0, 0.0)
        out += sim.step(t)
    return out


def test_a_fleet_shares_one_tdma_cycle_and_each_host_marks_the_others():
    sim = HedgehogSimulator(SimConfig(**CLEAN), robots=FLEET)
    samples = run_fleet(sim, 10.0, {'alpha': (1.0, 1.0, 0.0), 'beta': (2.0, 1.0, math.pi / 2)},
                        obstacles=[(11, (0.5, 0.5))])
    per = {a: [s for s in samples if s.address == a] for a in (5, 6, 11)}
    for address, rows in per.items():
        assert len(rows) == pytest.approx(160 / 3, abs=2), address   # 16 Hz over 3 hedgehogs
    # beta's hedgehog sits 0.1 m ahead of its centre, and beta faces +y: (2.0, 1.1)
    assert (per[6][0].x_m, per[6][0].y_m) == pytest.approx((2.0, 1.1))
    assert all(s.flags == 0x02 for s in per[5] + per[6])     # robots' own, as simulated
    assert all(s.flags == 0x42 for s in per[11])
    for name, own in (('alpha', 5), ('beta', 6)):
        received = sim.received_by(samples, name)
        assert [s.address for s in received] == [s.address for s in samples]
        for s in received:
            assert s.flags == (0x02 if s.address == own else 0x42), (name, s.address)


def test_a_fleet_robot_without_ground_truth_leaves_the_cycle():
    sim = HedgehogSimulator(SimConfig(**CLEAN), robots=FLEET)
    samples = run_fleet(sim, 5.0, {'alpha': (1.0, 1.0, 0.0)})
    assert {s.address for s in samples} == {5}
    assert len(samples) == pytest.approx(80, abs=2)


@pytest.mark.parametrize('robots, message', [
    ({'alpha': [RobotHedgehog(5)], 'beta': [RobotHedgehog(5)]}, 'distinct'),
    ({'alpha': []}, 'at least one hedgehog'),
    ({}, 'at least one hedgehog')])
def test_a_fleet_with_bad_hedgehogs_is_refused(robots, message):
    with pytest.raises(ValueError, match=message):
        HedgehogSimulator(SimConfig(**CLEAN), robots=robots)


def test_unknown_robot_and_obstacle_on_a_robot_address_are_refused():
    sim = HedgehogSimulator(SimConfig(**CLEAN), robots=FLEET)
    with pytest.raises(KeyError, match='gamma'):
        sim.update_robot(0.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0, robot='gamma')
    with pytest.raises(ValueError, match="robot 'beta'"):
        sim.update_obstacle(6, 0.0, 1.0, 1.0, 0.0, 0.0)
    assert sim.robot_addresses('beta') == [6]
