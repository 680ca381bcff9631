#!/usr/bin/env python3
"""rostest: obstacle_tracker publishes static + tracked obstacles, inflates, keeps silent tracks
as growing discs (with the time of their last fix),
refuses malformed estimates and publishes its markers in the namespaces RViz expects."""
import threading
import unittest

import rospy
import rostest
from nav_msgs.msg import Odometry
from visualization_msgs.msg import MarkerArray

from marvelmind_nav.msg import hedge_pos_ang

from mecanum_nav import markers
from mecanum_nav.msg import ObstacleArray


def hedgehog(address, x, y, vx=0.0, vy=0.0, var=1e-4, frame='map'):
    msg = Odometry()
    msg.header.stamp = rospy.Time.now()
    msg.header.frame_id = frame
    msg.child_frame_id = 'hedgehog_%d' % address
    msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
    msg.pose.pose.orientation.w = 1.0
    cov = [0.0] * 36
    cov[0] = cov[7] = var
    msg.pose.covariance = cov
    msg.twist.twist.linear.x, msg.twist.twist.linear.y = vx, vy
    return msg


class ObstacleTrackerTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node('obstacle_tracker_rostest')
        cls.lock = threading.Lock()
        cls.arrays = []
        cls.marker_arrays = []
        rospy.Subscriber('/obstacles', ObstacleArray, cls.on_obstacles)
        rospy.Subscriber('/obstacle_tracker/markers', MarkerArray, cls.on_markers)
        cls.pub = rospy.Publisher('/hedgehogs/odometry', Odometry, queue_size=10)
        deadline = rospy.Time.now() + rospy.Duration(10)
        while cls.pub.get_num_connections() == 0 and rospy.Time.now() < deadline:
            rospy.sleep(0.05)

    @classmethod
    def on_obstacles(cls, msg):
        with cls.lock:
            cls.arrays.append(msg)

    @classmethod
    def on_markers(cls, msg):
        with cls.lock:
            cls.marker_arrays.append(msg)

    def latest(self, timeout=3.0):
        with self.lock:
            self.arrays.clear()
        deadline = rospy.Time.now() + rospy.Duration(timeout)
        while rospy.Time.now() < deadline:
            with self.lock:
                if self.arrays:
                    return self.arrays[-1]
            rospy.sleep(0.02)
        self.fail('no /obstacles within %.1f s' % timeout)

    def feed(self, msg_factory, duration_s, rate_hz=10.0):
        end = rospy.Time.now() + rospy.Duration(duration_s)
        while rospy.Time.now() < end:
            self.pub.publish(msg_factory())
            rospy.sleep(1.0 / rate_hz)

    def test_1_static_only_at_start(self):
        array = self.latest()
        self.assertEqual(array.header.frame_id, 'map')
        self.assertEqual([o.id for o in array.obstacles], [1000])
        static = array.obstacles[0]
        self.assertTrue(static.is_static)
        self.assertAlmostEqual(static.position.x, 1.0)
        self.assertAlmostEqual(static.effective_radius, 0.1)
        self.assertEqual(list(array.never_reported), [11, 12])   # configured, no fix yet

    def test_2_track_inflation_and_unknown_address(self):
        self.feed(lambda: hedgehog(11, 2.0, 1.0, vx=0.0, var=1e-4), 0.5)
        self.feed(lambda: hedgehog(5, 0.0, 0.0), 0.3)   # robot's hedgehog: not an obstacle
        self.pub.publish(hedgehog(11, 2.0, 1.0, var=1e-4))
        array = self.latest()
        ids = sorted(o.id for o in array.obstacles)
        self.assertEqual(ids, [11, 1000])
        moving = [o for o in array.obstacles if o.id == 11][0]
        self.assertFalse(moving.is_static)
        self.assertAlmostEqual(moving.radius, 0.1)
        self.assertAlmostEqual(moving.effective_radius, 0.1 + 2 * 0.01, places=6)
        self.assertAlmostEqual(moving.position.x, 2.0, places=3)
        self.assertAlmostEqual(moving.position_covariance[0], 1e-4)

    def test_3_malformed_estimates_do_not_move_track(self):
        self.pub.publish(hedgehog(12, 0.5, 1.5))
        rospy.sleep(0.1)
        for bad in (hedgehog(12, float('nan'), 1.0), hedgehog(12, 9.0, 9.0, frame='odom'),
                    hedgehog(12, 1.0, float('inf'))):
            self.pub.publish(bad)
            rospy.sleep(0.05)
        array = self.latest()
        track = [o for o in array.obstacles if o.id == 12]
        self.assertEqual(len(track), 1)
        self.assertAlmostEqual(track[0].position.x, 0.5, places=3)
        self.assertAlmostEqual(track[0].position.y, 1.5, places=3)
        self.assertAlmostEqual(track[0].effective_radius, 0.15 + 0.02, places=6)

    def test_4_silent_tracks_stay_as_growing_discs(self):
        fix = hedgehog(11, 2.0, 1.0, vx=0.1, var=1e-4)
        self.pub.publish(fix)
        rospy.sleep(0.9)   # timeout 0.6 s: silent
        array = self.latest()
        self.assertEqual(sorted(o.id for o in array.obstacles), [11, 12, 1000])
        self.assertEqual(list(array.never_reported), [])
        disc = [o for o in array.obstacles if o.id == 11][0]
        age = (array.header.stamp - disc.last_fix).to_sec()
        self.assertEqual(disc.last_fix, fix.header.stamp)
        self.assertGreater(age, 0.6)
        # still, at its last fix; 0.1 + 0.5 m/s * age + 2 sigma (0.02), the inflation capped
        # at 0.05 m by this launch's max_inflation_m
        self.assertEqual((disc.position.x, disc.velocity.x), (2.0, 0.0))
        self.assertAlmostEqual(disc.effective_radius, 0.1 + 0.5 * age + 0.02, places=6)
        self.assertAlmostEqual(disc.velocity_covariance[0], 0.25)
        static = [o for o in array.obstacles if o.id == 1000][0]
        self.assertEqual(static.last_fix, array.header.stamp)

    def test_5_markers_carry_expected_namespaces(self):
        fixes = rospy.Publisher('hedge_pos_ang', hedge_pos_ang, queue_size=10)
        rospy.sleep(0.5)
        for flags, x in ((0x02, 0.5), (0x03, 9.0), (0x02, float('nan')), (0x02, 0.6)):
            fixes.publish(hedge_pos_ang(address=5, x_m=x, y_m=0.5, flags=flags))
        self.feed(lambda: hedgehog(11, 2.0, 1.0), 0.4)
        with self.lock:
            self.marker_arrays.clear()
        rospy.sleep(0.3)
        with self.lock:
            arrays = list(self.marker_arrays)
        self.assertTrue(arrays, 'no markers')
        namespaces = {m.ns for m in arrays[-1].markers if m.ns}
        self.assertEqual(namespaces, set(markers.TRACKER_NAMESPACES))
        self.assertEqual(arrays[-1].markers[0].action, 3)   # DELETEALL first
        discs = [m for m in arrays[-1].markers if m.ns == markers.NS_OBSTACLE_DISCS]
        by_id = {m.id: m for m in discs}
        self.assertAlmostEqual(by_id[11].scale.x, 0.2)     # diameter of the real radius
        self.assertAlmostEqual(by_id[1000].scale.x, 0.2)
        self.assertGreater(discs[0].lifetime.to_sec(), 0.0)
        fix_points = [m for m in arrays[-1].markers if m.ns == markers.NS_HEDGE_FIXES][0].points
        # the flagged (0x01) and the NaN fix are not drawn
        self.assertEqual([round(p.x, 3) for p in fix_points], [0.5, 0.6])


if __name__ == '__main__':
    rostest.rosrun('mecanum_nav', 'obstacle_tracker_node', ObstacleTrackerTest)
