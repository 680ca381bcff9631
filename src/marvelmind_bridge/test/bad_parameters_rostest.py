#!/usr/bin/env python3
"""rostest: the marvelmind_bridge nodes exit at start-up with code 2 on a bad parameter, with the
stack's one message format ``parameter /node/name = value is invalid: accepted ...``."""
import unittest

import rospy
import rostest

from mecanum_common.ros.testing import run_node
from mecanum_common.settings import PARAMETER_EXIT_CODE

CASES = [
    ('hedge_bridge', ['_latency_s:=-0.5'],
     'parameter /bad_hedge_bridge_0/latency_s = -0.5 is invalid: accepted a finite number in '
     '[0, 5] s'),
    ('hedge_bridge', ['_heading_source:=compass'],
     'parameter /bad_hedge_bridge_1/heading_source = \'compass\' is invalid: accepted one of '
     'motion, pair_angle, imu_fusion'),
    ('hedge_bridge', ['_history_s:=0.01'],
     'parameter /bad_hedge_bridge_2/history_s = 0.01 is invalid: accepted a value > latency_s'),
    ('hedge_bridge', ['_gate_chi:=3.0'],
     'parameter /bad_hedge_bridge_3/gate_chi = 3.0 is invalid: accepted no such parameter'),
    ('hedge_serial', ['_baud:=12345'],
     'parameter /bad_hedge_serial_4/baud = 12345 is invalid: accepted one of 4800,'),
    ('sim_hedgehogs', ['_total_rate_hz:=0.0'],
     'parameter /bad_sim_hedgehogs_5/total_rate_hz = 0.0 is invalid: accepted a finite number '
     'in [0.05, 200] Hz'),
    ('sim_hedgehogs', ['_reboot_at_s:=-2.0'],
     'parameter /bad_sim_hedgehogs_6/reboot_at_s = -2.0 is invalid: accepted'),
]


class BadParameters(unittest.TestCase):
    def test_bad_parameters_stop_the_node_with_a_clear_message(self):
        rospy.init_node('bridge_bad_parameters', anonymous=True)
        for index, (node, args, expected) in enumerate(CASES):
            code, output = run_node('marvelmind_bridge', node, 'bad_%s_%d' % (node, index), args)
            self.assertEqual(code, PARAMETER_EXIT_CODE, '%s %s: exit code %d\n%s' % (
                node, args, code, output[-2000:]))
            self.assertIn(expected, output, '%s %s:\n%s' % (node, args, output))


if __name__ == '__main__':
    rostest.rosrun('marvelmind_bridge', 'bad_parameters', BadParameters)
