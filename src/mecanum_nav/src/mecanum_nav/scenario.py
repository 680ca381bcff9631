"""Scenario files: start pose, goal or reference path, obstacles, arena, plant and controller settings.

A scenario is a YAML mapping (schema in the package README, section "Scenarios"). ``load_scenario``
accepts a shipped scenario name (a file in ``mecanum_nav/scenarios/``) or any path, validates every
field and raises ``ValueError`` whose message starts with the field path, for example
``moving_obstacles[1].velocity: expected 2 numbers, got [0.1]``. Unknown keys are errors too, so a
typo never silently falls back to a default.

The same ``Scenario`` object drives the offline simulator, the ``sim_obstacles`` node (ground-truth
obstacle motion via ``obstacles_at``) and the ``mission_monitor`` node (reference and goal).
"""
import dataclasses
import functools
import glob
import math
import os
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional

import numpy as np
import yaml

from mecanum_nav.controller.settings import ControllerSettings

from mecanum_nav.obstacles import ObstacleState
from mecanum_nav.planning.settings import PathLayerSettings
from mecanum_nav.reference import PathReference, Reference, SetpointReference

SCENARIO_DIR_ENV = 'MECANUM_NAV_SCENARIO_DIR'
PATH_TYPES = ('square', 'line', 'circle', 'waypoints')
PLANT_INTEGRATIONS = ('exact', 'euler', 'model')
PLANT_LOCALISATIONS = ('ideal', 'marvelmind')   # offline.feed.FEEDS
DEFAULT_ARENA = (-0.5, 2.5, -0.5, 2.5)
DEFAULT_GOAL_TOLERANCE_M = 0.02
DEFAULT_GOAL_TOLERANCE_DEG = 2.0
DEFAULT_SETTLE_TIME_S = 1.0
FIRST_STATIC_OBSTACLE_ID = 1000  # same numbering as the obstacle tracker (Obstacle.msg)


@dataclass
class PlantSettings:
    """Simulated robot and localisation imperfections (all optional; zero means ideal)."""

    actuator_time_constant_s: float = 0.0
    """First-order lag of the applied body twist behind the command [s]; 0 = none."""
    position_noise_std_m: float = 0.0
    """Standard deviation of the Gaussian noise added to the measured robot x and y [m]
    (Marvelmind advertises +-2 cm)."""
    heading_noise_std_rad: float = 0.0
    """Standard deviation of the Gaussian noise added to the measured heading [rad]."""
    obstacle_position_noise_std_m: float = 0.0
    """Standard deviation of the noise on the moving obstacles' positions given to the controller [m]."""
    seed: int = 0
    """Seed of the noise generator: the same seed reproduces the same run."""
    substeps: int = 10
    """Integration sub-steps per control period (the actuator lag is resolved at this rate)."""
    integration: str = 'exact'
    """'exact': closed-form arc of a constant body twist per sub-step (a real robot); 'euler':
    the paper's eq. 3, explicit Euler, per sub-step; 'model': the controller's own model
    (``model.step_kinematics``: eq. 3 with the midpoint heading; with substeps 1 and no lag the
    plant is exactly what the controller predicts)."""
    localisation: str = 'ideal'
    """What the navigator sees offline (``offline.feed``): 'ideal' (the true pose plus the noise
    above, ground-truth obstacles: the paper's simulation) or 'marvelmind' (simulated Marvelmind
    samples through the bridge's and the tracker's cores, seeded by ``seed``, as in sim.launch;
    the noise fields above are then not used)."""

    def validate(self, prefix='plant'):
        for name in ('actuator_time_constant_s', 'position_noise_std_m', 'heading_noise_std_rad',
                     'obstacle_position_noise_std_m'):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0.0):
                raise ValueError('%s.%s: expected a finite number >= 0, got %r' % (prefix, name, value))
        if not isinstance(self.seed, int) or isinstance(self.seed, bool) or self.seed < 0:
            raise ValueError('%s.seed: expected an integer >= 0, got %r' % (prefix, self.seed))
        if self.localisation not in PLANT_LOCALISATIONS:
            raise ValueError('%s.localisation: expected one of %s, got %r'
                             % (prefix, ', '.join(PLANT_LOCALISATIONS), self.localisation))
        if self.integration not in PLANT_INTEGRATIONS:
            raise ValueError('%s.integration: expected one of %s, got %r'
                             % (prefix, ', '.join(PLANT_INTEGRATIONS), self.integration))
        if (not isinstance(self.substeps, int) or isinstance(self.substeps, bool)
                or not 1 <= self.substeps <= 1000):
            raise ValueError('%s.substeps: expected an integer in [1, 1000], got %r'
                             % (prefix, self.substeps))
        return self


@dataclass
class MovingObstacle:
    """A circular obstacle moving on a straight line at constant velocity (optionally bouncing).

    It rests at ``start`` until ``t_start``, moves with ``velocity`` until ``t_stop`` and then rests
    again. With ``bounce`` its centre reflects off the rectangle ``bounds`` (x_min, x_max, y_min,
    y_max), a triangle wave per axis.
    """

    address: int
    radius: float
    start: np.ndarray
    velocity: np.ndarray
    t_start: float = 0.0
    t_stop: float = math.inf
    bounce: bool = False
    bounds: Optional[tuple] = None
    silent: tuple = ()
    """Intervals ((t0, t1), ...) [s] during which its hedgehog does not report (battery,
    occlusion): the obstacle still moves by its law, the simulated Marvelmind leaves it out."""

    def is_silent(self, t) -> bool:
        """Its hedgehog does not report at time ``t`` [s] (t0 <= t < t1 of an interval)."""
        return any(t0 <= t < t1 for t0, t1 in self.silent)

    def __post_init__(self):
        self.start = np.asarray(self.start, dtype=float).reshape(2)
        self.velocity = np.asarray(self.velocity, dtype=float).reshape(2)

    def _moving_time(self, t):
        return min(max(t - self.t_start, 0.0), self.t_stop - self.t_start)

    def position_velocity_at(self, t):
        """Centre [m] and velocity [m/s] at time ``t`` [s] (scenario time, 0 = start)."""
        tau = self._moving_time(t)
        moving = self.t_start <= t < self.t_stop
        position = self.start + tau * self.velocity
        velocity = self.velocity.copy() if moving else np.zeros(2)
        if self.bounce and self.bounds is not None:
            for axis in range(2):
                low, high = self.bounds[2 * axis], self.bounds[2 * axis + 1]
                span = high - low
                folded = (position[axis] - low) % (2.0 * span)
                if folded > span:
                    position[axis] = low + 2.0 * span - folded
                    velocity[axis] = -velocity[axis]
                else:
                    position[axis] = low + folded
        return position, velocity

    def state_at(self, t) -> ObstacleState:
        position, velocity = self.position_velocity_at(t)
        return ObstacleState(x=float(position[0]), y=float(position[1]), vx=float(velocity[0]),
                             vy=float(velocity[1]), radius=float(self.radius), id=int(self.address),
                             is_static=False)


@dataclass
class FleetRobot:
    """One robot of a fleet scenario (``robots:``): its name (also its ROS namespace), its
    hedgehog address, and its own single-robot view of the scenario (start, goal or path, the
    controller with its overrides; the shared arena, obstacles, plant and tolerances)."""
    name: str
    address: int
    scenario: 'Scenario'


@dataclass
class Scenario:
    """One validated scenario (see ``load_scenario``); angles in rad, lengths in m, times in s.
    A fleet scenario (``robots``) keeps its first robot's start, goal or path and controller
    here as well; the offline single-robot loop refuses it (``offline.fleet`` runs it)."""

    name: str
    description: str
    start: np.ndarray
    arena: tuple
    duration: float
    goal: Optional[np.ndarray]
    path: Optional[Dict[str, Any]]
    static_obstacles: List[ObstacleState]
    moving_obstacles: List[MovingObstacle]
    controller: ControllerSettings
    goal_tolerance_m: float = DEFAULT_GOAL_TOLERANCE_M
    goal_tolerance_rad: float = math.radians(DEFAULT_GOAL_TOLERANCE_DEG)
    plant: PlantSettings = field(default_factory=PlantSettings)
    settle_time_s: float = DEFAULT_SETTLE_TIME_S
    stop_when_reached: bool = True
    source: str = ''
    planner: Optional[PathLayerSettings] = None
    """The optional ``planner:`` mapping (path layer settings); None or ``enabled: false`` = the
    scenario runs with its bare goal or path, as the paper's do."""
    robots: Optional[List[FleetRobot]] = None
    """The robots of a fleet scenario (``robots:``), None for a single robot."""

    @property
    def is_fleet(self) -> bool:
        return self.robots is not None

    @property
    def uses_planner(self) -> bool:
        return self.planner is not None and self.planner.enabled

    @property
    def is_setpoint(self) -> bool:
        return self.goal is not None

    def reference(self) -> Reference:
        """A fresh reference object: the goal pose, or the time-parameterised path."""
        if self.goal is not None:
            return SetpointReference(np.array(self.goal, dtype=float))
        return build_path_reference(self.path)

    def final_pose(self) -> np.ndarray:
        return np.asarray(self.reference().final_pose(), dtype=float)

    def obstacles_at(self, t) -> List[ObstacleState]:
        """Ground-truth obstacles at time ``t`` [s]: the static ones first, then the moving ones."""
        states = [dataclasses.replace(obstacle) for obstacle in self.static_obstacles]
        states.extend(obstacle.state_at(t) for obstacle in self.moving_obstacles)
        return states

    @property
    def num_obstacles(self) -> int:
        return len(self.static_obstacles) + len(self.moving_obstacles)


def build_path_reference(path: Dict[str, Any]) -> Reference:
    """The ``PathReference`` for a validated ``path`` mapping (see ``_parse_path``)."""
    kind = path['type']
    heading, t_start = path['heading'], path['t_start']
    if kind == 'square':
        return PathReference.square(np.array(path['origin']), path['side'], path['speed'],
                                    heading=heading, start_corner=path['start_corner'],
                                    ccw=path['ccw'], t_start=t_start)
    if kind == 'line':
        return PathReference.line(np.array(path['start']), np.array(path['end']), path['speed'],
                                  heading=heading, t_start=t_start)
    if kind == 'circle':
        return PathReference.circle(np.array(path['center']), path['radius'], path['speed'],
                                    heading=heading, n_points=path['n_points'], t_start=t_start,
                                    ccw=path['ccw'])
    return PathReference.waypoints(np.array(path['points']), path['speed'], heading=heading,
                                   t_start=t_start, closed=path['closed'])


# ----------------------------------------------------------------------------------------- files

def scenario_dir() -> str:
    """Directory of the shipped scenario files (``$MECANUM_NAV_SCENARIO_DIR`` overrides it)."""
    override = os.environ.get(SCENARIO_DIR_ENV)
    if override:
        return override
    here = os.path.dirname(os.path.abspath(__file__))
    source_tree = os.path.normpath(os.path.join(here, '..', '..', 'scenarios'))
    if os.path.isdir(source_tree):
        return source_tree
    try:  # installed: share/mecanum_nav/scenarios
        import rospkg
        return os.path.join(rospkg.RosPack().get_path('mecanum_nav'), 'scenarios')
    except Exception:  # rospkg missing or package not on ROS_PACKAGE_PATH
        return source_tree


def shipped_scenarios() -> List[str]:
    """Names (file stems) of the scenario files shipped in ``mecanum_nav/scenarios/``, sorted."""
    return sorted(os.path.splitext(os.path.basename(p))[0]
                  for p in glob.glob(os.path.join(scenario_dir(), '*.yaml')))


def scenario_path(name: str) -> str:
    """Path of a scenario given by shipped name (``square_static``) or by file path."""
    if os.path.isfile(name):
        return os.path.abspath(name)
    candidate = os.path.join(scenario_dir(), name if name.endswith('.yaml') else name + '.yaml')
    if os.path.isfile(candidate):
        return candidate
    raise ValueError('scenario %r: no such file and no shipped scenario of that name (shipped: %s)'
                     % (name, ', '.join(shipped_scenarios()) or 'none'))


def scenario_parameter(value: str, namespace: str = '', parameter: str = 'scenario') -> Scenario:
    """The scenario named by a node parameter (``~scenario``): ``load_scenario(value)``, with a
    failure raised as the stack's ParameterError naming the parameter, the value and why."""
    from mecanum_common.settings import ParameterError
    try:
        return load_scenario(value)
    except (OSError, ValueError) as error:
        raise ParameterError(parameter, value, 'a shipped scenario name or a path (%s)' % error,
                             namespace)


MODE_SHIPPED = 'shipped'
MODE_PAPER = 'paper'
MODES = (MODE_SHIPPED, MODE_PAPER)
"""How a scenario's goal is run: 'shipped' = what mpc_dcbf gives any goal (a clicked one, a
scenario's without a ``planner:`` section): the path layer and ``goal_homotopy_candidates``
candidates (``goal_defaults``); 'paper' = the paper's controller (bare goal, one candidate)."""


def mapping_in_mode(data: Dict[str, Any], mode: str) -> Dict[str, Any]:
    """A copy of the scenario mapping ``data`` with its goal run in ``mode`` (``MODES``): 'shipped'
    drops ``planner`` and ``controller.homotopy_candidates`` so the goal defaults apply, 'paper'
    sets ``planner: {enabled: false}`` and one candidate. A path-tracking scenario is returned
    unchanged (both modes run a trajectory alike)."""
    if mode not in MODES:
        raise ValueError('mode: expected one of %s, got %r' % (', '.join(MODES), mode))
    data = dict(data)
    if data.get('goal') is None:
        return data
    controller = dict(data.get('controller') or {})
    controller.pop('homotopy_candidates', None)
    data.pop('planner', None)
    if mode == MODE_PAPER:
        controller['homotopy_candidates'] = 1
        data['planner'] = {'enabled': False}
    data['controller'] = controller
    return data


def read_scenario_mapping(name_or_path: str):
    """(path, the scenario file's mapping as read from YAML) of a shipped name or a path."""
    path = scenario_path(name_or_path)
    try:
        with open(path) as stream:
            data = yaml.safe_load(stream)
    except yaml.YAMLError as error:
        raise ValueError('%s: not valid YAML: %s' % (path, error)) from None
    return path, data


def load_scenario(name_or_path: str, mode: Optional[str] = None) -> Scenario:
    """Load and validate a scenario file; ``ValueError`` names the offending field. ``mode``
    (``MODES``): run its goal in that mode instead of as the file says (``mapping_in_mode``)."""
    path, data = read_scenario_mapping(name_or_path)
    if mode is not None and isinstance(data, dict):
        data = mapping_in_mode(data, mode)
    default_name = os.path.splitext(os.path.basename(path))[0]
    scenario = scenario_from_dict(data, default_name=default_name)
    scenario.source = path
    return scenario


# ------------------------------------------------------------------------------------ validation

TOP_LEVEL_KEYS = ('name', 'description', 'start', 'goal', 'path', 'arena', 'duration',
                  'goal_tolerance_m', 'goal_tolerance_deg', 'settle_time_s', 'stop_when_reached',
                  'static_obstacles', 'moving_obstacles', 'controller', 'plant', 'planner',
                  'robots')
ROBOT_KEYS = ('name', 'address', 'start', 'goal', 'path', 'controller')
ROBOT_NAME_CHARACTERS = set('abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_')
PATH_KEYS = {
    'square': ('type', 'origin', 'side', 'speed', 'heading', 't_start', 'start_corner', 'ccw'),
    'line': ('type', 'start', 'end', 'speed', 'heading', 't_start'),
    'circle': ('type', 'center', 'radius', 'speed', 'heading', 't_start', 'n_points', 'ccw'),
    'waypoints': ('type', 'points', 'speed', 'heading', 't_start', 'closed'),
}
STATIC_KEYS = ('position', 'radius', 'id')
MOVING_KEYS = ('address', 'radius', 'start', 'velocity', 't_start', 't_stop', 'bounce', 'bounds',
               'silent')


def _is_number(value):
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _number(data, key, where, default=None, low=-math.inf, high=math.inf, low_open=False,
            allow_inf=False):
    value = data.get(key, default) if isinstance(data, dict) else data
    name = '%s.%s' % (where, key) if where else key
    if value is None:
        raise ValueError('%s: required, expected a number' % name)
    if not _is_number(value) or math.isnan(value) or (math.isinf(value) and not allow_inf):
        raise ValueError('%s: expected a finite number, got %r' % (name, value))
    value = float(value)
    if value < low or value > high or (low_open and value == low):
        raise ValueError('%s: %r out of range %s%s, %s]' % (name, value, '(' if low_open else '[',
                                                            low, high))
    return value


def _vector(value, length, name):
    if (not isinstance(value, (list, tuple)) or len(value) != length
            or not all(_is_number(v) and math.isfinite(v) for v in value)):
        raise ValueError('%s: expected %d numbers, got %r' % (name, length, value))
    return np.array(value, dtype=float)


def _integer(value, name, low, high):
    if not isinstance(value, int) or isinstance(value, bool) or not low <= value <= high:
        raise ValueError('%s: expected an integer in [%d, %d], got %r' % (name, low, high, value))
    return value


def _boolean(value, name):
    if not isinstance(value, bool):
        raise ValueError('%s: expected true or false, got %r' % (name, value))
    return value


def _mapping(value, name, allowed):
    if not isinstance(value, dict):
        raise ValueError('%s: expected a mapping, got %r' % (name, value))
    for key in value:
        if key not in allowed:
            raise ValueError('%s.%s: unknown key (allowed: %s)' % (name, key, ', '.join(allowed)))
    return value


def _arena(value, name):
    arena = _vector(value, 4, name)
    if not (arena[0] < arena[1] and arena[2] < arena[3]):
        raise ValueError('%s: expected [x_min, x_max, y_min, y_max] with x_min < x_max and '
                         'y_min < y_max, got %r' % (name, value))
    return tuple(float(v) for v in arena)


def _inside(point, arena):
    return arena[0] <= point[0] <= arena[1] and arena[2] <= point[1] <= arena[3]


def _heading(value, name):
    if value in ('tangent', 'fixed'):
        return value
    if _is_number(value) and math.isfinite(value):
        return float(value)
    raise ValueError("%s: expected 'tangent', 'fixed' or a heading in rad, got %r" % (name, value))


def _parse_path(raw, arena):
    if not isinstance(raw, dict):
        raise ValueError('path: expected a mapping, got %r' % (raw,))
    kind = raw.get('type')
    if kind not in PATH_TYPES:
        raise ValueError('path.type: expected one of %s, got %r' % (', '.join(PATH_TYPES), kind))
    _mapping(raw, 'path', PATH_KEYS[kind])
    path = {'type': kind,
            'speed': _number(raw, 'speed', 'path', low=0.0, low_open=True, high=5.0),
            'heading': _heading(raw.get('heading', 'tangent'), 'path.heading'),
            't_start': _number(raw, 't_start', 'path', default=0.0, low=0.0)}
    if kind == 'square':
        path['origin'] = _vector(raw.get('origin'), 2, 'path.origin').tolist()
        path['side'] = _number(raw, 'side', 'path', low=0.0, low_open=True)
        path['start_corner'] = _integer(raw.get('start_corner', 0), 'path.start_corner', 0, 3)
        path['ccw'] = _boolean(raw.get('ccw', True), 'path.ccw')
        ox, oy, side = path['origin'][0], path['origin'][1], path['side']
        points = [(ox, oy), (ox + side, oy), (ox + side, oy + side), (ox, oy + side)]
    elif kind == 'line':
        path['start'] = _vector(raw.get('start'), 2, 'path.start').tolist()
        path['end'] = _vector(raw.get('end'), 2, 'path.end').tolist()
        if path['start'] == path['end']:
            raise ValueError('path.end: equals path.start, a line needs two distinct points')
        points = [path['start'], path['end']]
    elif kind == 'circle':
        path['center'] = _vector(raw.get('center'), 2, 'path.center').tolist()
        path['radius'] = _number(raw, 'radius', 'path', low=0.0, low_open=True)
        path['n_points'] = _integer(raw.get('n_points', 72), 'path.n_points', 8, 10000)
        path['ccw'] = _boolean(raw.get('ccw', True), 'path.ccw')
        cx, cy, rad = path['center'][0], path['center'][1], path['radius']
        points = [(cx - rad, cy - rad), (cx + rad, cy + rad)]
    else:
        points_raw = raw.get('points')
        if not isinstance(points_raw, list) or len(points_raw) < 2:
            raise ValueError('path.points: expected a list of at least 2 [x, y] points, got %r'
                             % (points_raw,))
        points = [_vector(p, 2, 'path.points[%d]' % i).tolist() for i, p in enumerate(points_raw)]
        path['points'] = points
        path['closed'] = _boolean(raw.get('closed', False), 'path.closed')
    for point in points:
        if not _inside(point, arena):
            raise ValueError('path: point %r lies outside the arena %r' % (list(point), list(arena)))
    return path


def _parse_static(raw, index, arena):
    where = 'static_obstacles[%d]' % index
    _mapping(raw, where, STATIC_KEYS)
    position = _vector(raw.get('position'), 2, where + '.position')
    radius = _number(raw, 'radius', where, low=0.0, low_open=True, high=2.0)
    obstacle_id = _integer(raw.get('id', FIRST_STATIC_OBSTACLE_ID + index), where + '.id', 0,
                           2 ** 32 - 1)
    return ObstacleState(x=float(position[0]), y=float(position[1]), vx=0.0, vy=0.0,
                         radius=radius, id=obstacle_id, is_static=True)


def _parse_moving(raw, index, arena):
    where = 'moving_obstacles[%d]' % index
    _mapping(raw, where, MOVING_KEYS)
    if 'address' not in raw:
        raise ValueError('%s.address: required, the hedgehog address (1..254)' % where)
    address = _integer(raw['address'], where + '.address', 1, 254)
    radius = _number(raw, 'radius', where, low=0.0, low_open=True, high=2.0)
    start = _vector(raw.get('start'), 2, where + '.start')
    velocity = _vector(raw.get('velocity'), 2, where + '.velocity')
    if np.hypot(*velocity) > 5.0:
        raise ValueError('%s.velocity: speed %.3f m/s above 5 m/s' % (where, np.hypot(*velocity)))
    t_start = _number(raw, 't_start', where, default=0.0, low=0.0)
    t_stop = _number(raw, 't_stop', where, default=math.inf, allow_inf=True)
    if raw.get('t_stop') is None:
        t_stop = math.inf
    if t_stop <= t_start:
        raise ValueError('%s.t_stop: %r must be greater than t_start %r' % (where, t_stop, t_start))
    bounce = _boolean(raw.get('bounce', False), where + '.bounce')
    bounds = None
    if 'bounds' in raw:
        bounds = _arena(raw['bounds'], where + '.bounds')
    elif bounce:
        bounds = tuple(arena)
    if bounce and not _inside(start, bounds):
        raise ValueError('%s.start: %r outside the bounce bounds %r' % (where, start.tolist(),
                                                                        list(bounds)))
    return MovingObstacle(address=address, radius=radius, start=start, velocity=velocity,
                          t_start=t_start, t_stop=t_stop, bounce=bounce, bounds=bounds,
                          silent=_parse_silent(raw.get('silent', []), where + '.silent'))


def _parse_silent(raw, where):
    """``silent: [[t0, t1], ...]`` [s], 0 <= t0 < t1 (t1 may be .inf: silent for good)."""
    if not isinstance(raw, (list, tuple)):
        raise ValueError('%s: expected a list of [t0, t1] intervals [s], got %r' % (where, raw))
    intervals = []
    for i, interval in enumerate(raw):
        name = '%s[%d]' % (where, i)
        if not isinstance(interval, (list, tuple)) or len(interval) != 2:
            raise ValueError('%s: expected [t0, t1] (s), got %r' % (name, interval))
        t0 = _number(interval[0], name + '[0]', '', low=0.0)
        t1 = _number(interval[1], name + '[1]', '', allow_inf=True)
        if t1 <= t0:
            raise ValueError('%s: t1 = %r must be greater than t0 = %r' % (name, t1, t0))
        intervals.append((t0, t1))
    return tuple(intervals)


def _parse_controller(raw, arena):
    if raw is None:
        raw = {}
    if not isinstance(raw, dict):
        raise ValueError('controller: expected a mapping of ControllerSettings fields, got %r' % (raw,))
    defaults = ControllerSettings()
    known = set(defaults.to_dict())
    for key in raw:
        if key not in known:
            raise ValueError('controller.%s: unknown ControllerSettings field (known: %s)'
                             % (key, ', '.join(sorted(known))))
    merged = defaults.to_dict()
    merged.update(raw)
    if 'arena' in raw:
        if tuple(float(v) for v in _vector(raw['arena'], 4, 'controller.arena')) != tuple(arena):
            raise ValueError('controller.arena: %r differs from the scenario arena %r; set only '
                             'the top-level arena' % (raw['arena'], list(arena)))
    merged['arena'] = list(arena)
    try:
        settings = ControllerSettings.from_dict(merged)
        settings.validate()
    except ValueError as error:
        message = str(error)
        raise ValueError(message if message.startswith('controller') else 'controller.' + message) \
            from None
    except TypeError as error:
        raise ValueError('controller: %s' % error) from None
    return settings


def _parse_planner(raw, has_goal):
    """The optional ``planner`` mapping: PathLayerSettings fields over config/path_layer.yaml."""
    if raw is None:
        return None
    if not isinstance(raw, dict):
        raise ValueError('planner: expected a mapping of path layer settings, got %r' % (raw,))
    try:
        settings = PathLayerSettings.from_dict(raw)
    except ValueError as error:  # ParameterError: names the parameter, value and range
        raise ValueError('planner.%s: %s' % (getattr(error, 'name', '?'), error)) from None
    if settings.enabled and not has_goal:
        raise ValueError('planner.enabled: the path layer plans to a goal; this scenario has a path')
    return settings


@functools.lru_cache(maxsize=1)
def goal_defaults():
    """The mpc_dcbf node's defaults (config/mpc_dcbf.yaml) that a goal gets wherever it comes
    from (RViz, a scenario file, a campaign) unless the scenario says otherwise: the path layer
    (``path_layer``) and the homotopy candidates (``goal_homotopy_candidates``)."""
    from mecanum_nav.node_settings import MpcDcbfSettings
    return MpcDcbfSettings.from_dict({})


def scenario_from_dict(data: Dict[str, Any], default_name: str = 'scenario') -> Scenario:
    """Validate a scenario mapping (as read from YAML) and build the ``Scenario``."""
    if not isinstance(data, dict):
        raise ValueError('scenario: expected a mapping at the top level, got %r' % (type(data).__name__,))
    for key in data:
        if key not in TOP_LEVEL_KEYS:
            raise ValueError('%s: unknown key (allowed: %s)' % (key, ', '.join(TOP_LEVEL_KEYS)))
    if data.get('robots') is not None:
        return _fleet_from_dict(data, default_name)
    name = data.get('name', default_name)
    if not isinstance(name, str) or not name:
        raise ValueError('name: expected a non-empty string, got %r' % (name,))
    description = data.get('description', '')
    if not isinstance(description, str):
        raise ValueError('description: expected a string, got %r' % (description,))
    arena = _arena(data.get('arena', list(DEFAULT_ARENA)), 'arena')
    if 'start' not in data:
        raise ValueError('start: required, [x_m, y_m, theta_rad]')
    start = _vector(data['start'], 3, 'start')
    if not _inside(start, arena):
        raise ValueError('start: %r outside the arena %r' % (start.tolist(), list(arena)))
    has_goal, has_path = data.get('goal') is not None, data.get('path') is not None
    if has_goal == has_path:
        raise ValueError('goal/path: give exactly one of goal ([x_m, y_m, theta_rad], a set point) '
                         'or path (a reference trajectory)')
    goal = path = None
    if has_goal:
        goal = _vector(data['goal'], 3, 'goal')
        if not _inside(goal, arena):
            raise ValueError('goal: %r outside the arena %r' % (goal.tolist(), list(arena)))
    else:
        path = _parse_path(data['path'], arena)
    duration = _number(data, 'duration', '', low=0.0, low_open=True, high=3600.0)
    tolerance_m = _number(data, 'goal_tolerance_m', '', default=DEFAULT_GOAL_TOLERANCE_M, low=0.0,
                          low_open=True)
    tolerance_deg = _number(data, 'goal_tolerance_deg', '', default=DEFAULT_GOAL_TOLERANCE_DEG,
                            low=0.0, low_open=True, high=180.0)
    settle = _number(data, 'settle_time_s', '', default=DEFAULT_SETTLE_TIME_S, low=0.0)
    stop_when_reached = _boolean(data.get('stop_when_reached', True), 'stop_when_reached')
    statics_raw = data.get('static_obstacles') or []
    movers_raw = data.get('moving_obstacles') or []
    for key, value in (('static_obstacles', statics_raw), ('moving_obstacles', movers_raw)):
        if not isinstance(value, list):
            raise ValueError('%s: expected a list, got %r' % (key, value))
    statics = [_parse_static(raw, i, arena) for i, raw in enumerate(statics_raw)]
    movers = [_parse_moving(raw, i, arena) for i, raw in enumerate(movers_raw)]
    addresses = [m.address for m in movers]
    for i, address in enumerate(addresses):
        if address in addresses[:i]:
            raise ValueError('moving_obstacles[%d].address: %d used twice' % (i, address))
    controller_raw = data.get('controller')
    if goal is not None and 'homotopy_candidates' not in (controller_raw or {}) and \
            isinstance(controller_raw or {}, dict):
        # one default for a goal: what mpc_dcbf does with a goal clicked in RViz
        controller_raw = dict(controller_raw or {},
                              homotopy_candidates=goal_defaults().goal_homotopy_candidates)
    controller = _parse_controller(controller_raw, arena)
    plant_raw = data.get('plant') or {}
    _mapping(plant_raw, 'plant', [f.name for f in dataclasses.fields(PlantSettings)])
    plant = PlantSettings(**plant_raw).validate()
    planner_raw = data.get('planner')
    if goal is not None and planner_raw is None:
        planner_raw = dict(goal_defaults().path_layer)   # the clicked-goal path layer
    planner = _parse_planner(planner_raw, goal is not None)
    scenario = Scenario(name=name, description=description.strip(), start=start, arena=arena,
                        duration=duration, goal=goal, path=path, static_obstacles=statics,
                        moving_obstacles=movers, controller=controller,
                        goal_tolerance_m=tolerance_m, goal_tolerance_rad=math.radians(tolerance_deg),
                        plant=plant, settle_time_s=settle, stop_when_reached=stop_when_reached,
                        planner=planner)
    _check_goal_clear_of_static_obstacles(scenario)
    return scenario


def fleet_robot_mapping(data: Dict[str, Any], index: int,
                        default_name: str = 'scenario') -> Dict[str, Any]:
    """Robot ``index``'s single-robot view of the fleet scenario mapping ``data``, as a scenario
    mapping: the shared keys, the robot's start, goal or path, the scenario's ``controller:`` with
    the robot's overrides over it, named ``FLEET/ROBOT`` (unvalidated: ``scenario_from_dict``
    validates it)."""
    raw = data['robots'][index]
    where = 'robots[%d]' % index
    controller = dict(data.get('controller') or {}) if isinstance(
        data.get('controller') or {}, dict) else data.get('controller')
    if raw.get('controller') is not None:
        if not isinstance(raw['controller'], dict):
            raise ValueError('%s.controller: expected a mapping of ControllerSettings '
                             'overrides, got %r' % (where, raw['controller']))
        controller.update(raw['controller'])
    shared = {key: value for key, value in data.items() if key not in ('robots', 'name')}
    view = dict(shared, name='%s/%s' % (data.get('name', default_name), raw.get('name')),
                controller=controller)
    for key in ('start', 'goal', 'path'):
        if raw.get(key) is not None:
            view[key] = raw[key]
    return view


def _fleet_from_dict(data: Dict[str, Any], default_name: str) -> Scenario:
    """A fleet scenario: ``robots:`` instead of ``start`` and ``goal``/``path``. Each robot's
    view is validated as a single-robot scenario (its start, goal or path and controller
    overrides on the shared rest), so every single-robot rule holds per robot."""
    for key in ('start', 'goal', 'path'):
        if data.get(key) is not None:
            raise ValueError('%s: a fleet scenario gives it per robot (robots[i].%s), not at the '
                             'top level' % (key, key))
    raw_robots = data['robots']
    if not isinstance(raw_robots, list) or not raw_robots:
        raise ValueError('robots: expected a non-empty list of robots (name, address, start, '
                         'goal or path), got %r' % (raw_robots,))
    name = data.get('name', default_name)
    obstacle_addresses = {m.get('address') for m in (data.get('moving_obstacles') or [])
                          if isinstance(m, dict)}
    robots, names, addresses = [], [], []
    for i, raw in enumerate(raw_robots):
        where = 'robots[%d]' % i
        _mapping(raw, where, ROBOT_KEYS)
        robot_name = raw.get('name')
        if not isinstance(robot_name, str) or not robot_name or robot_name[0].isdigit() or \
                not set(robot_name) <= ROBOT_NAME_CHARACTERS:
            raise ValueError('%s.name: expected a ROS name (letters, digits, _; not starting with '
                             'a digit; also the robot\'s namespace), got %r' % (where, robot_name))
        if robot_name in names:
            raise ValueError('%s.name: %r used twice' % (where, robot_name))
        if 'address' not in raw:
            raise ValueError('%s.address: required, the robot\'s hedgehog address (1..254)' % where)
        address = _integer(raw['address'], where + '.address', 1, 254)
        if address in addresses or address in obstacle_addresses:
            raise ValueError('%s.address: %d is already %s' % (
                where, address, 'another robot\'s' if address in addresses
                else 'a moving obstacle\'s'))
        view = fleet_robot_mapping(data, i, default_name)
        try:
            robot_scenario = scenario_from_dict(view, default_name=name)
        except ValueError as error:
            raise ValueError('%s.%s' % (where, error)) from None
        robots.append(FleetRobot(robot_name, address, robot_scenario))
        names.append(robot_name)
        addresses.append(address)
    for i, a in enumerate(robots):
        for j in range(i):
            b = robots[j]
            needed = a.scenario.controller.robot_radius + b.scenario.controller.robot_radius
            if math.hypot(a.scenario.start[0] - b.scenario.start[0],
                          a.scenario.start[1] - b.scenario.start[1]) < needed:
                raise ValueError('robots[%d].start: overlaps robots[%d] (%r and %r, %.3f m apart, '
                                 'less than their radii %.3f m)' % (
                                     i, j, a.name, b.name, math.hypot(
                                         a.scenario.start[0] - b.scenario.start[0],
                                         a.scenario.start[1] - b.scenario.start[1]), needed))
    first = robots[0].scenario
    return dataclasses.replace(first, name=name, robots=robots)


def _check_goal_clear_of_static_obstacles(scenario: Scenario):
    """A goal inside a static obstacle's safety circle can never be reached safely: reject it."""
    settings = scenario.controller
    final = scenario.final_pose() if scenario.goal is None else scenario.goal
    field_name = 'goal' if scenario.goal is not None else 'path'
    for index, obstacle in enumerate(scenario.static_obstacles):
        needed = settings.robot_radius + obstacle.radius + settings.d_safe
        distance = math.hypot(final[0] - obstacle.x, final[1] - obstacle.y)
        if distance < needed:
            raise ValueError('%s: final pose (%.3f, %.3f) lies %.3f m from static_obstacles[%d], '
                             'inside its safety circle (robot_radius + radius + d_safe = %.3f m)'
                             % (field_name, final[0], final[1], distance, index, needed))
