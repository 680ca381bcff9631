"""Heading acquisition: with one hedgehog the heading is only observable from motion, so a robot
whose heading estimate is too uncertain to drive on makes a short, slow, straight move in its body
x direction and lets the estimator see the displacement.

The world direction of that move is unknown (that is the problem being solved), so the safety
check cannot use the barrier along one predicted path. It is heading-independent instead: the move
is allowed only while the whole disc the robot can reach during it (radius = remaining distance)
stays clear of every obstacle's safety circle over the move's duration (moving obstacles predicted
at constant velocity) and inside the arena shrunk by the robot radius. Each control step re-checks
with the remaining distance, so an obstacle that comes closer ends the move and the robot holds
with the barrier active.
"""
from dataclasses import dataclass

import numpy as np

IDLE, MOVING, WAITING = 'idle', 'moving', 'waiting'


@dataclass
class AcquisitionSettings:
    """speed_m_s: forward speed of the move [m/s]; distance_m: length of one move [m];
    margin_m: extra clearance beyond the safety circles and the arena [m]; wait_s: pause after a
    move for the estimator to take it in [s]; attempts: moves tried before giving up and holding
    ('no heading after N acquisition moves')."""
    speed_m_s: float = 0.1
    distance_m: float = 0.4
    margin_m: float = 0.05
    wait_s: float = 1.0
    attempts: int = 2


def disc_is_clear(position, reach_m, duration_s, obstacles, robot_radius_m, d_safe_m, arena,
                  margin_m, steps=10):
    """True when every point within ``reach_m`` of ``position`` stays outside every obstacle's
    safety circle (robot radius + obstacle radius + d_safe + margin) for the next ``duration_s``
    and inside ``arena`` (x_min, x_max, y_min, y_max: the robot-centre bounds, already net of
    the robot's radius) shrunk by the margin.

    ``obstacles``: objects with x, y, vx, vy, radius [m, m/s], as mecanum_nav.obstacles."""
    x, y = float(position[0]), float(position[1])
    edge = reach_m + margin_m
    if (x - edge < arena[0] or x + edge > arena[1] or y - edge < arena[2]
            or y + edge > arena[3]):
        return False
    times = np.linspace(0.0, max(duration_s, 0.0), steps + 1)
    for ob in obstacles:
        ox = ob.x + times * ob.vx
        oy = ob.y + times * ob.vy
        need = reach_m + robot_radius_m + ob.radius + d_safe_m + margin_m
        if np.any(np.hypot(ox - x, oy - y) < need):
            return False
    return True


class HeadingAcquisition:
    """The move's state: start it with begin(), then command() each control step.

    command() returns (v_long, v_lat, omega) for the move, or None when the move does not (or no
    longer) run; ``reason`` then says why (for the status text)."""

    def __init__(self, settings=None):
        self.settings = settings or AcquisitionSettings()
        self.state = IDLE
        self.start_xy = None
        self.waiting_since = None
        self.attempts = 0
        self.reason = ''

    def reset(self):
        """Forget past attempts (the heading became certain)."""
        self.state = IDLE
        self.start_xy = None
        self.waiting_since = None
        self.attempts = 0
        self.reason = ''

    def command(self, now_s, position, obstacles, robot_radius_m, d_safe_m, arena):
        """The move's input at time ``now_s`` [s] from the robot's ``position`` (x, y) [m]."""
        s = self.settings
        if self.state == WAITING:
            if now_s - self.waiting_since < s.wait_s:
                return None
            self.state = IDLE
        if self.state == IDLE:
            if self.attempts >= s.attempts:
                self.reason = 'no heading after %d acquisition moves' % self.attempts
                return None
            self.state, self.start_xy = MOVING, np.array(position[:2], dtype=float)
            self.attempts += 1
        driven = float(np.hypot(*(np.asarray(position[:2], dtype=float) - self.start_xy)))
        remaining = s.distance_m - driven
        if remaining <= 1e-3:   # within a millimetre: done (no creeping for float dust)
            self.state, self.waiting_since = WAITING, now_s
            self.reason = 'acquisition move %d done, waiting for the estimate' % self.attempts
            return None
        if not disc_is_clear(position, remaining, remaining / s.speed_m_s, obstacles,
                             robot_radius_m, d_safe_m, arena, s.margin_m):
            self.state, self.waiting_since = WAITING, now_s
            if driven < 0.01:
                self.attempts -= 1   # it never started: not an attempt
            self.reason = 'no room for a heading-acquisition move'
            return None
        self.reason = 'heading acquisition move %d (%.2f m to go)' % (self.attempts, remaining)
        return (s.speed_m_s, 0.0, 0.0)


__all__ = ['AcquisitionSettings', 'HeadingAcquisition', 'disc_is_clear']
