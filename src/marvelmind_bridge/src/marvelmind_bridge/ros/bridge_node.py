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
import threading

import diagnostic_updater
import numpy as np
import rospy
import tf2_ros
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseWithCovarianceStamped, TransformStamped, Twist
from nav_msgs.msg import Odometry

from marvelmind_nav.msg import hedge_imu_fusion, hedge_pos, hedge_pos_a, hedge_pos_ang

from mecanum_common.conversions import quaternion_to_yaw, yaw_to_quaternion
from mecanum_common.ros.node import guarded_timer, make_updater, read_settings

from marvelmind_bridge.estimation.ekf import IX, IY, ITH, IVL, IVT, IW
from marvelmind_bridge.estimation.ingest import HEADING_IMU_FUSION, HedgeIngest
from marvelmind_bridge.estimation.validation import HedgeSample, REJECTION_REASONS
from marvelmind_bridge.settings import HedgeBridgeSettings

TOPIC_TYPES = {'hedge_pos_ang': hedge_pos_ang, 'hedge_pos_a': hedge_pos_a, 'hedge_pos': hedge_pos}
UNOBSERVED_VARIANCE = 1e3   # z, roll, pitch (and their rates) are not estimated by a planar filter
ROBOT_STATUS = 'robot localisation'     # published as "hedge_bridge: robot localisation"
TRACKS_STATUS = 'hedgehog tracks'


PLANAR_INDEX = (0, 1, 5)   # x, y, yaw in the 6 x 6 (x, y, z, roll, pitch, yaw) covariance


def planar_covariance(cov3: np.ndarray) -> list:
    """6x6 row-major covariance (x, y, z, roll, pitch, yaw) from a (x, y, yaw) 3x3 block (the
    unobserved z, roll, pitch get UNOBSERVED_VARIANCE), on plain floats (50 Hz, twice a tick)."""
    block = np.asarray(cov3, dtype=float).tolist()
    full = [0.0] * 36
    full[14] = full[21] = full[28] = UNOBSERVED_VARIANCE
    for i, row in zip(PLANAR_INDEX, block):
        for j, value in zip(PLANAR_INDEX, row):
            full[6 * i + j] = value
    return full


class HedgeBridgeNode:
    def __init__(self, ingest: HedgeIngest, opts: HedgeBridgeSettings):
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
        self.pub_odom = rospy.Publisher('robot/odometry', Odometry, queue_size=10)
        self.pub_pose = rospy.Publisher('robot/pose', PoseWithCovarianceStamped, queue_size=10)
        self.pub_tracks = rospy.Publisher('hedgehogs/odometry', Odometry, queue_size=50)
        self.updater = make_updater('marvelmind')
        self.updater.add(ROBOT_STATUS, self._diagnose_robot)
        self.updater.add(TRACKS_STATUS, self._diagnose_tracks)
        # The estimate is published at rate_hz while tracking and not at all while stale.
        self.odometry_rate = diagnostic_updater.HeaderlessTopicDiagnostic(
            '/robot/odometry', self.updater, diagnostic_updater.FrequencyStatusParam(
                {'min': opts.rate_hz, 'max': opts.rate_hz}, 0.2, 5))
        self.tf_broadcaster = tf2_ros.TransformBroadcaster() if opts.publish_tf else None
        for topic in opts.topics:
            rospy.Subscriber(topic, TOPIC_TYPES[topic], self._on_hedge, callback_args=topic,
                             queue_size=100)
        rospy.Subscriber(opts.odom_topic, Odometry, self._on_odom, queue_size=50)
        rospy.Subscriber(opts.cmd_vel_topic, Twist, self._on_cmd_vel, queue_size=10)
        if ingest.settings.heading_source == HEADING_IMU_FUSION:
            rospy.Subscriber('hedge_imu_fusion', hedge_imu_fusion, self._on_imu, queue_size=50)
        self._timers = [
            guarded_timer(1.0 / opts.rate_hz, self._on_publish, 'hedge_bridge'),
            guarded_timer(1.0 / opts.hedgehogs_rate_hz, self._on_tracks, 'hedge_bridge'),
            guarded_timer(1.0 / opts.diagnostics_rate_hz,
                          lambda _event: self.updater.force_update(), 'hedge_bridge')]

    # ---------------------------------------------------------------- helpers
    def _warn(self, key, text):
        """Throttled per reason, so one noisy reason does not hide another."""
        now = rospy.Time.now().to_sec()
        last = self._last_warn.get(key)
        if last is None or now - last >= self.opts.warn_throttle_s or now < last:
            self._last_warn[key] = now
            rospy.logwarn('hedge_bridge: %s' % text)

    # ---------------------------------------------------------------- callbacks
    def _on_hedge(self, msg, topic):
        try:
            receipt = rospy.Time.now().to_sec()
            address = getattr(msg, 'address', self.opts.hedge_pos_address)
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
        self.odom_pose = (stamp, p.x, p.y, quaternion_to_yaw(q.x, q.y, q.z, q.w))
        with self.lock:
            self.ingest.add_twist(stamp, tw.linear.x, tw.linear.y, tw.angular.z,
                                  self.opts.odom_velocity_std)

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
            self.ingest.add_twist(now, *values, self.opts.cmd_vel_velocity_std, measured=False)

    def _on_imu(self, msg):
        q = np.array([msg.qx, msg.qy, msg.qz, msg.qw])
        if not np.all(np.isfinite(q)) or np.linalg.norm(q) < 0.5:
            self.bad_input['imu_fusion'] += 1
            self._warn('imu_fusion', 'unusable hedge_imu_fusion quaternion ignored')
            return
        yaw = quaternion_to_yaw(*(q / np.linalg.norm(q)))
        with self.lock:
            self.ingest.add_heading(rospy.Time.now().to_sec(),
                                    yaw + self.opts.imu_yaw_offset_rad)

    def _odometry_alive(self, now):
        return self.last_odom_rx is not None and now - self.last_odom_rx <= \
            self.opts.odom_timeout_s

    # ---------------------------------------------------------------- outputs
    def _on_publish(self, _event):
        stamp = rospy.Time.now()
        now = stamp.to_sec()
        with self.lock:
            if self.ingest.is_stale(now):
                return    # no fresh-looking estimate while stale; diagnostics says ERROR
            x, Pm = self.ingest.robot_estimate(now)
            at_odom = None
            # The estimate at the odometry's time is for tf only: predicted only when a /tf
            # listener will receive it (robot_estimate does not modify the filter).
            if self.odom_pose is not None and self.tf_broadcaster is not None and \
                    self.tf_broadcaster.pub_tf.get_num_connections() > 0:
                at_odom = self.ingest.robot_estimate(self.odom_pose[0])[0]
        o = self.opts
        odom = Odometry()
        odom.header.stamp = stamp
        odom.header.frame_id = o.map_frame
        odom.child_frame_id = o.base_frame
        pose = odom.pose.pose
        pose.position.x, pose.position.y = float(x[IX]), float(x[IY])
        _, _, pose.orientation.z, pose.orientation.w = yaw_to_quaternion(float(x[ITH]))
        odom.pose.covariance = planar_covariance(Pm[np.ix_([IX, IY, ITH], [IX, IY, ITH])])
        odom.twist.twist.linear.x, odom.twist.twist.linear.y = float(x[IVL]), float(x[IVT])
        odom.twist.twist.angular.z = float(x[IW])
        odom.twist.covariance = planar_covariance(Pm[np.ix_([IVL, IVT, IW], [IVL, IVT, IW])])
        self.pub_odom.publish(odom)
        self.odometry_rate.tick()
        if self.pub_pose.get_num_connections() > 0:   # for RViz: built only when watched
            msg = PoseWithCovarianceStamped()
            msg.header = odom.header
            msg.pose = odom.pose
            self.pub_pose.publish(msg)
        self.published += 1
        if at_odom is not None:
            self._publish_map_to_odom(stamp, at_odom)

    def _publish_map_to_odom(self, stamp, est):
        """map->odom such that map->odom->base_link equals the estimate at the odometry's time."""
        _, xo, yo, yaw_o = self.odom_pose
        yaw = est[ITH] - yaw_o
        c, s = math.cos(yaw), math.sin(yaw)
        t = TransformStamped()
        t.header.stamp = stamp
        t.header.frame_id = self.opts.map_frame
        t.child_frame_id = self.opts.odom_frame
        t.transform.translation.x = float(est[IX] - (c * xo - s * yo))
        t.transform.translation.y = float(est[IY] - (s * xo + c * yo))
        _, _, t.transform.rotation.z, t.transform.rotation.w = yaw_to_quaternion(yaw)
        self.tf_broadcaster.sendTransform(t)

    def _on_tracks(self, _event):
        stamp = rospy.Time.now()
        now = stamp.to_sec()
        with self.lock:
            dropped = self.ingest.drop_silent_tracks(now)
            # Each track at its last fix, stamped with the fix's time: the obstacle tracker
            # predicts it on and knows how old the fix is (a silent hedgehog stays an obstacle).
            states = [(a, tr.last_fix_time, tr.predict_to(tr.last_fix_time))
                      for a, tr in self.ingest.tracks.tracks.items()]
        for address in dropped:
            rospy.loginfo('hedge_bridge: hedgehog %d silent for more than %.1f s: track dropped'
                          % (address, self.ingest.tracks.settings.timeout_s))
        for address, fix_time, (x, Pm) in states:
            msg = Odometry()
            msg.header.stamp = rospy.Time.from_sec(fix_time)
            msg.header.frame_id = self.opts.map_frame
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

    def _diagnose_robot(self, status):
        stamp = rospy.Time.now()
        now = stamp.to_sec()
        with self.lock:
            ing = self.ingest
            age = ing.fix_age(now)
            est = ing.robot_estimate(now)
            counts = dict(ing.counts)
            clock_resets = ing.clock.resets
            foreign_clocks = ing.clock.foreign_clocks
        if est is None:
            waited = (stamp - self.start_time).to_sec()
            status.summary(DiagnosticStatus.ERROR if waited > ing.settings.stale_timeout_s
                           else DiagnosticStatus.WARN,
                           'no valid fix from robot hedgehog(s) %s yet' % sorted(ing.robot_offsets))
        elif age > ing.settings.stale_timeout_s:
            status.summary(DiagnosticStatus.ERROR, 'stale: no valid Marvelmind fix for %.1f s, '
                           'estimate not published' % age)
        else:
            status.summary(DiagnosticStatus.OK, 'tracking')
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
        values.append(('device_clock_resets', clock_resets))
        values.append(('foreign_clocks_detected', foreign_clocks))
        values += [('bad_%s' % k, v) for k, v in sorted(self.bad_input.items())]
        for key, value in values:
            status.add(key, value)
        return status

    def _diagnose_tracks(self, status):
        with self.lock:
            ing = self.ingest
            track_counts = dict(ing.track_counts)
            tracks = ing.track_addresses()
            dropped = ing.tracks.dropped
        status.summary(DiagnosticStatus.OK, '%d tracks: %s' % (len(tracks), tracks))
        for key, value in [('tracks', ' '.join(map(str, tracks))),
                           ('dropped_tracks', dropped)] + sorted(track_counts.items()):
            status.add(key, value)
        return status


def build_ingest(settings: HedgeBridgeSettings) -> HedgeIngest:
    """The ROS-free pipeline configured from the node's settings."""
    return HedgeIngest(settings.ingest_settings(), settings.validator(), settings.ekf_settings(),
                       settings.track_settings(), settings.motion_settings(),
                       settings.clock_settings())


def main():
    rospy.init_node('hedge_bridge')
    settings = read_settings(HedgeBridgeSettings)
    ingest = build_ingest(settings)
    HedgeBridgeNode(ingest, settings)
    rospy.loginfo('hedge_bridge: robot hedgehogs %s, heading from %s, latency %.3f s, topics %s'
                  % ([(h.address, h.offset_x_m, h.offset_y_m)
                      for h in ingest.settings.robot_hedgehogs],
                     settings.heading_source, settings.latency_s, settings.topics))
    rospy.spin()
