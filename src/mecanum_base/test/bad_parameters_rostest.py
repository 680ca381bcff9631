#!/usr/bin/env python3
"""rostest: the real nodes, started against the test's master with a bad parameter, refuse to run."""
import unittest

import rospy
import rostest

from mecanum_common.ros.testing import run_node

from mecanum_common.settings import PARAMETER_EXIT_CODE

# (executable, node name, parameter, value on the command line, value as printed, accepted)
CASES = [
    ('base', 'bad_base_a', 'wheel_radius_m', '-0.1', '-0.1', 'a finite number in (0, inf) m'),
    ('base', 'bad_base_b', 'cmd_vel_timeout', '0.0', '0.0', 'a finite number in (0, 10] s'),
    ('base', 'bad_base_c', 'cmd_vel_timout', '0.3', '0.3', 'no such parameter'),
    ('sim_base', 'bad_sim_a', 'speed', '0.0', '0.0', 'a finite number in [0.01, 100]'),
    ('sim_base', 'bad_sim_b', 'half_track_m', 'wide', "'wide'", 'a finite number in (0, inf) m'),
    ('motor_driver', 'bad_driver_a', 'wheel_directions', '[1, 2, 1, 1]', '[1, 2, 1, 1]',
     'a list of four values, each +1 or -1 (order FL, FR, RL, RR)'),
    ('motor_driver', 'bad_driver_b', 'encoder_ticks_per_rev', '0', '0',
     'a finite number in (0, inf) ticks/rev'),
    # The deprecated name runs the same node, and says so.
    ('base_node', 'bad_old_name', 'rate_hz', '0.5', '0.5', 'a finite number in [1, 1000] Hz'),
]


class BadParametersTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node('bad_parameters_rostest')

    def test_nodes_exit_naming_the_parameter(self):
        for executable, name, param, value, printed, accepted in CASES:
            with self.subTest(node=executable, param=param):
                code, output = run_node('mecanum_base', executable, name,
                                        ['_%s:=%s' % (param, value)], timeout_s=20.0)
                self.assertEqual(code, PARAMETER_EXIT_CODE, output)
                self.assertIn('parameter /%s/%s = %s is invalid: accepted %s'
                              % (name, param, printed, accepted), output)
                self.assertEqual('mecanum_base/base_node is deprecated' in output,
                                 executable == 'base_node', output)

if __name__ == '__main__':
    rostest.rosrun('mecanum_base', 'bad_parameters_rostest', BadParametersTest)
