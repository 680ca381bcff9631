"""Plane geometry of planned paths: inflated circles, straight and circular-arc pieces and the
``PlannedPath`` made of them (arc-length parameterisation, projection of a point, clearance).

Arcs are kept exact (centre, radius, start angle, signed sweep) instead of being sampled into
chords, so a path that wraps around an inflated circle never cuts into it. numpy only.
"""
import bisect
import math
from dataclasses import dataclass
from typing import List, Sequence

import numpy as np

TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class Circle:
    """A disc the robot centre must stay out of: centre (x, y) [m], radius [m]."""
    x: float
    y: float
    radius: float

    @property
    def center(self):
        return np.array([self.x, self.y])


def point_segment_distance(point, a, b):
    """Distance [m] from point (2,) to the segment a-b."""
    p, a, b = (np.asarray(v, dtype=float) for v in (point, a, b))
    ab = b - a
    denominator = float(ab @ ab)
    t = 0.0 if denominator == 0.0 else min(max(float((p - a) @ ab) / denominator, 0.0), 1.0)
    return float(np.linalg.norm(p - (a + t * ab)))


def segment_distances(centers, a, b):
    """Distances [m] from each of centers (M, 2) to the segment a-b (vectorised)."""
    centers = np.asarray(centers, dtype=float).reshape(-1, 2)
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    ab = b - a
    denominator = float(ab @ ab)
    if denominator == 0.0:
        return np.linalg.norm(centers - a, axis=1)
    t = np.clip((centers - a) @ ab / denominator, 0.0, 1.0)
    return np.linalg.norm(centers - (a + t[:, None] * ab), axis=1)


class LinePiece:
    """Straight piece from start (2,) to end (2,)."""

    def __init__(self, start, end):
        self.start = np.asarray(start, dtype=float).reshape(2).copy()
        self.end = np.asarray(end, dtype=float).reshape(2).copy()
        delta = self.end - self.start
        self.length = float(np.linalg.norm(delta))
        self.direction = delta / self.length if self.length > 0.0 else np.array([1.0, 0.0])
        # plain floats for the per-step projection (numpy's per-call cost dominates there)
        self._sx, self._sy = float(self.start[0]), float(self.start[1])
        self._dx, self._dy = float(self.direction[0]), float(self.direction[1])

    def xy_at(self, s):
        """(x, y) at arc length s [m] (clamped), as floats."""
        s = min(max(s, 0.0), self.length)
        return self._sx + s * self._dx, self._sy + s * self._dy

    def point_at(self, s):
        return self.start + min(max(s, 0.0), self.length) * self.direction

    def points_at(self, s):
        """Points (k, 2) at the arc lengths s (k,) [m] (each clamped to the piece)."""
        return self.start + np.minimum(np.maximum(s, 0.0), self.length)[:, None] * self.direction

    def heading_at(self, s):
        return math.atan2(self.direction[1], self.direction[0])

    def project(self, point):
        """Arc length along the piece of the point nearest to ``point``."""
        along = (float(point[0]) - self._sx) * self._dx + (float(point[1]) - self._sy) * self._dy
        return min(max(along, 0.0), self.length)

    def distance_to(self, point):
        return point_segment_distance(point, self.start, self.end)

    def reversed(self):
        return LinePiece(self.end, self.start)

    def __repr__(self):
        return 'LinePiece(%s -> %s)' % (self.start.round(4).tolist(), self.end.round(4).tolist())


class ArcPiece:
    """Arc of the circle (center, radius) from angle start_angle [rad] sweeping ``sweep`` [rad]
    (positive: counter-clockwise)."""

    def __init__(self, center, radius, start_angle, sweep):
        self.center = np.asarray(center, dtype=float).reshape(2).copy()
        self.radius = float(radius)
        self.start_angle = float(start_angle)
        self.sweep = float(sweep)
        self.length = abs(self.sweep) * self.radius

    def _angle(self, s):
        fraction = 0.0 if self.length == 0.0 else min(max(s, 0.0), self.length) / self.length
        return self.start_angle + fraction * self.sweep

    def point_at(self, s):
        angle = self._angle(s)
        return self.center + self.radius * np.array([math.cos(angle), math.sin(angle)])

    def xy_at(self, s):
        """(x, y) at arc length s [m] (clamped), as floats."""
        angle = self._angle(s)
        return (float(self.center[0]) + self.radius * math.cos(angle),
                float(self.center[1]) + self.radius * math.sin(angle))

    def points_at(self, s):
        """Points (k, 2) at the arc lengths s (k,) [m] (each clamped to the piece)."""
        fraction = np.zeros(len(s)) if self.length == 0.0 else \
            np.minimum(np.maximum(s, 0.0), self.length) / self.length
        angle = self.start_angle + fraction * self.sweep
        return self.center + self.radius * np.column_stack((np.cos(angle), np.sin(angle)))

    def heading_at(self, s):
        return self._angle(s) + math.copysign(0.5 * math.pi, self.sweep)

    @property
    def start(self):
        return self.point_at(0.0)

    @property
    def end(self):
        return self.point_at(self.length)

    def _offset_in_sweep(self, point):
        """Angle [rad] from the arc's start to ``point``'s polar angle, in the sweep's direction,
        in [0, 2 pi)."""
        delta = np.asarray(point, dtype=float) - self.center
        angle = math.atan2(delta[1], delta[0])
        offset = (angle - self.start_angle) if self.sweep >= 0.0 else (self.start_angle - angle)
        return offset % TWO_PI

    def project(self, point):
        offset = self._offset_in_sweep(point)
        span = abs(self.sweep)
        if offset <= span:
            return offset * self.radius
        # Outside the sweep: the nearer end (beyond the end, or before the start).
        return self.length if offset - span < TWO_PI - offset else 0.0

    def distance_to(self, point):
        point = np.asarray(point, dtype=float)
        if self._offset_in_sweep(point) <= abs(self.sweep):
            return abs(float(np.linalg.norm(point - self.center)) - self.radius)
        return min(float(np.linalg.norm(point - self.start)), float(np.linalg.norm(point - self.end)))

    def reversed(self):
        return ArcPiece(self.center, self.radius, self.start_angle + self.sweep, -self.sweep)

    def __repr__(self):
        return 'ArcPiece(c=%s, r=%.4f, from %.4f sweep %.4f)' % (
            self.center.round(4).tolist(), self.radius, self.start_angle, self.sweep)


class PlannedPath:
    """A continuous path of line and arc pieces, parameterised by arc length s in [0, length]."""

    def __init__(self, pieces: Sequence):
        kept = [piece for piece in pieces if piece.length > 1e-12]
        if not kept:
            raise ValueError('a path needs at least one piece longer than 1e-12 m')
        self.pieces: List = kept
        self.cumulative = np.concatenate(([0.0], np.cumsum([p.length for p in kept])))
        self._bounds = [float(v) for v in self.cumulative]   # for bisect
        self.length = float(self.cumulative[-1])

    @property
    def start(self):
        return self.pieces[0].start

    @property
    def end(self):
        return self.pieces[-1].end

    @property
    def is_straight(self):
        return len(self.pieces) == 1 and isinstance(self.pieces[0], LinePiece)

    def _piece(self, s):
        index = int(np.searchsorted(self.cumulative, s, side='right') - 1)
        index = min(max(index, 0), len(self.pieces) - 1)
        return index, s - self.cumulative[index]

    def point_at(self, s):
        """Point (2,) at arc length s [m] (clamped to [0, length])."""
        index, local = self._piece(min(max(float(s), 0.0), self.length))
        return self.pieces[index].point_at(local)

    def points_at(self, s):
        """Points (k, 2) at the arc lengths s (k,) [m], ascending (clamped to [0, length]), in
        one pass per piece: the same points as ``point_at`` one by one."""
        s = np.minimum(np.maximum(np.asarray(s, dtype=float).reshape(-1), 0.0), self.length)
        last = len(self.pieces) - 1
        first = min(max(bisect.bisect_right(self._bounds, float(s[0])) - 1, 0), last)
        final = min(max(bisect.bisect_right(self._bounds, float(s[-1])) - 1, 0), last)
        if first == final:   # the usual case: the horizon within one piece
            return self.pieces[first].points_at(s - self._bounds[first])
        out = np.empty((len(s), 2))
        cuts = np.searchsorted(s, self.cumulative[first + 1:final + 1], side='left')
        starts = [0] + [int(c) for c in cuts]
        ends = [int(c) for c in cuts] + [len(s)]
        for i, begin, end in zip(range(first, final + 1), starts, ends):
            if end > begin:
                out[begin:end] = self.pieces[i].points_at(s[begin:end] - self._bounds[i])
        return out

    def heading_at(self, s):
        """Direction of travel [rad] at arc length s [m] (unwrapped; wrap it where needed)."""
        index, local = self._piece(min(max(float(s), 0.0), self.length))
        return self.pieces[index].heading_at(local)

    def project(self, point, s_min=0.0, s_max=None):
        """(s, distance): the arc length in [s_min, s_max] of the path point nearest to ``point``
        and the distance [m] to it. Ties go to the smaller s."""
        s_max = self.length if s_max is None else s_max
        s_min, s_max = max(0.0, float(s_min)), min(self.length, float(s_max))
        if s_max < s_min:
            s_min = s_max
        point = (float(point[0]), float(point[1]))
        best_s, best_distance = s_min, math.inf
        for index, piece in enumerate(self.pieces):
            begin, end = self.cumulative[index], self.cumulative[index + 1]
            if end < s_min or begin > s_max:
                continue
            s = min(max(begin + piece.project(point), s_min), s_max)
            x, y = piece.xy_at(s - begin)
            distance = math.hypot(x - point[0], y - point[1])
            if distance < best_distance - 1e-12:
                best_s, best_distance = s, distance
        return best_s, best_distance

    def distance_to(self, point):
        """Smallest distance [m] from ``point`` to the path (exact for lines and arcs)."""
        return min(piece.distance_to(point) for piece in self.pieces)

    def sample_points(self, spacing=0.05):
        """Points (K, 2) along the path, at most ``spacing`` [m] apart, ends included (for display)."""
        count = max(2, int(math.ceil(self.length / spacing)) + 1)
        return np.array([self.point_at(s) for s in np.linspace(0.0, self.length, count)])

    def __repr__(self):
        return 'PlannedPath(length=%.3f m, %s)' % (self.length, self.pieces)
