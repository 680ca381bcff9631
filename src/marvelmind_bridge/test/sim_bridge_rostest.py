#!/usr/bin/env python3
"""rostest: sim_hedgehogs + hedge_bridge track a known motion within 3 cm; obstacle velocities.

This node plays the simulator and the base: it publishes /sim/ground_truth and /odom for a robot
driving a circle with a constant body twist (closed-form pose of ROS time, odometry 2 % too
fast, like slipping wheels), and /sim/obstacle_odometry for two obstacles at constant velocity.
sim_hedgehogs turns that into Marvelmind samples (noise, latency, dropouts, outliers, TDMA between
three hedgehogs) and hedge_bridge must recover the robot pose and the obstacles' velocities.
With ``~clock_speed`` > 0 the test also publishes /clock (use_sim_time) at that real-time factor;
``~robot_addresses`` and ``~pair_angle_offset_deg`` describe a paired-hedgehog configuration.
"""
import math
import threading
import time
import unittest

import numpy as np
import rospy
import rostest
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from tf2_msgs.msg import TFMessage

from marvelmind_nav.msg import hedge_pos, hedge_pos_ang

BODY_TWIST = (0.15, 0.05, 0.25)           # v_long m/s, v_lat m/s, omega rad/s
START = (1.0, 0.5, 0.3)                   # x m, y m, yaw rad
ODOM_SCALE = 1.02
OBSTACLES = {11: ((0.0, 2.2), (0.12, -0.06)), 12: ((2.2, 0.0), (-0.05, 0.1))}
SETTLE_S = 5.0
MEASURE_S = 9.0


def robot_pose(t):
    """Exact pose after t seconds of the constant body twist."""
    vl, vt, w = BODY_TWIST
    x0, y0, th0 = START
    th = th0 + w * t
    ds, dc = math.sin(th) - math.sin(th0), math.cos(th) - math.cos(th0)
    return x0 + (vl * ds + vt * dc) / w, y0 + (-vl * dc + vt * ds) / w, th


def quaternion_z(yaw):
    return math.sin(yaw / 2.0), math.cos(yaw / 2.0)


class SimBridgeTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node('sim_bridge_test')
        speed = rospy.get_param('~clock_speed', 0.0)
        cls.robot_addresses = set(rospy.get_param('~robot_addresses', [5]))
        cls.pair_angle_offset_deg = rospy.get_param('~pair_angle_offset_deg', None)
        cls.latency_s = rospy.get_param('~latency_s', 0.05)
        if speed > 0.0:
            # Play sim_base's /clock role (use_sim_time is set in the launch file): every node
            # must run on ROS time, here twice as fast as the wall clock.
            threading.Thread(target=cls._publish_clock, args=(speed,), daemon=True).start()
        cls.lock = threading.Lock()
        cls.estimates = []       # (stamp, x, y, yaw, vl)
        cls.tracks = {}          # address -> list of (stamp, x, y, vx, vy)
        cls.hedge_a = []         # (receipt, msg)
        cls.hedge_pos_count = 0
        cls.diagnostics = []
        cls.map_to_odom = []     # (stamp, x, y, yaw)
        cls.odom_history = []    # (stamp, x, y, yaw) of the /odom poses published
        cls.pub_truth = rospy.Publisher('/sim/ground_truth', Odometry, queue_size=10)
        cls.pub_odom = rospy.Publisher('/odom', Odometry, queue_size=10)
        cls.pub_obst = rospy.Publisher('/sim/obstacle_odometry', Odometry, queue_size=10)
        rospy.Subscriber('/robot/odometry', Odometry, cls._on_estimate, queue_size=100)
        rospy.Subscriber('/hedgehogs/odometry', Odometry, cls._on_track, queue_size=100)
        rospy.Subscriber('hedge_pos_ang', hedge_pos_ang, cls._on_hedge_a, queue_size=100)
        rospy.Subscriber('hedge_pos', hedge_pos, cls._on_hedge_pos, queue_size=100)
        rospy.Subscriber('/diagnostics', DiagnosticArray, cls._on_diag, queue_size=20)
        rospy.Subscriber('/tf', TFMessage, cls._on_tf, queue_size=100)
        # Let every connection form before the motion starts (slow on a loaded machine).
        deadline = time.time() + 15.0
        while time.time() < deadline and not all(
                p.get_num_connections() > 0 for p in (cls.pub_truth, cls.pub_odom, cls.pub_obst)):
            time.sleep(0.05)
        rospy.sleep(0.5)
        cls.t0 = rospy.Time.now().to_sec()
        cls.odom_pose = [0.0, 0.0, 0.0]
        cls.last_odom_t = None
        cls.timer = rospy.Timer(rospy.Duration(0.02), cls._on_tick)
        # The settling time counts from the bridge's first estimate, not from the launch.
        deadline = time.time() + 15.0
        while time.time() < deadline and not cls.estimates:
            time.sleep(0.05)
        cls.t_first_estimate = rospy.Time.now().to_sec()
        rospy.sleep(SETTLE_S + MEASURE_S)
        cls.timer.shutdown()

    @staticmethod
    def _publish_clock(speed):
        pub = rospy.Publisher('/clock', Clock, queue_size=10)
        wall0, sim0 = time.time(), 1000.0
        while not rospy.is_shutdown():
            try:
                pub.publish(Clock(clock=rospy.Time.from_sec(sim0 + speed * (time.time() - wall0))))
            except rospy.ROSException:
                return      # shutting down
            time.sleep(0.002)

    @classmethod
    def _on_tick(cls, _event):
        stamp = rospy.Time.now()
        t = stamp.to_sec() - cls.t0
        x, y, th = robot_pose(t)
        vl, vt, w = BODY_TWIST
        truth = Odometry()
        truth.header.stamp, truth.header.frame_id, truth.child_frame_id = stamp, 'map', 'base_link'
        truth.pose.pose.position.x, truth.pose.pose.position.y = x, y
        truth.pose.pose.orientation.z, truth.pose.pose.orientation.w = quaternion_z(th)
        truth.twist.twist.linear.x, truth.twist.twist.linear.y = vl, vt
        truth.twist.twist.angular.z = w
        cls.pub_truth.publish(truth)
        # Odometry integrates a slightly wrong twist in its own frame (starts at 0, 0, 0).
        if cls.last_odom_t is not None:
            dt = t - cls.last_odom_t
            c, s = math.cos(cls.odom_pose[2]), math.sin(cls.odom_pose[2])
            cls.odom_pose[0] += dt * ODOM_SCALE * (c * vl - s * vt)
            cls.odom_pose[1] += dt * ODOM_SCALE * (s * vl + c * vt)
            cls.odom_pose[2] += dt * ODOM_SCALE * w
        cls.last_odom_t = t
        odom = Odometry()
        odom.header.stamp, odom.header.frame_id, odom.child_frame_id = stamp, 'odom', 'base_link'
        odom.pose.pose.position.x, odom.pose.pose.position.y = cls.odom_pose[:2]
        odom.pose.pose.orientation.z, odom.pose.pose.orientation.w = quaternion_z(cls.odom_pose[2])
        odom.twist.twist.linear.x, odom.twist.twist.linear.y = vl * ODOM_SCALE, vt * ODOM_SCALE
        odom.twist.twist.angular.z = w * ODOM_SCALE
        cls.pub_odom.publish(odom)
        with cls.lock:
            cls.odom_history.append((stamp.to_sec(), cls.odom_pose[0], cls.odom_pose[1],
                                     cls.odom_pose[2]))
        for address, (p0, v) in OBSTACLES.items():
            o = Odometry()
            o.header.stamp, o.header.frame_id = stamp, 'map'
            o.child_frame_id = 'obstacle_%d' % address
            o.pose.pose.position.x, o.pose.pose.position.y = p0[0] + v[0] * t, p0[1] + v[1] * t
            o.pose.pose.orientation.w = 1.0
            o.twist.twist.linear.x, o.twist.twist.linear.y = v
            cls.pub_obst.publish(o)

    @classmethod
    def _on_estimate(cls, msg):
        q = msg.pose.pose.orientation
        with cls.lock:
            cls.estimates.append((msg.header.stamp.to_sec(), msg.pose.pose.position.x,
                                  msg.pose.pose.position.y, 2.0 * math.atan2(q.z, q.w),
                                  msg.twist.twist.linear.x, msg.header.frame_id,
                                  msg.child_frame_id, msg.pose.covariance[0]))

    @classmethod
    def _on_track(cls, msg):
        with cls.lock:
            cls.tracks.setdefault(msg.child_frame_id, []).append(
                (msg.header.stamp.to_sec(), msg.pose.pose.position.x, msg.pose.pose.position.y,
                 msg.twist.twist.linear.x, msg.twist.twist.linear.y, msg.twist.covariance[0]))

    @classmethod
    def _on_hedge_a(cls, msg):
        with cls.lock:
            cls.hedge_a.append((rospy.Time.now().to_sec(), msg))

    @classmethod
    def _on_hedge_pos(cls, _msg):
        with cls.lock:
            cls.hedge_pos_count += 1

    @classmethod
    def _on_tf(cls, msg):
        for t in msg.transforms:
            if (t.header.frame_id, t.child_frame_id) == ('map', 'odom'):
                r, q = t.transform.translation, t.transform.rotation
                with cls.lock:
                    cls.map_to_odom.append((t.header.stamp.to_sec(), r.x, r.y,
                                            2.0 * math.atan2(q.z, q.w)))

    @classmethod
    def _on_diag(cls, msg):
        with cls.lock:
            cls.diagnostics.append(msg)

    def test_robot_estimate_within_3cm_while_moving(self):
        with self.lock:
            rows = [e for e in self.estimates if e[0] - self.t_first_estimate >= SETTLE_S]
        self.assertGreater(len(rows), 0.5 * 50 * MEASURE_S, '50 Hz of /robot/odometry (fewer when loaded)')
        self.assertEqual((rows[0][5], rows[0][6]), ('map', 'base_link'))
        pos_err, yaw_err = [], []
        for stamp, x, y, yaw, _vl, _f, _c, _cov in rows:
            tx, ty, tth = robot_pose(stamp - self.t0)
            pos_err.append(math.hypot(x - tx, y - ty))
            yaw_err.append(abs(math.atan2(math.sin(yaw - tth), math.cos(yaw - tth))))
        pos_err, yaw_err = np.array(pos_err), np.array(yaw_err)
        rospy.loginfo('position error: median %.4f p95 %.4f max %.4f m; yaw max %.4f rad'
                      % (np.median(pos_err), np.percentile(pos_err, 95), pos_err.max(),
                         yaw_err.max()))
        self.assertLess(pos_err.max(), 0.03, 'every estimate within 3 cm of ground truth')
        self.assertLess(np.median(pos_err), 0.015)
        # initial_yaw was given 0.2 rad wrong: heading became observable from motion.
        self.assertLess(yaw_err.max(), 0.1)
        self.assertGreater(rows[-1][7], 0.0, 'position covariance filled')

    def test_map_to_odom_composes_to_ground_truth(self):
        with self.lock:
            tfs = [t for t in self.map_to_odom if t[0] - self.t_first_estimate >= SETTLE_S]
            history = list(self.odom_history)
        self.assertGreater(len(tfs), 0.5 * 50 * MEASURE_S)
        stamps = np.array([h[0] for h in history])
        worst = 0.0
        for stamp, mx, my, myaw in tfs:
            _, ox, oy, oyaw = history[int(np.argmin(np.abs(stamps - stamp)))]
            c, s = math.cos(myaw), math.sin(myaw)
            # map->odom->base_link with the odometry pose of (about) the same instant
            bx, by = mx + c * ox - s * oy, my + s * ox + c * oy
            tx, ty, _ = robot_pose(stamp - self.t0)
            worst = max(worst, math.hypot(bx - tx, by - ty))
        self.assertLess(worst, 0.035)

    def test_obstacle_hedgehogs_have_right_velocity(self):
        with self.lock:
            tracks = {k: list(v) for k, v in self.tracks.items()}
        self.assertEqual(sorted(tracks), ['hedgehog_11', 'hedgehog_12'],
                         'one track per obstacle address, none for the robot hedgehog 5')
        for address, (p0, v) in OBSTACLES.items():
            rows = [r for r in tracks['hedgehog_%d' % address]
                    if r[0] - self.t_first_estimate >= SETTLE_S]
            self.assertGreater(len(rows), 3.0 * MEASURE_S)
            vx = np.mean([r[3] for r in rows])
            vy = np.mean([r[4] for r in rows])
            self.assertAlmostEqual(vx, v[0], delta=0.03)
            self.assertAlmostEqual(vy, v[1], delta=0.03)
            errors = [math.hypot(x - (p0[0] + v[0] * (stamp - self.t0)),
                                 y - (p0[1] + v[1] * (stamp - self.t0)))
                      for stamp, x, y, _vx, _vy, _var in rows]
            rospy.loginfo('hedgehog %d: velocity (%.3f, %.3f) m/s, position error median %.4f '
                          'max %.4f m' % (address, vx, vy, np.median(errors), max(errors)))
            # 4..5 fixes/s per obstacle with 2 cm noise, each at the time of its last fix
            self.assertLess(np.median(errors), 0.04)
            self.assertLess(max(errors), 0.12)
            self.assertTrue(all(r[5] > 0.0 for r in rows), 'velocity covariance filled')

    def test_sim_wire_format_like_upstream(self):
        with self.lock:
            samples = list(self.hedge_a)
            n_pos = self.hedge_pos_count
        addresses = self.robot_addresses | set(OBSTACLES)
        self.assertEqual({m.address for _, m in samples}, addresses)
        self.assertTrue(all(m.flags & 0x02 for _, m in samples), 'bit 1: ms timestamps')
        self.assertTrue(all(m.flags & 0x40 for _, m in samples
                            if m.address not in self.robot_addresses))
        self.assertAlmostEqual(n_pos, len(samples), delta=3, msg='hedge_pos carries every sample')
        first = min(self.robot_addresses)
        robot = [(rx, m) for rx, m in samples if m.address == first]
        span = robot[-1][0] - robot[0][0]
        rate = (len(robot) - 1) / span
        self.assertAlmostEqual(rate, 16.0 / len(addresses), delta=0.5,
                               msg='TDMA: 16 Hz shared by all hedgehogs')
        # Measurement times from the device clock (its offset = the least-delayed sample).
        offset = min(rx - m.timestamp_ms / 1000.0 for rx, m in samples) - self.latency_s
        for rx, m in samples:
            if m.address not in self.robot_addresses or self.pair_angle_offset_deg is None:
                self.assertEqual(m.angle, 0.0)
            elif not m.flags & 0x01:
                # the pair's angle is in degrees: heading at the measurement plus the offset
                t_meas = m.timestamp_ms / 1000.0 + offset
                expected = math.degrees(robot_pose(t_meas - self.t0)[2]) + \
                    self.pair_angle_offset_deg
                # within 3 deg (radians would be off by tens of degrees)
                self.assertLess(abs((m.angle - expected + 180.0) % 360.0 - 180.0), 3.0)
        stamps = [m.timestamp_ms for _, m in robot]
        self.assertTrue(all(b > a for a, b in zip(stamps, stamps[1:])))
        self.assertAlmostEqual((stamps[-1] - stamps[0]) / 1000.0, span, delta=0.1)
        # Device clock, not ROS time.
        self.assertGreater(abs(robot[-1][1].timestamp_ms - robot[-1][0] * 1000.0), 1e5)
        self.assertAlmostEqual(robot[-1][1].z_m, 0.25, delta=0.1)

    def test_diagnostics_ok_and_count_dropouts(self):
        with self.lock:
            diags = list(self.diagnostics)
        robot = [s for d in diags for s in d.status if s.name == 'hedge_bridge: robot localisation']
        self.assertTrue(robot)
        self.assertEqual(robot[-1].level, 0, robot[-1].message)
        values = {kv.key: kv.value for kv in robot[-1].values}
        for key in ('coordinates_unavailable', 'not_finite', 'outside_arena', 'outlier',
                    'repeated_timestamp', 'backwards_timestamp', 'robot_fix'):
            self.assertIn(key, values)
        self.assertGreater(int(values['robot_fix']), 40)


if __name__ == '__main__':
    rostest.rosrun('marvelmind_bridge', 'sim_bridge', SimBridgeTest)
