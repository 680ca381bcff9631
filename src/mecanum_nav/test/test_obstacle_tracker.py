"""Unit tests of the ROS-free obstacle tracker: parsing, staleness, inflation, reach rule, node
settings, velocity covariance and the tracking-error statistics."""
import math

import pytest

from mecanum_common.settings import ParameterError

from mecanum_nav.obstacle_tracker import (ObstacleTracker, ObstacleTrackerSettings, TrackerConfig,
                                          inflation, parse_radius_by_address,
                                          parse_static_obstacles, tracking_errors)


def make_tracker(**kw):
    config = dict(static_obstacles=parse_static_obstacles([{'x': 1.0, 'y': 0.25, 'radius': 0.1}]),
                  radius_by_address={11: 0.1, 12: 0.15}, track_timeout_s=1.0,
                  inflation_sigmas=2.0, max_inflation_m=0.1)
    config.update(kw)
    return ObstacleTracker(TrackerConfig(**config))


def test_parse_static_obstacles_assigns_ids_and_validates():
    obstacles = parse_static_obstacles([{'x': 1, 'y': 2, 'radius': 0.1},
                                        {'x': 0.5, 'y': 0.5, 'radius': 0.2, 'id': 7}])
    assert [o.id for o in obstacles] == [1000, 7]
    assert obstacles[0].x == 1.0 and obstacles[0].effective_radius == 0.1
    assert all(o.is_static for o in obstacles)
    with pytest.raises(ValueError, match=r'static_obstacles\[0\]\.radius'):
        parse_static_obstacles([{'x': 1, 'y': 2, 'radius': -0.1}])
    with pytest.raises(ValueError, match=r'static_obstacles\[1\]\.y is missing'):
        parse_static_obstacles([{'x': 1, 'y': 2, 'radius': 0.1}, {'x': 1, 'radius': 0.1}])
    with pytest.raises(ValueError, match=r'static_obstacles\[0\]\.x'):
        parse_static_obstacles([{'x': float('nan'), 'y': 2, 'radius': 0.1}])
    assert parse_static_obstacles(None) == []


def test_parse_radius_by_address():
    assert parse_radius_by_address([11, 12], [0.1, 0.2]) == {11: 0.1, 12: 0.2}
    assert parse_radius_by_address([11, 12], [0.1], default_radius=0.05) == {11: 0.1, 12: 0.05}
    with pytest.raises(ValueError, match='obstacle_addresses\\[1\\] = 300'):
        parse_radius_by_address([11, 300], [0.1, 0.1])
    with pytest.raises(ValueError, match='no default'):
        parse_radius_by_address([11, 12], [0.1])
    with pytest.raises(ValueError, match='appears twice'):
        parse_radius_by_address([11, 11], [0.1, 0.1])
    with pytest.raises(ValueError, match=r'obstacle_radii_m\[0\] = 0'):
        parse_radius_by_address([11], [0])


def test_inflation_uses_largest_standard_deviation_and_is_capped():
    # sigma_x = 0.02 m, sigma_y = 0.03 m -> 2 * 0.03 = 0.06 m
    assert inflation((0.0004, 0, 0, 0.0009), 2.0, 0.1) == pytest.approx(0.06)
    # correlated: eigenvalues of [[2, 1], [1, 2]] * 1e-4 are 1e-4 and 3e-4 -> 2 * sqrt(3e-4)
    assert inflation((2e-4, 1e-4, 1e-4, 2e-4), 2.0, 0.1) == pytest.approx(2 * math.sqrt(3e-4))
    assert inflation((1.0, 0, 0, 1.0), 2.0, 0.1) == pytest.approx(0.1)
    assert inflation((float('nan'), 0, 0, 0), 2.0, 0.07) == pytest.approx(0.07)
    assert inflation((0.0, 0, 0, 0.0), 2.0, 0.1) == 0.0


def test_track_is_published_with_inflated_radius_and_extrapolated_position():
    tracker = make_tracker()
    assert tracker.update(11, 10.0, 1.0, 1.0, 0.2, -0.1, (0.0001, 0, 0, 0.0001))
    obstacles = tracker.obstacles(10.5)
    assert [o.id for o in obstacles] == [1000, 11]
    moving = obstacles[1]
    assert not moving.is_static
    assert moving.x == pytest.approx(1.1) and moving.y == pytest.approx(0.95)
    assert moving.radius == 0.1
    assert moving.effective_radius == pytest.approx(0.1 + 2 * 0.01)
    assert moving.speed == pytest.approx(math.hypot(0.2, 0.1))


def test_unknown_address_and_non_finite_input_are_refused_and_counted():
    tracker = make_tracker()
    assert not tracker.update(5, 1.0, 0.0, 0.0)          # the robot's own hedgehog
    assert not tracker.update(11, 1.0, float('nan'), 0.0)
    assert not tracker.update(11, 1.0, 0.0, 0.0, covariance=(float('inf'), 0, 0, 0))
    assert tracker.rejected == 3
    assert [o.id for o in tracker.obstacles(1.0)] == [1000]


def test_out_of_order_estimate_is_refused():
    tracker = make_tracker()
    assert tracker.update(11, 2.0, 1.0, 1.0)
    assert not tracker.update(11, 1.5, 0.0, 0.0)
    assert tracker.obstacles(2.0)[1].x == pytest.approx(1.0)


def test_a_silent_track_stays_as_a_growing_disc_until_it_reports_again():
    tracker = make_tracker(track_timeout_s=0.5, silent_growth_speed_m_s=0.5,
                           silent_growth_max_m=1.0)
    assert tracker.never_reported() == [11, 12]
    tracker.update(11, 1.0, 1.0, 1.0, vx=0.2, vy=0.0)
    tracker.update(12, 1.3, 2.0, 2.0, vx=0.8, vy=0.0)
    assert tracker.never_reported() == []
    # age 0.5 of 11: still predicted at its velocity, 1.0 + 0.2 * 0.5
    moving = {o.id: o for o in tracker.obstacles(1.5)}
    assert moving[11].x == pytest.approx(1.1) and not moving[11].silent
    # age 0.6: silent, a still disc at its last fix, radius 0.1 + 0.5 m/s * 0.6 s = 0.4;
    # 12 (age 0.3) not yet
    discs = {o.id: o for o in tracker.obstacles(1.6)}
    assert sorted(discs) == [11, 12, 1000] and tracker.stale_drops == 1
    d = discs[11]
    assert (d.x, d.y, d.vx, d.vy, d.silent, d.stamp) == (1.0, 1.0, 0.0, 0.0, True, 1.0)
    assert d.effective_radius == pytest.approx(0.4)
    assert d.velocity_covariance == (0.25, 0.0, 0.0, 0.25)   # grown over the horizon at 0.5 m/s
    # 12 at age 0.9 grows at its own speed, 0.8 m/s: 0.15 + 0.72; 11 capped at 0.1 + 1.0
    discs = {o.id: o for o in tracker.obstacles(2.2)}
    assert discs[12].effective_radius == pytest.approx(0.87) and tracker.stale_drops == 2
    assert discs[11].effective_radius == pytest.approx(0.1 + 0.6)
    capped = {o.id: o for o in tracker.obstacles(5.0)}[11]
    assert capped.effective_radius == pytest.approx(1.1)
    assert capped.velocity_covariance == (0.0, 0.0, 0.0, 0.0)   # it grows no more
    # a fresh fix makes it an ordinary track again
    tracker.update(11, 5.0, 0.0, 0.0)
    fresh = {o.id: o for o in tracker.obstacles(5.0)}[11]
    assert not fresh.silent and fresh.effective_radius == pytest.approx(0.1)


def test_reach_rule_leaves_out_far_obstacles_unless_moving_fast_towards_reach():
    tracker = make_tracker(reach_m=1.0, reach_horizon_s=2.0, robot_radius_m=0.2,
                           inflation_sigmas=0.0)
    tracker.update(11, 0.0, 3.0, 0.0)            # clearance 3 - 0.1 - 0.2 = 2.7 > 1.0: out
    tracker.update(12, 0.0, 3.0, 3.0, vx=1.0)    # clearance 4.24-0.35 = 3.89 <= 1 + 2*1: ... out
    obstacles = tracker.obstacles(0.0, robot_xy=(0.0, 0.0))
    # static at (1, .25): clearance 1.031 - 0.1 - 0.2 = 0.731: kept
    assert [o.id for o in obstacles] == [1000]
    assert tracker.left_out == 2
    tracker.update(12, 0.1, 2.0, 0.0, vx=0.5)    # clearance 2 - .15 - .2 = 1.65 <= 1 + 0.5*2
    assert sorted(o.id for o in tracker.obstacles(0.1, robot_xy=(0.0, 0.0))) == [12, 1000]


def test_nearest_obstacles_kept_when_more_than_slots():
    tracker = make_tracker(max_obstacles=2, inflation_sigmas=0.0)
    tracker.update(11, 0.0, 0.3, 0.0)
    tracker.update(12, 0.0, 2.5, 2.5)
    obstacles = tracker.obstacles(0.0, robot_xy=(0.0, 0.0))
    assert [o.id for o in obstacles] == [11, 1000]
    assert tracker.left_out == 1


def test_config_validation_names_setting():
    with pytest.raises(ValueError, match='track_timeout_s = 0'):
        TrackerConfig(track_timeout_s=0).validate()
    with pytest.raises(ValueError, match='max_obstacles'):
        TrackerConfig(max_obstacles=-1).validate()
    with pytest.raises(ValueError, match='radius of obstacle 11'):
        TrackerConfig(radius_by_address={11: 0.0}).validate()


def test_extrapolation_grows_the_covariance_and_the_inflation_follows_it():
    tracker = make_tracker(max_inflation_m=0.15)
    # position variance 1e-4 m^2 (1 cm), velocity variance 0.01 m^2/s^2 (0.1 m/s)
    assert tracker.update(11, 10.0, 1.0, 1.0, 0.2, 0.0, (1e-4, 0, 0, 1e-4), (0.01, 0, 0, 0.01))
    at_fix = [o for o in tracker.obstacles(10.0) if o.id == 11][0]
    assert at_fix.effective_radius == pytest.approx(0.1 + 2 * 0.01)
    later = [o for o in tracker.obstacles(10.5) if o.id == 11][0]
    # 1e-4 + 0.5^2 * 0.01 = 0.0026 m^2 -> sigma 0.051 m -> 2 sigma = 0.102 m (under the cap)
    assert later.covariance[0] == pytest.approx(0.0026)
    assert later.effective_radius == pytest.approx(0.1 + 2 * math.sqrt(0.0026))
    assert later.velocity_covariance == (0.01, 0.0, 0.0, 0.01)
    assert later.x == pytest.approx(1.1)


def test_velocity_covariance_must_be_finite():
    tracker = make_tracker()
    assert not tracker.update(11, 1.0, 1.0, 1.0, 0.0, 0.0, (1e-4, 0, 0, 1e-4),
                              (float('nan'), 0, 0, 0.01))
    assert tracker.rejected == 1


def test_tracking_errors_by_hand():
    pairs = [((1.0, 1.0, 0.1, 0.0), (1.03, 1.04, 0.1, 0.0)),      # 5 cm, 0 m/s
             ((2.0, 0.0, 0.0, 0.2), (2.0, 0.0, 0.0, 0.0)),        # 0 cm, 0.2 m/s
             ((float('nan'), 0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0))]  # skipped
    errors = tracking_errors(pairs)
    assert errors.samples == 2
    assert errors.position_rms_m == pytest.approx(math.sqrt(0.05 ** 2 / 2))
    assert errors.position_max_m == pytest.approx(0.05)
    assert errors.velocity_rms_m_s == pytest.approx(math.sqrt(0.2 ** 2 / 2))
    assert errors.velocity_max_m_s == pytest.approx(0.2)
    assert math.isnan(tracking_errors([]).position_rms_m)


def test_node_settings_defaults_from_the_yaml_build_the_config():
    settings = ObstacleTrackerSettings.from_dict({'obstacle_addresses': [11, 12],
                                                  'obstacle_radii_m': [0.2]})
    config = settings.tracker_config()
    assert config.radius_by_address == {11: 0.2, 12: 0.10}
    assert (config.max_inflation_m, config.inflation_sigmas, config.track_timeout_s) == \
        (0.15, 2.0, 1.0)
    defaults = TrackerConfig()
    built = ObstacleTrackerSettings.from_dict({}).tracker_config()
    for name in ('track_timeout_s', 'inflation_sigmas', 'max_inflation_m', 'robot_radius_m',
                 'reach_m', 'reach_horizon_s'):
        assert getattr(built, name) == getattr(defaults, name), name


@pytest.mark.parametrize('params, named', [
    ({'track_timeout_s': -1.0}, 'track_timeout_s'),
    ({'obstacle_addresses': [11, 300]}, 'obstacle_addresses'),
    ({'obstacle_addresses': [11, 11]}, 'obstacle_addresses'),
    ({'static_obstacles': [{'x': 1.0, 'y': 0.5, 'radius': 0}]}, 'static_obstacles'),
    ({'max_inflation': 0.1}, 'max_inflation'),
])
def test_node_settings_reject_bad_values_with_the_unified_message(params, named):
    with pytest.raises(ParameterError) as info:
        ObstacleTrackerSettings.from_dict(params, namespace='/obstacle_tracker/')
    assert str(info.value).startswith('parameter /obstacle_tracker/%s = %r is invalid: accepted'
                                      % (named, params[named]))


def test_worst_axis_std_of_a_velocity_covariance():
    from mecanum_nav.obstacles import worst_axis_std
    assert worst_axis_std([0.04, 0.0, 0.0, 0.01]) == pytest.approx(0.2)        # sqrt(0.04)
    # [[0.02, 0.01], [0.01, 0.02]]: eigenvalues 0.03 and 0.01 -> sqrt(0.03)
    assert worst_axis_std([0.02, 0.01, 0.01, 0.02]) == pytest.approx(math.sqrt(0.03))
    assert worst_axis_std([0.0, 0.0, 0.0, -1e-18]) == 0.0
    assert math.isnan(worst_axis_std([float('nan'), 0, 0, 0]))
    assert math.isnan(worst_axis_std([1.0, 0.0, 0.0]))


def test_reported_obstacle_is_what_the_controller_sees_of_an_obstacles_entry():
    import math as _math
    from mecanum_nav.obstacles import reported_obstacle
    moving = reported_obstacle(11, 1.0, 2.0, 0.1, 0.0, 0.10, 0.14, False, (0.04, 0.0, 0.0, 0.01))
    assert (moving.radius, moving.velocity_std, moving.id, moving.is_static) == \
        (0.14, pytest.approx(0.2), 11, False)             # sqrt(0.04): the worst axis
    static = reported_obstacle(1000, 0.0, 0.0, 0.0, 0.0, 0.2, 0.1, True, (1.0, 0.0, 0.0, 1.0))
    assert (static.radius, static.velocity_std) == (0.2, 0.0)   # never below the physical radius
    bad = reported_obstacle(12, 0.0, 0.0, 0.0, 0.0, 0.1, 0.1, False, (float('nan'), 0, 0, 0))
    assert _math.isnan(bad.velocity_std)
