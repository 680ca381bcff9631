#!/usr/bin/env python3
"""rostest node for the whole-graph integration tests (test/*.test): waits for mission_monitor's
verdict and asserts on it (goal / square reached in time, no collision, clearance >= d_safe - 2 cm,
measured from ground truth), on the /cmd_vel rate over the mission (simulated time), and on the
marker namespaces against the RViz configuration, and with check_base_certified on base_node's
diagnostics: executed = certified (issue 18), no command of the mission was rescaled or
rate-limited by the base (saturation_events and acceleration_limited_ticks stay 0).

Parameters (private): wall_timeout_s (float, 300), cmd_rate_hz (float, 10; 0 = no check),
cmd_rate_tolerance (float, 0.15 = 15 %), check_markers (bool, false), rviz_config (path),
check_base_certified (bool, false).
"""
import json
import threading
import unittest

import rospy
import rostest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist
from std_msgs.msg import String, Time
from visualization_msgs.msg import MarkerArray

from mecanum_nav import markers


def rviz_namespaces(path, topic):
    """Enabled namespaces of the MarkerArray display on ``topic`` in an .rviz file."""
    import yaml
    with open(path) as stream:
        config = yaml.safe_load(stream)
    for display in config['Visualization Manager']['Displays']:
        if display.get('Class') == 'rviz/MarkerArray' and display.get('Marker Topic') == topic:
            return {ns for ns, on in display.get('Namespaces', {}).items() if on}
    raise AssertionError('no MarkerArray display for %s in %s' % (topic, path))


class MissionCheck(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node('mission_check')
        cls.lock = threading.Lock()
        cls.result = None
        cls.start = None
        cls.cmd_times = []
        cls.namespaces = {'/mpc_dcbf/markers': set(), '/obstacle_tracker/markers': set()}
        rospy.Subscriber('/mission_monitor/result', String, cls.on_result)
        rospy.Subscriber('/mission/start', Time, cls.on_start)
        rospy.Subscriber('/cmd_vel', Twist, cls.on_cmd, queue_size=50)
        cls.base_status = None   # the latest base_node watchdog status: {key: value}
        cls.base_status_after_result = None
        if rospy.get_param('~check_base_certified', False):
            rospy.Subscriber('/diagnostics', DiagnosticArray, cls.on_diagnostics, queue_size=20)
        if rospy.get_param('~check_markers', False):
            for topic in cls.namespaces:
                rospy.Subscriber(topic, MarkerArray, cls.on_markers, callback_args=topic,
                                 queue_size=5)
        deadline = rospy.get_param('~wall_timeout_s', 300.0)
        import time
        end = time.monotonic() + deadline
        while time.monotonic() < end and not rospy.is_shutdown():
            with cls.lock:
                if cls.result is not None:
                    break
            time.sleep(0.2)
        if rospy.get_param('~check_base_certified', False):
            # base_node publishes its diagnostics every ~1 s (simulated): wait for one that left
            # after the verdict, so it covers the whole mission.
            end = time.monotonic() + 30.0
            while time.monotonic() < end and not rospy.is_shutdown():
                with cls.lock:
                    if cls.result is None or cls.base_status_after_result is not None:
                        break
                time.sleep(0.2)

    @classmethod
    def on_diagnostics(cls, msg):
        for status in msg.status:
            if status.name.endswith('command watchdog and odometry'):
                values = {item.key: item.value for item in status.values}
                with cls.lock:
                    cls.base_status = values
                    if cls.result is not None:
                        cls.base_status_after_result = values

    @classmethod
    def on_result(cls, msg):
        with cls.lock:
            cls.result = json.loads(msg.data)
            cls.result_time = rospy.Time.now()

    @classmethod
    def on_start(cls, msg):
        cls.start = msg.data

    @classmethod
    def on_cmd(cls, _msg):
        with cls.lock:
            if cls.result is None:
                cls.cmd_times.append(rospy.Time.now().to_sec())

    @classmethod
    def on_markers(cls, msg, topic):
        with cls.lock:
            cls.namespaces[topic].update(m.ns for m in msg.markers if m.ns)

    def verdict(self):
        self.assertIsNotNone(self.result, 'mission_monitor gave no result within %.0f s of wall '
                             'time' % rospy.get_param('~wall_timeout_s', 300.0))
        return self.result

    def test_1_goal_reached_in_time(self):
        result = self.verdict()
        self.assertEqual(result['outcome'], 'reached', result)
        self.assertIsNotNone(result['time_to_goal_s'])

    def test_2_no_collision(self):
        result = self.verdict()
        self.assertFalse(result['collision'], result)
        if result['min_clearance_m'] is not None:
            self.assertGreater(result['min_clearance_m'], 0.0, result)

    def test_3_clearance_at_least_d_safe_minus_2cm(self):
        result = self.verdict()
        if result['min_clearance_m'] is not None:
            self.assertGreaterEqual(result['min_clearance_m'], result['clearance_limit_m'],
                                    result)
        self.assertTrue(result['success'], result['reasons'])

    def test_4_cmd_vel_at_control_rate(self):
        rate = rospy.get_param('~cmd_rate_hz', 10.0)
        if rate <= 0:
            return
        self.verdict()
        start = self.start.to_sec() if self.start is not None else 0.0
        times = [t for t in self.cmd_times if t >= start]
        self.assertGreater(len(times), 20, 'too few /cmd_vel messages: %d' % len(times))
        measured = (len(times) - 1) / (times[-1] - times[0])
        tolerance = rospy.get_param('~cmd_rate_tolerance', 0.15)
        self.assertLess(abs(measured - rate), tolerance * rate,
                        '/cmd_vel at %.2f Hz (simulated time), expected %.1f Hz' % (measured,
                                                                                    rate))

    def test_6_obstacle_tracking_error_reported(self):
        """With ~max_obstacle_rms_position_m set: the mission report carries the tracker's error
        against the ground truth, and it is within that bound."""
        bound = rospy.get_param('~max_obstacle_rms_position_m', None)
        if bound is None:
            return
        tracking = self.verdict()['obstacle_tracking']
        self.assertGreater(tracking['samples'], 50, tracking)
        self.assertLessEqual(tracking['rms_position_m'], bound, tracking)
        self.assertIsNotNone(tracking['rms_velocity_m_s'], tracking)

    def test_7_base_executed_every_command_unchanged(self):
        """Executed = certified: base_node never rescaled (saturation) nor rate-limited
        (acceleration limit, tick by tick) a command through the mission."""
        if not rospy.get_param('~check_base_certified', False):
            return
        self.verdict()
        status = self.base_status_after_result
        self.assertIsNotNone(status, 'no base_node diagnostics after the mission verdict (last '
                             'seen: %r)' % (self.base_status,))
        self.assertEqual(status['acceleration_limited_ticks'], '0', status)
        self.assertEqual(status['saturation_events'], '0', status)

    def test_5_marker_namespaces_match_rviz_config(self):
        if not rospy.get_param('~check_markers', False):
            return
        config = rospy.get_param('~rviz_config')
        for topic, seen in self.namespaces.items():
            expected = rviz_namespaces(config, topic)
            self.assertTrue(seen, 'no markers on %s' % topic)
            self.assertEqual(seen - expected, set(), 'namespaces on %s not enabled in %s'
                             % (topic, config))
            # every configured namespace is used by the node (raw fixes need hedge_pos_ang),
            # but those drawn only in some situations (homotopy candidates: K > 1 and an
            # obstacle near the plan) need not appear in every scenario
            self.assertEqual(expected - seen - set(markers.CONDITIONAL_NAMESPACES), set(),
                             'namespaces of %s never published on %s' % (config, topic))


if __name__ == '__main__':
    rostest.rosrun('mecanum_nav', 'mission_check', MissionCheck)
