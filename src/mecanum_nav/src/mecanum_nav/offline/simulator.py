"""Offline closed loop (the paper's "Python-based simulation"): MPC controller, plant, moving obstacles.

Each control period Ts the loop measures the robot (true pose plus optional seeded Gaussian noise,
like Marvelmind's), gives the controller the measured pose, the reference over the horizon and the
obstacles of that instant, then lets the plant integrate the returned input for Ts:

* the plant is the exact continuous-time solution of xdot = R(theta) u for a body twist u held over
  each sub-step (an arc, not the controller's Euler step), so model error is present as on a robot
  (``integration: euler`` with one sub-step makes the plant the controller's own model instead);
* with ``actuator_time_constant_s`` > 0 the applied twist follows the command through a first-order
  lag, discretised exactly per sub-step;
* obstacles move by their scenario law; the controller sees their current position and velocity.

No ROS import: the loop runs headless under pytest and from the ``simulate`` tool.
"""
import dataclasses
import logging
import math
import time
from typing import Callable, Optional

import numpy as np

from mecanum_nav.controller.mpc import MpcController
from mecanum_nav.model import angle_difference, step_kinematics, wrap_angle
from mecanum_nav.offline.report import RunLogRecorder
from mecanum_nav.scenario import PlantSettings, Scenario

LOG = logging.getLogger('rosout')
MIN_OMEGA_FOR_ARC = 1e-9


def integrate_body_twist(pose, twist, dt):
    """Pose after holding the body twist (v_long, v_lat, omega) for dt [s], exactly (closed form)."""
    x, y, theta = (float(v) for v in pose)
    v_long, v_lat, omega = (float(v) for v in twist)
    if abs(omega) < MIN_OMEGA_FOR_ARC:
        c, s = math.cos(theta), math.sin(theta)
        return np.array([x + dt * (v_long * c - v_lat * s), y + dt * (v_long * s + v_lat * c), theta])
    theta_end = theta + omega * dt
    sin_delta = math.sin(theta_end) - math.sin(theta)
    cos_delta = math.cos(theta_end) - math.cos(theta)
    return np.array([x + (v_long * sin_delta + v_lat * cos_delta) / omega,
                     y + (v_lat * sin_delta - v_long * cos_delta) / omega,
                     theta_end])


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
    """

    def __init__(self, scenario: Scenario, plant_settings: Optional[PlantSettings] = None,
                 progress: Optional[Callable] = None,
                 prebuilt_controller: Optional[MpcController] = None, **settings_overrides):
        self.scenario = scenario
        self.settings = scenario.controller.replace(**settings_overrides) if settings_overrides \
            else scenario.controller
        self.plant_settings = plant_settings or scenario.plant
        self.progress = progress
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
        recorder.append_final(t=t, x=plant.pose, x_ref=reference.sample(t, Ts, 1)[0],
                              obstacles=scenario.obstacles_at(t))
        return recorder.to_log()


def _with_position_noise(obstacle, rng, std):
    if obstacle.is_static:
        return obstacle
    dx, dy = rng.normal(0.0, std, 2)
    return dataclasses.replace(obstacle, x=obstacle.x + float(dx), y=obstacle.y + float(dy))


def simulate(scenario: Scenario, progress=None, plant_settings=None, **settings_overrides):
    """Convenience: build the closed loop for ``scenario`` and run it; returns the ``RunLog``."""
    return ClosedLoopSimulator(scenario, plant_settings=plant_settings, progress=progress,
                               **settings_overrides).run()
