"""Simulated Mecanum base (ROS-free): four first-order-lag wheels and the exact pose they produce.

Each wheel follows its commanded speed (clipped to the speed limit) as a first-order lag with
time constant tau, solved exactly over a step: w(t+dt) = c + (w - c) exp(-dt/tau). The pose is
integrated with the step's *mean* wheel speeds (closed-form mean of the exponential), turned into
a body twist by forward kinematics and integrated along the arc, so the only approximation is
holding the body twist's direction constant within one small step.

Optional noise, from a seeded generator so runs repeat: ``process_noise_std_rad_s`` disturbs the
real wheel speeds (slip: truth and odometry part ways), ``encoder_noise_std_rad_s`` disturbs only
what the encoders report.
"""
import math
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

from mecanum_base.kinematics import MecanumGeometry, forward_kinematics
from mecanum_common.conversions import integrate_body_twist


@dataclass
class WheelSimSettings:
    """Dynamics of the simulated wheels (values from sim_base's settings)."""

    time_constant_s: float
    """First-order lag time constant of each wheel, s; 0 makes the wheels follow instantly."""
    max_wheel_speed_rad_s: float
    """Hard speed limit of the simulated motors, rad/s."""
    process_noise_std_rad_s: float
    """Standard deviation of the noise added to the real wheel speeds each step, rad/s."""
    encoder_noise_std_rad_s: float
    """Standard deviation of the noise added to the reported wheel speeds, rad/s."""
    seed: int
    """Seed of the noise generator."""


class WheelSimulator:
    """State: true pose (x, y, theta) in the map frame, true wheel speeds and angles."""

    def __init__(self, geometry: MecanumGeometry, settings: WheelSimSettings,
                 x0: float = 0.0, y0: float = 0.0, theta0: float = 0.0):
        self.geometry = geometry
        self.settings = settings
        self._rng = np.random.default_rng(settings.seed)
        self.x, self.y, self.theta = float(x0), float(y0), float(theta0)
        self.wheel_speeds = np.zeros(4)
        self.wheel_angles = np.zeros(4)
        self.body_twist = np.zeros(3)
        self.command = np.zeros(4)

    def set_command(self, wheel_speeds: Optional[Sequence[float]]):
        """Commanded wheel speeds (rad/s, FL FR RL RR); None means stop."""
        cmd = np.zeros(4) if wheel_speeds is None else np.asarray(wheel_speeds, dtype=float)
        limit = self.settings.max_wheel_speed_rad_s
        self.command = np.clip(cmd, -limit, limit)

    def step(self, dt: float):
        """Advance the simulation by ``dt`` seconds."""
        if dt <= 0.0:
            return
        tau = self.settings.time_constant_s
        w0 = self.wheel_speeds
        c = self.command
        if tau <= 0.0:
            w1 = c.copy()
            mean = c.copy()
        else:
            decay = math.exp(-dt / tau)
            w1 = c + (w0 - c) * decay
            mean = c + (w0 - c) * (tau / dt) * (1.0 - decay)
        if self.settings.process_noise_std_rad_s > 0.0:
            disturbance = self._rng.normal(0.0, self.settings.process_noise_std_rad_s, 4)
            w1 = w1 + disturbance
            mean = mean + 0.5 * disturbance
        limit = self.settings.max_wheel_speed_rad_s
        self.wheel_speeds = np.clip(w1, -limit, limit)
        mean = np.clip(mean, -limit, limit)
        self.wheel_angles = self.wheel_angles + mean * dt
        vx, vy, wz = forward_kinematics(self.geometry, mean)
        self.x, self.y, self.theta = integrate_body_twist(
            self.x, self.y, self.theta, vx, vy, wz, dt)
        self.body_twist = forward_kinematics(self.geometry, self.wheel_speeds)

    def measured_wheel_speeds(self) -> np.ndarray:
        """What the encoders report (true speeds plus encoder noise)."""
        if self.settings.encoder_noise_std_rad_s > 0.0:
            return self.wheel_speeds + self._rng.normal(
                0.0, self.settings.encoder_noise_std_rad_s, 4)
        return self.wheel_speeds.copy()
