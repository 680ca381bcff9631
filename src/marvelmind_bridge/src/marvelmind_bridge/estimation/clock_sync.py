"""Measurement times from device timestamps: removes the delivery jitter of stamping on receipt.

A fix's device timestamp counts milliseconds on the hedgehog's own clock (since its wake-up, or
the Dashboard's wall clock for real-time packets), never ROS time. The difference
``receipt - device_time`` is the clock offset plus the delivery delay; a low quantile of it over
a recent window is the offset plus the usual smallest delay, so ``device_time + that`` is the time
the fix would have been received without queueing, scheduling or transport hiccups. A quantile
rather than the minimum, because a single sample stamped too early (under use_sim_time a
process's /clock can lag behind the publisher's) would otherwise shift every fix of the window.
A device clock restart (wake-up) or jump shows up as a lasting change of the difference: after a
few consecutive samples that no longer fit, the estimate starts over (the misfits before that get
the old offset, which puts a restarted clock's first samples far in the past, where the filters
reject them as too old). A device clock that runs at another rate than ROS time (a bag played
faster, say) keeps restarting the estimate, so the error stays bounded by about
``jump_threshold_s`` plus the drift over ``jump_confirmations`` samples.
"""
from collections import deque
from dataclasses import dataclass
from typing import Deque, Dict, Tuple


@dataclass
class ClockSyncSettings:
    window_s: float = 5.0              # receipt-time window of the running quantile
    quantile: float = 0.2              # of receipt - device time; 0 = the minimum
    jump_threshold_s: float = 0.15     # a sample delayed this much more than the best one does
                                       # not fit the clock model (or the device clock jumped)
    jump_confirmations: int = 3        # consecutive misfits that mean the device clock jumped

    def validate(self) -> None:
        if not self.window_s > 0.0:
            raise ValueError('window_s must be > 0, got %r' % self.window_s)
        if not 0.0 <= self.quantile < 1.0:
            raise ValueError('quantile must be in [0, 1), got %r' % self.quantile)
        if not self.jump_threshold_s > 0.0:
            raise ValueError('jump_threshold_s must be > 0, got %r' % self.jump_threshold_s)
        if int(self.jump_confirmations) < 1:
            raise ValueError('jump_confirmations must be >= 1, got %r' % self.jump_confirmations)


class ClockSync:
    """One running low-quantile offset per hedgehog address."""

    def __init__(self, settings: ClockSyncSettings = ClockSyncSettings()):
        settings.validate()
        self.settings = settings
        self._history: Dict[int, Deque[Tuple[float, float]]] = {}
        self._misfits: Dict[int, int] = {}
        self.resets = 0

    def receipt_time(self, address: int, device_time_s: float, receipt_s: float) -> float:
        """De-jittered receipt time of a sample (subtract the latency for the measurement time)."""
        diff = receipt_s - device_time_s
        history = self._history.setdefault(address, deque())
        if history:
            current = self._offset(history)
            if diff > current + self.settings.jump_threshold_s:
                self._misfits[address] = self._misfits.get(address, 0) + 1
                if self._misfits[address] < self.settings.jump_confirmations:
                    # Most likely one delayed sample, exactly what the minimum corrects.
                    return device_time_s + current
                history.clear()
                self.resets += 1
            self._misfits[address] = 0
        history.append((receipt_s, diff))
        while history and history[0][0] < receipt_s - self.settings.window_s:
            history.popleft()
        return device_time_s + self._offset(history)

    def _offset(self, history) -> float:
        ordered = sorted(d for _, d in history)
        return ordered[int(self.settings.quantile * (len(ordered) - 1))]

    def forget(self, address: int) -> None:
        self._history.pop(address, None)
        self._misfits.pop(address, None)
