"""Four-Mecanum-wheel kinematics (ROS-free): body twist <-> wheel speeds, saturation, rate limits.

Wheel order is always FL, FR, RL, RR. Rollers form an X seen from above (the usual layout), so
with r the wheel radius, lx the half wheelbase, ly the half track and k = lx + ly:

    w_FL = (vx - vy - k w) / r        w_FR = (vx + vy + k w) / r
    w_RL = (vx + vy - k w) / r        w_RR = (vx - vy + k w) / r

Wheel speeds here are in the *kinematic* convention: positive means the wheel rolls the robot
forward. Motor polarity (a motor wired or mounted the other way round) is applied only at the
hardware boundary with ``to_motor`` / ``from_motor``, so topics never carry polarity.
"""
import math
from dataclasses import dataclass, field
from typing import Sequence, Tuple

import numpy as np

WHEEL_NAMES = ('front_left_wheel', 'front_right_wheel', 'rear_left_wheel', 'rear_right_wheel')


@dataclass
class MecanumGeometry:
    """Geometry and limits of the base; defaults describe the paper's 340 x 320 x 230 mm platform."""

    wheel_radius_m: float = 0.04
    """Mecanum wheel radius (80 mm wheels), m."""
    half_wheelbase_m: float = 0.115
    """lx: distance from the robot centre to the front (or rear) axle, m (230 mm wheelbase)."""
    half_track_m: float = 0.135
    """ly: distance from the robot centre to the left (or right) wheel contact line, m (270 mm track)."""
    max_wheel_speed_rad_s: float = 20.0
    """Largest wheel speed commanded, rad/s (0.8 m/s at the rim with r = 0.04 m)."""
    max_wheel_accel_rad_s2: float = 0.0
    """Largest change of wheel speed per second, rad/s^2; 0 disables the acceleration limit."""
    wheel_directions: Tuple[int, int, int, int] = field(default=(1, 1, 1, 1))
    """Motor polarity per wheel (FL, FR, RL, RR): +1 or -1; used only at the motor boundary."""

    @property
    def k(self) -> float:
        """lx + ly, m."""
        return self.half_wheelbase_m + self.half_track_m

    def validate(self) -> 'MecanumGeometry':
        """Raise ValueError naming the first bad field, its value and the accepted range."""
        positive = (('wheel_radius_m', self.wheel_radius_m),
                    ('half_wheelbase_m', self.half_wheelbase_m),
                    ('half_track_m', self.half_track_m),
                    ('max_wheel_speed_rad_s', self.max_wheel_speed_rad_s))
        for name, value in positive:
            if not _is_finite_number(value) or value <= 0.0:
                raise ValueError('%s = %r: must be a finite number > 0' % (name, value))
        if not _is_finite_number(self.max_wheel_accel_rad_s2) or self.max_wheel_accel_rad_s2 < 0.0:
            raise ValueError('max_wheel_accel_rad_s2 = %r: must be a finite number >= 0 '
                             '(0 disables the limit)' % (self.max_wheel_accel_rad_s2,))
        dirs = tuple(self.wheel_directions) if isinstance(
            self.wheel_directions, (list, tuple)) else None
        if dirs is None or len(dirs) != 4 or any(d not in (1, -1) or isinstance(d, bool)
                                                 for d in dirs):
            raise ValueError('wheel_directions = %r: must be a list of four values, each +1 or -1 '
                             '(order FL, FR, RL, RR)' % (self.wheel_directions,))
        self.wheel_directions = tuple(int(d) for d in dirs)
        return self

    @classmethod
    def from_dict(cls, d) -> 'MecanumGeometry':
        """Build from a parameter dict (unknown keys rejected by name) and validate."""
        known = {f for f in cls.__dataclass_fields__}
        unknown = sorted(set(d) - known)
        if unknown:
            raise ValueError('unknown geometry parameter(s) %s; accepted: %s'
                             % (', '.join(unknown), ', '.join(sorted(known))))
        values = {}
        for key, value in d.items():
            if key == 'wheel_directions':
                values[key] = value
            else:
                try:
                    values[key] = float(value)
                except (TypeError, ValueError):
                    raise ValueError('%s = %r: must be a number' % (key, value)) from None
        return cls(**values).validate()


def _is_finite_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def is_finite_twist(vx, vy, wz) -> bool:
    """True when all three components are finite numbers."""
    return all(math.isfinite(v) for v in (vx, vy, wz))


def inverse_kinematics(geometry: MecanumGeometry, vx: float, vy: float, wz: float) -> np.ndarray:
    """Body twist (m/s, m/s, rad/s) -> wheel speeds (FL, FR, RL, RR), rad/s, kinematic convention."""
    k = geometry.k
    r = geometry.wheel_radius_m
    return np.array([vx - vy - k * wz,
                     vx + vy + k * wz,
                     vx + vy - k * wz,
                     vx - vy + k * wz]) / r


def forward_kinematics(geometry: MecanumGeometry, wheel_speeds: Sequence[float]) -> np.ndarray:
    """Wheel speeds (FL, FR, RL, RR), rad/s -> body twist (vx, vy, wz), least-squares inverse of IK."""
    fl, fr, rl, rr = (float(w) for w in wheel_speeds)
    r = geometry.wheel_radius_m
    return np.array([r / 4.0 * (fl + fr + rl + rr),
                     r / 4.0 * (-fl + fr + rl - rr),
                     r / (4.0 * geometry.k) * (-fl + fr - rl + rr)])


def saturate(wheel_speeds: Sequence[float], max_wheel_speed: float) -> Tuple[np.ndarray, float]:
    """Scale all four wheels by one factor so the fastest is at most ``max_wheel_speed``.

    One common factor keeps the ratio between the wheels, hence the direction of the body twist
    (the robot moves slower along the same line/arc instead of veering). Returns the wheel speeds
    and the factor applied (1.0 when no wheel exceeded the limit).
    """
    w = np.asarray(wheel_speeds, dtype=float)
    fastest = float(np.max(np.abs(w))) if w.size else 0.0
    if fastest <= max_wheel_speed:
        return w.copy(), 1.0
    factor = max_wheel_speed / fastest
    return w * factor, factor


def limit_acceleration(previous: Sequence[float], target: Sequence[float],
                       max_accel: float, dt: float) -> Tuple[np.ndarray, bool]:
    """Move from ``previous`` toward ``target`` with no wheel changing faster than ``max_accel``.

    The change of all four wheels is scaled by one factor, so the commanded twist moves along the
    straight line from the old to the new twist. ``max_accel <= 0`` disables the limit. Returns
    the wheel speeds and whether the limit was active.
    """
    prev = np.asarray(previous, dtype=float)
    tgt = np.asarray(target, dtype=float)
    if max_accel <= 0.0 or dt <= 0.0:
        return tgt.copy(), False
    delta = tgt - prev
    largest = float(np.max(np.abs(delta)))
    allowed = max_accel * dt
    if largest <= allowed:
        return tgt.copy(), False
    return prev + delta * (allowed / largest), True


def to_motor(geometry: MecanumGeometry, wheel_speeds: Sequence[float]) -> np.ndarray:
    """Kinematic wheel speeds -> motor speeds (apply per-wheel polarity)."""
    return np.asarray(wheel_speeds, dtype=float) * np.asarray(geometry.wheel_directions, dtype=float)


def from_motor(geometry: MecanumGeometry, motor_values: Sequence[float]) -> np.ndarray:
    """Motor speeds/angles -> kinematic wheel speeds/angles (polarity is its own inverse)."""
    return to_motor(geometry, motor_values)


def integrate_body_twist(x: float, y: float, theta: float, vx: float, vy: float, wz: float,
                         dt: float) -> Tuple[float, float, float]:
    """Exact pose after holding the body twist (vx, vy, wz) for ``dt`` from (x, y, theta).

    The body velocity rotates with the robot, so the path is an arc; integrating
    R(theta + wz t) [vx, vy] in closed form avoids the drift of an Euler step.
    """
    theta1 = theta + wz * dt
    if abs(wz * dt) < 1e-9:
        # Second-order expansion; the closed form divides by wz.
        mid = theta + 0.5 * wz * dt
        c, s = math.cos(mid), math.sin(mid)
        dx = (vx * c - vy * s) * dt
        dy = (vx * s + vy * c) * dt
    else:
        int_cos = (math.sin(theta1) - math.sin(theta)) / wz
        int_sin = (math.cos(theta) - math.cos(theta1)) / wz
        dx = vx * int_cos - vy * int_sin
        dy = vx * int_sin + vy * int_cos
    return x + dx, y + dy, wrap_angle(theta1)


def wrap_angle(a: float) -> float:
    """Wrap to (-pi, pi]."""
    wrapped = math.atan2(math.sin(a), math.cos(a))
    if wrapped <= -math.pi:
        wrapped += 2.0 * math.pi
    return wrapped
