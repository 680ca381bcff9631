"""Measurement times from device timestamps: removes the delivery jitter of stamping on receipt.

A fix's device timestamp counts milliseconds on the hedgehog's own clock (since its wake-up, or
the Dashboard's wall clock for real-time packets), never ROS time. The difference
``receipt - device_time`` is the clock offset plus the delivery delay; a low quantile of it over
a recent window is the offset plus the usual smallest delay, so ``device_time + that`` is the time
the fix would have been received without queueing, scheduling or transport hiccups. A quantile
rather than the minimum, because a single sample stamped too early (under use_sim_time a
process's /clock can lag behind the publisher's) would otherwise shift every fix of the window.
A sample fits the clock model when ``receipt - device_time`` is within ``jump_threshold_s`` of the
offset (later: one delayed sample, given the undelayed time; earlier than the offset by more than
that: it cannot be the same clock, a fix never arrives before it was taken). Samples that do not
fit are held out (verdict ``foreign_clock``: the caller rejects them, so neither the EKF nor the
motion heading sees a fix at a wrong time) and become the *candidate* of a new clock:

* device-clock reset (hedgehog reboot, jump): ``jump_confirmations`` consecutive candidates that
  agree among themselves, spanning at least ``confirm_s``, with no sample of the current clock
  since the first of them: the address is re-synchronised to the new clock (``resets``, verdict
  ``clock_reset``); the estimate is kept, only the clock model starts over;
* a second clock on the address (two sources, or a rebooted hedgehog while the old stream goes on):
  a sample of the current clock arrives while a candidate is pending: the candidate is a foreign
  clock (``foreign_clocks``); its samples keep being rejected, the current clock stays;
* a 32-bit wrap of the device counter (``wrap_s`` given) is unwrapped, not flagged.

A device clock that runs at another rate than ROS time (a bag played faster, say) drifts out of
the threshold and is re-synchronised every ``confirm_s`` or so, its samples held out meanwhile.
"""
from collections import deque
from dataclasses import dataclass
from typing import Deque, Dict, List, Optional, Tuple


CLOCK_OK = 'ok'
MAX_DELAY_S = 1.0   # a sample later than this (beyond the offset) is no delayed fix: another clock
CLOCK_RESET = 'clock_reset'
CLOCK_FOREIGN = 'foreign_clock'


@dataclass
class ClockSyncSettings:
    window_s: float = 5.0              # receipt-time window of the running quantile
    quantile: float = 0.2              # of receipt - device time; 0 = the minimum
    jump_threshold_s: float = 0.15     # a sample delayed this much more than the best one does
                                       # not fit the clock model (or the device clock jumped)
    jump_confirmations: int = 3        # consecutive samples of one new clock that re-synchronise
    confirm_s: float = 0.15            # ... spanning at least this long (receipt time)

    def validate(self) -> None:
        if not self.window_s > 0.0:
            raise ValueError('window_s must be > 0, got %r' % self.window_s)
        if not 0.0 <= self.quantile < 1.0:
            raise ValueError('quantile must be in [0, 1), got %r' % self.quantile)
        if not self.jump_threshold_s > 0.0:
            raise ValueError('jump_threshold_s must be > 0, got %r' % self.jump_threshold_s)
        if int(self.jump_confirmations) < 1:
            raise ValueError('jump_confirmations must be >= 1, got %r' % self.jump_confirmations)
        if not self.confirm_s >= 0.0:
            raise ValueError('confirm_s must be >= 0, got %r' % self.confirm_s)


@dataclass
class ClockVerdict:
    """What the clock model says of one sample: ``status`` (CLOCK_OK, CLOCK_RESET: re-synchronised
    at this sample, CLOCK_FOREIGN: held out), its de-jittered receipt time (None when held out)
    and its device time with counter wraps removed (seconds)."""
    status: str
    receipt_time_s: Optional[float]
    device_time_s: float


class _AddressClock:
    def __init__(self):
        self.history: Deque[Tuple[float, float]] = deque()
        self.candidates: List[Tuple[float, float]] = []   # (receipt, diff) of misfits
        self.foreign: List[Tuple[float, float]] = []      # (last receipt, diff) of foreign clocks
        self.wraps = 0


class ClockSync:
    """One running low-quantile offset per hedgehog address, with reset and foreign-clock
    detection (module docstring)."""

    def __init__(self, settings: ClockSyncSettings = ClockSyncSettings()):
        settings.validate()
        self.settings = settings
        self._clocks: Dict[int, _AddressClock] = {}
        self.resets = 0
        self.foreign_clocks = 0

    def receipt_time(self, address: int, device_time_s: float, receipt_s: float) -> Optional[float]:
        """De-jittered receipt time of a sample, None when it is held out (foreign clock)."""
        return self.classify(address, device_time_s, receipt_s).receipt_time_s

    def classify(self, address: int, device_time_s: float, receipt_s: float,
                 wrap_s: Optional[float] = None) -> ClockVerdict:
        clock = self._clocks.setdefault(address, _AddressClock())
        st = self.settings
        if wrap_s:
            device_time_s += clock.wraps * wrap_s
        diff = receipt_s - device_time_s
        if not clock.history:
            return self._accept(clock, receipt_s, diff, device_time_s, CLOCK_OK)
        offset = self._offset(clock.history)
        if wrap_s and abs(diff - wrap_s - offset) <= st.jump_threshold_s:
            clock.wraps += 1
            device_time_s += wrap_s
            diff -= wrap_s
        if -st.jump_threshold_s <= diff - offset <= st.jump_threshold_s:
            if clock.candidates:
                # The current clock goes on while another one appeared: that one is foreign.
                self._mark_foreign(clock, clock.candidates[-1])
                clock.candidates = []
            return self._accept(clock, receipt_s, diff, device_time_s, CLOCK_OK)
        clock.foreign = [(r, d) for r, d in clock.foreign if receipt_s - r <= st.window_s]
        for index, (_, d) in enumerate(clock.foreign):
            if abs(diff - d) <= st.jump_threshold_s:
                clock.foreign[index] = (receipt_s, d)
                return ClockVerdict(CLOCK_FOREIGN, None, device_time_s)
        if clock.candidates and abs(diff - clock.candidates[-1][1]) > st.jump_threshold_s:
            clock.candidates = []
        clock.candidates.append((receipt_s, diff))
        span = receipt_s - clock.candidates[0][0]
        if len(clock.candidates) >= st.jump_confirmations and span >= st.confirm_s:
            clock.history.clear()
            for r, d in clock.candidates[:-1]:
                clock.history.append((r, d))
            clock.candidates = []
            self.resets += 1
            return self._accept(clock, receipt_s, diff, device_time_s, CLOCK_RESET)
        if 0.0 < diff - offset <= MAX_DELAY_S and len(clock.candidates) == 1:
            # A single late sample: use it with the undelayed time (it may be the first of a
            # reset, then the later ones re-synchronise; a delayed fix is still a good fix).
            return ClockVerdict(CLOCK_OK, device_time_s + offset, device_time_s)
        return ClockVerdict(CLOCK_FOREIGN, None, device_time_s)

    def _mark_foreign(self, clock: _AddressClock, candidate: Tuple[float, float]) -> None:
        clock.foreign.append(candidate)
        self.foreign_clocks += 1

    def _accept(self, clock: _AddressClock, receipt_s: float, diff: float,
                device_time_s: float, status: str) -> ClockVerdict:
        history = clock.history
        history.append((receipt_s, diff))
        while history and history[0][0] < receipt_s - self.settings.window_s:
            history.popleft()
        return ClockVerdict(status, device_time_s + self._offset(history), device_time_s)

    def _offset(self, history) -> float:
        ordered = sorted(d for _, d in history)
        return ordered[int(self.settings.quantile * (len(ordered) - 1))]

    def forget(self, address: int) -> None:
        self._clocks.pop(address, None)
