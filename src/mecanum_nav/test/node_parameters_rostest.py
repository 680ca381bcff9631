#!/usr/bin/env python3
"""rostest: the mecanum_nav nodes exit at start-up (code 2) on a bad parameter, naming the
parameter, the value and the accepted range."""
import unittest

import rospy
import rostest

from mecanum_common.ros.testing import run_node
from mecanum_common.settings import PARAMETER_EXIT_CODE

CASES = [
    ('obstacle_tracker', ['_track_timeout_s:=-1.0'],
     '/track_timeout_s = -1.0 is invalid: accepted a finite number in (0, inf) s'),
    ('obstacle_tracker', ['_obstacle_addresses:=[11, 300]'],
     '/obstacle_addresses = [11, 300] is invalid: accepted'),
    ('obstacle_tracker', ['_static_obstacles:=[{x: 1.0, y: 0.5, radius: 0}]'],
     'static_obstacles[0].radius'),
    # the nodes on mecanum_common.settings: 'parameter /NODE/NAME = VALUE is invalid: accepted ...'
    ('mpc_dcbf', ['_odometry_timeout_s:=0.0'],
     'parameter {node}/odometry_timeout_s = 0.0 is invalid: accepted a finite number in (0, 10] s'),
    ('mpc_dcbf', ['_max_yaw_std_rad:=-0.1'],
     'parameter {node}/max_yaw_std_rad = -0.1 is invalid: accepted a finite number in (0, '),
    ('mpc_dcbf', ['_odometry_timeout:=0.2'],
     'parameter {node}/odometry_timeout = 0.2 is invalid: accepted no such parameter'),
    ('mpc_dcbf', ['_controller_overrides:={gamma: 5.0}'],
     'parameter {node}/controller_overrides.gamma = 5.0 is invalid: accepted a valid '
     'ControllerSettings value (gamma'),
    ('mpc_dcbf', ['_scenario:=no_such_scenario'],
     "parameter {node}/scenario = 'no_such_scenario' is invalid: accepted a shipped scenario"),
    ('mpc_dcbf', ['_controller_config:=/nonexistent/controller.yaml'],
     "parameter {node}/controller_config = '/nonexistent/controller.yaml' is invalid: accepted a "
     "readable YAML file (cannot read"),
    ('sim_obstacles', ['_scenario:=no_such_scenario'],
     "parameter {node}/scenario = 'no_such_scenario' is invalid: accepted a shipped scenario"),
    ('sim_obstacles', ['_rate_hz:=0.0'],
     'parameter {node}/rate_hz = 0.0 is invalid: accepted a finite number in (0, 200] Hz'),
    ('mission_monitor', ['_scenario:=setpoint_free', '_settle_s:=-1.0'],
     'parameter {node}/settle_s = -1.0 is invalid: accepted a finite number in [0, 60] s'),
]


class NodeParameters(unittest.TestCase):
    def test_bad_parameters_stop_the_node_with_a_clear_message(self):
        rospy.init_node('node_parameters', anonymous=True)
        for index, (node, args, expected) in enumerate(CASES):
            name = 'bad_%s_%d' % (node, index)
            expected = expected.format(node='/' + name)
            code, output = run_node('mecanum_nav', node, name, args)
            self.assertEqual(code, PARAMETER_EXIT_CODE, '%s %s: exit code %d\n%s' % (
                node, args, code, output[-2000:]))
            self.assertIn(expected, output, '%s %s:\n%s' % (node, args, output))


if __name__ == '__main__':
    rostest.rosrun('mecanum_nav', 'node_parameters_check', NodeParameters)
