"""Wheel odometry (ROS-free): integrate measured wheel speeds or angles into a pose with covariance.

Each update takes the four measured wheel speeds (and, when the encoders report them, the wheel
angles) with the time elapsed since the previous update. When angles are available the angle
increments give the travelled distance exactly; otherwise speed x dt is used. The resulting
body twist is held constant over the interval and integrated along the arc.

The covariance is a simple growth model: position variance grows with distance travelled and
yaw variance with the angle turned (both per metre / per radian, configurable), so a consumer
fusing /odom with an absolute fix (Marvelmind) weights it correctly over time.
"""
import math
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

from mecanum_base.kinematics import MecanumGeometry, forward_kinematics
from mecanum_common.conversions import integrate_body_twist

# Variance given to the pose/twist components a planar robot does not estimate (z, roll, pitch).
UNUSED_VARIANCE = 1e6


@dataclass
class OdometryNoise:
    """Covariance growth model of the wheel odometry (values from base_node's settings)."""

    position_variance_per_m: float
    """Added to var(x) and var(y) per metre travelled, m^2/m."""
    yaw_variance_per_rad: float
    """Added to var(yaw) per radian turned, rad^2/rad."""
    yaw_variance_per_m: float
    """Added to var(yaw) per metre travelled (slip while strafing), rad^2/m."""
    linear_velocity_variance: float
    """Variance of the reported vx, vy, (m/s)^2."""
    angular_velocity_variance: float
    """Variance of the reported wz, (rad/s)^2."""


class WheelOdometry:
    """Dead-reckoned pose (odom frame) from wheel feedback."""

    def __init__(self, geometry: MecanumGeometry, noise: OdometryNoise):
        self.geometry = geometry
        self.noise = noise
        self.reset()

    def reset(self):
        self.x = 0.0
        self.y = 0.0
        self.theta = 0.0
        self.twist = np.zeros(3)
        self.var_x = 0.0
        self.var_y = 0.0
        self.var_theta = 0.0
        self._last_angles = None

    def update(self, wheel_speeds: Sequence[float], dt: float,
               wheel_angles: Optional[Sequence[float]] = None):
        """Advance by ``dt`` seconds with the measured wheel speeds (rad/s) and optional angles (rad)."""
        speeds = np.asarray(wheel_speeds, dtype=float)
        self.twist = forward_kinematics(self.geometry, speeds)
        if dt <= 0.0:
            if wheel_angles is not None:
                self._last_angles = np.asarray(wheel_angles, dtype=float)
            return
        motion_twist = self.twist
        if wheel_angles is not None:
            angles = np.asarray(wheel_angles, dtype=float)
            if self._last_angles is not None:
                motion_twist = forward_kinematics(self.geometry, (angles - self._last_angles) / dt)
            self._last_angles = angles
        vx, vy, wz = motion_twist
        self.x, self.y, self.theta = integrate_body_twist(
            self.x, self.y, self.theta, vx, vy, wz, dt)
        distance = math.hypot(vx, vy) * dt
        turned = abs(wz) * dt
        self.var_x += self.noise.position_variance_per_m * distance
        self.var_y += self.noise.position_variance_per_m * distance
        self.var_theta += (self.noise.yaw_variance_per_rad * turned
                           + self.noise.yaw_variance_per_m * distance)

    def pose_covariance(self) -> list:
        """Row-major 6x6 (x, y, z, roll, pitch, yaw) covariance as a flat list of 36."""
        cov = np.diag([self.var_x, self.var_y, UNUSED_VARIANCE, UNUSED_VARIANCE, UNUSED_VARIANCE,
                       self.var_theta])
        return cov.flatten().tolist()

    def twist_covariance(self) -> list:
        lin = self.noise.linear_velocity_variance
        ang = self.noise.angular_velocity_variance
        cov = np.diag([lin, lin, UNUSED_VARIANCE, UNUSED_VARIANCE, UNUSED_VARIANCE, ang])
        return cov.flatten().tolist()
