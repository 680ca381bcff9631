"""Scenario families: every generated scenario is valid, reproducible from its seed, in the schema,
and has the geometry its family promises (head-on, overtaking, pincer, clutter, noise ranges; the
fleets' antipodal swap, crossing streams and random pairs, with starts and goals clear of each
other)."""
import math

import numpy as np
import pytest
import yaml

from mecanum_nav.offline.families import (FAMILIES, FLEET_FAMILIES, SIGHTING_TIME_S,
                                          FamilyError, family_parameters, generate_scenario,
                                          validity_problems)
from mecanum_nav.offline.campaign import scenario_yaml
from mecanum_nav.scenario import load_scenario, scenario_from_dict

PER_FAMILY = 25


def _generate(family, index, seed=3, **overrides):
    return generate_scenario(family, index, family_parameters(family, dict(count=1, **overrides)),
                             seed)


def _route_direction(data):
    start, goal = np.array(data['start'][:2]), np.array(data['goal'][:2])
    return (goal - start) / np.linalg.norm(goal - start)


@pytest.mark.parametrize('family', FAMILIES)
def test_every_generated_scenario_is_valid_and_clear_at_the_start(family):
    for index in range(PER_FAMILY):
        data = _generate(family, index)
        scenario = scenario_from_dict(yaml.safe_load(scenario_yaml(data)))
        assert validity_problems(scenario) == []
        settings = scenario.controller
        for obstacle in scenario.obstacles_at(0.0):
            distance = math.hypot(scenario.start[0] - obstacle.x, scenario.start[1] - obstacle.y)
            assert distance >= settings.robot_radius + obstacle.radius + settings.d_safe
        # Movers stay clear of the start's safety circle for SIGHTING_TIME_S (sampled every
        # 10 ms): the tracker sees them before they could reach a robot still standing there.
        for t in np.arange(0.0, SIGHTING_TIME_S + 1e-9, 0.01):
            for obstacle in scenario.obstacles_at(float(t)):
                distance = math.hypot(scenario.start[0] - obstacle.x,
                                      scenario.start[1] - obstacle.y)
                assert distance >= settings.robot_radius + obstacle.radius + settings.d_safe, \
                    (family, index, t, obstacle.id)
        final = scenario.final_pose()
        for obstacle in scenario.static_obstacles:
            distance = math.hypot(final[0] - obstacle.x, final[1] - obstacle.y)
            assert distance >= settings.robot_radius + obstacle.radius + settings.d_safe


def test_same_seed_gives_identical_yaml_and_other_seeds_differ():
    for family in FAMILIES:
        first = scenario_yaml(_generate(family, 4, seed=11))
        assert scenario_yaml(_generate(family, 4, seed=11)) == first
        assert scenario_yaml(_generate(family, 4, seed=12)) != first
        assert scenario_yaml(_generate(family, 5, seed=11)) != first


def test_a_case_does_not_depend_on_the_count_of_its_family():
    small = generate_scenario('random_setpoint', 2, family_parameters('random_setpoint',
                                                                      {'count': 3}), 5)
    large = generate_scenario('random_setpoint', 2, family_parameters('random_setpoint',
                                                                      {'count': 300}), 5)
    assert small == large


def test_validity_problems_names_a_start_inside_a_safety_circle():
    scenario = scenario_from_dict({
        'start': [0.0, 0.0, 0.0], 'goal': [2.0, 2.0, 0.0], 'duration': 5.0,
        # 0.3 m from the start; robot 0.235 + obstacle 0.1 + d_safe 0.03 = 0.365 m needed.
        'static_obstacles': [{'position': [0.3, 0.0], 'radius': 0.1}],
        'moving_obstacles': [{'address': 11, 'radius': 0.1, 'start': [2.0, 2.0],
                              'velocity': [0.0, 0.0]}]})
    problems = validity_problems(scenario)
    assert len(problems) == 1 and 'start 0.300 m from obstacle 1000' in problems[0]


def test_head_on_obstacle_walks_down_the_route_towards_the_robot():
    for index in range(10):
        data = _generate('head_on', index, lateral_offset_m=0.0)
        direction = _route_direction(data)
        (mover,) = data['moving_obstacles']
        velocity = np.array(mover['velocity'])
        assert np.dot(velocity, direction) == pytest.approx(-np.linalg.norm(velocity), rel=1e-3)
        # It starts on the route line (offset 0), ahead of the robot.
        relative = np.array(mover['start']) - np.array(data['start'][:2])
        assert abs(np.cross(direction, relative)) < 1e-3
        assert np.dot(direction, relative) > 0.0


def test_overtaking_obstacle_is_ahead_and_goes_the_same_way_slower_than_the_robot():
    for index in range(10):
        data = _generate('overtaking', index)
        direction = _route_direction(data)
        (mover,) = data['moving_obstacles']
        velocity = np.array(mover['velocity'])
        assert np.dot(velocity, direction) == pytest.approx(np.linalg.norm(velocity), rel=1e-3)
        assert 0.02 - 1e-4 <= np.linalg.norm(velocity) <= 0.08 + 1e-4
        assert np.dot(direction, np.array(mover['start']) - np.array(data['start'][:2])) > 0.0


def test_pincer_obstacles_come_from_both_sides_and_converge():
    for index in range(10):
        data = _generate('pincer', index)
        scenario = scenario_from_dict(data)
        first, second = scenario.moving_obstacles
        direction = _route_direction(data)
        start = np.array(data['start'][:2])
        sides = [np.cross(direction, m.start - start) for m in (first, second)]
        assert sides[0] * sides[1] < 0.0  # one left of the route, one right
        gap = [np.linalg.norm(first.position_velocity_at(t)[0] - second.position_velocity_at(t)[0])
               for t in (0.0, 1.0)]
        assert gap[1] < gap[0]


def test_dense_clutter_and_noise_ranges_are_respected():
    for index in range(10):
        clutter = _generate('dense_clutter', index)
        assert 4 <= len(clutter['static_obstacles']) <= 7
        assert all(0.04 <= s['radius'] <= 0.1 for s in clutter['static_obstacles'])
        plant = _generate('noisy_lag', index)['plant']
        assert 0.005 <= plant['position_noise_std_m'] <= 0.03
        assert 0.02 <= plant['actuator_time_constant_s'] <= 0.15
        assert plant['seed'] >= 0


def test_tracking_family_starts_on_its_path():
    for index in range(10):
        data = _generate('tracking_crossers', index)
        scenario = scenario_from_dict(data)
        assert scenario.goal is None
        reference_start = scenario.reference().pose_at(0.0)
        assert np.allclose(scenario.start[:2], reference_start[:2], atol=1e-4)
        assert len(scenario.moving_obstacles) in (1, 2)


def test_bad_family_parameters_are_rejected_with_their_path():
    with pytest.raises(FamilyError, match='families.wandering: unknown family'):
        family_parameters('wandering', {})
    with pytest.raises(FamilyError, match=r'families.head_on.speed: unknown key'):
        family_parameters('head_on', {'speed': 1.0})
    with pytest.raises(FamilyError, match=r'families.pincer.obstacle_speed_m_s: expected'):
        family_parameters('pincer', {'obstacle_speed_m_s': [0.2, 0.1]})
    with pytest.raises(FamilyError, match=r'families.noisy_lag.plant.noise: unknown key'):
        family_parameters('noisy_lag', {'plant': {'noise': 0.1}})
    with pytest.raises(FamilyError, match=r'families.clutter.wall_static_fraction: expected '
                                          r'values in \[0, 1\], got 1.5'):
        family_parameters('clutter', {'wall_static_fraction': 1.5})
    with pytest.raises(FamilyError, match=r'families.clutter.passage_extra_m: expected'):
        family_parameters('clutter', {'passage_extra_m': -0.01})


def test_written_yaml_loads_from_a_file_path(tmp_path):
    path = tmp_path / 'head_on_0000.yaml'
    path.write_text(scenario_yaml(_generate('head_on', 0)))
    scenario = load_scenario(str(path))
    assert scenario.name == 'head_on_0000' and len(scenario.moving_obstacles) == 1


def test_clutter_family_by_the_walls_with_a_way_through():
    """clutter (issue 19): 10-30 small statics, 0-5 movers, start and goal 2-25 cm from a wall,
    statics often against the walls, and always a way through: the free space of the path
    layer's model (robot-centre arena minus statics grown by robot_radius + d_safe + 0.05 m
    clearance margin) connects start and goal, judged here by shapely, not the planner."""
    from shapely.geometry import MultiPolygon, Point, box
    from shapely.ops import unary_union
    counts, by_wall = set(), 0
    total = 0
    for index in range(12):
        data = _generate('clutter', index)
        statics, movers = data['static_obstacles'], data['moving_obstacles']
        assert 10 <= len(statics) <= 30 and 0 <= len(movers) <= 5
        assert all(0.03 <= s['radius'] <= 0.08 for s in statics)
        counts.add(len(statics))
        x_min, x_max, y_min, y_max = data['arena']
        for point in (data['start'], data['goal']):
            wall = min(point[0] - x_min, x_max - point[0], point[1] - y_min, y_max - point[1])
            assert 0.02 - 1e-4 <= wall <= 0.25 + 1e-4, (index, point)
        assert 1.2 - 1e-3 <= math.dist(data['start'][:2], data['goal'][:2]) <= 2.8 + 1e-3
        for s in statics:
            x, y = s['position']
            by_wall += min(x - x_min, x_max - x, y - y_min, y_max - y) <= 0.35 + 1e-4
        total += len(statics)
        settings = data['controller']
        inflation = settings['robot_radius'] + settings['d_safe'] + 0.05
        free = box(x_min, y_min, x_max, y_max).difference(unary_union(
            [Point(*s['position']).buffer(s['radius'] + inflation, resolution=64)
             for s in statics]))
        pieces = list(free.geoms) if isinstance(free, MultiPolygon) else [free]
        start, goal = Point(*data['start'][:2]), Point(*data['goal'][:2])
        assert any(p.intersects(start) and p.intersects(goal) for p in pieces), index
        assert data['planner']['enabled'] and data['duration'] == 45.0 + data['settle_time_s']
    assert len(counts) >= 5                 # the count varies over its range
    assert by_wall >= 0.35 * total          # about half against the walls (+ random ones near)


def test_every_family_dwells_after_arrival():
    for family in FAMILIES:
        data = _generate(family, 0, dwell_s=2.5, duration_s=10.0)
        assert (data['duration'], data['settle_time_s']) == (12.5, 2.5)


def test_fast_crossers_are_faster_than_the_robot():
    for index in range(PER_FAMILY):
        data = _generate('fast_crossers', index)
        assert 1 <= len(data['moving_obstacles']) <= 2
        for mover in data['moving_obstacles']:
            assert 0.3 - 1e-4 <= math.hypot(*mover['velocity']) <= 1.0 + 1e-4
        assert data['controller']['v_max'] < 0.3


def test_cornering_starts_in_a_corner_and_drives_the_obstacles_into_it():
    arena = (-0.5, 2.5, -0.5, 2.5)
    for index in range(PER_FAMILY):
        data = _generate('cornering', index)
        (x, y), goal = data['start'][:2], np.array(data['goal'][:2])
        dx, dy = min(x - arena[0], arena[1] - x), min(y - arena[2], arena[3] - y)
        assert 0.15 - 1e-4 <= dx <= 0.45 + 1e-4 and 0.15 - 1e-4 <= dy <= 0.45 + 1e-4
        # the outward normal of the corner, and the goal along one of its walls
        sign = np.array([1.0 if x > 1.0 else -1.0, 1.0 if y > 1.0 else -1.0])
        assert goal[0] == pytest.approx(x) or goal[1] == pytest.approx(y)
        for mover in data['moving_obstacles']:
            velocity = np.array(mover['velocity'])
            # 45 deg +- 20 deg toward the corner: both components outward, each >= sin 25 deg
            assert np.all(sign * velocity >= math.sin(math.radians(25.0)) *
                          np.linalg.norm(velocity) - 1e-3)


# ------------------------------------------------------------------------------ fleet families

def _fleet(data):
    """The scenario of a generated fleet mapping, through its YAML text (as a campaign writes)."""
    return scenario_from_dict(yaml.safe_load(scenario_yaml(data)))


@pytest.mark.parametrize('family', FLEET_FAMILIES)
def test_every_fleet_case_is_valid_with_starts_and_goals_clear_of_each_other(family):
    counts = set()
    for index in range(PER_FAMILY):
        data = _generate(family, index)
        scenario = _fleet(data)
        assert scenario.is_fleet and validity_problems(scenario) == []
        robots = scenario.robots
        counts.add(len(robots))
        assert [r.name for r in robots] == ['robot%d' % i for i in range(len(robots))]
        assert [r.address for r in robots] == list(range(1, len(robots) + 1))
        assert all(m.address >= 11 for m in scenario.moving_obstacles)
        settings = robots[0].scenario.controller
        assert (settings.robot_radius, settings.v_max) == (0.235, 0.26)
        need = 2 * settings.robot_radius + settings.d_safe
        for i, a in enumerate(robots):
            for b in robots[:i]:
                for pa, pb in ((a.scenario.start, b.scenario.start),
                               (a.scenario.goal, b.scenario.goal)):
                    assert math.hypot(pa[0] - pb[0], pa[1] - pb[1]) >= need, (index, a.name)
                if family != 'fleet_swap':   # in the swap a goal is another robot's start
                    for pa, pb in ((a.scenario.start, b.scenario.goal),
                                   (a.scenario.goal, b.scenario.start)):
                        assert math.hypot(pa[0] - pb[0], pa[1] - pb[1]) >= need
        # movers clear of every robot's start for SIGHTING_TIME_S, statics of starts and goals
        for t in np.arange(0.0, SIGHTING_TIME_S + 1e-9, 0.01):
            for obstacle in scenario.obstacles_at(float(t)):
                for robot in robots:
                    start = robot.scenario.start
                    assert math.hypot(start[0] - obstacle.x, start[1] - obstacle.y) >= \
                        settings.robot_radius + obstacle.radius + settings.d_safe
    expected = {'fleet_swap': set(range(2, 7)), 'fleet_crossing': {4},
                'fleet_random': {2, 3, 4}}[family]
    assert counts == expected


def test_fleet_swap_robots_are_on_the_circle_and_go_to_the_antipodal_point():
    # 4 robots, radius 1 m round the arena centre (1, 1), the first at 0 deg, facing the centre
    data = _generate('fleet_swap', 0, robots=4, circle_radius_m=1.0, phase_deg=0.0)
    starts = [r['start'] for r in data['robots']]
    goals = [r['goal'] for r in data['robots']]
    pi = round(math.pi, 4)
    assert starts == [[2.0, 1.0, pi], [1.0, 2.0, round(-math.pi / 2, 4)],
                      [0.0, 1.0, 0.0], [1.0, 0.0, round(math.pi / 2, 4)]]
    assert goals == [[0.0, 1.0, pi], [1.0, 0.0, round(-math.pi / 2, 4)],
                     [2.0, 1.0, 0.0], [1.0, 2.0, round(math.pi / 2, 4)]]
    # 3 robots at 90 deg on 1.2 m: (1, 2.2), (1 - 1.2 sin 120, 1 + 1.2 cos 120), ...
    data = _generate('fleet_swap', 0, robots=3, circle_radius_m=1.2, phase_deg=90.0)
    for robot, angle in zip(data['robots'], (90.0, 210.0, 330.0)):
        a = math.radians(angle)
        assert robot['start'][:2] == pytest.approx([1.0 + 1.2 * math.cos(a),
                                                    1.0 + 1.2 * math.sin(a)], abs=1e-4)
        assert robot['goal'][:2] == pytest.approx([1.0 - 1.2 * math.cos(a),
                                                   1.0 - 1.2 * math.sin(a)], abs=1e-4)
    # random draws: always antipodal through the centre
    for index in range(10):
        for robot in _generate('fleet_swap', index)['robots']:
            midpoint = (np.array(robot['start'][:2]) + np.array(robot['goal'][:2])) / 2.0
            assert midpoint == pytest.approx([1.0, 1.0], abs=1e-4)


def test_fleet_crossing_has_two_perpendicular_streams():
    for index in range(10):
        data = _generate('fleet_crossing', index, robots_per_stream=2)
        directions = []
        for robot in data['robots']:
            delta = np.array(robot['goal'][:2]) - np.array(robot['start'][:2])
            directions.append(tuple(np.round(delta / np.linalg.norm(delta), 6)))
            assert 1.8 - 1e-3 <= np.linalg.norm(delta) <= 2.4 + 1e-3
        assert directions == [(1.0, 0.0)] * 2 + [(0.0, 1.0)] * 2
    assert len(_generate('fleet_crossing', 0, robots_per_stream=3)['robots']) == 6


def test_fleet_seeds_reproduce_and_do_not_depend_on_the_count():
    for family in FLEET_FAMILIES:
        first = scenario_yaml(_generate(family, 3, seed=11))
        assert scenario_yaml(_generate(family, 3, seed=11)) == first
        assert scenario_yaml(_generate(family, 3, seed=12)) != first
        assert generate_scenario(family, 3, family_parameters(family, {'count': 300}), 11) == \
            yaml.safe_load(first)


def test_fleet_family_parameters_are_checked():
    with pytest.raises(FamilyError, match=r'families.fleet_swap.robots: expected integers in '
                                          r'\[2, 10\], got 1'):
        family_parameters('fleet_swap', {'robots': 1})
    with pytest.raises(FamilyError, match=r'families.fleet_crossing.robots_per_stream'):
        family_parameters('fleet_crossing', {'robots_per_stream': [0, 2]})
    with pytest.raises(FamilyError, match='do not fit on a circle'):
        _generate('fleet_swap', 0, robots=10, circle_radius_m=0.5)
    assert set(FLEET_FAMILIES).isdisjoint(FAMILIES)   # the default campaign's families


def test_fleet_validity_names_two_robots_on_top_of_each_other():
    scenario = scenario_from_dict({'duration': 5.0, 'robots': [
        {'name': 'a', 'address': 1, 'start': [0.0, 0.0, 0.0], 'goal': [2.0, 0.0, 0.0]},
        {'name': 'b', 'address': 2, 'start': [0.48, 0.0, 0.0], 'goal': [2.0, 0.2, 0.0]}]})
    problems = validity_problems(scenario)
    assert problems == ['a and b: starts 0.480 m apart, inside their safety circles (0.500 m)',
                        'a and b: final poses 0.200 m apart, inside their safety circles '
                        '(0.500 m)']
