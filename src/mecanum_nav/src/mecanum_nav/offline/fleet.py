"""Offline closed loop of a fleet: one Navigator per robot in one arena (issue 20).

Each robot of a fleet scenario (``Scenario.robots``) gets what a single robot gets in
``offline.simulator``: its own controller and ``Navigator`` built as mpc_dcbf builds them for its
view of the scenario (its start, goal or path, its controller overrides; the shared obstacles,
arena and tolerances), its own plant. All robots advance in lockstep, one control period at a
time: every robot observes, every navigator steps, then every plant integrates its command over
the same sub-steps.

What a robot sees (``feed``, default: the scenario's ``plant.localisation``):

* ``ideal`` (ground truth): the scenario's obstacles and every other robot as a moving obstacle
  at its true pose with its current velocity (the applied body twist in the map frame), radius
  its robot radius, id its hedgehog address;
* ``marvelmind``: one simulated Marvelmind system for the whole arena (``offline.feed``'s
  ``MarvelmindSystem``: one TDMA cycle for every robot's hedgehog, its ``address``, and every
  moving obstacle's), and per robot its own host, as the fleet's node graph has it: hedge_bridge's
  core with that robot's hedgehog as the robot (the others are tracks), fed the samples its host
  receives and its own wheel odometry, and the tracker's core, which reports the scenario's
  movers and every other robot (by address, with its robot radius) as moving obstacles. The
  stale timeout counts every hedgehog of the cycle. As in the single-robot loop the wheels then
  lag their commands as sim_base's do, and a robot's goal is judged with the mission monitor's
  ground-truth tolerances (``simulator.judged_scenario``).

How a robot knows the others (``shared_avoidance``, ``SHARED_AVOIDANCE_MODES``):

* ``shared`` (what mpc_dcbf ships, ``shared_avoidance: true``): after every control period each
  robot's navigator publishes its plan (``Navigator.plan``: the applied MPC prediction, its
  stamp, radius and address) and every other navigator receives it before the next period, as
  the /fleet/plan_<address> topics carry them in the graph (one period old, the plan timeout
  three). A robot predicts another by its plan and takes its share of the barrier
  (``navigation.shared_avoidance``), the tie-break making head-on pairs pass right;
* ``off`` (the ablation): no plans; each robot predicts the others at constant velocity from
  what it sees and avoids them alone.

Metrics (``fleet_metrics``): per robot the single-robot metrics against the scenario's
obstacles (``runlog.compute_metrics``) plus its deadlock check, the smallest robot-robot
clearance at every plant sub-step, the robot-robot contact events, the robots that arrived, the
deadlocked robots and the makespan (the time the last robot arrived).

Deadlock (``deadlocked``): a robot that did not arrive (not within its goal tolerances at the
end of the run) and whose distance to its goal position shrank by less than
``DEADLOCK_PROGRESS_M`` (5 cm) over the last ``DEADLOCK_WINDOW_S`` (5 s) of the run (the whole
run if shorter). A robot still closing in on its goal when the time ran out is slow, not
deadlocked; one pushed away from it counts as deadlocked.
"""
import dataclasses
import math
import time
from typing import Dict, List, Optional

import numpy as np

from mecanum_nav.controller.mpc import MpcController
from mecanum_nav.navigation.navigator import Navigator, ObstacleReport, PoseEstimate
from mecanum_nav.navigation.shared_avoidance import SharedAvoidanceSettings
from mecanum_nav.mission import fleet_metrics
from mecanum_nav.obstacles import ObstacleState
from mecanum_nav.offline.feed import FEEDS, MarvelmindSystem, refuse_silence_in_ideal_feed
from mecanum_nav.offline.simulator import (MecanumPlant, goal_errors, judged_scenario,
                                           navigator_settings, sim_base_time_constant_s)
from mecanum_nav.runlog import RunLogRecorder, compute_metrics
from mecanum_nav.scenario import Scenario

SHARED_AVOIDANCE_ON = 'shared'
SHARED_AVOIDANCE_OFF = 'off'
SHARED_AVOIDANCE_MODES = (SHARED_AVOIDANCE_ON, SHARED_AVOIDANCE_OFF)
"""How a robot knows the others (module docstring): 'shared' = plans published and predicted by,
reciprocal share, tie-break (the shipped default); 'off' = each predicts the others at constant
velocity from what it sees (the ablation). The campaign report has a row per mode."""
DEADLOCK_WINDOW_S = 5.0     # [s] the window at the end of a run in which a deadlock shows
DEADLOCK_PROGRESS_M = 0.05  # [m] less progress toward the goal than this over the window


class _IdealFleetFeed:
    """Ground truth for every robot (module docstring)."""

    def __init__(self, robots, views):
        self.robots, self.views = robots, views

    def advance(self, t, plants, scenario):
        pass

    def observe(self, index, t, plants, scenario):
        plant, view = plants[index], self.views[index]
        seen = view.obstacles_at(t) + self._others(index, plants)
        return PoseEstimate(t, plant.measure()), ObstacleReport(t, t, seen), None

    def _others(self, index, plants):
        """Every other robot as a moving obstacle (true pose, map-frame velocity)."""
        out = []
        for j, (robot, plant) in enumerate(zip(self.robots, plants)):
            if j == index:
                continue
            c, s = math.cos(plant.pose[2]), math.sin(plant.pose[2])
            v = plant.applied_twist
            out.append(ObstacleState(
                x=float(plant.pose[0]), y=float(plant.pose[1]), vx=float(c * v[0] - s * v[1]),
                vy=float(s * v[0] + c * v[1]), radius=float(self.views[j].controller.robot_radius),
                id=int(robot.address), is_static=False))
        return out


class _MarvelmindFleetFeed:
    """One simulated Marvelmind system, a host per robot (module docstring)."""

    def __init__(self, scenario, robots, seed, noise):
        self.names = [robot.name for robot in robots]
        self.system = MarvelmindSystem(scenario, robots, seed, noise)

    def advance(self, t, plants, scenario):
        self.system.advance(t, {name: (plant.pose, plant.applied_twist)
                                for name, plant in zip(self.names, plants)}, scenario)

    def observe(self, index, t, plants, scenario):
        return self.system.receivers[self.names[index]].observe(t, plants[index])


class FleetSimulator:
    """Runs a fleet scenario offline (module docstring); ``run()`` returns ``fleet_metrics``.

    ``feed``: 'ideal' or 'marvelmind' (default: the scenario's ``plant.localisation``);
    ``seed`` (default: the plant's) and ``noise`` seed and switch the marvelmind feed's noise,
    dropouts and outliers. ``plant_settings``: every robot's plant (default: the scenario's).
    ``settings_overrides`` (e.g. ``controller='mpc'``) apply to every robot's controller.
    ``prebuilt_controllers``: one ``MpcController`` per robot built with exactly its settings,
    to reuse (a campaign); ``run()`` resets them. ``shared_avoidance``: one of
    ``SHARED_AVOIDANCE_MODES`` (the shared mode's settings: the navigator settings'
    plan_timeout_s, robot_share, plan_age_growth_m_s, tie_break_*)."""

    def __init__(self, scenario: Scenario, feed: Optional[str] = None, seed: Optional[int] = None,
                 noise: bool = True, navigator=None, plant_settings=None,
                 prebuilt_controllers: Optional[List[MpcController]] = None,
                 shared_avoidance: str = SHARED_AVOIDANCE_ON, **settings_overrides):
        if not scenario.is_fleet:
            raise ValueError('scenario %r has no robots: list (a single robot: run it with '
                             'offline.simulator.ClosedLoopSimulator)' % scenario.name)
        if shared_avoidance not in SHARED_AVOIDANCE_MODES:
            raise ValueError('shared_avoidance: expected one of %s, got %r'
                             % (', '.join(SHARED_AVOIDANCE_MODES), shared_avoidance))
        plant = plant_settings or scenario.plant
        self.feed = feed or plant.localisation
        if self.feed not in FEEDS:
            raise ValueError('feed: expected one of %s, got %r' % (', '.join(FEEDS), self.feed))
        if self.feed == 'marvelmind' and plant.actuator_time_constant_s == 0.0:
            # sim.launch's wheels follow their commands with sim_base's first-order lag
            plant = dataclasses.replace(plant, actuator_time_constant_s=sim_base_time_constant_s())
        self.plant_settings = plant
        self.seed = int(plant.seed if seed is None else seed)
        self.noise = bool(noise)
        self.shared_avoidance = shared_avoidance
        self.scenario = scenario
        self.navigator_settings = navigator or navigator_settings()
        self.robots = scenario.robots
        self.views = [dataclasses.replace(
            robot.scenario, plant=plant,
            controller=robot.scenario.controller.replace(**settings_overrides)
            if settings_overrides else robot.scenario.controller) for robot in self.robots]
        self.judged = [judged_scenario(view, self.feed) for view in self.views]
        if prebuilt_controllers is None:
            self.controllers = [MpcController(view.controller) for view in self.views]
        else:
            if len(prebuilt_controllers) != len(self.views):
                raise ValueError('prebuilt_controllers: expected one per robot (%d), got %d'
                                 % (len(self.views), len(prebuilt_controllers)))
            for robot, view, controller in zip(self.robots, self.views, prebuilt_controllers):
                built = controller.settings.to_dict()
                differing = sorted(key for key, value in view.controller.to_dict().items()
                                   if built.get(key) != value)
                if differing:
                    raise ValueError('prebuilt_controllers: %s\'s was built with other settings '
                                     '(%s differ)' % (robot.name, ', '.join(differing)))
            self.controllers = list(prebuilt_controllers)
        o = self.navigator_settings
        self.shared_settings = SharedAvoidanceSettings(
            enabled=shared_avoidance == SHARED_AVOIDANCE_ON, plan_timeout_s=o.plan_timeout_s,
            share=o.robot_share, plan_age_growth_m_s=o.plan_age_growth_m_s,
            tie_break_offset_m=o.tie_break_offset_m, tie_break_angle_rad=o.tie_break_angle_rad,
            reciprocal_min_speed_m_s=o.reciprocal_min_speed_m_s)
        self.navigators: List[Navigator] = []
        self.logs = {}

    def _feed(self):
        if self.feed == 'marvelmind':
            return _MarvelmindFleetFeed(self.scenario, self.robots, self.seed, self.noise)
        refuse_silence_in_ideal_feed(self.scenario)
        return _IdealFleetFeed(self.robots, self.views)

    def run(self) -> Dict:
        scenario = self.scenario
        views, judged = self.views, self.judged
        Ts = views[0].controller.Ts
        if any(abs(view.controller.Ts - Ts) > 1e-12 for view in views):
            raise ValueError('robots[].controller.Ts: every robot of a fleet runs at one control '
                             'period')
        # Every plant is stepped one sub-step at a time (lockstep, robot-robot clearance at every
        # sub-step), each sub-step in one piece as the single-robot plant integrates it.
        substeps = views[0].plant.substeps
        plants = [MecanumPlant(view.start, dataclasses.replace(view.plant, substeps=1))
                  for view in views]
        feed = self._feed()
        recorders = [RunLogRecorder(scenario_name=view.name, controller=view.controller.controller,
                                    solver=view.controller.solver, Ts=Ts,
                                    robot_radius=view.controller.robot_radius,
                                    d_safe=view.controller.d_safe) for view in views]
        self.navigators = []
        for robot, controller, view in zip(self.robots, self.controllers, views):
            controller.reset(fresh_solvers=True)
            if controller.settings.to_dict() != view.controller.to_dict():
                controller.update_settings(
                    homotopy_candidates=view.controller.homotopy_candidates)
            navigator = Navigator(controller, self.navigator_settings, view.goal_tolerance_m,
                                  view.goal_tolerance_rad, address=robot.address,
                                  shared_avoidance=self.shared_settings)
            navigator.load_scenario(view)
            navigator.start_mission(0.0)
            self.navigators.append(navigator)
        finals = [np.asarray(view.final_pose(), dtype=float) for view in views]
        reference_ends = [0.0 if view.is_setpoint else view.reference().duration()
                          for view in views]
        settled = [0.0] * len(views)
        arrived = [None] * len(views)
        steps = int(math.ceil(scenario.duration / Ts - 1e-9))
        pair_min = math.inf
        contact = {}                  # (i, j) -> in contact at the last sub-step
        pair_collisions = 0
        t = 0.0
        feed.advance(0.0, plants, scenario)
        for k in range(steps):
            t = k * Ts
            commands = []
            for i, (navigator, plant, view) in enumerate(zip(self.navigators, plants, views)):
                pose, report, measured = feed.observe(i, t, plants, scenario)
                wall = time.perf_counter()
                command = navigator.step(t, pose, report)
                wall = time.perf_counter() - wall
                x_ref = command.x_ref[0] if command.x_ref is not None else plant.pose
                recorders[i].append(t=t, x=plant.pose, x_measured=measured, u=command.twist,
                                    x_ref=x_ref, obstacles=view.obstacles_at(t),
                                    result=command.result, wall_time=wall,
                                    constrained=command.controller_obstacles,
                                    safety=command.safety)
                commands.append(command.twist)
            if self.shared_settings.enabled:
                # every plan of this period reaches every other robot before the next one
                plans = [navigator.plan for navigator in self.navigators]
                for navigator in self.navigators:
                    for plan in plans:
                        if plan is not None:
                            navigator.receive_plan(plan)
            # Every plant over the same sub-steps; clearances to obstacles and between robots.
            h = Ts / substeps
            worst = [dict() for _ in views]
            for n in range(substeps):
                for i, (plant, command) in enumerate(zip(plants, commands)):
                    plant.step(command, h, t + n * h)
                t_sub = t + (n + 1) * h
                feed.advance(t_sub, plants, scenario)
                for i, (plant, view) in enumerate(zip(plants, views)):
                    radius = view.controller.robot_radius
                    for obstacle in view.obstacles_at(t_sub):
                        clearance = math.hypot(plant.pose[0] - obstacle.x,
                                               plant.pose[1] - obstacle.y) - \
                            radius - obstacle.radius
                        if clearance < worst[i].get(obstacle.id, math.inf):
                            worst[i][obstacle.id] = clearance
                for i in range(len(plants)):
                    for j in range(i):
                        gap = math.hypot(plants[i].pose[0] - plants[j].pose[0],
                                         plants[i].pose[1] - plants[j].pose[1]) - \
                            views[i].controller.robot_radius - views[j].controller.robot_radius
                        pair_min = min(pair_min, gap)
                        touching = gap < 0.0
                        if touching and not contact.get((i, j), False):
                            pair_collisions += 1
                        contact[(i, j)] = touching
            for i, (plant, view) in enumerate(zip(plants, views)):
                x_min, x_max, y_min, y_max = view.arena
                recorders[i].add_substeps(worst[i], max(0.0, x_min - plant.pose[0],
                                                        plant.pose[0] - x_max,
                                                        y_min - plant.pose[1],
                                                        plant.pose[1] - y_max))
                position_error, heading_error = goal_errors(plant.pose, finals[i])
                within = (t + Ts >= reference_ends[i] - 1e-9
                          and position_error <= judged[i].goal_tolerance_m
                          and heading_error <= judged[i].goal_tolerance_rad)
                settled[i] = settled[i] + Ts if within else 0.0
                if within and arrived[i] is None:
                    arrived[i] = t + Ts
                if not within:
                    arrived[i] = None
            if scenario.stop_when_reached and all(
                    value >= view.settle_time_s - 1e-9 for value, view in zip(settled, views)):
                t = (k + 1) * Ts
                break
        else:
            t = steps * Ts
        per_robot = {}
        for robot, recorder, plant, view, judge, navigator, final in zip(
                self.robots, recorders, plants, views, judged, self.navigators, finals):
            recorder.append_final(t=t, x=plant.pose, x_ref=view.reference().sample(t, Ts, 1)[0],
                                  obstacles=view.obstacles_at(t))
            log = recorder.to_log()
            log.topology_switches = navigator.topology_switches
            self.logs[robot.name] = log
            metrics = compute_metrics(log, judge)
            metrics['progress_last_window_m'] = round(goal_progress(log.t, log.x, final), 6)
            metrics['deadlocked'] = is_deadlocked(metrics['reached'],
                                                  metrics['progress_last_window_m'])
            per_robot[robot.name] = metrics
        metrics = fleet_metrics(per_robot, pair_min, pair_collisions, arrived, t)
        metrics.update(feed=self.feed, shared_avoidance=self.shared_avoidance)
        return metrics


def goal_progress(t, x, goal, window_s=DEADLOCK_WINDOW_S) -> float:
    """How much closer to its goal position a robot got over the last ``window_s`` of a run [m]
    (the whole run if shorter; negative when it went away): the distance at the last logged
    time <= t_end - window_s minus the distance at the end."""
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    distance = np.hypot(x[:, 0] - goal[0], x[:, 1] - goal[1])
    before = np.nonzero(t <= t[-1] - window_s + 1e-9)[0]
    return float(distance[before[-1] if before.size else 0] - distance[-1])


def is_deadlocked(reached, progress_m) -> bool:
    """Deadlock (module docstring): not arrived and less than DEADLOCK_PROGRESS_M of progress
    toward the goal over the last DEADLOCK_WINDOW_S."""
    return bool(not reached and progress_m < DEADLOCK_PROGRESS_M)


__all__ = ['DEADLOCK_PROGRESS_M', 'DEADLOCK_WINDOW_S', 'FleetSimulator', 'SHARED_AVOIDANCE_MODES',
           'SHARED_AVOIDANCE_OFF', 'SHARED_AVOIDANCE_ON',
           'fleet_metrics', 'goal_progress', 'is_deadlocked']
