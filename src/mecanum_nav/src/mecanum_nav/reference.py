"""Time-parameterised references for the MPC: a fixed goal pose (set-point) or a piecewise-linear
path driven at constant speed (the paper's square, straight lines, circles, any waypoint list),
or a planned path of the path layer advanced by the robot's progress (``ProgressPathReference``).

Every sample is a pose (x [m], y [m], theta [rad]) with theta wrapped into (-pi, pi]; the
controller unwraps it relative to the robot's heading before it enters the cost.
"""
import math

import numpy as np

from mecanum_nav.model import angle_difference, wrap_angle


class Reference(object):
    """Base class: poses as a function of time t [s]."""

    def pose_at(self, t):
        """Reference pose (3,) at time t [s]."""
        raise NotImplementedError

    def sample(self, t0, Ts, n):
        """Poses (n, 3) at t0, t0 + Ts, ..., t0 + (n-1) Ts [s]."""
        return np.array([self.pose_at(t0 + i * Ts) for i in range(int(n))]).reshape(int(n), 3)

    def final_pose(self):
        """The pose the reference ends at (3,)."""
        raise NotImplementedError

    def duration(self):
        """Time [s] at which the reference reaches its final pose; inf for a set-point."""
        raise NotImplementedError

    def is_finished(self, t):
        """True once the reference has reached its final pose (never for a set-point)."""
        return t >= self.duration()


class SetpointReference(Reference):
    """A constant goal pose (x, y, theta)."""

    def __init__(self, goal_pose):
        goal = np.asarray(goal_pose, dtype=float).reshape(-1)
        if goal.shape != (3,) or not np.all(np.isfinite(goal)):
            raise ValueError('goal_pose must be 3 finite numbers (x, y, theta), got %r' % (goal_pose,))
        self.goal = np.array([goal[0], goal[1], wrap_angle(goal[2])])

    def pose_at(self, t):
        return self.goal.copy()

    def sample(self, t0, Ts, n):
        return np.tile(self.goal, (int(n), 1))

    def final_pose(self):
        return self.goal.copy()

    def duration(self):
        return math.inf

    def is_finished(self, t):
        return False


class PathReference(Reference):
    """Piecewise-linear path through waypoints, travelled at constant speed [m/s] from t_start [s].

    heading: 'tangent' (face along the segment being travelled), 'fixed' (keep 0 rad, the map x
    axis: a holonomic base need not turn), or a number [rad] to hold. Before t_start the reference
    stays at the first waypoint, after the end at the last one.
    """

    def __init__(self, points, speed, heading='tangent', t_start=0.0, closed=False):
        pts = np.asarray(points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2 or pts.shape[0] < 2:
            raise ValueError('points must have shape (K, 2) with K >= 2, got %s' % (pts.shape,))
        if not np.all(np.isfinite(pts)):
            raise ValueError('points must be finite')
        if not (np.isfinite(speed) and speed > 0):
            raise ValueError('speed must be a finite number > 0 m/s, got %r' % (speed,))
        if not np.isfinite(t_start):
            raise ValueError('t_start must be finite, got %r' % (t_start,))
        if closed and np.linalg.norm(pts[0] - pts[-1]) > 1e-12:
            pts = np.vstack([pts, pts[:1]])
        seg = np.diff(pts, axis=0)
        lengths = np.linalg.norm(seg, axis=1)
        keep = lengths > 1e-12
        if not np.any(keep):
            raise ValueError('points must not all coincide')
        # Repeated waypoints would give zero-length segments with undefined tangents.
        pts = np.vstack([pts[:1], pts[1:][keep]])
        seg, lengths = seg[keep], lengths[keep]
        if isinstance(heading, str):
            if heading not in ('tangent', 'fixed'):
                raise ValueError("heading must be 'tangent', 'fixed' or a number [rad], got %r" % heading)
            self.heading_mode = heading
            self.fixed_heading = 0.0
        else:
            if not np.isfinite(heading):
                raise ValueError('heading must be finite, got %r' % (heading,))
            self.heading_mode = 'fixed'
            self.fixed_heading = wrap_angle(float(heading))
        self.points = pts
        self.speed = float(speed)
        self.t_start = float(t_start)
        self.closed = bool(closed)
        self.segment_lengths = lengths
        self.segment_headings = np.arctan2(seg[:, 1], seg[:, 0])
        self.cumulative = np.concatenate(([0.0], np.cumsum(lengths)))
        self.length = float(self.cumulative[-1])

    @classmethod
    def waypoints(cls, points, speed, heading='tangent', t_start=0.0, closed=False):
        return cls(points, speed, heading=heading, t_start=t_start, closed=closed)

    @classmethod
    def line(cls, p0, p1, speed, heading='tangent', t_start=0.0):
        return cls([p0, p1], speed, heading=heading, t_start=t_start)

    @classmethod
    def square(cls, origin, side, speed, heading='tangent', start_corner=0, ccw=True, t_start=0.0):
        """Closed square with lower-left corner origin and side [m], starting at corner
        start_corner (0 = origin, then counter-clockwise 1, 2, 3), travelled ccw or cw."""
        if not (np.isfinite(side) and side > 0):
            raise ValueError('side must be a finite number > 0 m, got %r' % (side,))
        if int(start_corner) not in (0, 1, 2, 3):
            raise ValueError('start_corner must be 0, 1, 2 or 3, got %r' % (start_corner,))
        o = np.asarray(origin, dtype=float).reshape(2)
        corners = o + side * np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
        order = [(int(start_corner) + i) % 4 for i in range(4)]
        if not ccw:
            order = [(int(start_corner) - i) % 4 for i in range(4)]
        return cls(corners[order], speed, heading=heading, t_start=t_start, closed=True)

    @classmethod
    def circle(cls, center, radius, speed, heading='tangent', n_points=72, t_start=0.0, ccw=True):
        """Closed circle (a polygon of n_points corners) starting at center + (radius, 0)."""
        if not (np.isfinite(radius) and radius > 0):
            raise ValueError('radius must be a finite number > 0 m, got %r' % (radius,))
        if int(n_points) < 3:
            raise ValueError('n_points must be >= 3, got %r' % (n_points,))
        c = np.asarray(center, dtype=float).reshape(2)
        sign = 1.0 if ccw else -1.0
        phi = sign * 2.0 * math.pi * np.arange(int(n_points)) / int(n_points)
        pts = c + radius * np.column_stack([np.cos(phi), np.sin(phi)])
        return cls(pts, speed, heading=heading, t_start=t_start, closed=True)

    def _heading(self, segment):
        if self.heading_mode == 'tangent':
            return float(self.segment_headings[segment])
        return self.fixed_heading

    def pose_at(self, t):
        s = (float(t) - self.t_start) * self.speed
        if s <= 0.0:
            p, seg = self.points[0], 0
        elif s >= self.length:
            p, seg = self.points[-1], len(self.segment_lengths) - 1
        else:
            seg = int(np.searchsorted(self.cumulative, s, side='right') - 1)
            seg = min(max(seg, 0), len(self.segment_lengths) - 1)
            frac = (s - self.cumulative[seg]) / self.segment_lengths[seg]
            p = self.points[seg] + frac * (self.points[seg + 1] - self.points[seg])
        return np.array([p[0], p[1], wrap_angle(self._heading(seg))])

    def final_pose(self):
        p = self.points[-1]
        return np.array([p[0], p[1], wrap_angle(self._heading(len(self.segment_lengths) - 1))])

    def duration(self):
        return self.t_start + self.length / self.speed


class ProgressPathReference(Reference):
    """Reference along a planned path (``mecanum_nav.planning.geometry.PlannedPath`` or anything
    with ``length``, ``point_at(s)``, ``heading_at(s)`` and ``project(point, s_min, s_max)``),
    advanced by the robot's own progress and ending at the goal pose as a set-point.

    The reference runs at ``speed`` [m/s] from an anchor (t_anchor, s_anchor): the pose at time t
    is the path point at s = s_anchor + speed (t - t_anchor), clamped to [s_anchor, length]; past
    the end it is the goal pose. Without ``advance`` calls the anchor stays (t_start, 0), a plain
    time-parameterised reference. ``advance(t, pose)`` moves the anchor to (t, the robot's
    projection onto the path), searched only within ``window_back_m`` behind and
    ``window_ahead_m`` (+ the distance the reference ran since the last call) ahead of the last
    anchor, so the projection never jumps to a far part of the path that passes close by. A robot
    that had to yield therefore finds its reference waiting where it is, not seconds ahead (a
    wall-clock reference would pull it across the corner it is waiting at, and then rush).

    heading: 'goal' holds the goal heading all the way (a holonomic base need not turn, and a
    constant heading keeps the MPC's rotation linearisation exact), 'tangent' faces along the
    path and turns to the goal heading over the last ``tangent_blend_m`` of it.
    """

    HEADINGS = ('goal', 'tangent')

    def __init__(self, path, speed, goal_heading, heading='goal', t_start=0.0, window_back_m=0.3,
                 window_ahead_m=0.5, tangent_blend_m=0.3):
        if not (np.isfinite(speed) and speed > 0):
            raise ValueError('speed must be a finite number > 0 m/s, got %r' % (speed,))
        if heading not in self.HEADINGS:
            raise ValueError("heading must be 'goal' or 'tangent', got %r" % (heading,))
        for name, value in (('goal_heading', goal_heading), ('t_start', t_start)):
            if not np.isfinite(value):
                raise ValueError('%s must be finite, got %r' % (name, value))
        for name, value in (('window_back_m', window_back_m), ('window_ahead_m', window_ahead_m),
                            ('tangent_blend_m', tangent_blend_m)):
            if not (np.isfinite(value) and value >= 0):
                raise ValueError('%s must be a finite number >= 0 m, got %r' % (name, value))
        if not (np.isfinite(path.length) and path.length > 0):
            raise ValueError('path must have a finite length > 0 m, got %r' % (path.length,))
        self.path = path
        self.speed = float(speed)
        self.heading_mode = heading
        self.goal_heading = wrap_angle(float(goal_heading))
        self.window_back_m = float(window_back_m)
        self.window_ahead_m = float(window_ahead_m)
        self.tangent_blend_m = float(tangent_blend_m)
        self.t_anchor = float(t_start)
        self.s_anchor = 0.0
        end = np.asarray(path.point_at(path.length), dtype=float)
        self.goal = np.array([end[0], end[1], self.goal_heading])
        self._offsets = None   # ((Ts, n), Ts * arange(n)) of the last sample()

    @property
    def length(self):
        return float(self.path.length)

    def advance(self, t, robot_pose):
        """Move the anchor to (t, the robot's projection onto the path); returns (s [m], distance
        of the robot from the path [m])."""
        t = float(t)
        ran = self.speed * max(t - self.t_anchor, 0.0)
        s, distance = self.path.project(np.asarray(robot_pose, dtype=float)[:2],
                                        self.s_anchor - self.window_back_m,
                                        self.s_anchor + ran + self.window_ahead_m)
        self.t_anchor, self.s_anchor = t, float(s)
        return self.s_anchor, float(distance)

    def arc_length_at(self, t):
        """Arc length [m] the reference is at, at time t [s]."""
        return min(self.s_anchor + self.speed * max(float(t) - self.t_anchor, 0.0), self.length)

    def _heading(self, s):
        if self.heading_mode == 'goal':
            return self.goal_heading
        tangent = float(self.path.heading_at(s))
        to_go = self.length - s
        if self.tangent_blend_m <= 0.0 or to_go >= self.tangent_blend_m:
            return tangent
        weight = 1.0 - to_go / self.tangent_blend_m
        return tangent + weight * angle_difference(self.goal_heading, tangent)

    def pose_at(self, t):
        s = self.arc_length_at(t)
        if s >= self.length:
            return self.goal.copy()
        p = self.path.point_at(s)
        heading = self.goal_heading if self.heading_mode == 'goal' else wrap_angle(self._heading(s))
        return np.array([p[0], p[1], heading])

    def sample(self, t0, Ts, n):
        """Poses (n, 3) at t0, t0 + Ts, ... (the MPC's reference every step): the same poses as
        ``pose_at`` one by one, with the path points in one pass when the path can
        (``points_at``)."""
        n = int(n)
        if self.heading_mode != 'goal' or not hasattr(self.path, 'points_at'):
            return super().sample(t0, Ts, n)
        if self._offsets is None or self._offsets[0] != (Ts, n):
            self._offsets = ((Ts, n), Ts * np.arange(n))
        s = self.s_anchor + self.speed * np.maximum(
            self._offsets[1] + (float(t0) - self.t_anchor), 0.0)
        out = np.empty((n, 3))
        out[:, 2] = self.goal_heading
        on_path = int(np.searchsorted(s, self.length, side='left'))   # s ascends with t
        out[on_path:, :2] = self.goal[:2]
        if on_path:
            out[:on_path, :2] = self.path.points_at(s[:on_path])
        return out

    def final_pose(self):
        return self.goal.copy()

    def duration(self):
        """When the reference reaches the goal if the robot keeps up from the anchor on [s]."""
        return self.t_anchor + (self.length - self.s_anchor) / self.speed


SIGHT_SPACING_M = 0.05
"""Arc-length spacing [m] of the path points tried as the line-of-sight target."""


def free_sight(origin, points, centers, radii):
    """Per point of ``points`` (S, 2): is the straight segment origin -> point clear of every disc
    (centres (M, 2), radii (M,))? A disc the origin already lies in blocks only a segment that
    goes deeper into it (the robot may leave the margin it stands in, never enter further)."""
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    centers = np.asarray(centers, dtype=float).reshape(-1, 2)
    if centers.shape[0] == 0:
        return np.ones(points.shape[0], dtype=bool)
    a = np.asarray(origin, dtype=float).reshape(2)
    ab = points - a                                   # (S, 2)
    ac = centers - a                                  # (M, 2)
    length2 = np.einsum('ij,ij->i', ab, ab)[:, None]  # (S, 1)
    t = np.clip((ab @ ac.T) / np.where(length2 > 0.0, length2, 1.0), 0.0, 1.0)   # (S, M)
    dx = a[0] + t * ab[:, 0:1] - centers[:, 0]
    dy = a[1] + t * ab[:, 1:2] - centers[:, 1]
    nearest = np.hypot(dx, dy)
    limit = np.minimum(np.asarray(radii, dtype=float).reshape(-1), np.hypot(ac[:, 0], ac[:, 1]))
    return np.all(nearest >= limit - 1e-9, axis=1)


class SightReference(Reference):
    """A planned path as a pursuit target: the MPC tracks the farthest point of the path in free
    line of sight from the robot (the sight target), and, for the prediction steps the robot
    could reach it by at ``speed`` [m/s], the path beyond it.

    ``base`` is the path layer's ``ProgressPathReference`` (its anchor: the robot's projection on
    the path); ``discs`` the static obstacles as (centres (M, 2), radii (M,)) already inflated by
    the robot radius, d_safe and the sight margin. The target is searched from the anchor
    forward every ``SIGHT_SPACING_M`` along the path, up to the first point hidden behind a disc.
    When the goal itself is in sight this is the bare goal (what the paper's controller gets),
    so a slow mover on the way is passed by the candidates, not trailed at the path speed.
    ``target_s`` is None (and ``sample`` the base reference's) when not even the anchor is in
    sight: the robot has been pushed behind an obstacle, and the progress reference leads it back.
    """

    def __init__(self, base, robot_xy, discs, speed):
        if not (np.isfinite(speed) and speed > 0):
            raise ValueError('speed must be a finite number > 0 m/s, got %r' % (speed,))
        self.base = base
        self.speed = float(speed)
        self.origin = np.asarray(robot_xy, dtype=float).reshape(2)
        path, length = base.path, base.length
        start = min(max(base.s_anchor, 0.0), length)
        count = max(int(math.ceil((length - start) / SIGHT_SPACING_M)), 0) + 1
        s = np.minimum(start + SIGHT_SPACING_M * np.arange(count), length)
        s[-1] = length
        points = path.points_at(s)
        visible = free_sight(self.origin, points, discs[0], discs[1])
        hidden = np.flatnonzero(~visible)
        last = (count - 1) if hidden.size == 0 else int(hidden[0]) - 1
        if last < 0:
            self.target_s, self.target = None, None
        else:
            self.target_s = float(s[last])
            self.target = points[last]

    @property
    def goal_in_sight(self):
        return self.target_s is not None and self.target_s >= self.base.length - 1e-9

    def sample(self, t0, Ts, n):
        base = self.base
        if self.target_s is None:
            return base.sample(t0, Ts, n)
        n = int(n)
        if self.goal_in_sight:
            return np.tile(base.goal, (n, 1))
        reach = float(np.hypot(*(self.target - self.origin)))
        s = self.target_s + np.maximum(self.speed * Ts * np.arange(n) - reach, 0.0)
        out = np.empty((n, 3))
        on_path = int(np.searchsorted(s, base.length, side='left'))
        out[on_path:] = base.goal
        if on_path:
            out[:on_path, :2] = base.path.points_at(s[:on_path])
            out[:on_path, 2] = base.goal_heading if base.heading_mode == 'goal' else \
                [wrap_angle(base._heading(v)) for v in s[:on_path]]
        return out

    def pose_at(self, t):
        return self.sample(t, 1.0, 1)[0]

    def final_pose(self):
        return self.base.final_pose()

    def duration(self):
        return self.base.duration()
