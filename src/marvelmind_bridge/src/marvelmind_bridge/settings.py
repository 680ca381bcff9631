"""Node settings of marvelmind_bridge (hedge_bridge, hedge_serial, sim_hedgehogs): every private
parameter once, with type, unit, accepted range and meaning; the defaults live in the package's
config YAML files (``DEFAULTS``), the single source of defaults.

The component settings of the ROS-free core (IngestSettings, EkfSettings, CvSettings,
MotionHeadingSettings, ClockSyncSettings, SampleValidator, SimConfig) are built from these, so a
node never runs with a default that is not in its YAML.
"""
import math
from dataclasses import dataclass
from typing import List

from mecanum_common.settings import NodeSettings, ParameterError, setting

from marvelmind_bridge.estimation.clock_sync import ClockSyncSettings
from marvelmind_bridge.estimation.cv_filter import CvSettings
from marvelmind_bridge.estimation.ekf import EkfSettings
from marvelmind_bridge.estimation.ingest import HEADING_SOURCES, IngestSettings
from marvelmind_bridge.estimation.motion_heading import MotionHeadingSettings
from marvelmind_bridge.estimation.validation import SampleValidator
from marvelmind_bridge.hedgehogs import parse_robot_hedgehogs
from marvelmind_bridge.sim.hedge_sim import SimConfig

DRIVER_TOPICS = ('hedge_pos_ang', 'hedge_pos_a', 'hedge_pos')
ACCEPTED_BAUD_RATES = (4800, 9600, 19200, 38400, 57600, 115200, 230400, 460800, 500000, 576000,
                       921600, 1000000, 1152000, 1500000, 2000000)
ROBOT_HEDGEHOGS_ACCEPTED = ('a non-empty list of {address: 1..255, offset_x_m, offset_y_m '
                            '(-2 .. 2 m)} with distinct addresses')


def _robot_hedgehogs_ok(value):
    try:
        parse_robot_hedgehogs(value)
    except ValueError:
        return False
    return True


def _robot_hedgehogs_setting(doc):
    return setting('m', doc, accepted=ROBOT_HEDGEHOGS_ACCEPTED, check=_robot_hedgehogs_ok)


@dataclass
class HedgeBridgeSettings(NodeSettings):
    """Private parameters of hedge_bridge (README "hedge_bridge")."""
    DEFAULTS = (('marvelmind_bridge', 'config/bridge.yaml'),)

    robot_hedgehogs: list = _robot_hedgehogs_setting(
        "the robot's hedgehog(s) and their mounting points in base_link")
    topics: List[str] = setting(doc='driver topics to read (relative names)',
                                choices=DRIVER_TOPICS,
                                check=lambda v: len(v) >= 1,
                                accepted='a non-empty subset of %s' % ', '.join(DRIVER_TOPICS))
    hedge_pos_address: int = setting('-', 'address assumed for hedge_pos (it carries none)',
                                     low=0, high=255)
    latency_s: float = setting('s', 'emission -> receipt of a fix', low=0.0, high=5.0)
    use_device_timestamps: bool = setting(doc='de-jitter receipt stamps with the device clock')
    clock_sync_window_s: float = setting('s', 'window of receipt - device time', low=0.0,
                                         high=3600.0, low_open=True)
    clock_sync_max_delay_s: float = setting(
        's', 'samples this much later than usual do not fit the clock model', low=0.0, high=60.0,
        low_open=True)
    clock_sync_quantile: float = setting('-', 'low quantile of receipt - device time taken as '
                                         'offset', low=0.0, high=0.9)
    clock_jump_confirmations: int = setting(
        '-', 'consecutive samples of one new consistent clock that re-synchronise the address',
        low=1, high=1000)
    clock_confirm_s: float = setting(
        's', '... spanning at least this long (receipt time)', low=0.0, high=60.0)
    heading_source: str = setting(doc='where the heading comes from', choices=HEADING_SOURCES)
    pair_angle_offset_deg: float = setting('deg', 'hedge_pos_ang.angle reported at yaw 0',
                                           low=-360.0, high=360.0)
    imu_yaw_offset_rad: float = setting('rad', 'added to the hedge_imu_fusion yaw',
                                        low=-2 * math.pi, high=2 * math.pi)
    initial_yaw: float = setting('rad', 'heading until motion makes it observable',
                                 low=-2 * math.pi, high=2 * math.pi)
    initial_yaw_std_rad: float = setting('rad', 'trust in initial_yaw', low=1e-3, high=10.0)
    heading_from_motion: bool = setting(doc='reset a grossly wrong heading from the driven path')
    heading_reset_rad: float = setting('rad', 'motion heading disagreement that resets',
                                       low=0.05, high=math.pi)
    heading_reset_confirmations: int = setting('-', 'consecutive fixes showing it', low=1,
                                               high=100)
    heading_reset_std_rad: float = setting('rad', 'heading std after a reset', low=1e-3,
                                           high=10.0)
    motion_window_s: float = setting('s', 'window of fixes compared with odometry', low=0.0,
                                     high=60.0, low_open=True)
    motion_min_distance_m: float = setting('m', 'driven chord needed for a motion heading',
                                           low=0.0, high=10.0, low_open=True)
    motion_max_odometry_age_s: float = setting(
        's', 'a fix counts for the motion heading only with a twist this recent', low=0.0,
        high=10.0, low_open=True)
    position_std_m: float = setting('m', 'fix noise per axis', low=0.0, high=10.0, low_open=True)
    heading_std_rad: float = setting('rad', 'paired-angle / IMU heading noise', low=0.0,
                                     high=10.0, low_open=True)
    accel_std_m_s2: float = setting('m/s^2', 'EKF white linear acceleration noise', low=0.0,
                                    high=100.0, low_open=True)
    angular_accel_std_rad_s2: float = setting('rad/s^2', 'EKF white angular acceleration noise',
                                              low=0.0, high=100.0, low_open=True)
    pose_process_std: List[float] = setting('m, m, rad per sqrt(s)', 'extra pose random walk',
                                            length=3, low=0.0, high=10.0)
    gate_chi2: float = setting('-', 'Mahalanobis^2 gate of a fix', low=0.0, high=1e6,
                               low_open=True)
    history_s: float = setting('s', 'replay buffer (> latency_s)', low=0.0, high=30.0,
                               low_open=True)
    reinit_after_rejections: int = setting('-', 'consistent gated-out fixes that re-initialise',
                                           low=1, high=1000)
    reinit_consistency_m: float = setting('m', 'how close successive rejected fixes must be',
                                          low=0.0, high=10.0, low_open=True)
    max_speed_m_s: float = setting('m/s', 'fastest plausible hedgehog motion', low=0.0,
                                   high=20.0, low_open=True)
    stale_timeout_s: float = setting('s', 'no valid fix this long: stale', low=0.01, high=600.0)
    arena: List[float] = setting('m', 'x_min, x_max, y_min, y_max (map frame)', length=4,
                                 low=-1e4, high=1e4)
    arena_margin_m: float = setting('m', 'fixes outside arena + margin are dropped', low=0.0,
                                    high=100.0)
    timestamp_reset_after: int = setting('-', 'consecutive backwards timestamps accepted as a '
                                         'device clock restart', low=1, high=1000)
    odom_topic: str = setting(doc='nav_msgs/Odometry, twist in base_link')
    cmd_vel_topic: str = setting(doc='used as twist when /odom is silent')
    odom_timeout_s: float = setting('s', '/odom older than this: use /cmd_vel', low=0.0,
                                    high=60.0, low_open=True)
    odom_velocity_std: List[float] = setting('m/s, m/s, rad/s', 'noise of the /odom twist',
                                             length=3, low=1e-6, high=10.0)
    cmd_vel_velocity_std: List[float] = setting('m/s, m/s, rad/s', 'noise of the commanded twist',
                                                length=3, low=1e-6, high=10.0)
    rate_hz: float = setting('Hz', '/robot/odometry, /robot/pose, tf rate', low=0.0, high=1000.0,
                             low_open=True)
    hedgehogs_rate_hz: float = setting('Hz', '/hedgehogs/odometry rate per track', low=0.0,
                                       high=1000.0, low_open=True)
    diagnostics_rate_hz: float = setting('Hz', '/diagnostics rate', low=0.0, high=100.0,
                                         low_open=True)
    warn_throttle_s: float = setting('s', 'at most one warning per reason per this long',
                                     low=0.0, high=3600.0)
    track_other_hedgehogs: bool = setting(doc='constant-velocity tracks for every other address')
    track_accel_std_m_s2: float = setting('m/s^2', 'CV white acceleration noise', low=0.0,
                                          high=100.0, low_open=True)
    track_position_std_m: float = setting('m', 'track fix noise per axis', low=0.0, high=10.0,
                                          low_open=True)
    track_gate_chi2: float = setting('-', 'Mahalanobis^2 gate of a track fix', low=0.0,
                                     high=1e6, low_open=True)
    track_reinit_after_rejections: int = setting('-', 'consistent gated-out fixes that restart '
                                                 'a track', low=1, high=1000)
    track_max_speed_m_s: float = setting('m/s', 'fastest plausible obstacle', low=0.0,
                                         high=20.0, low_open=True)
    track_timeout_s: float = setting('s', 'silent track dropped after this', low=0.0,
                                     high=600.0, low_open=True)
    map_frame: str = setting(doc='frame of the estimates')
    odom_frame: str = setting(doc='odometry frame (tf map -> odom)')
    base_frame: str = setting(doc='child frame of /robot/odometry')
    publish_tf: bool = setting(doc='broadcast tf map -> odom (needs /odom poses)')

    def check(self, namespace=''):
        if self.history_s <= self.latency_s:
            raise ParameterError('history_s', self.history_s, 'a value > latency_s = %r, so a '
                                 'delayed fix still finds its place in the replay buffer'
                                 % self.latency_s, namespace)
        x_min, x_max, y_min, y_max = self.arena
        if x_min >= x_max or y_min >= y_max:
            raise ParameterError('arena', self.arena, '[x_min, x_max, y_min, y_max] with '
                                 'min < max', namespace)

    # ------------------------------------------------------------ component settings
    def ingest_settings(self) -> IngestSettings:
        return IngestSettings(
            robot_hedgehogs=parse_robot_hedgehogs(self.robot_hedgehogs),
            latency_s=self.latency_s, heading_source=self.heading_source,
            pair_angle_offset_deg=self.pair_angle_offset_deg, initial_yaw_rad=self.initial_yaw,
            initial_yaw_std_rad=self.initial_yaw_std_rad,
            reinit_after_rejections=self.reinit_after_rejections,
            reinit_consistency_m=self.reinit_consistency_m, max_speed_m_s=self.max_speed_m_s,
            stale_timeout_s=self.stale_timeout_s,
            track_other_hedgehogs=self.track_other_hedgehogs,
            use_device_timestamps=self.use_device_timestamps,
            heading_from_motion=self.heading_from_motion,
            heading_reset_rad=self.heading_reset_rad,
            heading_reset_confirmations=self.heading_reset_confirmations,
            heading_reset_std_rad=self.heading_reset_std_rad)

    def ekf_settings(self) -> EkfSettings:
        return EkfSettings(
            accel_std_m_s2=self.accel_std_m_s2,
            angular_accel_std_rad_s2=self.angular_accel_std_rad_s2,
            pose_process_std=tuple(self.pose_process_std), position_std_m=self.position_std_m,
            heading_std_rad=self.heading_std_rad, gate_chi2=self.gate_chi2,
            history_s=self.history_s)

    def track_settings(self) -> CvSettings:
        return CvSettings(
            accel_std_m_s2=self.track_accel_std_m_s2, position_std_m=self.track_position_std_m,
            gate_chi2=self.track_gate_chi2,
            reinit_after_rejections=self.track_reinit_after_rejections,
            max_speed_m_s=self.track_max_speed_m_s, timeout_s=self.track_timeout_s)

    def motion_settings(self) -> MotionHeadingSettings:
        return MotionHeadingSettings(window_s=self.motion_window_s,
                                     min_distance_m=self.motion_min_distance_m,
                                     max_odometry_age_s=self.motion_max_odometry_age_s)

    def clock_settings(self) -> ClockSyncSettings:
        return ClockSyncSettings(window_s=self.clock_sync_window_s,
                                 jump_threshold_s=self.clock_sync_max_delay_s,
                                 quantile=self.clock_sync_quantile,
                                 jump_confirmations=self.clock_jump_confirmations,
                                 confirm_s=self.clock_confirm_s)

    def validator(self) -> SampleValidator:
        return SampleValidator(self.arena, self.arena_margin_m, self.timestamp_reset_after)


@dataclass
class HedgeSerialSettings(NodeSettings):
    """Private parameters of hedge_serial (README "hedge_serial")."""
    DEFAULTS = (('marvelmind_bridge', 'config/hedge_serial.yaml'),)

    port: str = setting(doc='serial device of the hedgehog or modem', check=bool,
                        accepted='a non-empty device path, e.g. /dev/ttyACM0')
    baud: int = setting('bit/s', 'baud rate (ignored by the USB virtual COM port)',
                        choices=ACCEPTED_BAUD_RATES)
    publish_latency: bool = setting(doc='also publish hedge_latency')
    reconnect_interval_s: float = setting('s', 'pause between attempts to (re)open the port',
                                          low=0.05, high=60.0)
    diagnostics_period_s: float = setting('s', 'period of the /diagnostics status', low=0.1,
                                          high=60.0)
    stale_timeout_s: float = setting('s', 'WARN when the open port delivered no valid frame '
                                     'this long', low=0.1, high=600.0)
    ack_waypoints: bool = setting(doc='acknowledge waypoint requests')


@dataclass
class SimHedgehogsSettings(NodeSettings):
    """Private parameters of sim_hedgehogs (README "sim_hedgehogs")."""
    DEFAULTS = (('marvelmind_bridge', 'config/sim_hedgehogs.yaml'),)

    robot_hedgehogs: list = _robot_hedgehogs_setting(
        "mounting point(s) in base_link; must match hedge_bridge's")
    total_rate_hz: float = setting('Hz', 'system update rate shared round-robin (TDMA)',
                                   low=0.05, high=200.0)
    latency_s: float = setting('s', 'emission -> publication', low=0.0, high=5.0)
    noise_enabled: bool = setting(doc='Gaussian noise on the fixes')
    noise_std_m: float = setting('m', 'noise per axis', low=0.0, high=1.0)
    dropouts_enabled: bool = setting(doc='samples with flags bit 0 set')
    dropout_probability: float = setting('-', 'per sample', low=0.0, high=1.0)
    outliers_enabled: bool = setting(doc='occasional jumps')
    outlier_probability: float = setting('-', 'per sample', low=0.0, high=1.0)
    outlier_min_m: float = setting('m', 'smallest outlier jump', low=0.0, high=100.0)
    outlier_max_m: float = setting('m', 'largest outlier jump (>= outlier_min_m)', low=0.0,
                                   high=100.0)
    seed: int = setting('-', 'random generator seed', low=0, high=2 ** 31 - 1)
    device_clock_start_ms: int = setting('ms', 'device clock at the first slot', low=0,
                                         high=2 ** 31 - 1)
    reboot_at_s: float = setting('s', 'restart the robot hedgehogs\' device clock this long after '
                                 'the first slot (a hedgehog reboot); 0 = never', low=0.0,
                                 high=1e6)
    reboot_clock_start_ms: int = setting('ms', 'device clock right after that reboot', low=0,
                                         high=2 ** 31 - 1)
    hedgehog_height_m: float = setting('m', 'z reported', low=-10.0, high=10.0)
    pair_angle_enabled: bool = setting(doc='fill hedge_pos_ang.angle with the robot heading')
    pair_angle_offset_deg: float = setting('deg', 'angle reported at yaw 0', low=-360.0,
                                           high=360.0)
    mark_other_hedgehogs: bool = setting(doc='flags bit 6 on non-robot samples')
    ground_truth_timeout_s: float = setting('s', 'a hedgehog without ground truth this long '
                                            'leaves the TDMA cycle', low=0.0, high=60.0,
                                            low_open=True)
    tick_rate_hz: float = setting('Hz', 'internal scheduling tick', low=1.0, high=2000.0)
    ground_truth_topic: str = setting(doc='nav_msgs/Odometry of the robot')
    obstacle_topic: str = setting(doc='nav_msgs/Odometry of the moving obstacles')
    silent_topic: str = setting(doc='std_msgs/UInt8MultiArray: the obstacle hedgehog addresses '
                                'that do not report now (the scenario player)')
    robots: dict = setting('m', 'a fleet: robot name (its namespace) -> its hedgehogs (like '
                           'robot_hedgehogs), replacing robot_hedgehogs; each robot\'s ground '
                           'truth is NAME/ground_truth_topic, its driver topics NAME/hedge_pos_ang '
                           '...; {} = one robot, topics in this node\'s namespace')

    def check(self, namespace=''):
        if self.outlier_max_m < self.outlier_min_m:
            raise ParameterError('outlier_max_m', self.outlier_max_m,
                                 '>= outlier_min_m = %r' % self.outlier_min_m, namespace)
        for name, hedgehogs in self.robots.items():
            try:
                parse_robot_hedgehogs(hedgehogs)
            except ValueError as error:
                raise ParameterError('robots.%s' % name, hedgehogs, '%s (%s)' % (
                    ROBOT_HEDGEHOGS_ACCEPTED, error), namespace)
        if self.robots and self.ground_truth_topic.startswith('/'):
            raise ParameterError('ground_truth_topic', self.ground_truth_topic,
                                 'a relative name with robots (resolved in each robot\'s '
                                 'namespace)', namespace)

    def fleet_robots(self):
        """robots as name -> [RobotHedgehog] (None without a fleet)."""
        return {str(name): parse_robot_hedgehogs(hedgehogs)
                for name, hedgehogs in self.robots.items()} or None

    def sim_config(self) -> SimConfig:
        return SimConfig(
            robot_hedgehogs=parse_robot_hedgehogs(self.robot_hedgehogs),
            total_rate_hz=self.total_rate_hz, latency_s=self.latency_s,
            noise_enabled=self.noise_enabled, noise_std_m=self.noise_std_m,
            dropouts_enabled=self.dropouts_enabled,
            dropout_probability=self.dropout_probability,
            outliers_enabled=self.outliers_enabled,
            outlier_probability=self.outlier_probability, outlier_min_m=self.outlier_min_m,
            outlier_max_m=self.outlier_max_m, seed=self.seed,
            device_clock_start_ms=self.device_clock_start_ms, reboot_at_s=self.reboot_at_s,
            reboot_clock_start_ms=self.reboot_clock_start_ms,
            hedgehog_height_m=self.hedgehog_height_m,
            pair_angle_enabled=self.pair_angle_enabled,
            pair_angle_offset_deg=self.pair_angle_offset_deg,
            mark_other_hedgehogs=self.mark_other_hedgehogs,
            ground_truth_timeout_s=self.ground_truth_timeout_s)
