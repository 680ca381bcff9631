"""Robot pose EKF with latency compensation by replay (ROS-free).

State ``s = (x, y, theta, v_long, v_lat, omega)``: map-frame pose of base_link and body-frame
velocities. The process model is constant body velocity (``x' = x + dt R(theta) v``, white
acceleration noise). Measurements:

- body twist (wheel odometry ``/odom`` or the commanded ``/cmd_vel``): linear in the velocities;
- a hedgehog position, mounted at ``offset`` in base_link: ``p + R(theta) offset``. With only one
  hedgehog and no heading measurement, heading becomes observable from motion through the
  correlation between the measured body velocity and the measured position change;
- a heading (paired-hedgehog angle or IMU fusion yaw).

Marvelmind fixes arrive ``latency_s`` after the ultrasound emission, later than odometry stamped at
the same instant. Every measurement is kept in a time-ordered buffer together with the filter state
after it; a fix that belongs before already processed measurements is inserted at its time and
everything after it is replayed, so the delayed fix corrects the past and the correction is
propagated with the measured motion instead of being applied late.
"""
import bisect
import math
from dataclasses import dataclass, field
from typing import List, Optional, Sequence, Tuple

import numpy as np

from mecanum_common.conversions import wrap_angle

from marvelmind_bridge.estimation.validation import REASON_OUTLIER, REASON_TOO_OLD

N_STATE = 6
IX, IY, ITH, IVL, IVT, IW = range(N_STATE)

KIND_TWIST = 'twist'
KIND_POSITION = 'position'
KIND_HEADING = 'heading'

CHI2_2DOF_999 = 13.8155   # 99.9 % quantile of chi-square with 2 degrees of freedom
CHI2_1DOF_999 = 10.8276


@dataclass
class EkfSettings:
    """Noise and gating parameters of :class:`RobotEkf` (SI units)."""
    accel_std_m_s2: float = 0.5          # white linear acceleration driving v_long, v_lat
    angular_accel_std_rad_s2: float = 1.5
    pose_process_std: Tuple[float, float, float] = (0.005, 0.005, 0.005)  # per sqrt(s): slip etc.
    position_std_m: float = 0.02         # Marvelmind fix noise (per axis)
    heading_std_rad: float = 0.05
    gate_chi2: float = CHI2_2DOF_999     # Mahalanobis^2 gate for position fixes
    heading_gate_chi2: float = CHI2_1DOF_999
    history_s: float = 1.0               # replay buffer length; fixes older than this are dropped
    initial_velocity_std: Tuple[float, float, float] = (0.3, 0.3, 0.5)

    def validate(self) -> None:
        positive = {
            'accel_std_m_s2': self.accel_std_m_s2,
            'angular_accel_std_rad_s2': self.angular_accel_std_rad_s2,
            'position_std_m': self.position_std_m, 'heading_std_rad': self.heading_std_rad,
            'gate_chi2': self.gate_chi2, 'heading_gate_chi2': self.heading_gate_chi2,
            'history_s': self.history_s}
        for name, value in positive.items():
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError('%s must be a finite number > 0, got %r' % (name, value))
        for name, triple in (('pose_process_std', self.pose_process_std),
                             ('initial_velocity_std', self.initial_velocity_std)):
            if len(triple) != 3 or any(not math.isfinite(v) or v < 0.0 for v in triple):
                raise ValueError('%s must be 3 finite numbers >= 0, got %r' % (name, triple))


@dataclass(order=True)
class _Event:
    t: float
    seq: int
    kind: str = field(compare=False)
    z: np.ndarray = field(compare=False)
    R: np.ndarray = field(compare=False)
    offset: Tuple[float, float] = field(compare=False, default=(0.0, 0.0))
    accepted: bool = field(compare=False, default=True)
    state: Optional[np.ndarray] = field(compare=False, default=None)
    cov: Optional[np.ndarray] = field(compare=False, default=None)


@dataclass
class FixResult:
    accepted: bool
    reason: Optional[str] = None
    mahalanobis2: float = 0.0


class RobotEkf:
    """EKF over (x, y, theta, v_long, v_lat, omega) with a replay buffer; see module docstring."""

    def __init__(self, settings: EkfSettings = EkfSettings()):
        settings.validate()
        self.settings = settings
        self._events: List[_Event] = []
        self._seq = 0
        self._base_t: Optional[float] = None
        self._base_x = np.zeros(N_STATE)
        self._base_P = np.eye(N_STATE)

    # ---------------------------------------------------------------- life cycle
    @property
    def initialized(self) -> bool:
        return self._base_t is not None

    def initialize(self, t: float, x: float, y: float, theta: float, theta_std: float,
                   position_std: Optional[float] = None,
                   velocity: Sequence[float] = (0.0, 0.0, 0.0)) -> None:
        """(Re)starts the filter at a pose; forgets the buffer."""
        pos_std = self.settings.position_std_m if position_std is None else position_std
        self._base_t = float(t)
        self._base_x = np.array([x, y, wrap_angle(theta), velocity[0], velocity[1], velocity[2]],
                                dtype=float)
        v_std = self.settings.initial_velocity_std
        self._base_P = np.diag([pos_std ** 2, pos_std ** 2, theta_std ** 2,
                                v_std[0] ** 2, v_std[1] ** 2, v_std[2] ** 2])
        self._events = []

    def initialize_from_fix(self, t: float, hx: float, hy: float, offset: Sequence[float],
                            theta: float, theta_std: float) -> None:
        """Starts at the base_link pose whose hedgehog point is (hx, hy) given a heading."""
        c, s = math.cos(theta), math.sin(theta)
        x = hx - (c * offset[0] - s * offset[1])
        y = hy - (s * offset[0] + c * offset[1])
        self.initialize(t, x, y, theta, theta_std)

    def relocate(self, t: float, hx: float, hy: float, offset: Sequence[float],
                 theta: Optional[float] = None, theta_std: Optional[float] = None) -> None:
        """Re-initialises the position at a fix (filter lost), keeping the body velocities and,
        unless a new one is given, the heading."""
        x, P = self.state_at(t)
        if theta is None:
            theta, theta_std = x[ITH], math.sqrt(max(P[ITH, ITH], 1e-6))
        self.initialize_from_fix(t, hx, hy, offset, theta, theta_std)
        self._base_x[IVL:] = x[IVL:]

    def reset_heading(self, t: float, theta: float, theta_std: float) -> None:
        """Replaces the heading at time t (heading measurements say the filter is lost)."""
        x, P = self.state_at(t)
        x[ITH] = wrap_angle(theta)
        P[ITH, :] = 0.0
        P[:, ITH] = 0.0
        P[ITH, ITH] = theta_std ** 2
        self._base_t, self._base_x, self._base_P = float(t), x, P
        self._events = []

    # ---------------------------------------------------------------- measurements
    def add_twist(self, t: float, v_long: float, v_lat: float, omega: float,
                  std: Sequence[float]) -> bool:
        """Body twist measurement; False when older than the buffer (then ignored)."""
        z = np.array([v_long, v_lat, omega], dtype=float)
        R = np.diag([s ** 2 for s in std])
        return self._insert(_Event(t, 0, KIND_TWIST, z, R)).accepted

    def add_position(self, t: float, hx: float, hy: float,
                     offset: Sequence[float] = (0.0, 0.0),
                     std: Optional[float] = None) -> FixResult:
        """Hedgehog fix taken at time t (already latency-corrected by the caller)."""
        s = self.settings.position_std_m if std is None else std
        event = _Event(t, 0, KIND_POSITION, np.array([hx, hy], dtype=float),
                       np.eye(2) * s ** 2, (float(offset[0]), float(offset[1])))
        return self._insert(event)

    def add_heading(self, t: float, theta: float, std: Optional[float] = None) -> FixResult:
        s = self.settings.heading_std_rad if std is None else std
        event = _Event(t, 0, KIND_HEADING, np.array([wrap_angle(theta)]), np.eye(1) * s ** 2)
        return self._insert(event)

    # ---------------------------------------------------------------- queries
    @property
    def last_time(self) -> Optional[float]:
        if self._events:
            return self._events[-1].t
        return self._base_t

    def state_at(self, t: float) -> Tuple[np.ndarray, np.ndarray]:
        """Estimate predicted to time t (from the latest state not after t); does not modify."""
        if not self.initialized:
            raise RuntimeError('RobotEkf.state_at called before initialize')
        t0, x, P = self._state_before(t)
        if t > t0:
            x, P = self._predict(x, P, t - t0)
        return x.copy(), P.copy()

    # ---------------------------------------------------------------- internals
    def _state_before(self, t: float) -> Tuple[float, np.ndarray, np.ndarray]:
        """Latest (time, state, covariance) at or before t, falling back to the oldest one."""
        keys = [e.t for e in self._events]
        i = bisect.bisect_right(keys, t)
        if i == 0:
            return self._base_t, self._base_x, self._base_P
        e = self._events[i - 1]
        return e.t, e.state, e.cov

    def _insert(self, event: _Event) -> FixResult:
        if not self.initialized:
            raise RuntimeError('RobotEkf measurement before initialize')
        if event.t < self._base_t:
            return FixResult(False, REASON_TOO_OLD)
        self._seq += 1
        event.seq = self._seq
        index = bisect.bisect_right(self._events, event)
        self._events.insert(index, event)
        if index == 0:
            t, x, P = self._base_t, self._base_x, self._base_P
        else:
            prev = self._events[index - 1]
            t, x, P = prev.t, prev.state, prev.cov
        result = FixResult(True)
        for k in range(index, len(self._events)):
            e = self._events[k]
            x, P = self._predict(x, P, e.t - t)
            t = e.t
            if k == index:
                x, P, result = self._apply(e, x, P, decide_gate=True)
                e.accepted = result.accepted
            elif e.accepted:
                x, P, _ = self._apply(e, x, P, decide_gate=False)
            e.state, e.cov = x, P
        self._prune()
        return result

    def _prune(self) -> None:
        if not self._events:
            return
        horizon = self._events[-1].t - self.settings.history_s
        drop = 0
        while drop < len(self._events) - 1 and self._events[drop].t < horizon:
            drop += 1
        if drop:
            last_dropped = self._events[drop - 1]
            self._base_t, self._base_x, self._base_P = (
                last_dropped.t, last_dropped.state, last_dropped.cov)
            del self._events[:drop]

    def _predict(self, x: np.ndarray, P: np.ndarray, dt: float) -> Tuple[np.ndarray, np.ndarray]:
        if dt <= 0.0:
            return x, P
        th, vl, vt, w = x[ITH], x[IVL], x[IVT], x[IW]
        c, s = math.cos(th), math.sin(th)
        xn = x.copy()
        xn[IX] += dt * (c * vl - s * vt)
        xn[IY] += dt * (s * vl + c * vt)
        xn[ITH] = wrap_angle(th + dt * w)
        F = np.eye(N_STATE)
        F[IX, ITH] = dt * (-s * vl - c * vt)
        F[IY, ITH] = dt * (c * vl - s * vt)
        F[IX, IVL], F[IX, IVT] = dt * c, -dt * s
        F[IY, IVL], F[IY, IVT] = dt * s, dt * c
        F[ITH, IW] = dt
        st = self.settings
        q_pose = np.square(st.pose_process_std) * dt
        Q = np.diag([q_pose[0], q_pose[1], q_pose[2],
                     st.accel_std_m_s2 ** 2 * dt, st.accel_std_m_s2 ** 2 * dt,
                     st.angular_accel_std_rad_s2 ** 2 * dt])
        return xn, F @ P @ F.T + Q

    def _apply(self, e: _Event, x: np.ndarray, P: np.ndarray,
               decide_gate: bool) -> Tuple[np.ndarray, np.ndarray, FixResult]:
        if e.kind == KIND_TWIST:
            H = np.zeros((3, N_STATE))
            H[0, IVL] = H[1, IVT] = H[2, IW] = 1.0
            nu = e.z - x[IVL:]
            gate = None
        elif e.kind == KIND_POSITION:
            th = x[ITH]
            c, s = math.cos(th), math.sin(th)
            ox, oy = e.offset
            predicted = np.array([x[IX] + c * ox - s * oy, x[IY] + s * ox + c * oy])
            H = np.zeros((2, N_STATE))
            H[0, IX] = H[1, IY] = 1.0
            H[0, ITH] = -s * ox - c * oy
            H[1, ITH] = c * ox - s * oy
            nu = e.z - predicted
            gate = self.settings.gate_chi2
        else:
            H = np.zeros((1, N_STATE))
            H[0, ITH] = 1.0
            nu = np.array([wrap_angle(e.z[0] - x[ITH])])
            gate = self.settings.heading_gate_chi2
        S = H @ P @ H.T + e.R
        S_inv = np.linalg.inv(S)
        d2 = float(nu @ S_inv @ nu)
        if decide_gate and gate is not None and d2 > gate:
            return x, P, FixResult(False, REASON_OUTLIER, d2)
        K = P @ H.T @ S_inv
        xn = x + K @ nu
        xn[ITH] = wrap_angle(xn[ITH])
        I_KH = np.eye(N_STATE) - K @ H
        Pn = I_KH @ P @ I_KH.T + K @ e.R @ K.T   # Joseph form keeps P symmetric positive
        return xn, Pn, FixResult(True, None, d2)
