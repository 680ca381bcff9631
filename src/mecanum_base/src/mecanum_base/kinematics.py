"""Four-Mecanum-wheel kinematics (ROS-free): body twist <-> wheel speeds, saturation, rate limits.

Wheel order is always FL, FR, RL, RR. Rollers form an X seen from above (the usual layout), so
with r the wheel radius, lx the half wheelbase, ly the half track and k = lx + ly:

    w_FL = (vx - vy - k w) / r        w_FR = (vx + vy + k w) / r
    w_RL = (vx + vy - k w) / r        w_RR = (vx - vy + k w) / r

Wheel speeds here are in the *kinematic* convention: positive means the wheel rolls the robot
forward. Motor polarity (a motor wired or mounted the other way round) is applied only at the
hardware boundary with ``to_motor`` / ``from_motor``, so topics never carry polarity.

``wheel_speed_limits_rows`` states the same limits as half-spaces of the body twist, for a
controller that must only ask for what the wheels can do. Angles and the exact integration of a
body twist live in ``mecanum_common.conversions``.
"""
import math
from dataclasses import dataclass, field
from typing import Sequence, Tuple

import numpy as np

WHEEL_NAMES = ('front_left_wheel', 'front_right_wheel', 'rear_left_wheel', 'rear_right_wheel')
WHEEL_SIGNS = ((1.0, -1.0, -1.0), (1.0, 1.0, 1.0), (1.0, 1.0, -1.0), (1.0, -1.0, 1.0))
"""Signs of (vx, vy, k wz) in r w_i per wheel FL, FR, RL, RR (the formulas above): the rows of
``wheel_speed_matrix`` and of the controller's wheel polytope and wheel-speed rate rows."""
IDENTITY_POLARITY = (1, 1, 1, 1)


@dataclass
class MecanumGeometry:
    """Geometry and limits of the base. No defaults here: the nodes build it from their settings
    (``mecanum_base.settings``, values from config/base.yaml), tests from hand-picked numbers."""

    wheel_radius_m: float
    """Mecanum wheel radius, m."""
    half_wheelbase_m: float
    """lx: distance from the robot centre to the front (or rear) axle, m."""
    half_track_m: float
    """ly: distance from the robot centre to the left (or right) wheel contact line, m."""
    max_wheel_speed_rad_s: float
    """Largest wheel speed commanded, rad/s."""
    max_wheel_accel_rad_s2: float
    """Largest change of wheel speed per second, rad/s^2; 0 disables the acceleration limit."""
    wheel_directions: Tuple[int, int, int, int] = field(default=IDENTITY_POLARITY)
    """Motor polarity per wheel (FL, FR, RL, RR): +1 or -1; used only at the motor boundary.
    The identity is the kinematic convention itself, not a tunable: only motor_driver sets it."""

    @property
    def k(self) -> float:
        """lx + ly, m."""
        return self.half_wheelbase_m + self.half_track_m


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


def wheel_speed_matrix(geometry: MecanumGeometry) -> np.ndarray:
    """J (4, 3) with ``J @ [v_long, v_lat, omega] = inverse_kinematics(...)``, rows FL, FR, RL, RR."""
    return np.array(WHEEL_SIGNS) * np.array([1.0, 1.0, geometry.k]) / geometry.wheel_radius_m


def wheel_speed_limits_rows(geometry: MecanumGeometry) -> Tuple[np.ndarray, np.ndarray]:
    """The body twists the base executes unsaturated: the wheel-speed polytope as half-spaces.

    Returns (A, b), A of shape (8, 3) and b of shape (8,), such that
    ``A @ [v_long, v_lat, omega] <= b`` holds exactly when every wheel speed satisfies
    ``|w_i| <= max_wheel_speed_rad_s``, i.e. when :func:`saturate` leaves the command unchanged.
    Rows 0-3 are ``+w_FL, +w_FR, +w_RL, +w_RR <= max``, rows 4-7 the same wheels with ``-w <= max``;
    every entry of b is ``max_wheel_speed_rad_s``. An MPC whose input set is this polytope never
    has its command changed by the base's saturation (ARCHITECTURE.md, safety layers).
    """
    jacobian = wheel_speed_matrix(geometry)
    rows = np.vstack([jacobian, -jacobian])
    return rows, np.full(8, float(geometry.max_wheel_speed_rad_s))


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
