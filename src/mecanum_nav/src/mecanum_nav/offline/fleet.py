"""Offline closed loop of a fleet: one Navigator per robot in one arena (issue 20, part 2).

Each robot of a fleet scenario (``Scenario.robots``) gets what a single robot gets in
``offline.simulator``: its own controller and ``Navigator`` built as mpc_dcbf builds them for its
view of the scenario (its start, goal or path, its controller overrides; the shared obstacles,
arena and tolerances), its own plant. All robots advance in lockstep, one control period at a
time: every robot observes, every navigator steps, then every plant integrates its command over
the same sub-steps.

What a robot sees (the ``ideal`` feed, ground truth): the scenario's obstacles and every other
robot as a moving obstacle at its true pose with its current velocity (the applied body twist in
the map frame), radius its robot radius, id its hedgehog address: each robot predicts the others
at constant velocity and avoids them alone (no shared plans yet). The simulated Marvelmind feed
(one TDMA cycle for every hedgehog, robots and obstacles) is not offered for fleets yet.

Metrics (``fleet_metrics``): per robot the single-robot metrics against the scenario's
obstacles (``runlog.compute_metrics``), plus the smallest robot-robot clearance at every plant
sub-step, the robot-robot contact events and the makespan (the time the last robot arrived).
"""
import math
import time
from typing import Dict, List

import numpy as np

from mecanum_nav.controller.mpc import MpcController
from mecanum_nav.navigation.navigator import Navigator, ObstacleReport, PoseEstimate
from mecanum_nav.obstacles import ObstacleState
from mecanum_nav.offline.simulator import MecanumPlant, goal_errors, navigator_settings
from mecanum_nav.runlog import RunLogRecorder, compute_metrics
from mecanum_nav.scenario import Scenario


class FleetSimulator:
    """Runs a fleet scenario offline (module docstring); ``run()`` returns ``fleet_metrics``."""

    def __init__(self, scenario: Scenario, feed: str = 'ideal', navigator=None):
        if not scenario.is_fleet:
            raise ValueError('scenario %r has no robots: list (a single robot: run it with '
                             'offline.simulator.ClosedLoopSimulator)' % scenario.name)
        if feed != 'ideal':
            raise ValueError('feed: a fleet runs with the ideal feed only so far, got %r' % feed)
        self.scenario = scenario
        self.navigator_settings = navigator or navigator_settings()
        self.robots = scenario.robots
        self.controllers = [MpcController(robot.scenario.controller) for robot in self.robots]
        self.navigators: List[Navigator] = []
        self.logs = {}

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
                vy=float(s * v[0] + c * v[1]), radius=float(robot.scenario.controller.robot_radius),
                id=int(robot.address), is_static=False))
        return out

    def run(self) -> Dict:
        scenario = self.scenario
        views = [robot.scenario for robot in self.robots]
        Ts = views[0].controller.Ts
        if any(abs(view.controller.Ts - Ts) > 1e-12 for view in views):
            raise ValueError('robots[].controller.Ts: every robot of a fleet runs at one control '
                             'period')
        plants = [MecanumPlant(view.start, view.plant) for view in views]
        recorders = [RunLogRecorder(scenario_name=view.name, controller=view.controller.controller,
                                    solver=view.controller.solver, Ts=Ts,
                                    robot_radius=view.controller.robot_radius,
                                    d_safe=view.controller.d_safe) for view in views]
        self.navigators = []
        for controller, view in zip(self.controllers, views):
            controller.reset()
            navigator = Navigator(controller, self.navigator_settings, view.goal_tolerance_m,
                                  view.goal_tolerance_rad)
            navigator.load_scenario(view)
            navigator.start_mission(0.0)
            self.navigators.append(navigator)
        finals = [np.asarray(view.final_pose(), dtype=float) for view in views]
        reference_ends = [0.0 if view.is_setpoint else view.reference().duration()
                          for view in views]
        settled = [0.0] * len(views)
        arrived = [None] * len(views)
        steps = int(math.ceil(scenario.duration / Ts - 1e-9))
        substeps = plants[0].settings.substeps
        pair_min = math.inf
        contact = {}                  # (i, j) -> in contact at the last sub-step
        pair_collisions = 0
        t = 0.0
        for k in range(steps):
            t = k * Ts
            commands = []
            for i, (navigator, plant, view) in enumerate(zip(self.navigators, plants, views)):
                seen = view.obstacles_at(t) + self._others(i, plants)
                wall = time.perf_counter()
                command = navigator.step(t, PoseEstimate(t, plant.measure()),
                                         ObstacleReport(t, t, seen))
                wall = time.perf_counter() - wall
                x_ref = command.x_ref[0] if command.x_ref is not None else plant.pose
                recorders[i].append(t=t, x=plant.pose, u=command.twist, x_ref=x_ref,
                                    obstacles=view.obstacles_at(t), result=command.result,
                                    wall_time=wall, constrained=command.controller_obstacles,
                                    safety=command.safety)
                commands.append(command.twist)
            # Every plant over the same sub-steps; clearances to obstacles and between robots.
            h = Ts / substeps
            worst = [dict() for _ in views]
            for n in range(substeps):
                for i, (plant, command) in enumerate(zip(plants, commands)):
                    plant.step(command, h, t + n * h)
                t_sub = t + (n + 1) * h
                for i, (plant, view) in enumerate(zip(plants, views)):
                    radius = view.controller.robot_radius
                    for obstacle in view.obstacles_at(t_sub):
                        clearance = math.hypot(plant.pose[0] - obstacle.x,
                                               plant.pose[1] - obstacle.y) - radius - obstacle.radius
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
                          and position_error <= view.goal_tolerance_m
                          and heading_error <= view.goal_tolerance_rad)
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
        for robot, recorder, plant, view, navigator in zip(self.robots, recorders, plants, views,
                                                           self.navigators):
            recorder.append_final(t=t, x=plant.pose, x_ref=view.reference().sample(t, Ts, 1)[0],
                                  obstacles=view.obstacles_at(t))
            log = recorder.to_log()
            log.topology_switches = navigator.topology_switches
            self.logs[robot.name] = log
            per_robot[robot.name] = compute_metrics(log, view)
        return fleet_metrics(per_robot, pair_min, pair_collisions, arrived, t)


def fleet_metrics(per_robot, pair_min, pair_collisions, arrived, t_end) -> Dict:
    """The fleet's metrics: ``robots`` (name -> single-robot metrics), the smallest robot-robot
    clearance [m] (None with one robot), the robot-robot contact events, whether every robot
    arrived, and the makespan [s] (when the last robot arrived and stayed; None if one did not)."""
    reached = all(m['reached'] for m in per_robot.values())
    return {
        'robots': per_robot,
        'all_reached': bool(reached),
        'min_robot_robot_clearance_m': None if not math.isfinite(pair_min) else round(pair_min, 6),
        'robot_robot_collisions': int(pair_collisions),
        'makespan_s': round(max(a for a in arrived), 3)
        if reached and all(a is not None for a in arrived) else None,
        'simulated_time_s': round(t_end, 3),
    }


__all__ = ['FleetSimulator', 'fleet_metrics']
