"""Offline closed loop: the navigator the robot runs (``navigation.Navigator``), a plant, obstacles.

Each control period Ts the loop hands the navigator what the robot would see (``offline.feed``:
``ideal`` = the true pose plus optional seeded Gaussian noise and ground-truth obstacles, the
paper's "Python-based simulation"; ``marvelmind`` = simulated Marvelmind samples through the
bridge's and the tracker's cores, as in sim.launch), calls ``Navigator.step`` exactly as the
mpc_dcbf node does, and lets the plant integrate the returned command for Ts:

* the plant is the exact continuous-time solution of xdot = R(theta) u for a body twist u held over
  each sub-step (an arc, not the controller's Euler step), so model error is present as on a robot
  (``integration: euler`` with one sub-step makes the plant the controller's own model instead);
* with ``actuator_time_constant_s`` > 0 the applied twist follows the command through a first-order
  lag, discretised exactly per sub-step;
* obstacles move by their scenario law;
* the log's clearance and arena excursion are also taken at every plant sub-step (the smallest
  clearance per obstacle and the largest excursion between two control instants,
  ``RunLogRecorder.add_substeps``), so a contact between control instants is not missed;
* the navigator decides everything else as on the robot: the path layer (a goal scenario without
  ``planner: {enabled: false}`` gets it, as a clicked goal does), homotopy candidates, holds,
  stops, the stall watch and which obstacles the controller's slots get.

No ROS import: the loop runs headless under pytest and from the ``simulate`` tool.
"""
import dataclasses
import logging
import math
import time
from typing import Callable, Optional

import numpy as np

from mecanum_common.conversions import integrate_body_twist as exact_body_twist
from mecanum_nav.controller.mpc import MpcController
from mecanum_nav.mission import run_outcome
from mecanum_nav.model import angle_difference, euler_step, step_kinematics, wrap_angle
from mecanum_nav.navigation.modes import Mode
from mecanum_nav.navigation.navigator import Navigator
from mecanum_nav.node_settings import MissionMonitorSettings, MpcDcbfSettings
from mecanum_nav.offline.feed import make_feed
from mecanum_nav.planning.settings import PathLayerSettings
from mecanum_nav.runlog import RunLogRecorder
from mecanum_nav.scenario import PlantSettings, Scenario

LOG = logging.getLogger('rosout')


def integrate_body_twist(pose, twist, dt):
    """Pose after holding the body twist (v_long, v_lat, omega) for dt [s], exactly (closed form:
    ``mecanum_common.conversions.integrate_body_twist``); the plant's sub-step integrator."""
    return np.array(exact_body_twist(*(float(v) for v in pose), *(float(v) for v in twist),
                                     float(dt)))


class MecanumPlant:
    """The simulated robot: true pose, applied twist (after actuator lag), noisy measurement."""

    def __init__(self, start_pose, settings: Optional[PlantSettings] = None):
        self.settings = (settings or PlantSettings()).validate()
        self.pose = np.array(start_pose, dtype=float).reshape(3)
        self.pose[2] = wrap_angle(self.pose[2])
        self.applied_twist = np.zeros(3)
        self.rng = np.random.default_rng(self.settings.seed)

    def step(self, command, dt, t=0.0, substep=None):
        """Apply the commanded body twist for dt [s] from time t; returns the new true pose
        (heading wrapped). ``substep(t, pose, applied twist)`` is called after every sub-step."""
        command = np.asarray(command, dtype=float).reshape(3)
        if not np.all(np.isfinite(command)):
            raise ValueError('command: expected 3 finite numbers, got %r' % (command.tolist(),))
        substeps = self.settings.substeps
        h = dt / substeps
        tau = self.settings.actuator_time_constant_s
        blend = 1.0 if tau <= 0.0 else 1.0 - math.exp(-h / tau)
        integrate = {'exact': integrate_body_twist, 'euler': euler_step,
                     'model': step_kinematics}[self.settings.integration]
        for i in range(substeps):
            previous = self.applied_twist
            self.applied_twist = previous + blend * (command - previous)
            # The exact mean of the exponentially settling twist over the sub-step.
            mean_twist = (command + (previous - command) * (tau / h) * blend) if tau > 0.0 \
                else self.applied_twist
            self.pose = integrate(self.pose, mean_twist, h)
            if substep is not None:
                substep(t + (i + 1) * h, self.pose, self.applied_twist)
        self.pose[2] = wrap_angle(self.pose[2])
        return self.pose.copy()

    def measure(self):
        """Measured pose: the true pose plus the configured Gaussian noise (heading wrapped)."""
        noise = np.array([self.settings.position_noise_std_m, self.settings.position_noise_std_m,
                          self.settings.heading_noise_std_rad])
        measured = self.pose.copy()
        if np.any(noise > 0.0):
            measured = measured + self.rng.normal(0.0, 1.0, 3) * noise
            measured[2] = wrap_angle(measured[2])
        return measured


def goal_errors(pose, goal):
    """(position error [m], absolute heading error [rad]) of a pose to a goal pose."""
    return (float(math.hypot(pose[0] - goal[0], pose[1] - goal[1])),
            abs(float(angle_difference(pose[2], goal[2]))))


def sim_base_time_constant_s():
    """sim_base's wheel lag [s] (mecanum_base config/sim_base.yaml ``time_constant_s``)."""
    from mecanum_base.settings import SimBaseSettings
    return float(SimBaseSettings.defaults()['time_constant_s'])


def navigator_settings(**overrides):
    """The mpc_dcbf node's settings (config/mpc_dcbf.yaml), for the offline navigator."""
    return MpcDcbfSettings.from_dict(overrides)


def judged_scenario(scenario, feed):
    """The scenario whose tolerances judge a run: its own with the ideal feed; with the
    marvelmind feed the ground-truth tolerances mission_monitor applies in sim.launch (the
    navigator stops within its tolerance of a noisy estimate)."""
    if feed == 'ideal':
        return scenario
    defaults = MissionMonitorSettings.defaults()
    return dataclasses.replace(
        scenario,
        goal_tolerance_m=max(scenario.goal_tolerance_m, defaults['ground_truth_tolerance_m']),
        goal_tolerance_rad=max(scenario.goal_tolerance_rad,
                               defaults['ground_truth_tolerance_rad']))


class ClosedLoopSimulator:
    """Runs one scenario with one controller configuration; ``run()`` returns the ``RunLog``.

    ``settings_overrides`` are applied with ``ControllerSettings.replace`` before the controller
    is built once (for example ``controller='mpc'`` or ``solver='ipopt'``). ``progress`` is called
    once per step with (t, t_end, step result or None when the controller did not run, true
    pose).

    ``prebuilt_controller``: an ``MpcController`` built earlier with exactly these settings, to
    reuse (a campaign runs thousands of scenarios with one configuration and builds the problem
    once); ``run()`` resets it first, so the run is the same as with a fresh controller.

    ``feed``: 'ideal' or 'marvelmind' (``offline.feed``; default: the plant's
    ``localisation``); ``seed`` (default: the plant's) and ``noise`` seed and switch the
    marvelmind feed's noise, dropouts and outliers. ``use_path_layer``: override the
    scenario's choice (``Scenario.uses_planner``); ``path_layer_from_s``: the bare goal until then
    (to reproduce a robot parked at the safety circles before the path layer takes over).
    ``navigator``: ``MpcDcbfSettings`` of the navigator (default: config/mpc_dcbf.yaml).
    ``commands``: keep every ``NavigationCommand`` in ``self.commands`` (tests).
    """

    def __init__(self, scenario: Scenario, plant_settings: Optional[PlantSettings] = None,
                 progress: Optional[Callable] = None,
                 prebuilt_controller: Optional[MpcController] = None,
                 use_path_layer: Optional[bool] = None, path_layer_from_s: float = 0.0,
                 feed: Optional[str] = None, seed: Optional[int] = None, noise: bool = True,
                 navigator=None,
                 commands: bool = False, **settings_overrides):
        if scenario.is_fleet:
            raise ValueError('scenario %r is a fleet (robots: %s): run it with '
                             'offline.fleet.FleetSimulator' % (
                                 scenario.name, ', '.join(r.name for r in scenario.robots)))
        if use_path_layer is not None and use_path_layer != scenario.uses_planner:
            if use_path_layer and not scenario.is_setpoint:
                raise ValueError('use_path_layer: the path layer plans to a goal; scenario %r '
                                 'tracks a path' % scenario.name)
            scenario = dataclasses.replace(scenario, planner=dataclasses.replace(
                scenario.planner or PathLayerSettings.from_dict({'enabled': True}),
                enabled=bool(use_path_layer)))
        self.scenario = scenario
        self.settings = scenario.controller.replace(**settings_overrides) if settings_overrides \
            else scenario.controller
        self.plant_settings = plant_settings or scenario.plant
        if (feed or self.plant_settings.localisation) == 'marvelmind' and \
                self.plant_settings.actuator_time_constant_s == 0.0:
            # sim.launch's wheels follow their commands with sim_base's first-order lag
            self.plant_settings = dataclasses.replace(
                self.plant_settings, actuator_time_constant_s=sim_base_time_constant_s())
        self.progress = progress
        self.path_layer_from_s = float(path_layer_from_s)
        self.feed = feed or self.plant_settings.localisation
        self.seed = int(self.plant_settings.seed if seed is None else seed)
        self.noise = bool(noise)
        make_feed(self.feed, scenario, self.plant_settings, self.seed, self.noise)   # validates
        self.navigator_settings = navigator or navigator_settings()
        self.judged = judged_scenario(scenario, self.feed)
        self.keep_commands = commands
        self.commands = []
        self.navigator = None
        self.last_command = None
        if prebuilt_controller is None:
            self.controller = MpcController(self.settings)
        else:
            built = prebuilt_controller.settings.to_dict()
            differing = sorted(key for key, value in self.settings.to_dict().items()
                               if built.get(key) != value)
            if differing:
                raise ValueError('prebuilt_controller: built with other settings than the '
                                 'scenario\'s (%s differ)' % ', '.join(differing))
            self.controller = prebuilt_controller

    def _navigator(self):
        """The navigator as mpc_dcbf builds it for this scenario (goal tolerances: the
        scenario's, which also end the run)."""
        scenario = self.scenario
        self.controller.reset(fresh_solvers=True)
        if self.controller.settings.to_dict() != self.settings.to_dict():
            self.controller.update_settings(homotopy_candidates=self.settings.homotopy_candidates)
        navigator = Navigator(self.controller, self.navigator_settings, scenario.goal_tolerance_m,
                              scenario.goal_tolerance_rad)
        delayed = self.path_layer_from_s > 0.0 and scenario.uses_planner
        navigator.load_scenario(dataclasses.replace(
            scenario, planner=dataclasses.replace(scenario.planner, enabled=False))
            if delayed else scenario)
        return navigator

    def run(self):
        scenario, settings = self.scenario, self.settings
        Ts = settings.Ts
        reference = scenario.reference()
        plant = MecanumPlant(scenario.start, self.plant_settings)
        feed = make_feed(self.feed, scenario, self.plant_settings, self.seed, self.noise)
        recorder = RunLogRecorder(scenario_name=scenario.name, controller=settings.controller,
                                  solver=settings.solver, Ts=Ts, robot_radius=settings.robot_radius,
                                  d_safe=settings.d_safe)
        navigator = self.navigator = self._navigator()
        navigator.start_mission(0.0)
        delayed = self.path_layer_from_s > 0.0 and scenario.uses_planner
        final_pose = np.asarray(reference.final_pose(), dtype=float)
        reference_end = 0.0 if scenario.is_setpoint else reference.duration()
        steps = int(math.ceil(scenario.duration / Ts - 1e-9))
        time_in_tolerance = 0.0
        self.commands = []
        t = 0.0
        feed.advance(0.0, plant.pose, plant.applied_twist, scenario)

        worst = {}                 # obstacle id -> smallest clearance over this period's sub-steps
        excursion = [0.0]          # largest distance outside the arena over them
        robot_radius = settings.robot_radius
        x_min, x_max, y_min, y_max = scenario.arena

        def substep(t_sub, pose, twist):
            feed.advance(t_sub, pose, twist, scenario)
            for obstacle in scenario.obstacles_at(t_sub):
                clearance = math.hypot(pose[0] - obstacle.x, pose[1] - obstacle.y) - \
                    robot_radius - obstacle.radius
                if clearance < worst.get(obstacle.id, math.inf):
                    worst[obstacle.id] = clearance
            excursion[0] = max(excursion[0], x_min - pose[0], pose[0] - x_max, y_min - pose[1],
                               pose[1] - y_max)

        for k in range(steps):
            t = k * Ts
            if delayed and t >= self.path_layer_from_s - 1e-9:
                navigator.load_scenario(scenario)
                navigator.start_mission(t)
                delayed = False
            pose, report, measured = feed.observe(t, plant, scenario)
            wall_start = time.perf_counter()
            command = navigator.step(t, pose, report)
            wall_time = time.perf_counter() - wall_start
            self.last_command = command
            if self.keep_commands:
                self.commands.append(command)
            x_ref = command.x_ref[0] if command.x_ref is not None else \
                navigator.reference.sample(max(t, 0.0), Ts, 1)[0] \
                if navigator.reference is not None else plant.pose
            recorder.append(t=t, x=plant.pose, x_measured=measured, u=command.twist, x_ref=x_ref,
                            obstacles=scenario.obstacles_at(t), result=command.result,
                            wall_time=wall_time, constrained=command.controller_obstacles,
                            safety=command.safety)
            if self.progress is not None:
                self.progress(t, scenario.duration, command.result, plant.pose)
            worst.clear()
            excursion[0] = 0.0
            plant.step(command.twist, Ts, t, substep)
            recorder.add_substeps(worst, excursion[0])
            position_error, heading_error = goal_errors(plant.pose, final_pose)
            judged = self.judged
            within = (t + Ts >= reference_end - 1e-9 and position_error <= judged.goal_tolerance_m
                      and heading_error <= judged.goal_tolerance_rad)
            time_in_tolerance = time_in_tolerance + Ts if within else 0.0
            if scenario.stop_when_reached and within and \
                    time_in_tolerance >= scenario.settle_time_s - 1e-9:
                t = (k + 1) * Ts
                break
        else:
            t = steps * Ts
        # The final pose after the last input, so metrics see where the robot ended.
        recorder.append_final(t=t, x=plant.pose, x_ref=reference.sample(t, Ts, 1)[0],
                              obstacles=scenario.obstacles_at(t))
        log = recorder.to_log()
        log.topology_switches = navigator.topology_switches
        return log

    @property
    def path_layer(self):
        """The navigator's path layer of the last run (None without one)."""
        return None if self.navigator is None else self.navigator.path_layer

    @property
    def final_mode(self):
        return None if self.navigator is None else self.navigator.mode

    def outcome(self, metrics):
        """``mission.run_outcome`` of the last run, given its metrics (compute_metrics with
        ``self.judged``)."""
        last = self.last_command
        return run_outcome(bool(metrics['reached']), last.mode.label if last else '',
                           last.text if last else '')


def simulate(scenario: Scenario, progress=None, plant_settings=None, use_path_layer=None,
             feed=None, **settings_overrides):
    """Convenience: build the closed loop for ``scenario`` and run it; returns the ``RunLog``."""
    return ClosedLoopSimulator(scenario, plant_settings=plant_settings, progress=progress,
                               use_path_layer=use_path_layer, feed=feed,
                               **settings_overrides).run()


__all__ = ['ClosedLoopSimulator', 'MecanumPlant', 'Mode', 'goal_errors', 'integrate_body_twist',
           'judged_scenario', 'navigator_settings', 'simulate']
