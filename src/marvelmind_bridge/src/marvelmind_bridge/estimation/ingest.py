"""Marvelmind ingestion pipeline of hedge_bridge without ROS: demultiplex, validate, filter, count.

:class:`HedgeIngest` receives every position sample (stamped on receipt), every body twist and
optional heading measurements and owns

- the :class:`~marvelmind_bridge.estimation.validation.SampleValidator` (flags, NaN, arena, timestamps),
- the robot's :class:`~marvelmind_bridge.estimation.ekf.RobotEkf` fed by the robot's hedgehog(s), each with
  its mounting offset, with Mahalanobis gating and re-initialisation after consistent rejections,
- a :class:`~marvelmind_bridge.estimation.cv_filter.TrackManager` for every other address,
- a counter per outcome (each rejection reason, accepted fixes, re-initialisations),
- stale detection: no valid robot fix for ``stale_timeout_s``,
- a heading-from-motion check (:mod:`~marvelmind_bridge.estimation.motion_heading`) that resets a heading the
  EKF cannot recover from by itself (single hedgehog, robot placed with an unknown heading).

All times are seconds of one clock (ROS time in the node). A fix is taken to have been measured
``latency_s`` before its receipt; the EKF replays what came after it. The receipt time is
de-jittered with the device timestamps (:mod:`~marvelmind_bridge.estimation.clock_sync`) unless
``use_device_timestamps`` is off.
"""
import logging
import math
from dataclasses import dataclass
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from marvelmind_bridge.estimation.clock_sync import (CLOCK_FOREIGN, CLOCK_RESET, ClockSync,
                                                     ClockSyncSettings)
from marvelmind_bridge.estimation.cv_filter import CvSettings, TrackManager
from mecanum_common.conversions import wrap_angle

from marvelmind_bridge.estimation.ekf import EkfSettings, RobotEkf, ITH
from marvelmind_bridge.hedgehogs import RobotHedgehog
from marvelmind_bridge.estimation.motion_heading import MotionHeading, MotionHeadingSettings
from marvelmind_bridge.estimation.validation import (HedgeSample, ReinitMonitor, SampleValidator,
                                                     REASON_FOREIGN_CLOCK, REASON_OUTLIER,
                                                     REJECTION_REASONS)

LOG = logging.getLogger('rosout')

HEADING_MOTION = 'motion'
HEADING_PAIR_ANGLE = 'pair_angle'
HEADING_IMU_FUSION = 'imu_fusion'
HEADING_SOURCES = (HEADING_MOTION, HEADING_PAIR_ANGLE, HEADING_IMU_FUSION)

OUTCOME_ROBOT = 'robot_fix'
OUTCOME_TRACK = 'track_fix'
OUTCOME_INITIALISED = 'robot_initialised'
OUTCOME_REINITIALISED = 'robot_reinitialised'
OUTCOME_IGNORED_ADDRESS = 'ignored_address'
DEVICE_COUNTER_WRAP = 2 ** 32   # the device timestamp is a 32-bit counter on the wire


@dataclass
class IngestSettings:
    """Everything :class:`HedgeIngest` needs besides the filters' own settings (SI units)."""
    robot_hedgehogs: Sequence[RobotHedgehog] = (RobotHedgehog(5),)
    latency_s: float = 0.05
    heading_source: str = HEADING_MOTION
    pair_angle_offset_deg: float = 0.0   # hedge_pos_ang.angle reported when base_link yaw is 0
    initial_yaw_rad: float = 0.0         # used until motion (or a heading sensor) tells better
    initial_yaw_std_rad: float = 0.5
    reinit_after_rejections: int = 5
    reinit_consistency_m: float = 0.15
    max_speed_m_s: float = 1.0
    stale_timeout_s: float = 1.0
    track_other_hedgehogs: bool = True
    use_device_timestamps: bool = True   # de-jitter receipt stamps with the device clock
    heading_from_motion: bool = True     # reset a grossly wrong heading (heading_source motion)
    heading_reset_rad: float = 0.6       # disagreement that triggers the reset
    heading_reset_confirmations: int = 2  # consecutive fixes that must agree before a reset
    heading_reset_std_rad: float = 0.15  # heading uncertainty after a reset

    def validate(self) -> None:
        if self.heading_source not in HEADING_SOURCES:
            raise ValueError('heading_source = %r, accepted: %s'
                             % (self.heading_source, list(HEADING_SOURCES)))
        for name, low, high in (('latency_s', 0.0, 5.0), ('initial_yaw_std_rad', 1e-3, 10.0),
                                ('stale_timeout_s', 1e-3, 600.0),
                                ('heading_reset_rad', 0.05, math.pi),
                                ('heading_reset_std_rad', 1e-3, 10.0)):
            value = getattr(self, name)
            if not (math.isfinite(value) and low <= value <= high):
                raise ValueError('%s = %r, accepted range %s .. %s' % (name, value, low, high))
        if int(self.heading_reset_confirmations) < 1:
            raise ValueError('heading_reset_confirmations = %r, accepted: >= 1'
                             % self.heading_reset_confirmations)
        if not self.robot_hedgehogs:
            raise ValueError('robot_hedgehogs must not be empty')


class HedgeIngest:
    """See module docstring. Not thread-safe: the node serialises calls with a lock."""

    def __init__(self, settings: IngestSettings = IngestSettings(),
                 validator: Optional[SampleValidator] = None,
                 ekf_settings: EkfSettings = EkfSettings(),
                 track_settings: CvSettings = CvSettings(),
                 motion_settings: MotionHeadingSettings = MotionHeadingSettings(),
                 clock_settings: ClockSyncSettings = ClockSyncSettings()):
        settings.validate()
        self.settings = settings
        self.validator = validator or SampleValidator()
        self.ekf = RobotEkf(ekf_settings)
        self.tracks = TrackManager(track_settings)
        self.motion = MotionHeading(motion_settings)
        self.clock = ClockSync(clock_settings)
        self._heading_votes = 0
        self.robot_offsets: Dict[int, Tuple[float, float]] = {
            h.address: (h.offset_x_m, h.offset_y_m) for h in settings.robot_hedgehogs}
        self._reinit = ReinitMonitor(settings.reinit_after_rejections,
                                     settings.reinit_consistency_m, settings.max_speed_m_s)
        # Rejected heading measurements that agree with each other: the heading is what's lost.
        # Angles go in as (cos, sin) points: 0.2 rad apart is about 0.2 "m" apart.
        self._heading_reinit = ReinitMonitor(settings.reinit_after_rejections, 0.2, 2.0)
        self.last_valid_fix_s: Optional[float] = None
        self.counts: Dict[str, int] = {r: 0 for r in REJECTION_REASONS}
        self.track_counts: Dict[str, int] = {r: 0 for r in REJECTION_REASONS}
        for key in (OUTCOME_ROBOT, OUTCOME_INITIALISED, OUTCOME_REINITIALISED,
                    OUTCOME_IGNORED_ADDRESS, 'relocated_after_stale', 'heading_fix',
                    'twist', 'twist_too_old', 'heading_reset_from_motion',
                    'heading_reset_from_sensor'):
            self.counts[key] = 0
        self.track_counts[OUTCOME_TRACK] = 0

    # ---------------------------------------------------------------- inputs
    def add_sample(self, sample: HedgeSample) -> str:
        """Validates and routes one sample; returns the outcome or the rejection reason."""
        is_robot = sample.address in self.robot_offsets
        counts = self.counts if is_robot else self.track_counts
        if not is_robot and not self.settings.track_other_hedgehogs:
            self.counts[OUTCOME_IGNORED_ADDRESS] += 1
            return OUTCOME_IGNORED_ADDRESS
        reason = self.validator.check_content(sample)
        if reason is not None:
            counts[reason] += 1
            return reason
        receipt, stamp_ms = self._receipt_time(sample)
        if receipt is None:
            # Not this address's clock (yet): held out of every filter and the motion heading.
            counts[REASON_FOREIGN_CLOCK] += 1
            return REASON_FOREIGN_CLOCK
        reason = self.validator.check_order(sample.address, stamp_ms)
        if reason is not None:
            counts[reason] += 1
            return reason
        t_meas = receipt - self.settings.latency_s
        if not is_robot:
            result = self.tracks.add_fix(sample.address, t_meas, sample.x_m, sample.y_m)
            if not result.accepted:
                self.track_counts[result.reason] += 1
                return result.reason
            self.track_counts[OUTCOME_TRACK] += 1
            return OUTCOME_TRACK
        return self._robot_fix(sample, t_meas)

    def add_twist(self, t: float, v_long: float, v_lat: float, omega: float,
                  std: Sequence[float], measured: bool = True) -> bool:
        """Body twist (odometry, or ``measured=False`` for a command); ignored until the first
        fix initialised the EKF. Only measured twists feed the motion heading: a displacement
        counts there only when the wheels confirm it."""
        if measured:
            self.motion.add_twist(t, v_long, v_lat, omega)
        if not self.ekf.initialized:
            return False
        if self.ekf.add_twist(t, v_long, v_lat, omega, std):
            self.counts['twist'] += 1
            return True
        self.counts['twist_too_old'] += 1
        return False

    def add_heading(self, t: float, theta: float, std: Optional[float] = None) -> bool:
        """External heading (IMU fusion yaw, radians); gated like a fix."""
        if not self.ekf.initialized:
            return False
        return self._heading_measurement(t, theta, std)

    def _heading_measurement(self, t: float, theta: float, std: Optional[float] = None) -> bool:
        result = self.ekf.add_heading(t, theta, std)
        if result.accepted:
            self._heading_reinit.accepted()
            self.counts['heading_fix'] += 1
            return True
        self.counts[result.reason] += 1
        if result.reason == REASON_OUTLIER and self._heading_reinit.rejected(
                t, math.cos(theta), math.sin(theta)):
            self.ekf.reset_heading(t, theta, self.ekf.settings.heading_std_rad)
            self.counts['heading_reset_from_sensor'] += 1
            LOG.warning('hedge_bridge: %d consistent heading measurements disagreed with the '
                        'estimate: heading reset to %.3f rad', self._heading_reinit.required,
                        theta)
        return False

    # ---------------------------------------------------------------- outputs
    def is_stale(self, now: float) -> bool:
        return self.last_valid_fix_s is None or now - self.last_valid_fix_s > \
            self.settings.stale_timeout_s

    def fix_age(self, now: float) -> float:
        return math.inf if self.last_valid_fix_s is None else now - self.last_valid_fix_s

    def robot_estimate(self, t: float) -> Optional[Tuple[np.ndarray, np.ndarray]]:
        if not self.ekf.initialized:
            return None
        return self.ekf.state_at(t)

    # ---------------------------------------------------------------- internals
    def _receipt_time(self, sample: HedgeSample) -> Tuple[Optional[float], int]:
        """(de-jittered receipt time or None when the clock sync holds the sample out,
        device timestamp with counter wraps removed, in the sample's units)."""
        if not self.settings.use_device_timestamps:
            return sample.receipt_time_s, int(sample.timestamp_ms)
        unit = sample.timestamp_unit_s
        verdict = self.clock.classify(sample.address, sample.timestamp_ms * unit,
                                      sample.receipt_time_s, DEVICE_COUNTER_WRAP * unit)
        if verdict.status == CLOCK_FOREIGN:
            return None, int(sample.timestamp_ms)
        if verdict.status == CLOCK_RESET:
            # A new device clock: its timestamps start over, so does their order check.
            self.validator.forget(sample.address)
            LOG.warning('hedge_bridge: device clock of hedgehog %d restarted: re-synchronised '
                        '(estimate kept)', sample.address)
        return verdict.receipt_time_s, int(round(verdict.device_time_s / unit))

    def _pair_heading(self, sample: HedgeSample) -> Optional[float]:
        if self.settings.heading_source != HEADING_PAIR_ANGLE or sample.angle_deg is None:
            return None
        return wrap_angle(math.radians(sample.angle_deg - self.settings.pair_angle_offset_deg))

    def _robot_fix(self, sample: HedgeSample, t_meas: float) -> str:
        offset = self.robot_offsets[sample.address]
        heading = self._pair_heading(sample)
        rx = sample.receipt_time_s
        self.motion.add_fix(t_meas, sample.x_m, sample.y_m, offset)
        if not self.ekf.initialized:
            yaw = self.settings.initial_yaw_rad if heading is None else heading
            yaw_std = self.settings.initial_yaw_std_rad if heading is None else \
                self.ekf.settings.heading_std_rad
            self.ekf.initialize_from_fix(t_meas, sample.x_m, sample.y_m, offset, yaw, yaw_std)
            self.last_valid_fix_s = rx
            self.counts[OUTCOME_INITIALISED] += 1
            LOG.info('hedge_bridge: robot estimate initialised at (%.3f, %.3f) m, yaw %.3f rad '
                     'from hedgehog %d', sample.x_m, sample.y_m, yaw, sample.address)
            return OUTCOME_INITIALISED
        if self.is_stale(rx):
            # After a long gap the prediction may be far off: trust the first valid fix again.
            self.ekf.relocate(t_meas, sample.x_m, sample.y_m, offset)
            self.last_valid_fix_s = rx
            self.counts['relocated_after_stale'] += 1
            self._reinit.accepted()
            return OUTCOME_REINITIALISED
        if self._heading_contradicted(t_meas):
            theta = self.motion.heading_at(t_meas)
            self.ekf.relocate(t_meas, sample.x_m, sample.y_m, offset, theta,
                              self.settings.heading_reset_std_rad)
            self.motion.clear()
            self._reinit.accepted()
            self.last_valid_fix_s = rx
            self.counts['heading_reset_from_motion'] += 1
            LOG.warning('hedge_bridge: the motion says the heading is %.2f rad, the estimate '
                        'disagreed by more than %.2f rad: heading reset', theta,
                        self.settings.heading_reset_rad)
            return OUTCOME_REINITIALISED
        if heading is not None:
            # First, so that a heading reset can rescue the position fixes it would spoil.
            self._heading_measurement(t_meas, heading)
        result = self.ekf.add_position(t_meas, sample.x_m, sample.y_m, offset)
        if not result.accepted:
            self.counts[result.reason] += 1
            # Compare base_link positions, so the fixes of a pair's two hedgehogs agree.
            yaw = self.ekf.state_at(t_meas)[0][ITH]
            c, s = math.cos(yaw), math.sin(yaw)
            bx = sample.x_m - (c * offset[0] - s * offset[1])
            by = sample.y_m - (s * offset[0] + c * offset[1])
            if result.reason == REASON_OUTLIER and self._reinit.rejected(t_meas, bx, by):
                self.ekf.relocate(t_meas, sample.x_m, sample.y_m, offset)
                self.last_valid_fix_s = rx
                self.counts[OUTCOME_REINITIALISED] += 1
                LOG.warning('hedge_bridge: %d consistent fixes disagreed with the estimate: '
                            're-initialised at (%.3f, %.3f) m', self._reinit.required,
                            sample.x_m, sample.y_m)
                return OUTCOME_REINITIALISED
            return result.reason
        self._reinit.accepted()
        self.last_valid_fix_s = rx
        self.counts[OUTCOME_ROBOT] += 1
        return OUTCOME_ROBOT

    def _heading_contradicted(self, t: float) -> bool:
        """True once the motion heading disagreed strongly on enough consecutive fixes."""
        if not (self.settings.heading_from_motion
                and self.settings.heading_source == HEADING_MOTION):
            return False
        theta = self.motion.heading_at(t)
        if theta is None:
            self._heading_votes = 0
            return False
        estimate = self.ekf.state_at(t)[0][ITH]
        if abs(wrap_angle(estimate - theta)) <= self.settings.heading_reset_rad:
            self._heading_votes = 0
            return False
        self._heading_votes += 1
        if self._heading_votes >= self.settings.heading_reset_confirmations:
            self._heading_votes = 0
            return True
        return False

    def drop_silent_tracks(self, now: float) -> List[int]:
        """Forget the tracks of hedgehogs silent for longer than the track timeout, with their
        validation and clock-sync state (a hedgehog that reports again starts afresh); returns
        their addresses."""
        dropped = self.tracks.drop_silent(now)
        for address in dropped:
            self.validator.forget(address)
            self.clock.forget(address)
        return dropped

    def track_addresses(self) -> List[int]:
        return sorted(self.tracks.tracks)

    def heading_std(self, t: float) -> float:
        est = self.robot_estimate(t)
        return math.inf if est is None else math.sqrt(est[1][ITH, ITH])
