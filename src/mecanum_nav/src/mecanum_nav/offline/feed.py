"""What the navigator sees offline: the two ways the offline loop feeds ``Navigator.step``.

* ``IdealFeed`` (the paper's "Python simulation", its figures and tables): the true robot pose
  plus the plant's optional Gaussian noise, exact and certain; ground-truth obstacles with their
  exact velocities (plus the plant's optional obstacle noise).
* ``MarvelmindFeed`` (what the robot runs): the simulated Marvelmind system of sim_hedgehogs
  (``marvelmind_bridge.sim.hedge_sim``: one TDMA cycle at 16 Hz shared by the robot's and every
  moving obstacle's hedgehog, noise, dropouts, outliers, latency), through hedge_bridge's
  estimation core (``HedgeIngest``: validation, the robot EKF with latency replay fed the wheel
  odometry's twist, constant-velocity tracks of the other hedgehogs) and the obstacle tracker's
  core (static obstacles, radii by address, uncertainty inflation, staleness). Every setting comes
  from the same YAML files the nodes read (sim_hedgehogs.yaml, bridge.yaml, obstacle_tracker.yaml)
  with the overrides sim.launch applies (start heading and its std, the stale timeout from the
  hedgehog count).

  Its parts: ``MarvelmindSystem`` is the simulated system of an arena (one ``HedgehogSimulator``,
  one TDMA cycle) with a ``MarvelmindReceiver`` per robot (that robot's host: its HedgeIngest,
  whose robot is its own hedgehog, and its tracker), each fed the samples as its host receives
  them (``HedgehogSimulator.received_by``: flags bit 6 on the others' samples) and its own wheel
  odometry. ``MarvelmindFeed`` is that system with the single robot of a scenario;
  ``offline.fleet`` builds it with every robot of a fleet, each robot's tracker then also
  reporting the other robots (by their hedgehog addresses, with their robot radii) as moving
  obstacles, as the fleet's node graph does.

Both feeds expose ``advance(t, pose, twist, scenario)`` once per plant sub-step (true pose, applied
body twist) and ``observe(t, plant, scenario)`` once per control period, which returns the
(``PoseEstimate`` or None, ``ObstacleReport``, measured pose for the log).
"""
import dataclasses
import math

import numpy as np

from marvelmind_bridge.estimation.ekf import ITH, IX, IY
from marvelmind_bridge.estimation.validation import HedgeSample
from marvelmind_bridge.estimation.ingest import HedgeIngest
from marvelmind_bridge.hedgehogs import RobotHedgehog
from marvelmind_bridge.settings import HedgeBridgeSettings, SimHedgehogsSettings
from marvelmind_bridge.sim.hedge_sim import HedgehogSimulator
from mecanum_common.conversions import wrap_angle
from mecanum_nav.navigation.navigator import ObstacleReport, PoseEstimate
from mecanum_nav.obstacle_tracker import ObstacleTracker, ObstacleTrackerSettings, \
    scenario_obstacles
from mecanum_nav.obstacles import reported_obstacle
from mecanum_nav.offline.launch_helpers import ROBOT_HEDGEHOGS, localisation_timeout_s
from mecanum_nav.scenario import PLANT_LOCALISATIONS

FEEDS = PLANT_LOCALISATIONS   # PlantSettings.localisation
SIM_INITIAL_YAW_STD_RAD = 0.05   # sim.launch's initial_yaw_std: the start heading is exact


class IdealFeed:
    """Ground truth (module docstring)."""

    def __init__(self, plant_settings):
        self.rng = np.random.default_rng(plant_settings.seed + 1)
        self.noise = plant_settings.obstacle_position_noise_std_m

    def advance(self, t, pose, twist, scenario):
        pass

    def observe(self, t, plant, scenario):
        seen = scenario.obstacles_at(t)
        if self.noise > 0.0:
            seen = [o if o.is_static else dataclasses.replace(
                o, x=o.x + float(dx), y=o.y + float(dy))
                for o, (dx, dy) in zip(seen, self.rng.normal(0.0, self.noise, (len(seen), 2)))]
        measured = plant.measure()
        return PoseEstimate(t, measured), ObstacleReport(t, t, seen), measured


class MarvelmindReceiver:
    """One robot's host: hedge_bridge's estimation core (``HedgeIngest``, its robot = its own
    hedgehog(s), every other address a constant-velocity track) and the obstacle tracker's core
    (static obstacles and radii by address), fed the samples its host receives and its own wheel
    odometry. ``robot_hedgehogs``: its hedgehogs as bridge.yaml lists them (None: bridge.yaml's);
    ``radius_by_address``: every hedgehog the tracker reports as a moving obstacle (the scenario's
    movers and, in a fleet, the other robots with their robot radii)."""

    def __init__(self, start_yaw, static, radius_by_address, stale_timeout_s, latency_s,
                 robot_hedgehogs=None):
        start_yaw = float(start_yaw)
        if abs(start_yaw) > 2.0 * math.pi:   # bridge.yaml's initial_yaw takes [-2 pi, 2 pi]
            start_yaw = float(wrap_angle(start_yaw))
        overrides = {'initial_yaw': start_yaw,
                     'initial_yaw_std_rad': SIM_INITIAL_YAW_STD_RAD,
                     'stale_timeout_s': float(stale_timeout_s), 'latency_s': float(latency_s)}
        if robot_hedgehogs is not None:
            overrides['robot_hedgehogs'] = [dict(h) for h in robot_hedgehogs]
        bridge = HedgeBridgeSettings.from_dict(overrides)
        self.ingest = HedgeIngest(bridge.ingest_settings(), bridge.validator(),
                                  bridge.ekf_settings(), bridge.track_settings(),
                                  bridge.motion_settings(), bridge.clock_settings())
        self.odom_velocity_std = bridge.odom_velocity_std
        tracker = ObstacleTrackerSettings.from_dict({})
        self.tracker = ObstacleTracker(tracker.tracker_config(static, dict(radius_by_address)))
        self.estimate = None

    def add_twist(self, t, twist):
        """The wheel odometry's body twist, as base_node publishes it on /odom."""
        self.ingest.add_twist(t, float(twist[0]), float(twist[1]), float(twist[2]),
                              self.odom_velocity_std)

    def add_samples(self, t, samples):
        """The driver's samples as this host receives them (``HedgehogSimulator.received_by``),
        stamped on receipt at ``t``."""
        for sample in samples:
            self.ingest.add_sample(HedgeSample(
                int(sample.address), int(sample.timestamp_ms), float(sample.x_m),
                float(sample.y_m), float(sample.z_m), int(sample.flags), t,
                float(sample.angle_deg), 0.001))

    def observe(self, t, plant):
        """(``PoseEstimate`` or None when stale, ``ObstacleReport``, measured pose for the log)."""
        pose = None
        if not self.ingest.is_stale(t):
            estimate = self.ingest.robot_estimate(t)
            if estimate is not None:
                x, P = estimate
                state = np.array([x[IX], x[IY], x[ITH]], dtype=float)
                pose = PoseEstimate(t, state, (P[IX, IX], P[IX, IY], P[IY, IX], P[IY, IY]),
                                    math.sqrt(max(P[ITH, ITH], 0.0)))
                self.estimate = state
        self.ingest.drop_silent_tracks(t)
        for address, track in self.ingest.tracks.tracks.items():
            # at its last fix, stamped with its time, as hedge_bridge publishes it
            x, P = track.predict_to(track.last_fix_time)
            if address in self.tracker.config.radius_by_address:
                self.tracker.update(address, track.last_fix_time, x[0], x[1], x[2], x[3],
                                    (P[0, 0], P[0, 1], P[1, 0], P[1, 1]),
                                    (P[2, 2], P[2, 3], P[3, 2], P[3, 3]))
        robot_xy = None if self.estimate is None else self.estimate[:2]
        obstacles = [reported_obstacle(o.id, o.x, o.y, o.vx, o.vy, o.radius, o.effective_radius,
                                       o.is_static, o.velocity_covariance,
                                       0.0 if o.is_static else t - o.stamp)
                     for o in self.tracker.obstacles(t, robot_xy)]
        measured = self.estimate if self.estimate is not None else plant.pose
        return pose, ObstacleReport(t, t, obstacles, self.tracker.never_reported()), measured


class MarvelmindSystem:
    """One simulated Marvelmind system for every robot of an arena (module docstring): one
    ``HedgehogSimulator`` (one TDMA cycle for every robot's and every moving obstacle's
    hedgehog) and a ``MarvelmindReceiver`` per robot (``receivers``, by robot name).

    ``robots``: None for the single robot of a scenario (its hedgehogs as sim_hedgehogs.yaml and
    bridge.yaml list them, robot name ''), or the ``FleetRobot`` list of a fleet scenario: each
    robot's hedgehog is its ``address`` (mounted where the YAML files mount the robot's first
    hedgehog) and its tracker also reports every other robot, by its address, with that
    robot's radius. The stale timeout follows from every hedgehog in the cycle (sim.launch's
    ``localisation_timeout_s``)."""

    def __init__(self, scenario, robots=None, seed=0, noise=True):
        sim = SimHedgehogsSettings.from_dict({'seed': int(seed), 'noise_enabled': bool(noise),
                                              'dropouts_enabled': bool(noise),
                                              'outliers_enabled': bool(noise)})
        config = sim.sim_config()
        static, radii = scenario_obstacles(scenario)
        if robots is None:
            self.hedgehogs = HedgehogSimulator(config)
            robot_hedgehogs = ROBOT_HEDGEHOGS
            views = {'': (float(scenario.start[2]), radii, None)}
        else:
            mount = config.robot_hedgehogs[0]
            own = {r.name: [RobotHedgehog(int(r.address), mount.offset_x_m, mount.offset_y_m)]
                   for r in robots}
            self.hedgehogs = HedgehogSimulator(config, robots=own)
            robot_hedgehogs = len(robots)
            views = {}
            for robot in robots:
                seen = dict(radii)
                seen.update({int(other.address): float(other.scenario.controller.robot_radius)
                             for other in robots if other.name != robot.name})
                views[robot.name] = (float(robot.scenario.start[2]), seen,
                                     [{'address': int(robot.address),
                                       'offset_x_m': mount.offset_x_m,
                                       'offset_y_m': mount.offset_y_m}])
        self.hedgehog_count = robot_hedgehogs + len(scenario.moving_obstacles)
        self.stale_timeout_s = localisation_timeout_s(self.hedgehog_count, sim.total_rate_hz)
        self.receivers = {name: MarvelmindReceiver(start_yaw, static, seen,
                                                   self.stale_timeout_s, sim.latency_s, mine)
                          for name, (start_yaw, seen, mine) in views.items()}

    def advance(self, t, states, scenario):
        """Ground truth at ``t``: ``states`` maps each robot name to its (true pose, applied
        body twist); the scenario's movers by their law. Every host then gets its odometry
        twist and the samples due by ``t`` as it receives them."""
        for name, (pose, twist) in states.items():
            c, s = math.cos(pose[2]), math.sin(pose[2])
            self.hedgehogs.update_robot(t, pose[0], pose[1], pose[2], c * twist[0] - s * twist[1],
                                        s * twist[0] + c * twist[1], twist[2], robot=name)
        for obstacle in scenario.obstacles_at(t):
            if not obstacle.is_static:
                self.hedgehogs.update_obstacle(obstacle.id, t, obstacle.x, obstacle.y,
                                               obstacle.vx, obstacle.vy)
        # a scenario's silent intervals, as sim_obstacles -> sim_hedgehogs in sim.launch
        self.hedgehogs.set_silent([m.address for m in scenario.moving_obstacles
                                   if m.is_silent(t)])
        for name, (_, twist) in states.items():
            self.receivers[name].add_twist(t, twist)
        samples = self.hedgehogs.step(t)
        for name in states:
            self.receivers[name].add_samples(t, self.hedgehogs.received_by(samples, name))


class MarvelmindFeed:
    """Simulated Marvelmind -> bridge core -> tracker core for the single robot of a scenario
    (module docstring): a ``MarvelmindSystem`` with one receiver. ``noise`` False switches
    noise, dropouts and outliers off (sim.launch noise:=false); ``seed`` seeds them."""

    def __init__(self, scenario, seed=0, noise=True):
        self.system = MarvelmindSystem(scenario, None, seed, noise)
        self.receiver = self.system.receivers['']

    @property
    def ingest(self):
        """The receiver's bridge core (HedgeIngest)."""
        return self.receiver.ingest

    def advance(self, t, pose, twist, scenario):
        self.system.advance(t, {'': (pose, twist)}, scenario)

    def observe(self, t, plant, scenario):
        return self.receiver.observe(t, plant)


def refuse_silence_in_ideal_feed(scenario):
    """ValueError when a moving obstacle of ``scenario`` has ``silent`` intervals: the ideal feed
    reports ground truth, in which no hedgehog goes silent, so the silence would be ignored
    without a word; it needs the Marvelmind feed (as sim.launch has it)."""
    for i, mover in enumerate(scenario.moving_obstacles):
        if mover.silent:
            raise ValueError(
                'moving_obstacles[%d].silent: a silenced hedgehog needs the Marvelmind feed '
                '(plant.localisation: marvelmind, or --feed marvelmind); the ideal feed reports '
                'ground truth, where nothing goes silent' % i)


def make_feed(name, scenario, plant_settings, seed=0, noise=True):
    if name == 'ideal':
        refuse_silence_in_ideal_feed(scenario)
        return IdealFeed(plant_settings)
    if name == 'marvelmind':
        return MarvelmindFeed(scenario, seed, noise)
    raise ValueError('feed: expected one of %s, got %r' % (', '.join(FEEDS), name))


__all__ = ['FEEDS', 'IdealFeed', 'MarvelmindFeed', 'MarvelmindReceiver', 'MarvelmindSystem',
           'make_feed', 'refuse_silence_in_ideal_feed']
