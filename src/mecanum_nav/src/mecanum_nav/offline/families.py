"""Scenario families for Monte-Carlo campaigns: seeded random scenarios in the scenario schema.

A family turns (parameters, seed, index) into one scenario mapping, exactly what a scenario YAML
file holds (schema: package README, section "Scenarios"), validated with
``mecanum_nav.scenario.scenario_from_dict``. The same (seed, family, index) always gives the same
mapping, whatever else the campaign contains, because each scenario draws from its own generator
seeded with (campaign seed, CRC-32 of the family name, index).

Every generated scenario is valid by construction (``validity_problems`` returns nothing): the
start is clear of every obstacle's safety circle (robot_radius + radius + d_safe, plus
``CLEAR_MARGIN_M``) at t = 0 and every mover also for its first ``SIGHTING_TIME_S`` (0.8 s, the
time the tracker needs for its first fixes and a velocity; a contact before that says nothing
about the controller), the goal (or the path's final pose) is clear of every static safety
circle, and obstacles do not start on the robot. Positions are drawn again until that holds.

Fleet families (``FLEET_FAMILIES``, issue 20: ``fleet_swap``, ``fleet_crossing``,
``fleet_random``) give a ``robots:`` scenario instead (robot0, robot1, ... at hedgehog addresses
1, 2, ...), valid the same way for every robot (a mover clear of every robot's start for
SIGHTING_TIME_S, a static of every start and goal), and no two robots' starts, nor two goals,
inside each other's safety circles (2 robot radii + d_safe, plus CLEAR_MARGIN_M); ``FAMILIES``
stays the single-robot ones (the default campaign runs every one of them).

Parameters are either one value or ``[low, high]`` (drawn uniformly; integers for the obstacle
and robot counts); ``FAMILY_PARAMETERS`` and ``FLEET_FAMILY_PARAMETERS`` list each family's keys
and defaults (README, section "Campaigns"). A campaign tool, so it lives in the offline layer, but it needs numpy and the
scenario module only (no CasADi, no matplotlib).
"""
import math
import zlib
from typing import Any, Dict, List

import numpy as np

from mecanum_nav.controller.settings import ControllerSettings
from mecanum_nav.scenario import (DEFAULT_ARENA, Scenario, build_path_reference,
                                  goal_defaults as scenario_goal_defaults,
                                  scenario_from_dict)

CLEAR_MARGIN_M = 0.05  # extra distance beyond the safety circle at t = 0 (the D-CBF needs h > 0)
SIGHTING_TIME_S = 0.8  # a mover stays clear of the start's safety circle this long from t = 0
MAX_DRAWS = 2000  # rejection-sampling attempts per placed item before the family gives up
FIRST_MOVING_ADDRESS = 11  # hedgehog addresses of the simulated moving obstacles: 11, 12, ...
DIGITS = 4  # values in the written YAML are rounded to 0.1 mm / 0.1 mrad
MODE_SHIPPED = 'shipped'   # a goal gets what a clicked goal gets (path layer, candidates)
MODE_PAPER = 'paper'       # the paper's controller: bare goal, one candidate
MODES = (MODE_SHIPPED, MODE_PAPER)
PLANT_RANGE_KEYS = ('actuator_time_constant_s', 'position_noise_std_m', 'heading_noise_std_rad',
                    'obstacle_position_noise_std_m')
PLANT_FIXED_KEYS = ('substeps', 'integration', 'localisation')

# Keys every family takes, with their defaults.
COMMON_PARAMETERS = {
    'count': 0,                           # scenarios of this family [-]
    'duration_s': 15.0,                   # simulated time of each scenario [s]
    'dwell_s': 3.0,                       # keep simulating this long after arrival [s]
    'travel_m': [0.8, 2.2],               # start -> goal distance (set-point families) [m]
    'static_obstacles': 0,                # number of static obstacles [-]
    'moving_obstacles': 0,                # number of moving obstacles [-]
    'static_radius_m': [0.05, 0.15],      # [m]
    'moving_radius_m': [0.08, 0.12],      # [m]
    'obstacle_speed_m_s': [0.05, 0.15],   # moving obstacle speed [m/s]
    'arrival_jitter_s': [-1.0, 1.0],      # crossing time minus the robot's nominal arrival [s]
    'goal_tolerance_m': 0.05,             # [m] (the paper's 2 cm is too tight under noise)
    'goal_tolerance_deg': 5.0,            # [deg]
    'plant': {},                          # PlantSettings fields: a value or [low, high]
    'controller': {},                     # ControllerSettings overrides for this family
}
# Family -> its own keys and defaults (on top of COMMON_PARAMETERS).
FAMILY_PARAMETERS = {
    'random_setpoint': {'static_obstacles': [0, 3], 'moving_obstacles': [0, 2]},
    'head_on': {'moving_obstacles': 1, 'lateral_offset_m': [-0.1, 0.1],
                'obstacle_speed_m_s': [0.05, 0.2]},
    'overtaking': {'moving_obstacles': 1, 'lead_fraction': [0.15, 0.35],
                   'obstacle_speed_m_s': [0.02, 0.08], 'lateral_offset_m': [-0.05, 0.05],
                   'travel_m': [1.6, 2.4]},
    'pincer': {'moving_obstacles': 2, 'meet_fraction': [0.35, 0.65],
               'approach_angle_deg': [30.0, 90.0]},
    'dense_clutter': {'static_obstacles': [4, 7], 'moving_obstacles': [0, 1],
                      'static_radius_m': [0.04, 0.1]},
    'tracking_crossers': {'moving_obstacles': [1, 2], 'path_speed_m_s': [0.1, 0.2],
                          'corner': [True, False]},
    # Obstacles faster than the robot (0.26 m/s): the barrier can be infeasible (issue 18).
    'fast_crossers': {'moving_obstacles': [1, 2], 'obstacle_speed_m_s': [0.3, 1.0]},
    # The robot starts in a corner pocket and drives along a wall; obstacles drive diagonally
    # into the corner or onto its route, pushing it toward the walls.
    'cornering': {'moving_obstacles': [1, 2], 'obstacle_speed_m_s': [0.1, 0.25],
                  'corner_inset_m': [0.15, 0.45], 'travel_m': [0.8, 1.8],
                  'approach_deviation_deg': [-20.0, 20.0], 'arrival_jitter_s': [-0.5, 1.0]},
    'noisy_lag': {'static_obstacles': [0, 2], 'moving_obstacles': [0, 2],
                  'plant': {'position_noise_std_m': [0.005, 0.03],
                            'heading_noise_std_rad': [0.0, 0.03],
                            'obstacle_position_noise_std_m': [0.0, 0.02],
                            'actuator_time_constant_s': [0.02, 0.15]}},
    # issue 19: a cluttered room; start and goal by the walls, statics half against the walls,
    # each static kept only if the planner's model still connects start and goal with
    # passage_extra_m to spare (beyond the path layer's clearance margin)
    'clutter': {'static_obstacles': [10, 30], 'moving_obstacles': [0, 5],
                'static_radius_m': [0.03, 0.08], 'travel_m': [1.2, 2.8],
                'wall_offset_m': [0.02, 0.25], 'wall_static_fraction': 0.5,
                'passage_extra_m': 0.03, 'duration_s': 45.0},
}
FAMILIES = tuple(FAMILY_PARAMETERS)   # the single-robot families (the default campaign's)
# Fleet families (issue 20): several robots in one arena, ``robots:`` scenarios run by
# offline.fleet; every robot gets the campaign's controller (robot radius 0.235 m and the
# paper's limits by default). Robots are robot0, robot1, ... with hedgehog addresses 1, 2, ...
FLEET_FAMILY_PARAMETERS = {
    # the classic benchmark: robots evenly on a circle round the arena centre, each to the
    # antipodal point, facing the centre
    'fleet_swap': {'robots': [2, 6], 'circle_radius_m': [0.9, 1.3], 'phase_deg': [0.0, 360.0],
                   'duration_s': 30.0},
    # two streams crossing at right angles near the arena centre: robots_per_stream side by
    # side lane_spacing_m apart, one stream along +x, the other along +y, travel_m each; a
    # stream's segment is shifted back along its direction by stream_offset_m (who is first)
    'fleet_crossing': {'robots_per_stream': 2, 'lane_spacing_m': [0.6, 0.8],
                       'travel_m': [1.8, 2.4], 'centre_offset_m': [-0.15, 0.15],
                       'stream_offset_m': [-0.2, 0.2], 'duration_s': 30.0},
    # random start/goal pairs (all starts and goals clear of one another), movers crossing
    # the robots' routes
    'fleet_random': {'robots': [2, 4], 'moving_obstacles': [0, 3], 'travel_m': [1.0, 2.4],
                     'duration_s': 30.0},
}
FLEET_FAMILIES = tuple(FLEET_FAMILY_PARAMETERS)
ALL_FAMILY_PARAMETERS = dict(FAMILY_PARAMETERS, **FLEET_FAMILY_PARAMETERS)
ALL_FAMILIES = FAMILIES + FLEET_FAMILIES
MAX_FLEET_ROBOTS = FIRST_MOVING_ADDRESS - 1   # robot addresses 1 .. 10, movers 11, 12, ...
INTEGER_KEYS = ('count', 'static_obstacles', 'moving_obstacles', 'robots', 'robots_per_stream')


class FamilyError(ValueError):
    """A campaign spec's family entry is malformed; the message starts with its path."""


# ------------------------------------------------------------------------------------ parameters

def family_parameters(family: str, overrides: Dict[str, Any], where: str = '') -> Dict[str, Any]:
    """The family's parameters: defaults, then ``overrides``; unknown keys raise ``FamilyError``."""
    where = where or 'families.%s' % family
    if family not in ALL_FAMILY_PARAMETERS:
        raise FamilyError('%s: unknown family (known: %s)' % (where, ', '.join(ALL_FAMILIES)))
    params = dict(COMMON_PARAMETERS)
    params.update(ALL_FAMILY_PARAMETERS[family])
    if not isinstance(overrides, dict):
        raise FamilyError('%s: expected a mapping, got %r' % (where, overrides))
    for key in overrides:
        if key not in params:
            raise FamilyError('%s.%s: unknown key (allowed: %s)' % (where, key, ', '.join(params)))
    params.update(overrides)
    params['plant'] = dict(ALL_FAMILY_PARAMETERS[family].get('plant', {}),
                           **(overrides.get('plant') or {}))
    for key, value in params.items():
        if key in ('plant', 'controller', 'corner'):
            continue
        _check_range(value, '%s.%s' % (where, key), integer=key in INTEGER_KEYS)
    count = params['count']
    if not isinstance(count, int) or isinstance(count, bool) or count < 0:
        raise FamilyError('%s.count: expected an integer >= 0, got %r' % (where, count))
    for key, value in params['plant'].items():
        if key in PLANT_RANGE_KEYS:
            _check_range(value, '%s.plant.%s' % (where, key))
        elif key not in PLANT_FIXED_KEYS:
            raise FamilyError('%s.plant.%s: unknown key (allowed: %s)'
                              % (where, key, ', '.join(PLANT_RANGE_KEYS + PLANT_FIXED_KEYS)))
    if not isinstance(params['controller'], dict):
        raise FamilyError('%s.controller: expected a mapping of ControllerSettings fields' % where)
    if family == 'clutter':
        _check_clutter(params, where)
    if family in FLEET_FAMILIES:
        _check_fleet(params, where)
    return params


def _check_fleet(params, where):
    """A fleet family's robot counts: 2 .. MAX_FLEET_ROBOTS robots (robots_per_stream: 1 ..
    MAX_FLEET_ROBOTS / 2 per stream)."""
    for key, low, high in (('robots', 2, MAX_FLEET_ROBOTS),
                           ('robots_per_stream', 1, MAX_FLEET_ROBOTS // 2)):
        if key not in params:
            continue
        value = params[key]
        values = value if isinstance(value, list) else [value]
        if not all(low <= v <= high for v in values):
            raise FamilyError('%s.%s: expected integers in [%d, %d], got %r'
                              % (where, key, low, high, value))


def _check_clutter(params, where):
    """clutter's own bounds: wall_static_fraction in [0, 1], passage_extra_m and wall_offset_m
    >= 0 [m]."""
    for key, low, high in (('wall_static_fraction', 0.0, 1.0), ('passage_extra_m', 0.0, 1.0),
                           ('wall_offset_m', 0.0, 1.0)):
        value = params[key]
        values = value if isinstance(value, list) else [value]
        if not all(low <= v <= high for v in values):
            raise FamilyError('%s.%s: expected values in [%g, %g], got %r'
                              % (where, key, low, high, value))


def _check_range(value, where, integer=False):
    kind = (int,) if integer else (int, float)
    values = value if isinstance(value, list) else [value]
    ok = (len(values) in (1, 2) and all(isinstance(v, kind) and not isinstance(v, bool)
                                        and math.isfinite(v) for v in values))
    if not ok or (len(values) == 2 and values[0] > values[1]):
        raise FamilyError('%s: expected %s or [low, high] with low <= high, got %r'
                          % (where, 'an integer' if integer else 'a number', value))


def _draw(rng, value, integer=False):
    """One value of a parameter: the value itself, or uniform in [low, high]."""
    if not isinstance(value, list):
        return value
    low, high = value
    if integer:
        return int(rng.integers(low, high + 1))
    return float(rng.uniform(low, high))


def _round(value):
    return round(float(value), DIGITS)


def _unit(angle):
    return np.array([math.cos(angle), math.sin(angle)])


# ------------------------------------------------------------------------------------ generation

class _Builder(object):
    """Draws one scenario: start, goal or path, obstacles, plant; checks clearances as it goes."""

    def __init__(self, family, index, params, controller: ControllerSettings, arena, seed):
        self.family, self.index, self.params = family, index, params
        self.settings, self.arena = controller, tuple(arena)
        self.rng = np.random.default_rng([int(seed), zlib.crc32(family.encode()), int(index)])
        self.static: List[dict] = []
        self.moving: List[dict] = []
        self.start = self.goal = None
        self.path = None

    def value(self, key, integer=False):
        return _draw(self.rng, self.params[key], integer or key in INTEGER_KEYS)

    def safety_distance(self, radius):
        return self.settings.robot_radius + radius + self.settings.d_safe + CLEAR_MARGIN_M

    def uniform_point(self, inset=0.0):
        x_min, x_max, y_min, y_max = self.arena
        return np.array([self.rng.uniform(x_min + inset, x_max - inset),
                         self.rng.uniform(y_min + inset, y_max - inset)])

    def nominal_speed(self):
        # The holonomic robot drives both linear axes at v_max: along a diagonal that is
        # sqrt(2) v_max, along an axis v_max; the mean is a fair guess of when it gets somewhere.
        return self.settings.v_max * (1.0 + math.sqrt(2.0)) / 2.0

    def draw_start_goal(self):
        for _ in range(MAX_DRAWS):
            start = self.uniform_point(inset=0.1)
            travel = self.value('travel_m')
            goal = start + travel * _unit(self.rng.uniform(-math.pi, math.pi))
            if self.inside(goal, 0.1):
                self.start = np.array([start[0], start[1], self.rng.uniform(-math.pi, math.pi)])
                self.goal = np.array([goal[0], goal[1], self.rng.uniform(-math.pi, math.pi)])
                self.start = np.array([_round(v) for v in self.start])
                self.goal = np.array([_round(v) for v in self.goal])
                return
        raise FamilyError('%s: no start/goal pair %r m apart fits the arena %r'
                          % (self.family, self.params['travel_m'], self.arena))

    def draw_corner_start_goal(self):
        """Start in a random corner pocket (corner_inset_m from both walls), goal travel_m along
        one of the two walls (same inset), both headings random."""
        x_min, x_max, y_min, y_max = self.arena
        for _ in range(MAX_DRAWS):
            sx, sy = (1.0 if self.rng.uniform() < 0.5 else -1.0 for _ in range(2))
            corner = np.array([x_max if sx > 0 else x_min, y_max if sy > 0 else y_min])
            self.corner_sign = np.array([sx, sy])   # outward normal of the corner's two walls
            start = corner - self.corner_sign * np.array([self.value('corner_inset_m'),
                                                          self.value('corner_inset_m')])
            along = np.array([-sx, 0.0]) if self.rng.uniform() < 0.5 else np.array([0.0, -sy])
            goal = start + self.value('travel_m') * along
            if self.inside(start, 0.1) and self.inside(goal, 0.1):
                self.start = np.array([_round(start[0]), _round(start[1]),
                                       _round(self.rng.uniform(-math.pi, math.pi))])
                self.goal = np.array([_round(goal[0]), _round(goal[1]),
                                      _round(self.rng.uniform(-math.pi, math.pi))])
                return
        raise FamilyError('%s: no corner start with a goal %r m along a wall fits the arena %r'
                          % (self.family, self.params['travel_m'], self.arena))

    def draw_path(self):
        """A straight line or an L (one corner) from the start, driven at path_speed_m_s."""
        speed = _round(self.value('path_speed_m_s'))
        length = max(speed * (self.params['duration_s'] - 5.0), 0.3)
        corner = self.params['corner']
        corner = bool(self.rng.integers(0, 2)) if isinstance(corner, list) else bool(corner)
        for _ in range(MAX_DRAWS):
            start = self.uniform_point(inset=0.1)
            heading = self.rng.uniform(-math.pi, math.pi)
            if corner:
                first = length * self.rng.uniform(0.3, 0.7)
                turn = math.copysign(math.pi / 2.0, self.rng.uniform(-1.0, 1.0))
                middle = start + first * _unit(heading)
                end = middle + (length - first) * _unit(heading + turn)
                points = [start, middle, end]
            else:
                end = start + length * _unit(heading)
                points = [start, end]
            if all(self.inside(p, 0.1) for p in points):
                points = [[_round(p[0]), _round(p[1])] for p in points]
                if corner:
                    self.path = {'type': 'waypoints', 'points': points, 'speed': speed,
                                 'heading': 'tangent'}
                else:
                    self.path = {'type': 'line', 'start': points[0], 'end': points[1],
                                 'speed': speed, 'heading': 'tangent'}
                reference = build_path_reference(dict(self.path, t_start=0.0, closed=False))
                self.start = np.array([_round(v) for v in reference.pose_at(0.0)])
                self.goal = np.asarray(reference.final_pose(), dtype=float)
                self.path_reference = reference
                return
        raise FamilyError('%s: no path of %.2f m fits the arena %r' % (self.family, length,
                                                                        self.arena))

    def inside(self, point, inset=0.0):
        x_min, x_max, y_min, y_max = self.arena
        return (x_min + inset <= point[0] <= x_max - inset
                and y_min + inset <= point[1] <= y_max - inset)

    def robot_position_at(self, fraction):
        """Point at ``fraction`` of the way along the straight line or path, and the direction."""
        if self.path is not None:
            reference = self.path_reference
            t = fraction * reference.duration()
            pose = reference.pose_at(t)
            return pose[:2], _unit(pose[2]), t
        delta = self.goal[:2] - self.start[:2]
        distance = float(np.hypot(*delta))
        return (self.start[:2] + fraction * delta, delta / distance,
                fraction * distance / self.nominal_speed())

    def clear_of_start(self, position, radius, velocity=(0.0, 0.0), start=None):
        """Clear of the start's safety circle (plus CLEAR_MARGIN_M) at t = 0 and, moving at
        ``velocity``, for the first SIGHTING_TIME_S: a mover that would reach a robot still
        standing at its start before the tracker has its first fixes and a velocity tests the
        perception delay, not the controller. ``start``: that start (default: the robot's)."""
        start = self.start if start is None else start
        offset = np.asarray(position, dtype=float) - np.asarray(start, dtype=float)[:2]
        velocity = np.asarray(velocity, dtype=float)
        speed2 = float(velocity @ velocity)
        t = 0.0 if speed2 == 0.0 else min(max(-float(offset @ velocity) / speed2, 0.0),
                                           SIGHTING_TIME_S)
        return float(np.hypot(*(offset + t * velocity))) >= self.safety_distance(radius)

    def add_static(self, position, radius):
        position = np.array([_round(position[0]), _round(position[1])])
        radius = _round(radius)
        if not (self.inside(position) and self.clear_of_start(position, radius)
                and float(np.hypot(*(position - self.goal[:2]))) >= self.safety_distance(radius)):
            return False
        self.static.append({'position': position.tolist(), 'radius': radius})
        return True

    def add_moving(self, position, velocity, radius):
        position = np.array([_round(position[0]), _round(position[1])])
        velocity = np.array([_round(velocity[0]), _round(velocity[1])])
        radius = _round(radius)
        if not self.clear_of_start(position, radius, velocity):
            return False
        for other in self.moving:  # two movers that start overlapping are not a scenario
            if float(np.hypot(*(position - np.array(other['start'])))) < radius + other['radius']:
                return False
        entry = {'address': FIRST_MOVING_ADDRESS + len(self.moving), 'radius': radius,
                 'start': position.tolist(), 'velocity': velocity.tolist()}
        self.moving.append(entry)
        return True

    def repeat(self, what, attempt):
        for _ in range(MAX_DRAWS):
            if attempt():
                return
        raise FamilyError('%s #%d: could not place %s clear of the start and goal in %d draws'
                          % (self.family, self.index, what, MAX_DRAWS))

    # -- obstacle patterns ------------------------------------------------------------------------

    def static_near_route(self):
        """A static obstacle near the straight route (the ones that matter)."""
        def attempt():
            point, direction, _ = self.robot_position_at(self.rng.uniform(0.15, 0.85))
            normal = np.array([-direction[1], direction[0]])
            return self.add_static(point + self.rng.uniform(-0.4, 0.4) * normal,
                                   self.value('static_radius_m'))
        self.repeat('a static obstacle', attempt)

    def static_anywhere(self):
        self.repeat('a static obstacle', lambda: self.add_static(
            self.uniform_point(), self.value('static_radius_m')))

    def crosser(self):
        """Crosses the route at a random point when the robot would nominally be there."""
        def attempt():
            point, direction, t_cross = self.robot_position_at(self.rng.uniform(0.2, 0.8))
            t_cross = max(t_cross + self.value('arrival_jitter_s'), 0.5)
            side = 1.0 if self.rng.uniform() < 0.5 else -1.0
            angle = math.atan2(direction[1], direction[0]) + side * math.radians(
                self.rng.uniform(60.0, 120.0))
            velocity = self.value('obstacle_speed_m_s') * _unit(angle)
            return self.add_moving(point - t_cross * velocity, velocity,
                                   self.value('moving_radius_m'))
        self.repeat('a crossing obstacle', attempt)

    def head_on(self):
        """Starts beyond the goal side of the route and walks along it towards the start."""
        def attempt():
            point, direction, t_meet = self.robot_position_at(self.rng.uniform(0.4, 0.7))
            speed = self.value('obstacle_speed_m_s')
            normal = np.array([-direction[1], direction[0]])
            # Meet at ``point``: the obstacle covers speed * t_meet against the robot's direction.
            start = point + speed * t_meet * direction + self.value('lateral_offset_m') * normal
            return self.add_moving(start, -speed * direction, self.value('moving_radius_m'))
        self.repeat('a head-on obstacle', attempt)

    def overtaken(self):
        """A slow obstacle ahead on the route, going the same way: the robot must pass it."""
        def attempt():
            point, direction, _ = self.robot_position_at(self.value('lead_fraction'))
            normal = np.array([-direction[1], direction[0]])
            speed = self.value('obstacle_speed_m_s')
            return self.add_moving(point + self.value('lateral_offset_m') * normal,
                                   speed * direction, self.value('moving_radius_m'))
        self.repeat('an obstacle to overtake', attempt)

    def corner_driver(self):
        """Drives diagonally toward the robot's corner (45 deg between the two walls, deviated by
        approach_deviation_deg), reaching a point of the route between the start and 60 % of it
        when the robot nominally gets there (plus arrival_jitter_s, at least 1.5 s): it pushes
        the robot into the walls."""
        def attempt():
            point, _, t_meet = self.robot_position_at(self.rng.uniform(0.0, 0.6))
            t_meet = max(t_meet + self.value('arrival_jitter_s'), 1.5)
            diagonal = math.atan2(self.corner_sign[1], self.corner_sign[0])
            angle = diagonal + math.radians(self.value('approach_deviation_deg'))
            velocity = self.value('obstacle_speed_m_s') * _unit(angle)
            radius = self.value('moving_radius_m')
            start = point - t_meet * velocity
            if not self.add_moving(start, velocity, radius):
                return False
            self.moving[-1]['t_stop'] = _round(self.time_to_wall(start, velocity, radius))
            return True
        self.repeat('an obstacle driving into the corner', attempt)

    def time_to_wall(self, start, velocity, radius):
        """When a disc from ``start`` at ``velocity`` touches the room's wall: the arena is the
        robot-centre bounds, so the wall is robot_radius beyond it (an obstacle parks there,
        pinning the robot, instead of leaving the room and the beacons' map)."""
        x_min, x_max, y_min, y_max = self.arena
        room = self.settings.robot_radius - radius
        times = []
        for axis, (low, high) in enumerate(((x_min, x_max), (y_min, y_max))):
            if velocity[axis] > 0.0:
                times.append((high + room - start[axis]) / velocity[axis])
            elif velocity[axis] < 0.0:
                times.append((low - room - start[axis]) / velocity[axis])
        return max(min(times), 0.1)

    def pincer_pair(self):
        """Two obstacles from either side of the route converging on one point of it."""
        def attempt():
            self.moving = []
            point, direction, t_meet = self.robot_position_at(self.value('meet_fraction'))
            t_meet = max(t_meet + self.value('arrival_jitter_s'), 0.5)
            heading = math.atan2(direction[1], direction[0])
            placed = True
            for side in (1.0, -1.0):
                # Coming from ahead-left and ahead-right at approach_angle to the route.
                angle = heading + math.pi - side * math.radians(self.value('approach_angle_deg'))
                velocity = -self.value('obstacle_speed_m_s') * _unit(angle)
                placed = placed and self.add_moving(point - t_meet * velocity, velocity,
                                                    self.value('moving_radius_m'))
            return placed
        self.repeat('a pincer pair', attempt)

    # -- clutter (issue 19) -------------------------------------------------------------------

    def near_wall_point(self, offset):
        """A point ``offset`` [m] inside a random wall of the arena, anywhere along it."""
        x_min, x_max, y_min, y_max = self.arena
        wall = int(self.rng.integers(0, 4))
        along_x = self.rng.uniform(x_min + offset, x_max - offset)
        along_y = self.rng.uniform(y_min + offset, y_max - offset)
        return np.array([(x_min + offset, along_y), (x_max - offset, along_y),
                         (along_x, y_min + offset), (along_x, y_max - offset)][wall])

    def draw_start_goal_by_walls(self):
        """Start and goal each ``wall_offset_m`` from a wall, ``travel_m`` apart."""
        low, high = (self.params['travel_m'] if isinstance(self.params['travel_m'], list)
                     else (self.params['travel_m'],) * 2)
        for _ in range(MAX_DRAWS):
            start = self.near_wall_point(self.value('wall_offset_m'))
            goal = self.near_wall_point(self.value('wall_offset_m'))
            if low <= float(np.hypot(*(goal - start))) <= high:
                self.start = np.array([_round(v) for v in (start[0], start[1],
                                                           self.rng.uniform(-math.pi, math.pi))])
                self.goal = np.array([_round(v) for v in (goal[0], goal[1],
                                                          self.rng.uniform(-math.pi, math.pi))])
                return
        raise FamilyError('%s: no start/goal pair by the walls %r m apart fits the arena %r'
                          % (self.family, self.params['travel_m'], self.arena))

    def clutter_planner(self, planner_settings):
        from mecanum_nav.planning.visibility import PathPlanner
        margin = float(planner_settings.get('clearance_margin_m', 0.05)) + \
            float(self.params['passage_extra_m'])
        return PathPlanner(self.arena, self.settings.robot_radius, self.settings.d_safe, margin)

    def connected(self, planner):
        from mecanum_nav.obstacles import ObstacleState
        statics = [ObstacleState(x=s['position'][0], y=s['position'][1], radius=s['radius'])
                   for s in self.static]
        return planner.plan(self.start, self.goal, statics).ok

    def static_keeping_a_path(self, planner):
        """A static obstacle (against a wall with probability wall_static_fraction, else
        anywhere), drawn again while it would cut every path from start to goal in the planner's
        model (complete: README "Path layer"), so every case has a way through."""
        def attempt():
            radius = self.value('static_radius_m')
            if self.rng.uniform() < float(self.params['wall_static_fraction']):
                position = self.near_wall_point(self.rng.uniform(0.0, 0.35))
            else:
                position = self.uniform_point()
            if not self.add_static(position, radius):
                return False
            if self.connected(planner):
                return True
            self.static.pop()
            return False
        self.repeat('a static obstacle that leaves a way through', attempt)


class _FleetBuilder(_Builder):
    """Draws one fleet scenario: every robot's start and goal, then the obstacles (each placed
    with a random robot as ``start``/``goal``, ``use_robot``, by the single-robot patterns). A
    mover keeps clear of every robot's start as a single robot's (``clear_of_start``), a static
    obstacle of every start and goal; robots' starts are clear of one another, so are their
    goals, by 2 robot radii + d_safe + CLEAR_MARGIN_M."""

    def __init__(self, *args):
        super(_FleetBuilder, self).__init__(*args)
        self.starts: List[np.ndarray] = []
        self.goals: List[np.ndarray] = []

    def draw_fleet(self):
        {'fleet_swap': self.draw_swap, 'fleet_crossing': self.draw_crossing,
         'fleet_random': self.draw_random}[self.family]()
        self.use_robot(0)

    def use_robot(self, index):
        self.start, self.goal = self.starts[index], self.goals[index]

    def robot_distance(self):
        """Centre distance two robots need (their safety circles plus CLEAR_MARGIN_M)."""
        return 2.0 * self.settings.robot_radius + self.settings.d_safe + CLEAR_MARGIN_M

    def add_robot(self, start, goal, start_heading, goal_heading, cross=True):
        """Place a robot if its start is clear of the other starts and its goal of the other
        goals (with ``cross``, also its start of their goals and its goal of their starts: in
        the antipodal swap a goal is another robot's start, the robot that leaves it)."""
        start = np.array([_round(start[0]), _round(start[1]), _round(start_heading)])
        goal = np.array([_round(goal[0]), _round(goal[1]), _round(goal_heading)])
        if not (self.inside(start, 0.1) and self.inside(goal, 0.1)):
            return False
        need = self.robot_distance()
        pairs = [(start, self.starts), (goal, self.goals)]
        if cross:
            pairs += [(start, self.goals), (goal, self.starts)]
        for point, others in pairs:
            if any(math.hypot(point[0] - o[0], point[1] - o[1]) < need for o in others):
                return False
        self.starts.append(start)
        self.goals.append(goal)
        return True

    def centre(self):
        x_min, x_max, y_min, y_max = self.arena
        return np.array([(x_min + x_max) / 2.0, (y_min + y_max) / 2.0])

    def draw_swap(self):
        """``robots`` evenly on a circle of circle_radius_m round the arena centre (the first at
        phase_deg), each to the antipodal point, start and goal facing the centre."""
        count = self.value('robots', integer=True)
        radius = self.value('circle_radius_m')
        phase = math.radians(self.value('phase_deg'))
        if 2.0 * radius * math.sin(math.pi / count) < self.robot_distance():
            raise FamilyError('%s #%d: %d robots do not fit on a circle of %.3f m (neighbours '
                              '%.3f m apart, %.3f m needed)' % (
                                  self.family, self.index, count, radius,
                                  2.0 * radius * math.sin(math.pi / count),
                                  self.robot_distance()))
        centre = self.centre()
        for i in range(count):
            angle = phase + 2.0 * math.pi * i / count
            heading = math.atan2(math.sin(angle + math.pi), math.cos(angle + math.pi))
            if not self.add_robot(centre + radius * _unit(angle), centre - radius * _unit(angle),
                                  heading, heading, cross=False):
                raise FamilyError('%s #%d: the circle of %.3f m does not fit the arena %r'
                                  % (self.family, self.index, radius, self.arena))

    def draw_crossing(self):
        """Two streams of robots_per_stream robots side by side (lane_spacing_m apart), one
        along +x, one along +y, crossing near the arena centre (centre_offset_m per axis); each
        stream's segment of travel_m is shifted back along its direction by its own
        stream_offset_m; every robot faces its direction of travel."""
        count = self.value('robots_per_stream', integer=True)
        for _ in range(MAX_DRAWS):
            self.starts, self.goals = [], []
            spacing, travel = self.value('lane_spacing_m'), self.value('travel_m')
            centre = self.centre() + np.array([self.value('centre_offset_m'),
                                               self.value('centre_offset_m')])
            placed = True
            for direction, normal in ((np.array([1.0, 0.0]), np.array([0.0, 1.0])),
                                      (np.array([0.0, 1.0]), np.array([1.0, 0.0]))):
                back = travel / 2.0 + self.value('stream_offset_m')
                heading = math.atan2(direction[1], direction[0])
                for k in range(count):
                    lane = (k - (count - 1) / 2.0) * spacing
                    start = centre + lane * normal - back * direction
                    placed = placed and self.add_robot(start, start + travel * direction,
                                                       heading, heading)
            if placed:
                return
        raise FamilyError('%s #%d: no two streams of %d robots with lanes %r m apart and %r m '
                          'of travel fit the arena %r' % (
                              self.family, self.index, count, self.params['lane_spacing_m'],
                              self.params['travel_m'], self.arena))

    def draw_random(self):
        """``robots`` random start/goal pairs travel_m apart, random headings, every start and
        goal clear of the others."""
        for i in range(self.value('robots', integer=True)):
            for _ in range(MAX_DRAWS):
                start = self.uniform_point(inset=0.1)
                goal = start + self.value('travel_m') * _unit(self.rng.uniform(-math.pi, math.pi))
                if self.add_robot(start, goal, self.rng.uniform(-math.pi, math.pi),
                                  self.rng.uniform(-math.pi, math.pi)):
                    break
            else:
                raise FamilyError('%s #%d: no start/goal pair for robot %d clear of the others'
                                  % (self.family, self.index, i))

    def clear_of_start(self, position, radius, velocity=(0.0, 0.0), start=None):
        starts = self.starts if start is None else [start]
        return all(_Builder.clear_of_start(self, position, radius, velocity, s) for s in starts)

    def add_static(self, position, radius):
        position = np.array([_round(position[0]), _round(position[1])])
        radius = _round(radius)
        if not (self.inside(position) and self.clear_of_start(position, radius)
                and all(float(np.hypot(*(position - g[:2]))) >= self.safety_distance(radius)
                        for g in self.goals)):
            return False
        self.static.append({'position': position.tolist(), 'radius': radius})
        return True

    def robots_section(self):
        """The scenario's ``robots:`` list: robot0, robot1, ... at hedgehog addresses 1, 2, ..."""
        return [{'name': 'robot%d' % i, 'address': 1 + i, 'start': start.tolist(),
                 'goal': goal.tolist()} for i, (start, goal) in enumerate(zip(self.starts,
                                                                              self.goals))]


def generate_scenario(family: str, index: int, params: Dict[str, Any], seed: int,
                      controller: Dict[str, Any] = None, arena=DEFAULT_ARENA,
                      mode: str = MODE_SHIPPED) -> Dict[str, Any]:
    """Scenario mapping number ``index`` of ``family`` (params from ``family_parameters``).

    ``controller`` holds campaign-wide ControllerSettings overrides (the family's own
    ``controller`` parameters win). ``mode``: 'shipped' gives a goal what mpc_dcbf gives a
    clicked goal (the path layer and ``goal_homotopy_candidates`` candidates, unless the
    overrides set ``homotopy_candidates``), 'paper' the paper's controller (no path layer, one
    candidate, whatever the overrides say). The returned mapping has passed ``scenario_from_dict``
    and ``validity_problems``; it carries the full controller settings and the ``planner``
    section, so the YAML replays the same run even if the code defaults change.
    """
    if mode not in MODES:
        raise FamilyError('mode: expected one of %s, got %r' % (', '.join(MODES), mode))
    overrides = dict(controller or {})
    overrides.update(params.get('controller') or {})
    overrides.pop('arena', None)
    goal_defaults = scenario_goal_defaults()
    planner = None
    if family != 'tracking_crossers':   # a goal (tracking_crossers track a path)
        if mode == MODE_PAPER:
            overrides['homotopy_candidates'] = 1
            planner = {'enabled': False}
        else:
            overrides.setdefault('homotopy_candidates', goal_defaults.goal_homotopy_candidates)
            planner = dict(goal_defaults.path_layer)
    settings = ControllerSettings.from_dict(dict(ControllerSettings().to_dict(), **overrides,
                                                 arena=list(arena)))
    if family in FLEET_FAMILIES:
        builder = _FleetBuilder(family, index, params, settings, arena, seed)
        builder.draw_fleet()
    else:
        builder = _Builder(family, index, params, settings, arena, seed)
    if family in FLEET_FAMILIES:
        pass
    elif family == 'tracking_crossers':
        builder.draw_path()
    elif family == 'clutter':
        builder.draw_start_goal_by_walls()
    elif family == 'cornering':
        builder.draw_corner_start_goal()
    else:
        builder.draw_start_goal()
    clutter_planner = builder.clutter_planner(planner or {}) if family == 'clutter' else None
    for _ in range(builder.value('static_obstacles')):
        if family in FLEET_FAMILIES:
            builder.use_robot(int(builder.rng.integers(0, len(builder.starts))))
            builder.static_near_route()
        elif family == 'dense_clutter':
            builder.static_anywhere()
        elif family == 'clutter':
            builder.static_keeping_a_path(clutter_planner)
        else:
            builder.static_near_route()
    movers = builder.value('moving_obstacles')
    pattern = {'head_on': builder.head_on, 'overtaking': builder.overtaken,
               'cornering': builder.corner_driver}.get(family, builder.crosser)
    if family == 'pincer':
        if movers:
            builder.pincer_pair()
    elif family in FLEET_FAMILIES:
        for _ in range(movers):   # each crosses a random robot's route
            builder.use_robot(int(builder.rng.integers(0, len(builder.starts))))
            pattern()
    else:
        for _ in range(movers):
            pattern()
    plant = {}
    for key, value in sorted(params['plant'].items()):
        plant[key] = value if key in PLANT_FIXED_KEYS else _round(_draw(builder.rng, value))
    plant['seed'] = int(builder.rng.integers(0, 2 ** 31 - 1))
    name = case_name(family, index)
    data = {
        'name': name,
        'description': '%s #%d of the campaign generator (seed %d)' % (family, index, seed),
    }
    if family not in FLEET_FAMILIES:
        data['start'] = builder.start.tolist()
    data.update({
        'arena': [float(v) for v in arena],
        # every family dwells after arrival: a ram after arrival counts
        'duration': float(params['duration_s']) + float(params['dwell_s']),
        'settle_time_s': float(params['dwell_s']),
        'goal_tolerance_m': float(params['goal_tolerance_m']),
        'goal_tolerance_deg': float(params['goal_tolerance_deg']),
    })
    if family in FLEET_FAMILIES:
        data['robots'] = builder.robots_section()
    elif builder.path is not None:
        data['path'] = builder.path
    else:
        data['goal'] = builder.goal.tolist()
    data['static_obstacles'] = builder.static
    data['moving_obstacles'] = builder.moving
    data['plant'] = plant
    controller_section = settings.to_dict()
    controller_section.pop('arena')  # the scenario's top-level arena is the one used
    data['controller'] = controller_section
    if planner is not None:
        data['planner'] = planner
    scenario = scenario_from_dict(data, default_name=name)
    problems = validity_problems(scenario)
    if problems:  # a bug in a family, never a bad draw: the builder checks as it places
        raise AssertionError('%s: generated an invalid scenario: %s' % (name, '; '.join(problems)))
    return data


def case_name(family: str, index: int) -> str:
    """``<family>_<index>`` with the index zero-padded to 4 digits (file names sort)."""
    return '%s_%04d' % (family, index)


def validity_problems(scenario: Scenario) -> List[str]:
    """What makes a scenario unfit for a campaign (empty list: fit): the start inside an
    obstacle's safety circle at t = 0, the final pose inside a static one, the start or the
    final pose outside the arena. A fleet: that for every robot (prefixed with its name), and
    two robots' starts, or two robots' final poses, inside each other's safety circles (both
    radii + d_safe)."""
    if scenario.is_fleet:
        return fleet_validity_problems(scenario)
    settings = scenario.controller
    problems = []
    final = scenario.final_pose()
    for obstacle in scenario.obstacles_at(0.0):
        needed = settings.robot_radius + obstacle.radius + settings.d_safe
        distance = math.hypot(scenario.start[0] - obstacle.x, scenario.start[1] - obstacle.y)
        if distance < needed:
            problems.append('start %.3f m from obstacle %d, inside its safety circle (%.3f m)'
                            % (distance, obstacle.id, needed))
        if obstacle.is_static:
            distance = math.hypot(final[0] - obstacle.x, final[1] - obstacle.y)
            if distance < needed:
                problems.append('final pose %.3f m from static obstacle %d, inside its safety '
                                'circle (%.3f m)' % (distance, obstacle.id, needed))
    x_min, x_max, y_min, y_max = scenario.arena
    for label, point in (('start', scenario.start), ('final pose', final)):
        if not (x_min <= point[0] <= x_max and y_min <= point[1] <= y_max):
            problems.append('%s (%.3f, %.3f) outside the arena' % (label, point[0], point[1]))
    return problems


def fleet_validity_problems(scenario: Scenario) -> List[str]:
    """``validity_problems`` of a fleet scenario (its docstring)."""
    problems = []
    robots = scenario.robots
    for robot in robots:
        problems += ['%s: %s' % (robot.name, p) for p in validity_problems(robot.scenario)]
    for i, a in enumerate(robots):
        for b in robots[:i]:
            needed = a.scenario.controller.robot_radius + b.scenario.controller.robot_radius + \
                max(a.scenario.controller.d_safe, b.scenario.controller.d_safe)
            for label, pa, pb in (('starts', a.scenario.start, b.scenario.start),
                                  ('final poses', a.scenario.final_pose(),
                                   b.scenario.final_pose())):
                distance = math.hypot(pa[0] - pb[0], pa[1] - pb[1])
                if distance < needed:
                    problems.append('%s and %s: %s %.3f m apart, inside their safety circles '
                                    '(%.3f m)' % (b.name, a.name, label, distance, needed))
    return problems
