"""Validation of Marvelmind position samples before they reach a filter (ROS-free).

Every rule returns a named rejection reason so that the node can count each one in /diagnostics:

- ``coordinates_unavailable``: ``flags & 0x01`` set; the device says x/y/z must not be used.
- ``not_finite``: NaN or infinite coordinate.
- ``outside_arena``: the hedgehog point lies outside the arena rectangle plus a margin.
- ``repeated_timestamp``: the same device timestamp as the last accepted sample of this address
  (also what a second subscribed topic carrying the same sample looks like).
- ``backwards_timestamp``: older than the last accepted sample; after several consecutive
  backwards samples that increase among themselves the device clock is taken to have restarted
  (hedgehogs reset their millisecond clock on wake-up) and the stream is accepted again.
- ``outlier``: a jump the motion cannot explain (Mahalanobis distance against the filter, decided
  by the filter; :class:`ReinitMonitor` handles the recovery when the filter is the one lost).
- ``too_old``: a fix older than the filter's replay buffer.
- ``foreign_clock``: the device timestamp does not fit the address's clock sync (another clock on
  the address, or the first samples after a device-clock reset until the sync is re-established;
  see :mod:`~marvelmind_bridge.estimation.clock_sync`).
"""
import math
from dataclasses import dataclass
from typing import Dict, List, Optional, Sequence, Tuple

FLAG_COORDINATES_UNAVAILABLE = 0x01
FLAG_TIMESTAMP_MS = 0x02
FLAG_OTHER_HEDGEHOG = 0x40

REASON_COORDINATES_UNAVAILABLE = 'coordinates_unavailable'
REASON_NOT_FINITE = 'not_finite'
REASON_OUTSIDE_ARENA = 'outside_arena'
REASON_REPEATED_TIMESTAMP = 'repeated_timestamp'
REASON_BACKWARDS_TIMESTAMP = 'backwards_timestamp'
REASON_OUTLIER = 'outlier'
REASON_TOO_OLD = 'too_old'
REASON_FOREIGN_CLOCK = 'foreign_clock'

REJECTION_REASONS = (
    REASON_COORDINATES_UNAVAILABLE, REASON_NOT_FINITE, REASON_OUTSIDE_ARENA,
    REASON_REPEATED_TIMESTAMP, REASON_BACKWARDS_TIMESTAMP, REASON_OUTLIER, REASON_TOO_OLD,
    REASON_FOREIGN_CLOCK)


@dataclass
class HedgeSample:
    """One position sample of one hedgehog as received from a driver topic."""
    address: int
    timestamp_ms: int        # device clock, ms; unrelated to ROS time, only differences matter
    x_m: float
    y_m: float
    z_m: float
    flags: int
    receipt_time_s: float    # ROS time at which the message was received
    angle_deg: Optional[float] = None   # hedge_pos_ang.angle (degrees), None for other topics
    timestamp_unit_s: float = 0.001     # 1/64 s for hedge_pos_ang from firmware < V5.20


class SampleValidator:
    """Stateless checks (flags, finiteness, arena) plus per-address device-timestamp order."""

    def __init__(self, arena: Sequence[float] = (-0.5, 2.5, -0.5, 2.5), arena_margin_m: float = 0.5,
                 timestamp_reset_after: int = 5):
        if len(arena) != 4 or arena[0] >= arena[1] or arena[2] >= arena[3]:
            raise ValueError('arena must be (x_min, x_max, y_min, y_max) with min < max, got %r'
                             % (list(arena),))
        if arena_margin_m < 0.0:
            raise ValueError('arena_margin_m must be >= 0, got %r' % arena_margin_m)
        if timestamp_reset_after < 1:
            raise ValueError('timestamp_reset_after must be >= 1, got %r' % timestamp_reset_after)
        self.arena = tuple(float(a) for a in arena)
        self.arena_margin_m = float(arena_margin_m)
        self.timestamp_reset_after = int(timestamp_reset_after)
        self._last_timestamp_ms: Dict[int, int] = {}
        self._backwards_run: Dict[int, List[int]] = {}

    def check(self, sample: HedgeSample) -> Optional[str]:
        """Returns None when the sample may be used, else the rejection reason.

        Only accepted samples advance the per-address timestamp, so a rejected sample never
        makes a later good one look repeated.
        """
        return self.check_content(sample) or self.check_order(sample.address,
                                                              int(sample.timestamp_ms))

    def check_content(self, sample: HedgeSample) -> Optional[str]:
        """Flags, finiteness and arena; None when the coordinates may be used."""
        if sample.flags & FLAG_COORDINATES_UNAVAILABLE:
            return REASON_COORDINATES_UNAVAILABLE
        if not all(math.isfinite(v) for v in (sample.x_m, sample.y_m, sample.z_m)):
            return REASON_NOT_FINITE
        if sample.angle_deg is not None and not math.isfinite(sample.angle_deg):
            return REASON_NOT_FINITE
        if not self.inside_arena(sample.x_m, sample.y_m):
            return REASON_OUTSIDE_ARENA
        return None

    def check_order(self, address: int, stamp_ms: int) -> Optional[str]:
        """Device-timestamp order of one address; None when the stamp is new."""
        return self._check_timestamp(address, int(stamp_ms))

    def inside_arena(self, x: float, y: float) -> bool:
        x_min, x_max, y_min, y_max = self.arena
        m = self.arena_margin_m
        return x_min - m <= x <= x_max + m and y_min - m <= y <= y_max + m

    def _check_timestamp(self, address: int, stamp_ms: int) -> Optional[str]:
        last = self._last_timestamp_ms.get(address)
        if last is None or stamp_ms > last:
            self._last_timestamp_ms[address] = stamp_ms
            self._backwards_run.pop(address, None)
            return None
        if stamp_ms == last:
            return REASON_REPEATED_TIMESTAMP
        run = self._backwards_run.setdefault(address, [])
        if run and stamp_ms <= run[-1]:
            run.clear()
        run.append(stamp_ms)
        if len(run) >= self.timestamp_reset_after:
            # A consistent new clock: the device restarted (wake-up resets its ms counter).
            self._last_timestamp_ms[address] = stamp_ms
            self._backwards_run.pop(address, None)
            return None
        return REASON_BACKWARDS_TIMESTAMP

    def forget(self, address: int) -> None:
        self._last_timestamp_ms.pop(address, None)
        self._backwards_run.pop(address, None)


class ReinitMonitor:
    """Decides when gated-out fixes mean that the filter, not the sensor, is wrong.

    A single jump is an outlier; ``required`` consecutive rejected fixes that agree with each other
    (each within ``consistency_m`` plus what ``max_speed_m_s`` allows since the previous one) say
    the filter is lost, and the caller re-initialises at the latest fix.
    """

    def __init__(self, required: int = 5, consistency_m: float = 0.15, max_speed_m_s: float = 1.0):
        if required < 1:
            raise ValueError('required must be >= 1, got %r' % required)
        if consistency_m <= 0.0:
            raise ValueError('consistency_m must be > 0, got %r' % consistency_m)
        if max_speed_m_s <= 0.0:
            raise ValueError('max_speed_m_s must be > 0, got %r' % max_speed_m_s)
        self.required = int(required)
        self.consistency_m = float(consistency_m)
        self.max_speed_m_s = float(max_speed_m_s)
        self._run: List[Tuple[float, float, float]] = []

    def rejected(self, t: float, x: float, y: float) -> bool:
        """Records a gated-out fix; True when the filter should re-initialise at it."""
        if self._run:
            t0, x0, y0 = self._run[-1]
            allowed = self.consistency_m + self.max_speed_m_s * max(0.0, t - t0)
            if math.hypot(x - x0, y - y0) > allowed:
                self._run.clear()
        self._run.append((t, x, y))
        if len(self._run) >= self.required:
            self._run.clear()
            return True
        return False

    def accepted(self) -> None:
        self._run.clear()

    @property
    def pending(self) -> int:
        return len(self._run)
