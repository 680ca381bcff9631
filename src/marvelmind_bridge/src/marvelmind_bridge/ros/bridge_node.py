"""hedge_bridge: Marvelmind positions + wheel odometry -> robot pose estimate and hedgehog tracks.

ROS adapter around :class:`marvelmind_bridge.estimation.ingest.HedgeIngest`: subscribes the driver topics
(hedge_pos_ang / hedge_pos_a / hedge_pos, relative names), /odom (or /cmd_vel when no odometry
arrives) and optionally hedge_imu_fusion; publishes /robot/odometry, /robot/pose, tf map -> odom,
/hedgehogs/odometry and /diagnostics. See README.md for every parameter.
"""
import os

# OpenBLAS worker threads busy-wait between the filter's tiny matrix products and burn a
# core each in a multi-threaded rospy node; set before numpy is first imported.
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
os.environ.setdefault('OMP_NUM_THREADS', '1')

import math
import sys
import threading

import numpy as np
import rospy
import tf2_ros
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseWithCovarianceStamped, TransformStamped, Twist
from nav_msgs.msg import Odometry

from marvelmind_nav.msg import hedge_imu_fusion, hedge_pos, hedge_pos_a, hedge_pos_ang

from marvelmind_bridge.ros import bridge_params as P
from marvelmind_bridge.estimation.clock_sync import ClockSyncSettings
from marvelmind_bridge.estimation.cv_filter import CvSettings
from marvelmind_bridge.estimation.ekf import EkfSettings, IX, IY, ITH, IVL, IVT, IW
from marvelmind_bridge.estimation.ingest import HEADING_IMU_FUSION, HEADING_SOURCES, HedgeIngest, IngestSettings
from marvelmind_bridge.estimation.motion_heading import MotionHeadingSettings
from marvelmind_bridge.estimation.validation import HedgeSample, REJECTION_REASONS, SampleValidator

TOPIC_TYPES = {'hedge_pos_ang': hedge_pos_ang, 'hedge_pos_a': hedge_pos_a, 'hedge_pos': hedge_pos}
UNOBSERVED_VARIANCE = 1e3   # z, roll, pitch (and their rates) are not estimated by a planar filter


def yaw_from_quaternion(q) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def planar_covariance(cov3: np.ndarray) -> list:
    """6x6 row-major covariance (x, y, z, roll, pitch, yaw) from a (x, y, yaw) 3x3 block."""
    full = np.diag([0.0, 0.0, UNOBSERVED_VARIANCE, UNOBSERVED_VARIANCE, UNOBSERVED_VARIANCE, 0.0])
    idx = [0, 1, 5]
    for i in range(3):
        for j in range(3):
            full[idx[i], idx[j]] = cov3[i, j]
    return full.flatten().tolist()


class HedgeBridgeNode:
    def __init__(self, ingest: HedgeIngest, opts: dict):
        self.ingest = ingest
        self.opts = opts
        self.lock = threading.Lock()
        self.start_time = rospy.Time.now()
        self.last_odom_rx = None
        self.last_cmd_rx = None
        self.odom_pose = None       # (stamp_s, x, y, yaw) of the latest /odom
        self.bad_input = {'odometry': 0, 'cmd_vel': 0, 'imu_fusion': 0}
        self.published = 0
        self._last_warn = {}
        self.pub_odom = rospy.Publisher('/robot/odometry', Odometry, queue_size=10)
        self.pub_pose = rospy.Publisher('/robot/pose', PoseWithCovarianceStamped, queue_size=10)
        self.pub_tracks = rospy.Publisher('/hedgehogs/odometry', Odometry, queue_size=50)
        self.pub_diag = rospy.Publisher('/diagnostics', DiagnosticArray, queue_size=5)
        self.tf_broadcaster = tf2_ros.TransformBroadcaster() if opts['publish_tf'] else None
        for topic in opts['topics']:
            rospy.Subscriber(topic, TOPIC_TYPES[topic], self._on_hedge, callback_args=topic,
                             queue_size=100)
        rospy.Subscriber(opts['odom_topic'], Odometry, self._on_odom, queue_size=50)
        rospy.Subscriber(opts['cmd_vel_topic'], Twist, self._on_cmd_vel, queue_size=10)
        if ingest.settings.heading_source == HEADING_IMU_FUSION:
            rospy.Subscriber('hedge_imu_fusion', hedge_imu_fusion, self._on_imu, queue_size=50)
        self._timers = [
            rospy.Timer(rospy.Duration(1.0 / opts['rate_hz']), self._guarded(self._on_publish)),
            rospy.Timer(rospy.Duration(1.0 / opts['hedgehogs_rate_hz']),
                        self._guarded(self._on_tracks)),
            rospy.Timer(rospy.Duration(1.0 / opts['diagnostics_rate_hz']),
                        self._guarded(self._on_diagnostics))]

    # ---------------------------------------------------------------- helpers
    def _warn(self, key, text):
        """Throttled per reason, so one noisy reason does not hide another."""
        now = rospy.Time.now().to_sec()
        last = self._last_warn.get(key)
        if last is None or now - last >= self.opts['warn_throttle_s'] or now < last:
            self._last_warn[key] = now
            rospy.logwarn('hedge_bridge: %s' % text)

    def _guarded(self, callback):
        """An exception in a rospy.Timer callback ends that timer's thread for good: log instead."""
        def run(event):
            try:
                callback(event)
            except Exception as exc:
                self._warn('timer_' + callback.__name__, '%s failed: %r' % (callback.__name__, exc))
        return run

    # ---------------------------------------------------------------- callbacks
    def _on_hedge(self, msg, topic):
        try:
            receipt = rospy.Time.now().to_sec()
            address = getattr(msg, 'address', self.opts['hedge_pos_address'])
            angle = getattr(msg, 'angle', None)
            # Upstream converts 1/64 s stamps (flags bit 1 clear, firmware < V5.20) to ms for
            # hedge_pos and hedge_pos_a but not for hedge_pos_ang.
            unit = 1.0 / 64.0 if (topic == 'hedge_pos_ang' and not msg.flags & 0x02) else 0.001
            sample = HedgeSample(int(address), int(msg.timestamp_ms), float(msg.x_m),
                                 float(msg.y_m), float(msg.z_m), int(msg.flags), receipt,
                                 None if angle is None else float(angle), unit)
            with self.lock:
                outcome = self.ingest.add_sample(sample)
            if outcome in REJECTION_REASONS:
                counts = self.ingest.counts if sample.address in self.ingest.robot_offsets \
                    else self.ingest.track_counts
                self._warn(outcome, 'rejected %s sample of hedgehog %d on %s (%s, %d so far)'
                           % (outcome, sample.address, topic,
                              '(%.3f, %.3f) m flags 0x%02x' % (sample.x_m, sample.y_m,
                                                             sample.flags),
                              counts[outcome]))
        except Exception as exc:   # never die on input
            self._warn('exception', 'could not process %s message: %r' % (topic, exc))

    def _on_odom(self, msg: Odometry):
        try:
            self._handle_odom(msg)
        except Exception as exc:   # never die on input
            self._warn('odom_exception', 'could not process /odom: %r' % (exc,))

    def _handle_odom(self, msg: Odometry):
        tw, p, q = msg.twist.twist, msg.pose.pose.position, msg.pose.pose.orientation
        values = (tw.linear.x, tw.linear.y, tw.angular.z, p.x, p.y, q.x, q.y, q.z, q.w)
        if not all(math.isfinite(v) for v in values):
            self.bad_input['odometry'] += 1
            self._warn('odometry', 'non-finite /odom message ignored (%d so far)'
                       % self.bad_input['odometry'])
            return
        now = rospy.Time.now().to_sec()
        stamp = msg.header.stamp.to_sec() if not msg.header.stamp.is_zero() else now
        self.last_odom_rx = now
        self.odom_pose = (stamp, p.x, p.y, yaw_from_quaternion(q))
        with self.lock:
            self.ingest.add_twist(stamp, tw.linear.x, tw.linear.y, tw.angular.z,
                                  self.opts['odom_velocity_std'])

    def _on_cmd_vel(self, msg: Twist):
        values = (msg.linear.x, msg.linear.y, msg.angular.z)
        if not all(math.isfinite(v) for v in values):
            self.bad_input['cmd_vel'] += 1
            self._warn('cmd_vel', 'non-finite /cmd_vel ignored')
            return
        now = rospy.Time.now().to_sec()
        self.last_cmd_rx = now
        if self._odometry_alive(now):
            return
        with self.lock:
            self.ingest.add_twist(now, *values, self.opts['cmd_vel_velocity_std'])

    def _on_imu(self, msg):
        q = np.array([msg.qw, msg.qx, msg.qy, msg.qz])
        if not np.all(np.isfinite(q)) or np.linalg.norm(q) < 0.5:
            self.bad_input['imu_fusion'] += 1
            self._warn('imu_fusion', 'unusable hedge_imu_fusion quaternion ignored')
            return
        w, x, y, z = q / np.linalg.norm(q)
        yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
        with self.lock:
            self.ingest.add_heading(rospy.Time.now().to_sec(),
                                    yaw + self.opts['imu_yaw_offset_rad'])

    def _odometry_alive(self, now):
        return self.last_odom_rx is not None and now - self.last_odom_rx <= \
            self.opts['odom_timeout_s']

    # ---------------------------------------------------------------- outputs
    def _on_publish(self, _event):
        stamp = rospy.Time.now()
        now = stamp.to_sec()
        with self.lock:
            if self.ingest.is_stale(now):
                return    # no fresh-looking estimate while stale; diagnostics says ERROR
            x, Pm = self.ingest.robot_estimate(now)
            at_odom = None
            if self.odom_pose is not None:
                at_odom = self.ingest.robot_estimate(self.odom_pose[0])[0]
        o = self.opts
        odom = Odometry()
        odom.header.stamp = stamp
        odom.header.frame_id = o['map_frame']
        odom.child_frame_id = o['base_frame']
        pose = odom.pose.pose
        pose.position.x, pose.position.y = float(x[IX]), float(x[IY])
        pose.orientation.z = math.sin(x[ITH] / 2.0)
        pose.orientation.w = math.cos(x[ITH] / 2.0)
        odom.pose.covariance = planar_covariance(Pm[np.ix_([IX, IY, ITH], [IX, IY, ITH])])
        odom.twist.twist.linear.x, odom.twist.twist.linear.y = float(x[IVL]), float(x[IVT])
        odom.twist.twist.angular.z = float(x[IW])
        odom.twist.covariance = planar_covariance(Pm[np.ix_([IVL, IVT, IW], [IVL, IVT, IW])])
        self.pub_odom.publish(odom)
        msg = PoseWithCovarianceStamped()
        msg.header = odom.header
        msg.pose = odom.pose
        self.pub_pose.publish(msg)
        self.published += 1
        if self.tf_broadcaster is not None and at_odom is not None:
            self._publish_map_to_odom(stamp, at_odom)

    def _publish_map_to_odom(self, stamp, est):
        """map->odom such that map->odom->base_link equals the estimate at the odometry's time."""
        _, xo, yo, yaw_o = self.odom_pose
        yaw = est[ITH] - yaw_o
        c, s = math.cos(yaw), math.sin(yaw)
        t = TransformStamped()
        t.header.stamp = stamp
        t.header.frame_id = self.opts['map_frame']
        t.child_frame_id = self.opts['odom_frame']
        t.transform.translation.x = float(est[IX] - (c * xo - s * yo))
        t.transform.translation.y = float(est[IY] - (s * xo + c * yo))
        t.transform.rotation.z = math.sin(yaw / 2.0)
        t.transform.rotation.w = math.cos(yaw / 2.0)
        self.tf_broadcaster.sendTransform(t)

    def _on_tracks(self, _event):
        stamp = rospy.Time.now()
        now = stamp.to_sec()
        with self.lock:
            dropped = self.ingest.tracks.drop_silent(now)
            for address in dropped:
                self.ingest.validator.forget(address)
                self.ingest.clock.forget(address)
            states = [(a, tr.predict_to(now)) for a, tr in self.ingest.tracks.tracks.items()]
        for address in dropped:
            rospy.loginfo('hedge_bridge: hedgehog %d silent for more than %.1f s: track dropped'
                          % (address, self.ingest.tracks.settings.timeout_s))
        for address, (x, Pm) in states:
            msg = Odometry()
            msg.header.stamp = stamp
            msg.header.frame_id = self.opts['map_frame']
            msg.child_frame_id = 'hedgehog_%d' % address
            msg.pose.pose.position.x, msg.pose.pose.position.y = float(x[0]), float(x[1])
            msg.pose.pose.orientation.w = 1.0
            pos = np.zeros((3, 3))
            pos[:2, :2] = Pm[:2, :2]
            pos[2, 2] = UNOBSERVED_VARIANCE
            msg.pose.covariance = planar_covariance(pos)
            msg.twist.twist.linear.x, msg.twist.twist.linear.y = float(x[2]), float(x[3])
            vel = np.zeros((3, 3))
            vel[:2, :2] = Pm[2:, 2:]
            vel[2, 2] = UNOBSERVED_VARIANCE
            msg.twist.covariance = planar_covariance(vel)
            self.pub_tracks.publish(msg)

    def _on_diagnostics(self, _event):
        stamp = rospy.Time.now()
        now = stamp.to_sec()
        with self.lock:
            ing = self.ingest
            age = ing.fix_age(now)
            est = ing.robot_estimate(now)
            counts = dict(ing.counts)
            track_counts = dict(ing.track_counts)
            tracks = ing.track_addresses()
        robot = DiagnosticStatus(name='hedge_bridge: robot localisation', hardware_id='marvelmind')
        if est is None:
            waited = (stamp - self.start_time).to_sec()
            robot.level = DiagnosticStatus.ERROR if waited > ing.settings.stale_timeout_s \
                else DiagnosticStatus.WARN
            robot.message = 'no valid fix from robot hedgehog(s) %s yet' % sorted(ing.robot_offsets)
        elif age > ing.settings.stale_timeout_s:
            robot.level = DiagnosticStatus.ERROR
            robot.message = ('stale: no valid Marvelmind fix for %.1f s, estimate not published'
                             % age)
        else:
            robot.level = DiagnosticStatus.OK
            robot.message = 'tracking'
        source = 'odom' if self._odometry_alive(now) else (
            'cmd_vel' if self.last_cmd_rx is not None and now - self.last_cmd_rx < 1.0 else 'none')
        values = [('last_fix_age_s', '%.3f' % age), ('twist_source', source),
                  ('published_estimates', self.published)]
        if est is not None:
            x, Pm = est
            values += [('x_m', '%.3f' % x[IX]), ('y_m', '%.3f' % x[IY]),
                       ('yaw_rad', '%.3f' % x[ITH]),
                       ('position_std_m', '%.4f' % math.sqrt(max(Pm[IX, IX] + Pm[IY, IY], 0.0))),
                       ('yaw_std_rad', '%.4f' % math.sqrt(max(Pm[ITH, ITH], 0.0)))]
        values += sorted(counts.items())
        values.append(('device_clock_resets', ing.clock.resets))
        values += [('bad_%s' % k, v) for k, v in sorted(self.bad_input.items())]
        robot.values = [KeyValue(key=k, value=str(v)) for k, v in values]
        others = DiagnosticStatus(name='hedge_bridge: hedgehog tracks', hardware_id='marvelmind',
                                  level=DiagnosticStatus.OK,
                                  message='%d tracks: %s' % (len(tracks), tracks))
        others.values = [KeyValue(key=k, value=str(v)) for k, v in
                         [('tracks', ' '.join(map(str, tracks))),
                          ('dropped_tracks', ing.tracks.dropped)] + sorted(track_counts.items())]
        self.pub_diag.publish(DiagnosticArray(header=rospy.Header(stamp=stamp),
                                              status=[robot, others]))


def read_parameters():
    """Reads and validates every parameter once; raises ParameterError naming the culprit."""
    default_robot = [{'address': 5, 'offset_x_m': 0.0, 'offset_y_m': 0.0}]
    robot = P.get_robot_hedgehogs('robot_hedgehogs', default_robot)
    settings = IngestSettings(
        robot_hedgehogs=robot,
        latency_s=P.get_float('latency_s', 0.05, 0.0, 5.0),
        heading_source=P.get_str('heading_source', 'motion', HEADING_SOURCES),
        pair_angle_offset_deg=P.get_float('pair_angle_offset_deg', 0.0, -360.0, 360.0),
        initial_yaw_rad=P.get_float('initial_yaw', 0.0, -2 * math.pi, 2 * math.pi),
        initial_yaw_std_rad=P.get_float('initial_yaw_std_rad', 0.5, 1e-3, 10.0),
        reinit_after_rejections=P.get_int('reinit_after_rejections', 5, 1, 1000),
        reinit_consistency_m=P.get_float('reinit_consistency_m', 0.15, 0.0, 10.0, low_open=True),
        max_speed_m_s=P.get_float('max_speed_m_s', 1.0, 0.0, 20.0, low_open=True),
        stale_timeout_s=P.get_float('stale_timeout_s', 1.0, 0.01, 600.0),
        track_other_hedgehogs=P.get_bool('track_other_hedgehogs', True),
        use_device_timestamps=P.get_bool('use_device_timestamps', True),
        heading_from_motion=P.get_bool('heading_from_motion', True),
        heading_reset_rad=P.get_float('heading_reset_rad', 0.6, 0.05, math.pi),
        heading_reset_confirmations=P.get_int('heading_reset_confirmations', 2, 1, 100),
        heading_reset_std_rad=P.get_float('heading_reset_std_rad', 0.15, 1e-3, 10.0))
    motion_settings = MotionHeadingSettings(
        window_s=P.get_float('motion_window_s', 4.0, 0.0, 60.0, low_open=True),
        min_distance_m=P.get_float('motion_min_distance_m', 0.3, 0.0, 10.0, low_open=True))
    ekf_settings = EkfSettings(
        accel_std_m_s2=P.get_float('accel_std_m_s2', 0.5, 0.0, 100.0, low_open=True),
        angular_accel_std_rad_s2=P.get_float('angular_accel_std_rad_s2', 1.5, 0.0, 100.0,
                                             low_open=True),
        pose_process_std=tuple(P.get_float_list('pose_process_std', [0.005, 0.005, 0.005], 3,
                                                0.0, 10.0)),
        position_std_m=P.get_float('position_std_m', 0.02, 0.0, 10.0, low_open=True),
        heading_std_rad=P.get_float('heading_std_rad', 0.05, 0.0, 10.0, low_open=True),
        gate_chi2=P.get_float('gate_chi2', 13.8, 0.0, 1e6, low_open=True),
        history_s=P.get_float('history_s', 1.0, 0.0, 30.0, low_open=True))
    if ekf_settings.history_s <= settings.latency_s:
        raise P.ParameterError('parameter ~history_s = %r must exceed ~latency_s = %r so that a '
                               'delayed fix still finds its place in the replay buffer'
                               % (ekf_settings.history_s, settings.latency_s))
    track_settings = CvSettings(
        accel_std_m_s2=P.get_float('track_accel_std_m_s2', 0.1, 0.0, 100.0, low_open=True),
        position_std_m=P.get_float('track_position_std_m', 0.02, 0.0, 10.0, low_open=True),
        gate_chi2=P.get_float('track_gate_chi2', 13.8, 0.0, 1e6, low_open=True),
        reinit_after_rejections=P.get_int('track_reinit_after_rejections', 4, 1, 1000),
        max_speed_m_s=P.get_float('track_max_speed_m_s', 1.5, 0.0, 20.0, low_open=True),
        timeout_s=P.get_float('track_timeout_s', 2.0, 0.0, 600.0, low_open=True))
    arena = P.get_float_list('arena', [-0.5, 2.5, -0.5, 2.5], 4, -1e4, 1e4)
    if arena[0] >= arena[1] or arena[2] >= arena[3]:
        raise P.ParameterError('parameter ~arena = %r must be [x_min, x_max, y_min, y_max] with '
                               'min < max' % arena)
    validator = SampleValidator(arena, P.get_float('arena_margin_m', 0.5, 0.0, 100.0),
                                P.get_int('timestamp_reset_after', 5, 1, 1000))
    topics = P.get_str_list('topics', ['hedge_pos_ang'], list(TOPIC_TYPES))
    if not topics:
        raise P.ParameterError('parameter ~topics is empty; accepted: a non-empty subset of %s'
                               % list(TOPIC_TYPES))
    opts = {
        'topics': topics,
        'hedge_pos_address': P.get_int('hedge_pos_address', robot[0].address, 0, 255),
        'odom_topic': P.get_str('odom_topic', '/odom'),
        'cmd_vel_topic': P.get_str('cmd_vel_topic', '/cmd_vel'),
        'odom_timeout_s': P.get_float('odom_timeout_s', 0.5, 0.0, 60.0, low_open=True),
        'odom_velocity_std': P.get_float_list('odom_velocity_std', [0.03, 0.03, 0.05], 3,
                                              1e-6, 10.0),
        'cmd_vel_velocity_std': P.get_float_list('cmd_vel_velocity_std', [0.1, 0.1, 0.2], 3,
                                                 1e-6, 10.0),
        'imu_yaw_offset_rad': P.get_float('imu_yaw_offset_rad', 0.0, -2 * math.pi, 2 * math.pi),
        'rate_hz': P.get_float('rate_hz', 50.0, 0.0, 1000.0, low_open=True),
        'hedgehogs_rate_hz': P.get_float('hedgehogs_rate_hz', 10.0, 0.0, 1000.0, low_open=True),
        'diagnostics_rate_hz': P.get_float('diagnostics_rate_hz', 1.0, 0.0, 100.0,
                                           low_open=True),
        'warn_throttle_s': P.get_float('warn_throttle_s', 5.0, 0.0, 3600.0),
        'map_frame': P.get_str('map_frame', 'map'),
        'odom_frame': P.get_str('odom_frame', 'odom'),
        'base_frame': P.get_str('base_frame', 'base_link'),
        'publish_tf': P.get_bool('publish_tf', True),
    }
    clock_settings = ClockSyncSettings(
        window_s=P.get_float('clock_sync_window_s', 5.0, 0.0, 3600.0, low_open=True),
        jump_threshold_s=P.get_float('clock_sync_max_delay_s', 0.15, 0.0, 60.0, low_open=True),
        quantile=P.get_float('clock_sync_quantile', 0.2, 0.0, 0.9))
    return settings, validator, ekf_settings, track_settings, motion_settings, clock_settings, opts


def main():
    rospy.init_node('hedge_bridge')
    try:
        settings, validator, ekf_settings, track_settings, motion_settings, clock_settings, \
            opts = read_parameters()
        ingest = HedgeIngest(settings, validator, ekf_settings, track_settings, motion_settings,
                             clock_settings)
    except (P.ParameterError, ValueError) as exc:
        rospy.logfatal('hedge_bridge: %s' % exc)
        sys.exit(2)
    HedgeBridgeNode(ingest, opts)
    rospy.loginfo('hedge_bridge: robot hedgehogs %s, heading from %s, latency %.3f s, topics %s'
                  % ([(h.address, h.offset_x_m, h.offset_y_m) for h in settings.robot_hedgehogs],
                     settings.heading_source, settings.latency_s, opts['topics']))
    rospy.spin()
