"""Scenario loader: the shipped files, obstacle motion laws and every validation error."""
import copy
import math
import os

import numpy as np
import pytest
import yaml

from mecanum_nav.scenario import (MovingObstacle, load_scenario, scenario_from_dict,
                                  scenario_path, shipped_scenarios)

PAPER_SCENARIOS = ('setpoint_free', 'setpoint_static', 'setpoint_moving', 'square_free',
                   'square_static', 'square_static_moving')

MINIMAL = {
    'start': [0.0, 0.0, 0.0],
    'goal': [2.0, 2.0, 0.0],
    'duration': 10.0,
}


def with_changes(**changes):
    data = copy.deepcopy(MINIMAL)
    for key, value in changes.items():
        if value is None:
            data.pop(key, None)
        else:
            data[key] = value
    return data


def test_the_six_paper_scenarios_are_shipped():
    assert set(PAPER_SCENARIOS) <= set(shipped_scenarios())


@pytest.mark.parametrize('name', PAPER_SCENARIOS)
def test_shipped_scenarios_load_with_paper_parameters(name):
    scenario = load_scenario(name)
    settings = scenario.controller
    assert scenario.name == name
    assert settings.v_max == pytest.approx(0.26)
    assert settings.omega_max == pytest.approx(1.8)
    assert settings.d_safe == pytest.approx(0.03)
    assert settings.gamma == pytest.approx(0.1)
    assert settings.robot_radius == pytest.approx(0.235)
    assert tuple(settings.arena) == (-0.5, 2.5, -0.5, 2.5)
    assert list(scenario.start) == [0.0, 0.0, 0.0]
    assert scenario.goal_tolerance_m == pytest.approx(0.02)
    assert scenario.goal_tolerance_rad == pytest.approx(math.radians(2.0))
    assert [m.address for m in scenario.moving_obstacles] == \
        list(range(11, 11 + len(scenario.moving_obstacles)))
    assert scenario.description


def test_paper_geometry():
    assert list(load_scenario('setpoint_free').goal[:2]) == [2.0, 2.0]
    static = load_scenario('setpoint_static')
    assert list(static.goal[:2]) == [2.0, 1.0]
    assert [o.radius for o in static.static_obstacles] == [0.05]
    assert len(load_scenario('setpoint_moving').moving_obstacles) == 3
    for name in ('square_free', 'square_static', 'square_static_moving'):
        scenario = load_scenario(name)
        assert scenario.path['type'] == 'square'
        settings = scenario.controller
        assert list(settings.Q) == [1000.0, 900.0, 10.0]
    for name in ('square_static', 'square_static_moving'):
        (obstacle,) = load_scenario(name).static_obstacles
        assert (obstacle.x, obstacle.y, obstacle.radius) == (1.0, 0.25, 0.1)
    assert len(load_scenario('square_static_moving').moving_obstacles) >= 1


@pytest.mark.parametrize('name', PAPER_SCENARIOS)
def test_reference_stays_inside_the_arena(name):
    scenario = load_scenario(name)
    reference = scenario.reference()
    end = 0.0 if scenario.is_setpoint else reference.duration()
    poses = reference.sample(0.0, 0.1, int(end / 0.1) + 2)
    x_min, x_max, y_min, y_max = scenario.arena
    assert np.all((poses[:, 0] >= x_min) & (poses[:, 0] <= x_max))
    assert np.all((poses[:, 1] >= y_min) & (poses[:, 1] <= y_max))
    if not scenario.is_setpoint:
        assert np.allclose(reference.sample(0.0, 0.1, 1)[0], scenario.start)


@pytest.mark.parametrize('name', ['setpoint_moving', 'square_static_moving'])
def test_moving_obstacles_cross_the_nominal_path(name):
    """Each moving obstacle comes within its safety distance of the straight-line / reference
    motion at the same instant, so the barrier must act: the scenario is a real encounter."""
    scenario = load_scenario(name)
    settings = scenario.controller
    reference = scenario.reference()
    times = np.arange(0.0, scenario.duration, 0.1)
    if scenario.is_setpoint:
        # Nominal motion: straight to the goal at the diagonal speed of the per-axis limit.
        delta = scenario.goal[:2] - scenario.start[:2]
        travel = np.max(np.abs(delta)) / settings.v_max
        fraction = np.clip(times / travel, 0.0, 1.0)[:, None]
        nominal = scenario.start[:2] + fraction * delta
    else:
        nominal = np.array([reference.pose_at(t)[:2] for t in times])
    for obstacle in scenario.moving_obstacles:
        centres = np.array([obstacle.position_velocity_at(t)[0] for t in times])
        distance = np.linalg.norm(centres - nominal, axis=1)
        safety = settings.robot_radius + obstacle.radius + settings.d_safe
        assert np.min(distance) < safety, 'obstacle %d never meets the nominal path' % obstacle.address


def test_obstacles_at_lists_static_first_then_moving():
    scenario = load_scenario('square_static_moving')
    states = scenario.obstacles_at(0.0)
    assert states[0].is_static and states[0].id == 1000
    assert [s.id for s in states[1:]] == [m.address for m in scenario.moving_obstacles]
    assert not any(s.is_static for s in states[1:])
    # Copies: a caller changing them does not change the scenario.
    states[0].x = 99.0
    assert scenario.obstacles_at(0.0)[0].x == 1.0


def test_moving_obstacle_rests_moves_and_stops():
    obstacle = MovingObstacle(address=11, radius=0.1, start=[1.0, 2.0], velocity=[0.2, -0.1],
                              t_start=2.0, t_stop=6.0)
    before = obstacle.state_at(1.0)
    assert (before.x, before.y, before.vx, before.vy) == (1.0, 2.0, 0.0, 0.0)
    moving = obstacle.state_at(3.0)
    assert (moving.x, moving.y) == pytest.approx((1.2, 1.9))
    assert (moving.vx, moving.vy) == (0.2, -0.1)
    assert moving.id == 11 and not moving.is_static and moving.radius == 0.1
    after = obstacle.state_at(10.0)
    assert (after.x, after.y) == pytest.approx((1.8, 1.6))
    assert (after.vx, after.vy) == (0.0, 0.0)


def test_moving_obstacle_bounces_off_its_bounds():
    obstacle = MovingObstacle(address=12, radius=0.1, start=[0.5, 0.0], velocity=[0.5, 0.0],
                              bounce=True, bounds=(0.0, 1.0, -1.0, 1.0))
    # 0.5 + 0.5 * 1.6 = 1.3 -> reflected at 1.0 to 0.7, now moving in -x.
    state = obstacle.state_at(1.6)
    assert state.x == pytest.approx(0.7)
    assert state.vx == pytest.approx(-0.5)
    # 0.5 + 0.5 * 3.4 = 2.2 -> reflected at 1.0 and again at 0.0: 0.2, moving in +x.
    state = obstacle.state_at(3.4)
    assert state.x == pytest.approx(0.2)
    assert state.vx == pytest.approx(0.5)


def test_bounce_defaults_to_the_arena():
    data = with_changes(moving_obstacles=[{'address': 11, 'radius': 0.1, 'start': [2.0, 0.0],
                                           'velocity': [1.0, 0.0], 'bounce': True}])
    obstacle = scenario_from_dict(data).moving_obstacles[0]
    assert obstacle.bounds == (-0.5, 2.5, -0.5, 2.5)
    assert obstacle.state_at(1.0).x == pytest.approx(2.0)  # 2 + 1 = 3 -> 2.5 - 0.5


def test_minimal_file_gets_documented_defaults():
    scenario = scenario_from_dict(MINIMAL, default_name='mini')
    assert scenario.name == 'mini'
    assert scenario.arena == (-0.5, 2.5, -0.5, 2.5)
    assert scenario.goal_tolerance_m == 0.02
    assert scenario.settle_time_s == 1.0 and scenario.stop_when_reached
    assert scenario.static_obstacles == [] and scenario.moving_obstacles == []
    assert scenario.plant.position_noise_std_m == 0.0
    assert scenario.plant.actuator_time_constant_s == 0.0
    assert scenario.controller.controller == 'mpc-dcbf'
    assert tuple(scenario.controller.arena) == scenario.arena


def test_controller_block_overrides_defaults_and_arena_propagates():
    data = with_changes(arena=[-1.0, 3.0, -1.0, 3.0], controller={'gamma': 0.3, 'N': 15})
    settings = scenario_from_dict(data).controller
    assert settings.gamma == 0.3 and settings.N == 15
    assert tuple(settings.arena) == (-1.0, 3.0, -1.0, 3.0)


@pytest.mark.parametrize('kind,extra', [
    ('line', {'start': [0.0, 0.0], 'end': [2.0, 1.0]}),
    ('circle', {'center': [1.0, 1.0], 'radius': 0.8}),
    ('waypoints', {'points': [[0, 0], [1, 0], [1, 1]], 't_start': 1.0}),
    ('square', {'origin': [0.0, 0.0], 'side': 1.5, 'start_corner': 0, 'ccw': False}),
])
def test_every_path_type_builds_a_reference(kind, extra):
    path = dict(type=kind, speed=0.2, heading='tangent', **extra)
    scenario = scenario_from_dict(with_changes(goal=None, path=path))
    reference = scenario.reference()
    assert math.isfinite(reference.duration())
    assert reference.sample(0.0, 0.1, 5).shape == (5, 3)


def test_numeric_heading_is_held():
    path = {'type': 'line', 'start': [0.0, 0.0], 'end': [2.0, 0.0], 'speed': 0.2, 'heading': 0.5}
    reference = scenario_from_dict(with_changes(goal=None, path=path)).reference()
    assert reference.pose_at(3.0)[2] == pytest.approx(0.5)


def test_scenario_path_accepts_names_and_files(tmp_path):
    assert scenario_path('square_free').endswith(os.path.join('scenarios', 'square_free.yaml'))
    assert scenario_path('square_free.yaml') == scenario_path('square_free')
    custom = tmp_path / 'mine.yaml'
    custom.write_text(yaml.safe_dump(MINIMAL))
    assert load_scenario(str(custom)).name == 'mine'
    with pytest.raises(ValueError, match="scenario 'nope': no such file"):
        scenario_path('nope')


def test_invalid_yaml_names_the_file(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('start: [0, 0\n')
    with pytest.raises(ValueError, match='not valid YAML'):
        load_scenario(str(bad))


MOVER = {'address': 11, 'radius': 0.1, 'start': [1.0, 1.0], 'velocity': [0.1, 0.0]}
STATIC = {'position': [1.0, 0.5], 'radius': 0.05}


def mover(**changes):
    item = dict(MOVER)
    item.update(changes)
    return {'moving_obstacles': [dict(MOVER), item]}


@pytest.mark.parametrize('changes,message', [
    ({'start': None}, r'^start: required'),
    ({'start': [0.0, 0.0]}, r'^start: expected 3 numbers'),
    ({'start': [0.0, 'a', 0.0]}, r'^start: expected 3 numbers'),
    ({'start': [0.0, float('nan'), 0.0]}, r'^start: expected 3 numbers'),
    ({'start': [5.0, 0.0, 0.0]}, r'^start: .* outside the arena'),
    ({'goal': None}, r'^goal/path: give exactly one'),
    ({'path': {'type': 'line', 'start': [0, 0], 'end': [1, 1], 'speed': 0.2}},
     r'^goal/path: give exactly one'),
    ({'goal': [2.0, 2.0]}, r'^goal: expected 3 numbers'),
    ({'goal': [3.0, 2.0, 0.0]}, r'^goal: .* outside the arena'),
    ({'duration': None}, r'^duration: required'),
    ({'duration': -1.0}, r'^duration: .* out of range'),
    ({'duration': 'long'}, r'^duration: expected a finite number'),
    ({'arena': [0, 1, 0]}, r'^arena: expected 4 numbers'),
    ({'arena': [1, 0, 0, 1]}, r'^arena: expected \[x_min, x_max, y_min, y_max\]'),
    ({'goal_tolerance_m': 0.0}, r'^goal_tolerance_m: .* out of range'),
    ({'goal_tolerance_deg': 200.0}, r'^goal_tolerance_deg: .* out of range'),
    ({'stop_when_reached': 'yes'}, r'^stop_when_reached: expected true or false'),
    ({'name': ''}, r'^name: expected a non-empty string'),
    ({'speed': 1.0}, r'^speed: unknown key'),
    ({'static_obstacles': {'position': [1, 1]}}, r'^static_obstacles: expected a list'),
    ({'static_obstacles': [STATIC, {'position': [1.0], 'radius': 0.1}]},
     r'^static_obstacles\[1\]\.position: expected 2 numbers'),
    ({'static_obstacles': [{'position': [1.0, 1.0], 'radius': 0.0}]},
     r'^static_obstacles\[0\]\.radius: .* out of range'),
    ({'static_obstacles': [{'position': [1.0, 1.0]}]}, r'^static_obstacles\[0\]\.radius: required'),
    ({'static_obstacles': [{'position': [1.0, 1.0], 'radius': 0.1, 'colour': 'red'}]},
     r'^static_obstacles\[0\]\.colour: unknown key'),
    ({'static_obstacles': [{'position': [2.0, 2.1], 'radius': 0.1}]},
     r'^goal: final pose .* inside its safety circle'),
    (mover(velocity=[0.1]), r'^moving_obstacles\[1\]\.velocity: expected 2 numbers'),
    (mover(velocity=[10.0, 0.0]), r'^moving_obstacles\[1\]\.velocity: speed .* above 5 m/s'),
    (mover(start=None), r'^moving_obstacles\[1\]\.start: expected 2 numbers'),
    (mover(address=0), r'^moving_obstacles\[1\]\.address: expected an integer in \[1, 254\]'),
    (mover(address=11.5), r'^moving_obstacles\[1\]\.address: expected an integer'),
    (mover(address=11), r'^moving_obstacles\[1\]\.address: 11 used twice'),
    (mover(address=12, t_start=5.0, t_stop=4.0), r'^moving_obstacles\[1\]\.t_stop: .* greater'),
    (mover(address=12, t_start=-1.0), r'^moving_obstacles\[1\]\.t_start: .* out of range'),
    (mover(address=12, bounce=1), r'^moving_obstacles\[1\]\.bounce: expected true or false'),
    (mover(address=12, bounds=[0, 1, 0]), r'^moving_obstacles\[1\]\.bounds: expected 4 numbers'),
    (mover(address=12, bounce=True, start=[3.0, 0.0]),
     r'^moving_obstacles\[1\]\.start: .* outside the bounce bounds'),
    ({'moving_obstacles': [{'radius': 0.1, 'start': [0, 0], 'velocity': [0, 0]}]},
     r'^moving_obstacles\[0\]\.address: required'),
    ({'controller': {'gamma': 1.5}}, r'^controller\.gamma'),
    ({'controller': {'gama': 0.2}}, r'^controller\.gama: unknown ControllerSettings field'),
    ({'controller': [1, 2]}, r'^controller: expected a mapping'),
    ({'controller': {'arena': [0, 1, 0, 1]}}, r'^controller\.arena: .* differs'),
    ({'plant': {'position_noise_std_m': -0.01}}, r'^plant\.position_noise_std_m: expected'),
    ({'plant': {'seed': 1.5}}, r'^plant\.seed: expected an integer'),
    ({'plant': {'substeps': 0}}, r'^plant\.substeps: expected an integer'),
    ({'plant': {'noise': 0.1}}, r'^plant\.noise: unknown key'),
])
def test_validation_errors_name_the_field(changes, message):
    with pytest.raises(ValueError, match=message):
        scenario_from_dict(with_changes(**changes))


@pytest.mark.parametrize('path,message', [
    ({'type': 'spiral', 'speed': 0.2}, r'^path\.type: expected one of'),
    ({'type': 'square', 'origin': [0, 0], 'side': 2.0}, r'^path\.speed: required'),
    ({'type': 'square', 'origin': [0, 0], 'side': -2.0, 'speed': 0.2}, r'^path\.side: .* out of range'),
    ({'type': 'square', 'origin': [0, 0], 'side': 2.0, 'speed': 0.2, 'start_corner': 4},
     r'^path\.start_corner: expected an integer in \[0, 3\]'),
    ({'type': 'square', 'origin': [0, 0], 'side': 2.0, 'speed': 0.2, 'heading': 'north'},
     r"^path\.heading: expected 'tangent', 'fixed'"),
    ({'type': 'square', 'origin': [0, 0], 'side': 2.0, 'speed': 0.2, 'radius': 1.0},
     r'^path\.radius: unknown key'),
    ({'type': 'square', 'origin': [1, 1], 'side': 2.0, 'speed': 0.2}, r'^path: point .* outside'),
    ({'type': 'line', 'start': [0, 0], 'end': [0, 0], 'speed': 0.2}, r'^path\.end: equals'),
    ({'type': 'circle', 'center': [1, 1], 'radius': 0.5, 'speed': 0.2, 'n_points': 3},
     r'^path\.n_points: expected an integer'),
    ({'type': 'waypoints', 'points': [[0, 0]], 'speed': 0.2}, r'^path\.points: expected a list'),
    ({'type': 'waypoints', 'points': [[0, 0], [1]], 'speed': 0.2},
     r'^path\.points\[1\]: expected 2 numbers'),
    ([1, 2], r'^path: expected a mapping'),
])
def test_path_validation_errors_name_the_field(path, message):
    with pytest.raises(ValueError, match=message):
        scenario_from_dict(with_changes(goal=None, path=path))


def test_top_level_must_be_a_mapping():
    with pytest.raises(ValueError, match='^scenario: expected a mapping'):
        scenario_from_dict([1, 2, 3])


def test_scenario_parameter_names_the_parameter_on_failure():
    from mecanum_common.settings import ParameterError
    from mecanum_nav.scenario import scenario_parameter
    assert scenario_parameter('setpoint_free').name == 'setpoint_free'
    with pytest.raises(ParameterError) as error:
        scenario_parameter('no_such_scenario', '/mpc_dcbf/')
    assert str(error.value).startswith("parameter /mpc_dcbf/scenario = 'no_such_scenario' is "
                                       "invalid: accepted a shipped scenario name or a path")


def test_any_number_of_obstacles_whatever_the_controller_slots():
    """The navigator gives the controller's slots to the most threatening obstacles; a scenario
    (a room with furniture) is never sized to the QP."""
    statics = [{'position': [0.5 + 0.4 * (i % 5), 1.5 + 0.5 * (i // 5)], 'radius': 0.05}
               for i in range(10)]
    scenario = scenario_from_dict({'start': [0, 0, 0], 'goal': [2.0, 0.0, 0.0], 'duration': 5.0,
                                   'controller': {'max_obstacles': 2},
                                   'static_obstacles': statics})
    assert scenario.num_obstacles == 10 and scenario.controller.max_obstacles == 2


def test_silent_intervals_of_a_moving_obstacle():
    base = {'start': [0.0, 0.0, 0.0], 'goal': [1.0, 0.0, 0.0], 'duration': 5.0}
    mover = {'address': 11, 'radius': 0.1, 'start': [1.0, 1.0], 'velocity': [0.1, 0.0]}
    scenario = scenario_from_dict(dict(base, moving_obstacles=[
        dict(mover, silent=[[1.0, 2.0], [3.0, float('inf')]])]))
    m = scenario.moving_obstacles[0]
    assert m.silent == ((1.0, 2.0), (3.0, math.inf))
    assert [m.is_silent(t) for t in (0.5, 1.0, 1.99, 2.0, 2.5, 3.0, 100.0)] == \
        [False, True, True, False, False, True, True]
    # it moves on while silent: the motion law ignores it
    assert m.state_at(1.5).x == pytest.approx(1.15)
    for bad, match in (([[2.0, 1.0]], r'silent\[0\]: t1 = 1.0 must be greater'),
                       ([[-1.0, 1.0]], r'silent\[0\]\[0\]'), ([1.0], r'silent\[0\]: expected'),
                       ('1-2', r'silent: expected a list')):
        with pytest.raises(ValueError, match=r'moving_obstacles\[0\]\.' + match):
            scenario_from_dict(dict(base, moving_obstacles=[dict(mover, silent=bad)]))
