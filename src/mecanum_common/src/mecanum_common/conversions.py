"""Angle and planar pose conversions used by every package (ROS-free; numpy only).

Angles in radians, wrapped into (-pi, pi]; quaternions as (x, y, z, w) tuples, the order of
geometry_msgs/Quaternion; planar twists in the body frame (v_long, v_lat, omega) per REP 103.
"""
import math

import numpy as np


def wrap_angle(angle):
    """Wrap an angle [rad] (scalar or array) into (-pi, pi]."""
    if isinstance(angle, float) or np.ndim(angle) == 0:
        wrapped = (float(angle) + math.pi) % (2.0 * math.pi) - math.pi
        return wrapped + 2.0 * math.pi if wrapped <= -math.pi else wrapped
    wrapped = np.mod(np.asarray(angle, dtype=float) + math.pi, 2.0 * math.pi) - math.pi
    # mod maps +pi to -pi; the contract interval is (-pi, pi], so move -pi back to +pi.
    return np.where(wrapped <= -math.pi, wrapped + 2.0 * math.pi, wrapped)


def angle_difference(a, b):
    """Shortest signed angle a - b [rad], in (-pi, pi] (scalars or arrays)."""
    if isinstance(a, float) and isinstance(b, float):   # hot path (np.ndim costs microseconds)
        return wrap_angle(a - b)
    if np.ndim(a) == 0 and np.ndim(b) == 0:
        return wrap_angle(float(a) - float(b))
    return wrap_angle(np.asarray(a, dtype=float) - np.asarray(b, dtype=float))


def yaw_to_quaternion(yaw):
    """(x, y, z, w) of a rotation by ``yaw`` [rad] about z."""
    return 0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw)


def quaternion_to_yaw(x, y, z, w):
    """Yaw [rad] of a quaternion (rotation about z of its heading; roll and pitch ignored).
    Returns NaN for a non-finite or zero quaternion, so callers can reject it."""
    values = (x, y, z, w)
    if not all(math.isfinite(v) for v in values) or sum(v * v for v in values) < 1e-12:
        return math.nan
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def integrate_body_twist(x, y, theta, v_long, v_lat, omega, dt):
    """Exact pose (x, y, theta) after holding the body twist for ``dt`` [s] from (x, y, theta).

    The body velocity turns with the robot, so the path is an arc; integrating
    R(theta + omega t) [v_long, v_lat] in closed form avoids the drift of an Euler step.
    The heading is returned wrapped into (-pi, pi].
    """
    theta1 = theta + omega * dt
    if abs(omega * dt) < 1e-9:
        # Second-order expansion: the closed form divides by omega.
        mid = theta + 0.5 * omega * dt
        c, s = math.cos(mid), math.sin(mid)
        return (x + (v_long * c - v_lat * s) * dt, y + (v_long * s + v_lat * c) * dt,
                wrap_angle(theta1))
    s0, c0, s1, c1 = math.sin(theta), math.cos(theta), math.sin(theta1), math.cos(theta1)
    dx = (v_long * (s1 - s0) + v_lat * (c1 - c0)) / omega
    dy = (v_long * (c0 - c1) + v_lat * (s1 - s0)) / omega
    return x + dx, y + dy, wrap_angle(theta1)


__all__ = ['wrap_angle', 'angle_difference', 'yaw_to_quaternion', 'quaternion_to_yaw',
           'integrate_body_twist']
