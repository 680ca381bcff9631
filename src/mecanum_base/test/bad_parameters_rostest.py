#!/usr/bin/env python3
"""rostest: the real nodes, started against the test's master with a bad parameter, refuse to run."""
import subprocess
import unittest

import rospy
import rostest

CASES = [
    ('base_node', 'bad_base_a', 'wheel_radius_m', '-0.1', 'accepted range (0, inf)'),
    ('base_node', 'bad_base_b', 'cmd_vel_timeout', '0.0', 'accepted range (0, 10]'),
    ('sim_base', 'bad_sim_a', 'speed', '0.0', 'accepted range [0.01, 100]'),
    ('sim_base', 'bad_sim_b', 'half_track_m', 'wide', 'must be a finite number'),
    ('motor_driver', 'bad_driver_a', 'wheel_directions', '[1, 2, 1, 1]', 'each +1 or -1'),
    ('motor_driver', 'bad_driver_b', 'encoder_ticks_per_rev', '0', 'accepted range (0, inf)'),
]


class BadParametersTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node('bad_parameters_rostest')

    def test_nodes_exit_naming_the_parameter(self):
        for node, name, param, value, expected in CASES:
            with self.subTest(node=node, param=param):
                proc = subprocess.run(
                    ['rosrun', 'mecanum_base', node, '__name:=' + name,
                     '_%s:=%s' % (param, value)],
                    stdout=subprocess.PIPE, stderr=subprocess.STDOUT, timeout=20,
                    universal_newlines=True)
                self.assertNotEqual(proc.returncode, 0, proc.stdout)
                self.assertIn('/%s/%s' % (name, param), proc.stdout)
                self.assertIn(expected, proc.stdout)


if __name__ == '__main__':
    rostest.rosrun('mecanum_base', 'bad_parameters_rostest', BadParametersTest)
