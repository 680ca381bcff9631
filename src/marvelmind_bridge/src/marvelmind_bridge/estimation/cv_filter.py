"""Constant-velocity Kalman filters for the hedgehogs that are not the robot (ROS-free).

Each other address (a moving obstacle carrying a hedgehog) gets a 2-D constant-velocity track,
state ``(x, y, vx, vy)`` in the map frame, driven by white acceleration noise. Fixes are gated by
their Mahalanobis distance; a run of consistent rejected fixes re-initialises the track (see
:class:`~marvelmind_bridge.estimation.validation.ReinitMonitor`). :class:`TrackManager` keeps one track per
address and drops tracks that stayed silent longer than a timeout.
"""
import math
from dataclasses import dataclass
from typing import Dict, List, Optional, Tuple

import numpy as np

from marvelmind_bridge.estimation.ekf import CHI2_2DOF_999, FixResult
from marvelmind_bridge.estimation.validation import REASON_OUTLIER, REASON_TOO_OLD, ReinitMonitor


@dataclass
class CvSettings:
    """Parameters of a constant-velocity track (SI units)."""
    accel_std_m_s2: float = 0.1       # white acceleration noise of the target
    position_std_m: float = 0.02      # fix noise per axis
    initial_velocity_std_m_s: float = 0.5
    gate_chi2: float = CHI2_2DOF_999
    reinit_after_rejections: int = 4
    reinit_consistency_m: float = 0.15
    max_speed_m_s: float = 1.5
    timeout_s: float = 2.0            # silence after which a track is dropped

    def validate(self) -> None:
        for name in ('accel_std_m_s2', 'position_std_m', 'initial_velocity_std_m_s', 'gate_chi2',
                     'reinit_consistency_m', 'max_speed_m_s', 'timeout_s'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError('%s must be a finite number > 0, got %r' % (name, value))
        if int(self.reinit_after_rejections) < 1:
            raise ValueError('reinit_after_rejections must be >= 1, got %r'
                             % self.reinit_after_rejections)


class CvTrack:
    """One constant-velocity Kalman filter; fixes must be added in time order."""

    def __init__(self, t: float, x: float, y: float, settings: CvSettings = CvSettings()):
        self.settings = settings
        self.t = float(t)
        self.last_fix_time = float(t)
        self.x = np.array([x, y, 0.0, 0.0])
        p, v = settings.position_std_m ** 2, settings.initial_velocity_std_m_s ** 2
        self.P = np.diag([p, p, v, v])
        self.updates = 1
        self.reinitialisations = 0
        self._reinit = ReinitMonitor(settings.reinit_after_rejections,
                                     settings.reinit_consistency_m, settings.max_speed_m_s)

    def _predicted(self, dt: float) -> Tuple[np.ndarray, np.ndarray]:
        if dt <= 0.0:
            return self.x.copy(), self.P.copy()
        F = np.eye(4)
        F[0, 2] = F[1, 3] = dt
        q = self.settings.accel_std_m_s2 ** 2
        q11, q12, q22 = q * dt ** 3 / 3.0, q * dt ** 2 / 2.0, q * dt
        Q = np.array([[q11, 0, q12, 0], [0, q11, 0, q12], [q12, 0, q22, 0], [0, q12, 0, q22]])
        return F @ self.x, F @ self.P @ F.T + Q

    def predict_to(self, t: float) -> Tuple[np.ndarray, np.ndarray]:
        """State and covariance at time t without changing the track."""
        return self._predicted(t - self.t)

    def add_fix(self, t: float, x: float, y: float) -> FixResult:
        if t < self.t:
            return FixResult(False, REASON_TOO_OLD)
        xp, Pp = self._predicted(t - self.t)
        H = np.zeros((2, 4))
        H[0, 0] = H[1, 1] = 1.0
        R = np.eye(2) * self.settings.position_std_m ** 2
        nu = np.array([x, y]) - H @ xp
        S = H @ Pp @ H.T + R
        S_inv = np.linalg.inv(S)
        d2 = float(nu @ S_inv @ nu)
        if d2 > self.settings.gate_chi2:
            if self._reinit.rejected(t, x, y):
                self._restart(t, x, y)
                return FixResult(True, None, d2)
            return FixResult(False, REASON_OUTLIER, d2)
        self._reinit.accepted()
        K = Pp @ H.T @ S_inv
        I_KH = np.eye(4) - K @ H
        self.x = xp + K @ nu
        self.P = I_KH @ Pp @ I_KH.T + K @ R @ K.T
        self.t = self.last_fix_time = float(t)
        self.updates += 1
        return FixResult(True, None, d2)

    def _restart(self, t: float, x: float, y: float) -> None:
        p, v = self.settings.position_std_m ** 2, self.settings.initial_velocity_std_m_s ** 2
        self.x = np.array([x, y, 0.0, 0.0])
        self.P = np.diag([p, p, v, v])
        self.t = self.last_fix_time = float(t)
        self.updates = 1
        self.reinitialisations += 1


class TrackManager:
    """One :class:`CvTrack` per address, dropped after ``settings.timeout_s`` of silence."""

    def __init__(self, settings: CvSettings = CvSettings()):
        settings.validate()
        self.settings = settings
        self.tracks: Dict[int, CvTrack] = {}
        self.dropped = 0

    def add_fix(self, address: int, t: float, x: float, y: float) -> FixResult:
        track = self.tracks.get(address)
        if track is None:
            self.tracks[address] = CvTrack(t, x, y, self.settings)
            return FixResult(True)
        return track.add_fix(t, x, y)

    def drop_silent(self, now: float) -> List[int]:
        """Removes and returns the addresses whose last fix is older than the timeout."""
        silent = [a for a, tr in self.tracks.items()
                  if now - tr.last_fix_time > self.settings.timeout_s]
        for address in silent:
            del self.tracks[address]
        self.dropped += len(silent)
        return silent

    def get(self, address: int) -> Optional[CvTrack]:
        return self.tracks.get(address)
