#!/usr/bin/env python3
"""rostest node: RViz loads rviz/mecanum_nav.rviz in a virtual display (Xvfb) without errors and
renders it; a screenshot (``import -window root``) is saved and must not be blank.

Parameters (private): rviz_config (path), screenshot (path, default
/tmp/mecanum_nav_integration/rviz.png), settle_s (wall seconds before the screenshot, 12).
"""
import os
import re
import subprocess
import tempfile
import time
import unittest

import rospy
import rostest
from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray


class RvizRender(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node('rviz_render')
        cls.tmp = tempfile.mkdtemp(prefix='rviz_render_')
        cls.xvfb = None
        cls.rviz = None

    @classmethod
    def tearDownClass(cls):
        for proc in (cls.rviz, cls.xvfb):
            if proc is not None and proc.poll() is None:
                proc.terminate()
                try:
                    proc.wait(10)
                except subprocess.TimeoutExpired:
                    proc.kill()

    def start_xvfb(self):
        read_fd, write_fd = os.pipe()
        type(self).xvfb = subprocess.Popen(
            ['Xvfb', '-displayfd', str(write_fd), '-screen', '0', '1280x800x24', '-nolisten',
             'tcp'], pass_fds=(write_fd,), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        os.close(write_fd)
        with os.fdopen(read_fd) as stream:
            number = stream.readline().strip()
        self.assertTrue(number.isdigit(), 'Xvfb did not report a display')
        return ':' + number

    def test_rviz_loads_config_and_renders(self):
        config = rospy.get_param('~rviz_config')
        self.assertTrue(os.path.isfile(config), config)
        display = self.start_xvfb()
        env = dict(os.environ, DISPLAY=display, LIBGL_ALWAYS_SOFTWARE='1')
        log_path = os.path.join(self.tmp, 'rviz.log')
        with open(log_path, 'w') as log:
            type(self).rviz = subprocess.Popen(['rviz', '-d', config], env=env, stdout=log,
                                               stderr=subprocess.STDOUT)
        # something to draw: an obstacle disc and the arena, on the topics the config shows
        pub = rospy.Publisher('/obstacle_tracker/markers', MarkerArray, queue_size=1, latch=True)
        disc = Marker(ns='obstacle_discs', id=1, type=Marker.CYLINDER, action=Marker.ADD)
        disc.header.frame_id = 'map'
        disc.pose.position.x = disc.pose.position.y = 1.0
        disc.pose.orientation.w = 1.0
        disc.scale.x = disc.scale.y = 0.2
        disc.scale.z = 0.1
        disc.color = ColorRGBA(0.2, 0.4, 0.9, 1.0)
        arena = Marker(ns='obstacle_inflation', id=2, type=Marker.LINE_STRIP, action=Marker.ADD)
        arena.header.frame_id = 'map'
        arena.pose.orientation.w = 1.0
        arena.scale.x = 0.03
        arena.color = ColorRGBA(1.0, 1.0, 0.0, 1.0)
        arena.points = [Point(x=x, y=y) for x, y in ((-0.5, -0.5), (2.5, -0.5), (2.5, 2.5),
                                                     (-0.5, 2.5), (-0.5, -0.5))]
        pub.publish(MarkerArray(markers=[disc, arena]))
        time.sleep(rospy.get_param('~settle_s', 12.0))
        self.assertIsNone(self.rviz.poll(), 'rviz exited (code %s):\n%s' % (
            self.rviz.returncode, open(log_path).read()[-3000:]))
        screenshot = rospy.get_param('~screenshot', '/tmp/mecanum_nav_integration/rviz.png')
        os.makedirs(os.path.dirname(screenshot), exist_ok=True)
        subprocess.run(['import', '-display', display, '-window', 'root', screenshot],
                       check=True, timeout=30)
        colours = int(subprocess.run(['identify', '-format', '%k', screenshot], check=True,
                                     stdout=subprocess.PIPE, timeout=30).stdout.strip())
        self.assertGreater(colours, 20, 'screenshot %s looks blank (%d colours)' % (screenshot,
                                                                                  colours))
        with open(log_path) as stream:
            errors = [line for line in stream if re.search(r'\[ ?ERROR\]|Failed to|Could not',
                                                            line)]
        self.assertEqual(errors, [], 'rviz reported errors:\n%s' % ''.join(errors))
        rospy.loginfo('rviz_render: screenshot %s with %d colours', screenshot, colours)


if __name__ == '__main__':
    rostest.rosrun('mecanum_nav', 'rviz_render', RvizRender)
