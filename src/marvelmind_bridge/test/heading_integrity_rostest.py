#!/usr/bin/env python3
"""rostest node of the estimation-integrity tests (test/heading_burst*.test, test/hedgehog_reboot.test).

Whole graph from sim.launch; the simulated driver's fixes are relayed from /hedge_pos_ang to
/gated/hedge_pos_ang (the navigation nodes read that one), so this node can add fixes of its own:

* ``~mode: burst``: once the robot is parked at its goal (mission result), publish ``~count``
  hedge_pos_ang for the robot's address at ``~rate_hz`` (wall time) of the ``~kinds`` given,
  interleaved: ``flagged`` (flags bit 0, wild coordinates), ``not_finite`` (NaN / inf),
  ``jump`` (10 m away), ``foreign_clock`` (the robot's true position with device timestamps of
  another clock, as after a hedgehog reboot or from a second source on the address). Afterwards
  the heading estimate must stay within ``~max_heading_error_deg`` of the ground truth (right
  after and ``~settle_s`` later), the robot must not have moved more than ``~max_motion_m`` and
  every node must be alive.
* ``~mode: reboot``: sim_hedgehogs restarts the robot hedgehog's device clock while the scenario
  drives (``/sim_hedgehogs/reboot_at_s``); the heading must stay within the limit throughout
  (``~max_heading_error_deg``) and within ``~max_final_heading_error_deg`` (5) once parked,
  the position estimate near the ground truth, hedge_bridge must count the reset in /diagnostics
  and the mission must succeed.
"""
import json
import math
import threading
import time
import unittest

import rosnode
import rospy
import rostest
from diagnostic_msgs.msg import DiagnosticArray
from marvelmind_nav.msg import hedge_pos_ang
from nav_msgs.msg import Odometry
from std_msgs.msg import String, Time

from mecanum_common.ros.testing import wall_wait
from mecanum_common.conversions import angle_difference, quaternion_to_yaw

NODES = ('/sim_obstacles', '/sim_base', '/sim_hedgehogs', '/hedge_bridge', '/base_node',
         '/obstacle_tracker', '/mpc_dcbf', '/mission_monitor')
KINDS = ('flagged', 'not_finite', 'jump', 'foreign_clock')
ROBOT_STATUS = 'hedge_bridge: robot localisation'


class HeadingIntegrity(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node('heading_integrity')
        cls.lock = threading.Lock()
        cls.robot_address = rospy.get_param('~robot_address', 5)
        cls.truth = None            # (x, y, yaw)
        cls.errors = []             # (sim time, position error m, heading error rad, yaw std)
        cls.truth_path = []         # (sim time, x, y)
        cls.last_device_ms = 0
        cls.result = None
        cls.mission_start = None
        cls.diagnostics = {}
        cls.pub = rospy.Publisher('/gated/hedge_pos_ang', hedge_pos_ang, queue_size=200)
        rospy.Subscriber('/hedge_pos_ang', hedge_pos_ang, cls.on_fix, queue_size=50)
        rospy.Subscriber('/sim/ground_truth', Odometry, cls.on_truth, queue_size=5)
        rospy.Subscriber('/robot/odometry', Odometry, cls.on_estimate, queue_size=50)
        rospy.Subscriber('/mission_monitor/result', String, cls.on_result)
        rospy.Subscriber('/mission/start', Time, cls.on_start)
        rospy.Subscriber('/diagnostics', DiagnosticArray, cls.on_diagnostics, queue_size=20)

    @classmethod
    def on_fix(cls, msg):
        if msg.address == cls.robot_address:
            with cls.lock:
                cls.last_device_ms = msg.timestamp_ms
        cls.pub.publish(msg)

    @classmethod
    def on_truth(cls, msg):
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        with cls.lock:
            cls.truth = (p.x, p.y, quaternion_to_yaw(q.x, q.y, q.z, q.w))
            cls.truth_path.append((rospy.Time.now().to_sec(), p.x, p.y))

    @classmethod
    def on_estimate(cls, msg):
        with cls.lock:
            truth = cls.truth
        if truth is None:
            return
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        yaw = quaternion_to_yaw(q.x, q.y, q.z, q.w)
        with cls.lock:
            cls.errors.append((rospy.Time.now().to_sec(), math.hypot(p.x - truth[0], p.y - truth[1]),
                               abs(angle_difference(yaw, truth[2])),
                               math.sqrt(max(msg.pose.covariance[35], 0.0))))

    @classmethod
    def on_result(cls, msg):
        cls.result = json.loads(msg.data)

    @classmethod
    def on_start(cls, msg):
        cls.mission_start = msg.data.to_sec()

    @classmethod
    def on_diagnostics(cls, msg):
        for status in msg.status:
            if status.name == ROBOT_STATUS:
                with cls.lock:
                    cls.diagnostics = {kv.key: kv.value for kv in status.values}

    # ------------------------------------------------------------------ helpers
    def errors_between(self, t0, t1=math.inf):
        with self.lock:
            return [e for e in self.errors if t0 <= e[0] <= t1]

    def assert_nodes_alive(self):
        for node in NODES:
            self.assertTrue(rosnode.rosnode_ping(node, max_count=1), '%s died' % node)

    def burst_message(self, kind, index, foreign_start_ms, burst_start_wall):
        with self.lock:
            x, y, _ = self.truth
            last_ms = self.last_device_ms
        msg = hedge_pos_ang(address=self.robot_address, timestamp_ms=last_ms + 1, x_m=x, y_m=y,
                            z_m=0.25, flags=0x02, angle=0.0)
        if kind == 'flagged':
            msg.flags, msg.x_m, msg.y_m = 0x03, 9.0, -9.0
        elif kind == 'not_finite':
            msg.x_m, msg.y_m = (float('nan'), y) if index % 2 else (x, float('inf'))
        elif kind == 'jump':
            angle = 0.7 * index
            msg.x_m, msg.y_m = x + 10.0 * math.cos(angle), y + 10.0 * math.sin(angle)
        else:
            # A second clock: started recently, running at real time.
            msg.timestamp_ms = foreign_start_ms + int(1000.0 * (time.monotonic() -
                                                               burst_start_wall))
        return msg

    # ------------------------------------------------------------------ tests
    def test_integrity(self):
        mode = rospy.get_param('~mode')
        if mode == 'burst':
            self.check_burst()
        elif mode == 'reboot':
            self.check_reboot()
        else:
            self.fail('~mode must be burst or reboot, got %r' % mode)

    def check_burst(self):
        self.assertTrue(wall_wait(lambda: self.result is not None, 150), 'no mission result')
        self.assertTrue(self.result['success'], self.result)
        rospy.sleep(1.0)
        kinds = rospy.get_param('~kinds', list(KINDS))
        for kind in kinds:
            self.assertIn(kind, KINDS)
        count = int(rospy.get_param('~count', 1000))
        period = 1.0 / float(rospy.get_param('~rate_hz', 500.0))
        max_heading = math.radians(rospy.get_param('~max_heading_error_deg', 5.0))
        max_motion = rospy.get_param('~max_motion_m', 0.03)
        settle_s = rospy.get_param('~settle_s', 5.0)
        with self.lock:
            parked = self.truth
        self.assertLess(abs(angle_difference(parked[2], 0.0)), math.radians(3.0),
                        'robot not parked at heading 0: %r' % (parked,))
        start = rospy.Time.now().to_sec()
        start_wall = time.monotonic()
        for index in range(count):
            kind = kinds[index % len(kinds)]
            self.pub.publish(self.burst_message(kind, index, 200, start_wall))
            next_wall = start_wall + (index + 1) * period
            time.sleep(max(0.0, next_wall - time.monotonic()))
        end = rospy.Time.now().to_sec()
        rospy.loginfo('heading_integrity: %d messages (%s) in %.2f s wall', count,
                      ','.join(kinds), time.monotonic() - start_wall)
        rospy.sleep(1.0)
        right_after = self.errors_between(end, end + 1.0)
        self.assertTrue(wall_wait(lambda: rospy.Time.now().to_sec() > end + settle_s, 60))
        later = self.errors_between(end + settle_s - 1.0, end + settle_s)
        during = self.errors_between(start, end + settle_s)
        self.assertGreater(len(right_after), 10, 'too few /robot/odometry after the burst')
        self.assertGreater(len(later), 10, 'too few /robot/odometry %.0f s later' % settle_s)
        worst_heading = max(e[2] for e in during)
        worst_position = max(e[1] for e in during)
        rospy.loginfo('heading_integrity: worst heading error %.2f deg, position %.3f m, '
                      'yaw std after %.3f rad; diagnostics %s', math.degrees(worst_heading),
                      worst_position, later[-1][3], self.diagnostics)
        self.assertLessEqual(worst_heading, max_heading,
                             'heading estimate off by %.1f deg after the burst (limit %.1f deg)'
                             % (math.degrees(worst_heading), math.degrees(max_heading)))
        self.assertLess(later[-1][3], 0.5, 'yaw std grew to %.2f rad' % later[-1][3])
        self.assertLess(worst_position, 0.05, 'position estimate moved %.3f m' % worst_position)
        with self.lock:
            path = [(x, y) for t, x, y in self.truth_path if t >= start]
        moved = max(math.hypot(x - parked[0], y - parked[1]) for x, y in path)
        self.assertLessEqual(moved, max_motion, 'parked robot moved %.3f m' % moved)
        self.assert_nodes_alive()

    def check_reboot(self):
        reboot_at = rospy.get_param('/sim_hedgehogs/reboot_at_s')
        max_heading = math.radians(rospy.get_param('~max_heading_error_deg', 5.0))
        self.assertTrue(wall_wait(lambda: self.result is not None, 200), 'no mission result')
        self.assertTrue(self.result['success'], self.result)
        with self.lock:
            first = self.errors[0][0] if self.errors else math.inf
        # From the sim's clock start: sim_hedgehogs counts reboot_at_s from its first slot.
        after = self.errors_between(first + reboot_at - 1.0)
        self.assertGreater(len(after), 50, 'too few /robot/odometry after the reboot')
        worst_heading = max(e[2] for e in after)
        worst_position = max(e[1] for e in after)
        rospy.loginfo('heading_integrity: reboot at %.1f s: worst heading error %.2f deg, '
                      'position %.3f m; diagnostics %s', reboot_at, math.degrees(worst_heading),
                      worst_position, self.diagnostics)
        self.assertLessEqual(worst_heading, max_heading, 'heading off by %.1f deg after the '
                             'hedgehog reboot' % math.degrees(worst_heading))
        self.assertLess(worst_position, rospy.get_param('~max_position_error_m', 0.1))
        # Parked at the goal after the mission, the heading is back within the burst limit: the
        # reboot left no lasting error (the looser bound above is the single-hedgehog lag while
        # driving, measured without a reboot too).
        final_limit = math.radians(rospy.get_param('~max_final_heading_error_deg', 5.0))
        now = rospy.Time.now().to_sec()
        self.assertTrue(wall_wait(lambda: rospy.Time.now().to_sec() > now + 2.0, 30))
        parked = self.errors_between(now + 1.0, now + 2.0)
        self.assertGreater(len(parked), 10, 'too few /robot/odometry once parked')
        final_heading = max(e[2] for e in parked)
        self.assertLessEqual(final_heading, final_limit, 'heading off by %.1f deg once parked '
                             'after the hedgehog reboot' % math.degrees(final_heading))
        self.assertGreaterEqual(int(self.diagnostics.get('device_clock_resets', 0)), 1,
                                'hedge_bridge did not count the device clock reset: %s'
                                % self.diagnostics)
        self.assert_nodes_alive()


if __name__ == '__main__':
    rostest.rosrun('marvelmind_bridge', 'heading_integrity', HeadingIntegrity)
