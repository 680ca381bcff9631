"""Heading from motion for a single hedgehog: compare the fixes' path with dead-reckoned odometry.

The body twist is integrated into a dead-reckoned frame ("dr"); each fix is stored both as its map
point and as the hedgehog point in the dr frame (dr pose plus the mounting offset). Over a short
window the two point sets differ by a rigid motion, whose rotation ``delta`` is the heading offset
between the frames: ``theta_map(t) = theta_dr(t) + delta``. The EKF alone cannot recover from a
heading that is wrong by more than about 90 degrees (it linearises around the wrong direction and
then gates the fixes out), so :class:`~marvelmind_bridge.estimation.ingest.HedgeIngest` resets the heading to
this estimate when they disagree strongly.

The chord between the medoids of the earliest and of the latest few fixes in the window is used
(a single outlier cannot move a medoid), and it must be long enough and about as long in both
frames (which rejects windows spoiled by outliers or a kidnap).
"""
import bisect
import math
from collections import deque
from dataclasses import dataclass
from typing import Deque, Optional, Sequence, Tuple


@dataclass
class MotionHeadingSettings:
    window_s: float = 4.0          # fixes older than this are forgotten
    min_distance_m: float = 0.3    # chord needed for an estimate (noise 2 cm -> ~0.07 rad)
    points_per_end: int = 3        # fixes averaged at each end of the chord
    length_tolerance_m: float = 0.1
    length_tolerance_ratio: float = 0.2
    max_odometry_age_s: float = 0.5   # a fix counts only when a twist this recent confirms motion

    def validate(self) -> None:
        for name in ('window_s', 'min_distance_m', 'length_tolerance_m', 'length_tolerance_ratio',
                     'max_odometry_age_s'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError('%s must be a finite number > 0, got %r' % (name, value))
        if int(self.points_per_end) < 1:
            raise ValueError('points_per_end must be >= 1, got %r' % self.points_per_end)


class MotionHeading:
    def __init__(self, settings: MotionHeadingSettings = MotionHeadingSettings()):
        settings.validate()
        self.settings = settings
        self._pose = None                 # (t, x, y, theta, v_long, v_lat, omega) dead reckoning
        self._history: Deque[Tuple[float, float, float, float]] = deque()
        self._fixes: Deque[Tuple[float, float, float, float, float]] = deque()

    def add_twist(self, t: float, v_long: float, v_lat: float, omega: float) -> None:
        if self._pose is None:
            self._pose = (t, 0.0, 0.0, 0.0, v_long, v_lat, omega)
        else:
            if t < self._pose[0]:
                return            # out of order: dead reckoning only moves forward
            x, y, th = self._pose_at(t)
            self._pose = (t, x, y, th, v_long, v_lat, omega)
        self._history.append(self._pose[:4])
        while self._history and self._history[0][0] < t - self.settings.window_s - 1.0:
            self._history.popleft()

    def _pose_at(self, t: float) -> Tuple[float, float, float]:
        """Dead-reckoned pose at t (midpoint integration from the last twist)."""
        t0, x, y, th, vl, vt, w = self._pose
        dt = t - t0
        mid = th + 0.5 * w * dt
        c, s = math.cos(mid), math.sin(mid)
        return x + dt * (c * vl - s * vt), y + dt * (s * vl + c * vt), th + w * dt

    def dr_heading_at(self, t: float) -> Optional[float]:
        if self._pose is None:
            return None
        if t >= self._pose[0]:
            return self._pose_at(t)[2]
        keys = [h[0] for h in self._history]
        i = bisect.bisect_right(keys, t)
        return self._history[max(i - 1, 0)][3] if self._history else None

    def _dr_pose_before(self, t: float) -> Optional[Tuple[float, float, float]]:
        if self._pose is None:
            return None
        if t >= self._pose[0]:
            return self._pose_at(t)
        keys = [h[0] for h in self._history]
        i = bisect.bisect_right(keys, t)
        if i == 0:
            return None
        return self._history[i - 1][1:]

    def add_fix(self, t: float, hx: float, hy: float, offset: Sequence[float]) -> None:
        """Stores a fix, unless no odometry twist within ``max_odometry_age_s`` confirms the
        dead-reckoned pose at its time (then its displacement would not be the wheels')."""
        if self._pose is None or abs(t - self._pose[0]) > self.settings.max_odometry_age_s \
                and t > self._pose[0]:
            return
        pose = self._dr_pose_before(t)
        if pose is None:
            return
        x, y, th = pose
        c, s = math.cos(th), math.sin(th)
        self._fixes.append((t, hx, hy, x + c * offset[0] - s * offset[1],
                            y + s * offset[0] + c * offset[1]))
        while self._fixes and self._fixes[0][0] < t - self.settings.window_s:
            self._fixes.popleft()

    def clear(self) -> None:
        self._fixes.clear()

    def delta(self) -> Optional[float]:
        """Rotation from the dr frame to the map frame, or None without a usable window."""
        k = int(self.settings.points_per_end)
        if len(self._fixes) < 2 * k:
            return None
        a = self._medoid(list(self._fixes)[:k])
        b = self._medoid(list(self._fixes)[-k:])
        d_map = (b[1] - a[1], b[2] - a[2])
        d_dr = (b[3] - a[3], b[4] - a[4])
        length_map, length_dr = math.hypot(*d_map), math.hypot(*d_dr)
        if length_dr < self.settings.min_distance_m:
            return None
        if abs(length_map - length_dr) > (self.settings.length_tolerance_m
                                          + self.settings.length_tolerance_ratio * length_dr):
            return None
        return math.atan2(d_map[1], d_map[0]) - math.atan2(d_dr[1], d_dr[0])

    @staticmethod
    def _medoid(rows):
        """The fix closest to the others in the map frame: one outlier cannot move it."""
        return min(rows, key=lambda r: sum(math.hypot(r[1] - o[1], r[2] - o[2]) for o in rows))

    def heading_at(self, t: float) -> Optional[float]:
        """Map-frame heading at t from motion, or None."""
        delta = self.delta()
        theta_dr = self.dr_heading_at(t)
        if delta is None or theta_dr is None:
            return None
        return theta_dr + delta
