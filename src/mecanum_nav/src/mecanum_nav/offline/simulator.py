"""Offline closed loop (the paper's "Python-based simulation"): MPC controller, plant, moving obstacles.

Each control period Ts the loop measures the robot (true pose plus optional seeded Gaussian noise,
like Marvelmind's), gives the controller the measured pose, the reference over the horizon and the
obstacles of that instant, then lets the plant integrate the returned input for Ts:

* the plant is the exact continuous-time solution of xdot = R(theta) u for a body twist u held over
  each sub-step (an arc, not the controller's Euler step), so model error is present as on a robot
  (``integration: euler`` with one sub-step makes the plant the controller's own model instead);
* with ``actuator_time_constant_s`` > 0 the applied twist follows the command through a first-order
  lag, discretised exactly per sub-step;
* obstacles move by their scenario law; the controller sees their current position and velocity;
* with the scenario's ``planner`` enabled, the reference is the path layer's path around the
  static obstacles (``planning.PathLayer``), updated each period from the measured pose.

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
from mecanum_nav.model import angle_difference, step_kinematics, wrap_angle
from mecanum_nav.planning.layer import PathLayer
from mecanum_nav.planning.settings import PathLayerSettings
from mecanum_nav.reference import SetpointReference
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

    def step(self, command, dt):
        """Apply the commanded body twist for dt [s]; returns the new true pose (heading wrapped)."""
        command = np.asarray(command, dtype=float).reshape(3)
        if not np.all(np.isfinite(command)):
            raise ValueError('command: expected 3 finite numbers, got %r' % (command.tolist(),))
        substeps = self.settings.substeps
        h = dt / substeps
        tau = self.settings.actuator_time_constant_s
        blend = 1.0 if tau <= 0.0 else 1.0 - math.exp(-h / tau)
        integrate = integrate_body_twist if self.settings.integration == 'exact' else step_kinematics
        for _ in range(substeps):
            previous = self.applied_twist
            self.applied_twist = previous + blend * (command - previous)
            # The exact mean of the exponentially settling twist over the sub-step.
            mean_twist = (command + (previous - command) * (tau / h) * blend) if tau > 0.0 \
                else self.applied_twist
            self.pose = integrate(self.pose, mean_twist, h)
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


class ClosedLoopSimulator:
    """Runs one scenario with one controller configuration; ``run()`` returns the ``RunLog``.

    ``settings_overrides`` are applied with ``ControllerSettings.replace`` before the controller
    is built once (for example ``controller='mpc'`` or ``solver='ipopt'``). ``progress`` is called
    once per step with (t, t_end, step result, true pose).

    ``prebuilt_controller``: an ``MpcController`` built earlier with exactly these settings, to
    reuse (a campaign runs thousands of scenarios with one configuration and builds the problem
    once); ``run()`` resets it first, so the run is the same as with a fresh controller.

    ``use_path_layer``: follow a path around the static obstacles from ``planning.PathLayer``
    (as mpc_dcbf does) instead of the bare set-point; default: the scenario's
    ``planner.enabled``. ``path_layer_from_s``: the bare set-point until then (to reproduce a robot
    parked at the safety circles before the path layer takes over). A goal the path layer refuses
    (no collision-free path) leaves the robot holding its start pose with the barrier active.
    """

    def __init__(self, scenario: Scenario, plant_settings: Optional[PlantSettings] = None,
                 progress: Optional[Callable] = None,
                 prebuilt_controller: Optional[MpcController] = None,
                 use_path_layer: Optional[bool] = None, path_layer_from_s: float = 0.0,
                 **settings_overrides):
        self.scenario = scenario
        self.settings = scenario.controller.replace(**settings_overrides) if settings_overrides \
            else scenario.controller
        self.plant_settings = plant_settings or scenario.plant
        self.progress = progress
        if use_path_layer is None:
            use_path_layer = scenario.uses_planner
        if use_path_layer and not scenario.is_setpoint:
            raise ValueError('use_path_layer: the path layer plans to a goal; scenario %r tracks '
                             'a path' % scenario.name)
        self.path_layer = None
        if use_path_layer:
            self.path_layer = PathLayer.for_controller(
                scenario.planner or PathLayerSettings.from_dict({'enabled': True}), self.settings)
        self.path_layer_from_s = float(path_layer_from_s)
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

    def run(self):
        scenario, settings = self.scenario, self.settings
        Ts, N = settings.Ts, settings.N
        reference = scenario.reference()
        final_pose = np.asarray(reference.final_pose(), dtype=float)
        reference_end = 0.0 if scenario.is_setpoint else reference.duration()
        plant = MecanumPlant(scenario.start, self.plant_settings)
        obstacle_rng = np.random.default_rng(self.plant_settings.seed + 1)
        obstacle_noise = self.plant_settings.obstacle_position_noise_std_m
        recorder = RunLogRecorder(scenario_name=scenario.name, controller=settings.controller,
                                  solver=settings.solver, Ts=Ts, robot_radius=settings.robot_radius,
                                  d_safe=settings.d_safe)
        self.controller.reset()
        goal_reference = reference
        if self.path_layer is not None:
            self.path_layer.reset()
        steps = int(math.ceil(scenario.duration / Ts - 1e-9))
        time_in_tolerance = 0.0
        t = 0.0
        for k in range(steps):
            t = k * Ts
            obstacles = scenario.obstacles_at(t)
            seen = obstacles
            if obstacle_noise > 0.0:
                seen = [_with_position_noise(o, obstacle_rng, obstacle_noise) for o in obstacles]
            measured = plant.measure()
            if self.path_layer is not None and t >= self.path_layer_from_s - 1e-9:
                reference = self.path_layer.update(
                    t, measured, [o for o in seen if o.is_static], final_pose,
                    [o for o in seen if not o.is_static]) or SetpointReference(scenario.start)
            else:
                reference = goal_reference
            x_ref = reference.sample(t, Ts, N + 1)
            wall_start = time.perf_counter()
            result = self.controller.step(measured, x_ref, seen)
            wall_time = time.perf_counter() - wall_start
            recorder.append(t=t, x=plant.pose, x_measured=measured, u=result.u, x_ref=x_ref[0],
                            obstacles=obstacles, result=result, wall_time=wall_time)
            if self.progress is not None:
                self.progress(t, scenario.duration, result, plant.pose)
            plant.step(result.u, Ts)
            position_error, heading_error = goal_errors(plant.pose, final_pose)
            within = (t + Ts >= reference_end - 1e-9 and position_error <= scenario.goal_tolerance_m
                      and heading_error <= scenario.goal_tolerance_rad)
            time_in_tolerance = time_in_tolerance + Ts if within else 0.0
            if scenario.stop_when_reached and within and time_in_tolerance >= scenario.settle_time_s - 1e-9:
                t = (k + 1) * Ts
                break
        else:
            t = steps * Ts
        # The final pose after the last input, so metrics see where the robot ended.
        recorder.append_final(t=t, x=plant.pose, x_ref=goal_reference.sample(t, Ts, 1)[0],
                              obstacles=scenario.obstacles_at(t))
        return recorder.to_log()


def _with_position_noise(obstacle, rng, std):
    if obstacle.is_static:
        return obstacle
    dx, dy = rng.normal(0.0, std, 2)
    return dataclasses.replace(obstacle, x=obstacle.x + float(dx), y=obstacle.y + float(dy))


def simulate(scenario: Scenario, progress=None, plant_settings=None, use_path_layer=None,
             **settings_overrides):
    """Convenience: build the closed loop for ``scenario`` and run it; returns the ``RunLog``."""
    return ClosedLoopSimulator(scenario, plant_settings=plant_settings, progress=progress,
                               use_path_layer=use_path_layer, **settings_overrides).run()
