"""ROS-free obstacle tracking: static obstacles from configuration plus moving obstacles tracked
from hedgehog position estimates, with staleness, uncertainty inflation and the reach rule.

Rules (documented in the package README, section "Nodes / obstacle_tracker"):

* Silence: a configured hedgehog's track whose last fix (its ``stamp``: hedge_bridge publishes
  each track at the time of its last fix) is older than ``track_timeout_s`` is *silent*; it is
  never dropped while silent: it stays as a still disc at its last-fix position whose radius
  grows by ``max(silent_growth_speed_m_s, its speed) * age`` (at most ``silent_growth_max_m``),
  so the disc covers wherever the obstacle can have gone, its constant-velocity prediction
  included; its velocity covariance is ``silent_growth_speed_m_s^2`` on both axes until the cap
  (then zero), so the controller grows the predicted disc at that speed over its horizon. A fix from it again makes
  it an ordinary track. Going silent is counted in ``stale_drops``. Every output obstacle
  carries its ``stamp`` = the time of its last fix (static: the output time), ``silent``, and
  :meth:`ObstacleTracker.never_reported` lists the configured hedgehogs without any fix yet.
* Prediction to the output time: a track's position is extrapolated at its constant velocity from
  its last update to the publication time (at most ``track_timeout_s`` ahead), so the controller
  sees where the obstacle is now, not where it was when the last fix arrived; its position
  covariance grows with that extrapolation, ``P_pos + dt^2 P_vel`` (the velocity error is what
  the extrapolation multiplies).
* Inflation: ``effective_radius = radius + min(inflation_sigmas * sigma_max, max_inflation_m)``
  where ``sigma_max`` is the square root of the largest eigenvalue of the 2 x 2 position
  covariance (at the output time). The cap only guards against a diverged covariance: it sits
  above what consistent tracks reach in the shipped scenarios (0.15 m against ~6 cm), so the
  inflation follows the covariance. Static obstacles carry their configured covariance
  (normally zero).
* Velocity covariance: a track's 2 x 2 velocity covariance is published unchanged
  (``Obstacle.velocity_covariance``), so the controller can grow the predicted radius with it.
* Tracking error (:func:`tracking_errors`): RMS and max position and velocity errors of paired
  (estimate, ground truth) samples, for the mission report.
* Reach: with a known robot position and ``reach_m > 0``, an obstacle is left out when its
  clearance from the robot, ``||p_obs - p_robot|| - effective_radius - robot_radius``, exceeds
  ``reach_m + speed_obs * reach_horizon_s`` (the obstacle may move towards the robot during the
  horizon); ``robot_radius`` defaults to the robot description's (mecanum_base
  config/robot.yaml), the radius the controller's barrier uses. Remaining obstacles are ordered
  by clearance and, with ``max_obstacles > 0``, only the nearest ``max_obstacles`` are kept (the
  controller has a fixed number of obstacle slots).
"""
import logging
import math
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from mecanum_base.robot import robot_description
from mecanum_common.settings import NodeSettings, ParameterError, setting
from mecanum_nav.obstacles import largest_eigenvalue

LOG = logging.getLogger('rosout')

STATIC_ID_BASE = 1000


@dataclass
class TrackedObstacle:
    """One obstacle as published on /obstacles (all SI, map frame)."""
    id: int
    x: float                     # m
    y: float                     # m
    vx: float = 0.0              # m/s
    vy: float = 0.0              # m/s
    radius: float = 0.05         # physical radius [m]
    effective_radius: float = 0.05   # radius + inflation [m]
    covariance: Tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)  # xx, xy, yx, yy [m^2]
    velocity_covariance: Tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)  # [m^2/s^2]
    is_static: bool = True
    stamp: float = 0.0           # time of the last fix [s] (static: the output time)
    silent: bool = False         # no fix for longer than track_timeout_s: a grown disc

    @property
    def speed(self):
        return math.hypot(self.vx, self.vy)


@dataclass
class TrackerConfig:
    """Settings of the tracker; see the module docstring for the rules they drive."""
    static_obstacles: List[TrackedObstacle] = field(default_factory=list)
    radius_by_address: Dict[int, float] = field(default_factory=dict)  # m, per hedgehog address
    track_timeout_s: float = 1.0
    inflation_sigmas: float = 2.0    # multiples of the position standard deviation [-]
    max_inflation_m: float = 0.15
    robot_radius_m: float = field(default_factory=lambda: robot_description().radius_m)  # m
    reach_m: float = 0.0             # 0 disables the reach rule
    reach_horizon_s: float = 2.0
    max_obstacles: int = 0           # 0 keeps every obstacle
    silent_growth_speed_m_s: float = 0.5   # a silent track's disc grows at this (at least) [m/s]
    silent_growth_max_m: float = 1.0       # ... by at most this [m]

    def validate(self):
        """Raise ValueError naming the setting, its value and the accepted range."""
        def need(cond, name, value, accepted):
            if not cond:
                raise ValueError('%s = %r is invalid: accepted %s' % (name, value, accepted))
        need(_finite(self.track_timeout_s) and self.track_timeout_s > 0, 'track_timeout_s',
             self.track_timeout_s, '> 0 s')
        need(_finite(self.inflation_sigmas) and self.inflation_sigmas >= 0, 'inflation_sigmas',
             self.inflation_sigmas, '>= 0')
        need(_finite(self.max_inflation_m) and self.max_inflation_m >= 0, 'max_inflation_m',
             self.max_inflation_m, '>= 0 m')
        need(_finite(self.robot_radius_m) and self.robot_radius_m >= 0, 'robot_radius_m',
             self.robot_radius_m, '>= 0 m')
        need(_finite(self.reach_m) and self.reach_m >= 0, 'reach_m', self.reach_m,
             '>= 0 m (0 disables)')
        need(_finite(self.reach_horizon_s) and self.reach_horizon_s >= 0, 'reach_horizon_s',
             self.reach_horizon_s, '>= 0 s')
        need(isinstance(self.max_obstacles, int) and self.max_obstacles >= 0, 'max_obstacles',
             self.max_obstacles, 'integer >= 0 (0 = no limit)')
        need(_finite(self.silent_growth_speed_m_s) and self.silent_growth_speed_m_s >= 0,
             'silent_growth_speed_m_s', self.silent_growth_speed_m_s, '>= 0 m/s')
        need(_finite(self.silent_growth_max_m) and self.silent_growth_max_m >= 0,
             'silent_growth_max_m', self.silent_growth_max_m, '>= 0 m')
        for address, radius in self.radius_by_address.items():
            need(isinstance(address, int) and 0 < address < 255, 'obstacle address', address,
                 '1..254')
            need(_finite(radius) and radius > 0, 'radius of obstacle %d' % address, radius,
                 '> 0 m')
        for obstacle in self.static_obstacles:
            need(_finite(obstacle.x) and _finite(obstacle.y), 'static obstacle %d position'
                 % obstacle.id, (obstacle.x, obstacle.y), 'finite metres')
            need(_finite(obstacle.radius) and obstacle.radius > 0, 'static obstacle %d radius'
                 % obstacle.id, obstacle.radius, '> 0 m')
        return self


def _finite(value):
    try:
        return math.isfinite(float(value))
    except (TypeError, ValueError):
        return False


def parse_static_obstacles(entries) -> List[TrackedObstacle]:
    """Static obstacles from a parameter list of ``{x, y, radius}`` dicts (metres).

    Ids are 1000, 1001, ... in list order unless an entry gives ``id``. Raises ValueError naming
    the entry index and field.
    """
    if entries is None:
        return []
    if not isinstance(entries, (list, tuple)):
        raise ValueError('static_obstacles = %r is invalid: accepted a list of {x, y, radius}'
                         % (entries,))
    result = []
    for index, entry in enumerate(entries):
        if not isinstance(entry, dict):
            raise ValueError('static_obstacles[%d] = %r is invalid: accepted {x, y, radius}'
                             % (index, entry))
        values = {}
        for key in ('x', 'y', 'radius'):
            if key not in entry:
                raise ValueError('static_obstacles[%d].%s is missing' % (index, key))
            if not _finite(entry[key]) or isinstance(entry[key], bool):
                raise ValueError('static_obstacles[%d].%s = %r is invalid: accepted a finite '
                                 'number (m)' % (index, key, entry[key]))
            values[key] = float(entry[key])
        if values['radius'] <= 0:
            raise ValueError('static_obstacles[%d].radius = %r is invalid: accepted > 0 m'
                             % (index, values['radius']))
        obstacle_id = int(entry.get('id', STATIC_ID_BASE + index))
        result.append(TrackedObstacle(id=obstacle_id, x=values['x'], y=values['y'],
                                      radius=values['radius'], effective_radius=values['radius'],
                                      is_static=True))
    return result


def parse_radius_by_address(addresses, radii, default_radius=None) -> Dict[int, float]:
    """Map hedgehog address -> obstacle radius [m] from two parallel parameter lists.

    ``radii`` may be shorter than ``addresses`` (even empty) when ``default_radius`` is given.
    """
    addresses = list(addresses or [])
    radii = list(radii or [])
    if len(radii) > len(addresses):
        raise ValueError('obstacle_radii_m has %d entries but obstacle_addresses only %d'
                         % (len(radii), len(addresses)))
    result = {}
    for index, address in enumerate(addresses):
        if isinstance(address, bool) or not isinstance(address, int) or not 0 < address < 255:
            raise ValueError('obstacle_addresses[%d] = %r is invalid: accepted an integer 1..254'
                             % (index, address))
        if index < len(radii):
            radius = radii[index]
            name = 'obstacle_radii_m[%d]' % index
        elif default_radius is not None:
            radius = default_radius
            name = 'obstacle_radius_default_m'
        else:
            raise ValueError('obstacle_radii_m has no entry for address %d and no default '
                             'radius is set' % address)
        if not _finite(radius) or float(radius) <= 0:
            raise ValueError('%s = %r is invalid: accepted > 0 m' % (name, radius))
        if address in result:
            raise ValueError('obstacle_addresses[%d] = %d appears twice' % (index, address))
        result[address] = float(radius)
    return result


def inflation(covariance, sigmas, cap) -> float:
    """Radius inflation [m] for a 2 x 2 position covariance given row-major (xx, xy, yx, yy)."""
    largest = largest_eigenvalue(covariance)
    if math.isnan(largest):
        return float(cap)
    sigma = math.sqrt(max(largest, 0.0))
    return float(min(sigmas * sigma, cap))


@dataclass
class ObstacleTrackerSettings(NodeSettings):
    """Private parameters of the obstacle_tracker node (README "obstacle_tracker"); defaults in
    config/obstacle_tracker.yaml, except ``robot_radius_m``: the robot description's radius_m
    (mecanum_base config/robot.yaml). :meth:`tracker_config` builds the :class:`TrackerConfig`."""
    DEFAULTS = (('mecanum_nav', 'config/obstacle_tracker.yaml'),)

    @classmethod
    def defaults(cls):
        return dict(super().defaults(), robot_radius_m=robot_description().radius_m)

    publish_rate_hz: float = setting('Hz', '/obstacles publication rate', low=0.0, high=200.0,
                                     low_open=True)
    frame_id: str = setting(doc='frame of /obstacles and of the accepted hedgehog estimates',
                            check=bool, accepted='a non-empty frame name')
    track_timeout_s: float = setting('s', 'a hedgehog track whose last fix is older than this '
                                     'is silent: a grown disc', low=0.0, low_open=True)
    silent_growth_speed_m_s: float = setting(
        'm/s', "a silent track's disc grows by max(this, its speed) times the age of its last "
        "fix (a plausible speed: 0.5 m/s, a walking person)", low=0.0, high=5.0)
    silent_growth_max_m: float = setting('m', 'cap of that growth', low=0.0, high=10.0)
    inflation_sigmas: float = setting('-', 'inflation = k * sigma_max of the position '
                                      'covariance', low=0.0)
    max_inflation_m: float = setting('m', 'cap of the inflation (guards a diverged covariance)',
                                     low=0.0)
    robot_radius_m: float = setting('m', 'robot radius for the reach rule (default: the robot '
                                    'description, mecanum_base config/robot.yaml)', low=0.0)
    reach_m: float = setting('m', 'leave out obstacles whose clearance exceeds this; 0 = keep '
                             'all', low=0.0)
    reach_horizon_s: float = setting('s', "an obstacle's speed times this is added to reach_m",
                                     low=0.0)
    max_obstacles: int = setting('-', 'keep only the nearest N; 0 = all', low=0)
    use_robot_position: bool = setting(doc='order / filter by distance from /robot/odometry')
    robot_timeout_s: float = setting('s', 'robot position older than this is not used',
                                     low=0.0, low_open=True)
    show_raw_fixes: bool = setting(doc='draw the raw hedge_pos_ang fixes in the markers')
    raw_fix_window_s: float = setting('s', 'raw fixes drawn for this long', low=0.0,
                                      low_open=True)
    robot_address: int = setting('-', "the robot's hedgehog address (drawn differently)",
                                 low=1, high=254)
    obstacle_addresses: List[int] = setting('-', 'hedgehog addresses of moving obstacles',
                                            low=1, high=254)
    obstacle_radii_m: List[float] = setting('m', 'their radii (parallel list, may be shorter)',
                                            low=0.0, low_open=True)
    obstacle_radius_default_m: float = setting('m', 'radius of addresses without one', low=0.0,
                                               low_open=True)
    static_obstacles: list = setting('m', 'static obstacles {x, y, radius[, id]}',
                                     accepted='a list of {x, y, radius} (m, radius > 0)')
    scenario: str = setting(doc="scenario name or file whose obstacles are added ('' = none)")

    def check(self, namespace=''):
        try:
            parse_static_obstacles(self.static_obstacles)
        except ValueError as error:
            raise ParameterError('static_obstacles', self.static_obstacles,
                                 'a list of {x, y, radius} (m, radius > 0): %s' % error,
                                 namespace)
        try:
            parse_radius_by_address(self.obstacle_addresses, self.obstacle_radii_m,
                                    self.obstacle_radius_default_m)
        except ValueError as error:
            raise ParameterError('obstacle_addresses', self.obstacle_addresses,
                                 'distinct addresses 1..254 with at most as many radii: %s'
                                 % error, namespace)

    def tracker_config(self, extra_static=(), extra_radii=None) -> TrackerConfig:
        """The tracker's configuration, plus a scenario's static obstacles and radii."""
        radii = parse_radius_by_address(self.obstacle_addresses, self.obstacle_radii_m,
                                        self.obstacle_radius_default_m)
        for address, radius in (extra_radii or {}).items():
            radii.setdefault(address, radius)
        return TrackerConfig(
            static_obstacles=parse_static_obstacles(self.static_obstacles) + list(extra_static),
            radius_by_address=radii, track_timeout_s=self.track_timeout_s,
            inflation_sigmas=self.inflation_sigmas, max_inflation_m=self.max_inflation_m,
            robot_radius_m=self.robot_radius_m, reach_m=self.reach_m,
            reach_horizon_s=self.reach_horizon_s, max_obstacles=self.max_obstacles,
            silent_growth_speed_m_s=self.silent_growth_speed_m_s,
            silent_growth_max_m=self.silent_growth_max_m).validate()


def scenario_obstacles(scenario):
    """(static obstacles, {address: radius}) of a scenario, for the tracker's configuration."""
    static = [TrackedObstacle(id=int(o.id) if getattr(o, 'id', 0) else 1000 + i, x=float(o.x),
                              y=float(o.y), radius=float(o.radius),
                              effective_radius=float(o.radius), is_static=True)
              for i, o in enumerate(scenario.static_obstacles)]
    radii = {int(m.address): float(m.radius) for m in scenario.moving_obstacles}
    return static, radii


class ObstacleTracker:
    """Holds the tracks; fed with hedgehog estimates, asked for the obstacle list at a time."""

    def __init__(self, config: TrackerConfig):
        self.config = config.validate()
        self._tracks: Dict[int, TrackedObstacle] = {}
        self.rejected = 0        # measurements refused (unknown address, non-finite, ...)
        self.stale_drops = 0     # tracks that went silent (no fix for track_timeout_s)
        self._silent = set()     # addresses silent at the last obstacles() call
        self.left_out = 0        # obstacles left out by the reach rule / slot limit (last call)

    @property
    def addresses(self):
        return sorted(self.config.radius_by_address)

    def track_ages(self, now) -> Dict[int, float]:
        """Age of each track's last fix at ``now`` [s]."""
        return {a: now - t.stamp for a, t in self._tracks.items()}

    def never_reported(self) -> List[int]:
        """The configured hedgehog addresses without any fix yet (no position to publish)."""
        return [a for a in self.addresses if a not in self._tracks]

    def update(self, address, stamp, x, y, vx=0.0, vy=0.0, covariance=(0.0, 0.0, 0.0, 0.0),
               velocity_covariance=(0.0, 0.0, 0.0, 0.0)):
        """Take one position estimate of hedgehog ``address``; returns False when refused."""
        if address not in self.config.radius_by_address:
            self.rejected += 1
            return False
        values = (stamp, x, y, vx, vy) + tuple(covariance) + tuple(velocity_covariance)
        if len(covariance) != 4 or len(velocity_covariance) != 4 or \
                not all(_finite(v) for v in values):
            self.rejected += 1
            LOG.warning('obstacle_tracker: refused non-finite estimate for hedgehog %d', address)
            return False
        previous = self._tracks.get(address)
        if previous is not None and stamp < previous.stamp:
            self.rejected += 1   # out of order: keep the newer one
            return False
        radius = self.config.radius_by_address[address]
        self._tracks[address] = TrackedObstacle(
            id=int(address), x=float(x), y=float(y), vx=float(vx), vy=float(vy), radius=radius,
            effective_radius=radius + inflation(covariance, self.config.inflation_sigmas,
                                                self.config.max_inflation_m),
            covariance=tuple(float(c) for c in covariance),
            velocity_covariance=tuple(float(c) for c in velocity_covariance), is_static=False,
            stamp=float(stamp))
        return True

    def drop_stale(self, now):
        """Forget tracks older than the timeout; returns the addresses dropped. (Not used by
        ``obstacles``, which keeps silent tracks as grown discs.)"""
        dropped = [a for a, t in self._tracks.items()
                   if now - t.stamp > self.config.track_timeout_s]
        for address in dropped:
            del self._tracks[address]
            LOG.warning('obstacle_tracker: no estimate of hedgehog %d for more than %.2f s, '
                        'dropping its track', address, self.config.track_timeout_s)
        self.stale_drops += len(dropped)
        return dropped

    def obstacles(self, now, robot_xy: Optional[Sequence[float]] = None) -> List[TrackedObstacle]:
        """Every obstacle the controller must respect at time ``now`` (s), nearest first; silent
        tracks as grown discs (module docstring), never dropped."""
        result = []
        for obstacle in self.config.static_obstacles:
            inflated = obstacle.radius + inflation(obstacle.covariance,
                                                   self.config.inflation_sigmas,
                                                   self.config.max_inflation_m)
            result.append(TrackedObstacle(**{**obstacle.__dict__, 'effective_radius': inflated,
                                             'stamp': now}))
        c = self.config
        silent = set()
        for address in sorted(self._tracks):
            track = self._tracks[address]
            age = now - track.stamp
            if age > c.track_timeout_s:
                silent.add(address)
                grow = min(max(c.silent_growth_speed_m_s, track.speed) * age,
                           c.silent_growth_max_m)
                # it grows on over the controller's horizon until the cap
                g2 = c.silent_growth_speed_m_s ** 2 if grow < c.silent_growth_max_m else 0.0
                result.append(TrackedObstacle(**{
                    **track.__dict__, 'vx': 0.0, 'vy': 0.0, 'silent': True,
                    'velocity_covariance': (g2, 0.0, 0.0, g2),
                    'effective_radius': track.radius + grow + inflation(
                        track.covariance, c.inflation_sigmas, c.max_inflation_m)}))
                continue
            dt = min(max(age, 0.0), self.config.track_timeout_s)
            covariance = tuple(p + dt * dt * v for p, v in zip(track.covariance,
                                                                track.velocity_covariance))
            result.append(TrackedObstacle(**{
                **track.__dict__, 'x': track.x + track.vx * dt, 'y': track.y + track.vy * dt,
                'covariance': covariance,
                'effective_radius': track.radius + inflation(
                    covariance, self.config.inflation_sigmas, self.config.max_inflation_m)}))
        for address in sorted(silent - self._silent):
            self.stale_drops += 1
            LOG.warning('obstacle_tracker: no fix of hedgehog %d for more than %.2f s: a disc '
                        'growing at %.2f m/s until it reports again', address, c.track_timeout_s,
                        c.silent_growth_speed_m_s)
        for address in sorted(self._silent - silent):
            if address in self._tracks:
                LOG.info('obstacle_tracker: hedgehog %d reports again', address)
        self._silent = silent
        total = len(result)
        if robot_xy is not None and all(_finite(v) for v in robot_xy):
            rx, ry = float(robot_xy[0]), float(robot_xy[1])

            def clearance(o):
                return math.hypot(o.x - rx, o.y - ry) - o.effective_radius - \
                    self.config.robot_radius_m

            if self.config.reach_m > 0:
                result = [o for o in result if clearance(o) <=
                          self.config.reach_m + o.speed * self.config.reach_horizon_s]
            result.sort(key=clearance)
        if self.config.max_obstacles > 0:
            result = result[:self.config.max_obstacles]
        self.left_out = total - len(result)
        return result


@dataclass
class TrackingErrors:
    """Error statistics of obstacle tracks against ground truth (SI units); NaN when empty."""
    samples: int
    position_rms_m: float
    position_max_m: float
    velocity_rms_m_s: float
    velocity_max_m_s: float


def tracking_errors(pairs) -> TrackingErrors:
    """RMS and max position and velocity errors of paired samples.

    ``pairs``: iterable of ``(estimate, truth)``, each ``(x, y, vx, vy)`` in m and m/s, the two
    taken at the same time (e.g. an /obstacles entry and the obstacle's ground truth predicted
    to the array's stamp). Non-finite pairs are skipped.
    """
    position, velocity = [], []
    for estimate, truth in pairs:
        values = tuple(estimate) + tuple(truth)
        if len(values) != 8 or not all(_finite(v) for v in values):
            continue
        position.append(math.hypot(estimate[0] - truth[0], estimate[1] - truth[1]))
        velocity.append(math.hypot(estimate[2] - truth[2], estimate[3] - truth[3]))
    if not position:
        return TrackingErrors(0, math.nan, math.nan, math.nan, math.nan)
    position, velocity = np.array(position), np.array(velocity)
    return TrackingErrors(len(position), float(np.sqrt(np.mean(position ** 2))),
                          float(position.max()), float(np.sqrt(np.mean(velocity ** 2))),
                          float(velocity.max()))
