#!/usr/bin/env python3
"""rostest: the real motor_driver node against the firmware logic on simulated motors behind a pty.

/wheel_cmd -> driver (polarity [1, -1, 1, -1]) -> V frames -> firmware PID -> simulated motors ->
encoder counts -> E frames -> driver -> /wheel_states, plus the firmware's watchdog, its error
reports, line noise in both directions, and an unplug/replug of the pty.
"""
import os
import sys
import threading
import time
import unittest

import rospy
import rostest
from sensor_msgs.msg import JointState

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
import config  # noqa: E402  (the firmware's modules, importable once the path is set)
from protocol import FLAG_HEARTBEAT_STOP  # noqa: E402
from sim_board import PtyBoard  # noqa: E402

from mecanum_common.ros.testing import MotorDriverOutputs

NAMES = ['front_left_wheel', 'front_right_wheel', 'rear_left_wheel', 'rear_right_wheel']
WHEEL_DIRECTIONS = [1, -1, 1, -1]     # as in firmware_motor_driver.test
SPEED_TOLERANCE_RAD_S = 0.12


class Commander:
    """Publishes a /wheel_cmd at 20 Hz from a thread until told otherwise (None = silent)."""

    def __init__(self, publisher):
        self.publisher = publisher
        self.speeds = None
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        while not rospy.is_shutdown():
            speeds = self.speeds
            if speeds is not None:
                self.publisher.publish(JointState(name=NAMES, velocity=speeds))
            time.sleep(0.05)


class FirmwareMotorDriverTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node('firmware_motor_driver_rostest')
        cls.sim = PtyBoard(rospy.get_param('~port')).start()
        outputs = MotorDriverOutputs()
        cls.lock, cls.states = outputs.lock, outputs.states
        cls.diagnostics, cls.logs = outputs.diagnostics, outputs.logs
        publisher = rospy.Publisher('/wheel_cmd', JointState, queue_size=10)
        cls.commander = Commander(publisher)
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline and not (
                cls.states and cls.sim.board.commands_received and cls.diagnostics
                and publisher.get_num_connections()):
            time.sleep(0.05)

    @classmethod
    def tearDownClass(cls):
        cls.sim.stop()


    # ---- helpers -------------------------------------------------------------------------------
    def states_since(self, t0):
        with self.lock:
            return [m for t, m in self.states if t >= t0]

    def logs_since(self, t0, text):
        with self.lock:
            return [m.msg for t, m in self.logs if t >= t0 and text in m.msg]

    def last_diagnostic_values(self, after):
        deadline = time.monotonic() + 3.0
        while time.monotonic() < deadline:
            with self.lock:
                recent = [s for t, s in self.diagnostics if t > after]
            if recent:
                return recent[-1], {kv.key: kv.value for kv in recent[-1].values}
            time.sleep(0.05)
        self.fail('no /diagnostics from motor_driver after t=%.1f' % after)

    def wait_for(self, condition, timeout_s, step_s=0.01):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if condition():
                return True
            time.sleep(step_s)
        return condition()

    def physical_speeds(self):
        with self.sim.lock:
            return self.sim.hal.wheel_speeds()

    def assert_wheel_states_near(self, t0, t1, expected, tolerance=SPEED_TOLERANCE_RAD_S):
        """Mean /wheel_states velocity per wheel between t0 and t1 close to ``expected``."""
        with self.lock:
            window = [m for t, m in self.states if t0 <= t <= t1]
        self.assertGreater(len(window), 10, 'too few /wheel_states in the window')
        for wheel, want in enumerate(expected):
            mean = sum(m.velocity[wheel] for m in window) / len(window)
            self.assertAlmostEqual(mean, want, delta=tolerance,
                                   msg='%s: mean %.3f, commanded %.3f' % (NAMES[wheel], mean, want))
        return window

    def drive(self, speeds, settle_s):
        self.commander.speeds = speeds
        time.sleep(settle_s)

    # ---- tests ---------------------------------------------------------------------------------
    def test_a_driver_logs_the_firmware_banner(self):
        # The banner comes at boot, possibly before this test's /rosout subscription connected:
        # the driver keeps it in its diagnostics (board_info) too, which are published at 1 Hz.
        self.assertTrue(self.sim.board.commands_received, 'the driver never reached the board')
        banner = 'mecanum_board firmware %s, protocol %s' % (config.FIRMWARE_VERSION,
                                                             config.PROTOCOL_VERSION)
        _, values = self.last_diagnostic_values(0.0)
        self.assertIn(banner, values.get('board_info', ''))

    def test_b_commanded_speeds_become_wheel_states(self):
        commanded = [2.0, -3.0, 4.0, 1.5]
        received_before = self.sim.board.commands_received
        self.drive(commanded, 2.0)
        t0 = time.monotonic()
        time.sleep(1.0)
        window = self.assert_wheel_states_near(t0, time.monotonic(), commanded)
        self.assertGreaterEqual(len(window), 40)       # E frames at 50 Hz
        self.assertLessEqual(len(window), 60)
        motor_targets = [s * d for s, d in zip(commanded, WHEEL_DIRECTIONS)]
        self.assertEqual(self.sim.board.targets, motor_targets)
        for got, want in zip(self.physical_speeds(), motor_targets):
            self.assertAlmostEqual(got, want, delta=0.2)
        rate = (self.sim.board.commands_received - received_before) / (time.monotonic() - t0 + 2.0)
        self.assertGreater(rate, 15.0)                 # the driver's 20 Hz V frames
        self.assertLess(rate, 25.0)
        self.assertEqual(self.sim.board.flags, 0)

    def test_c_stale_wheel_cmd_stops_the_wheels_through_the_heartbeat(self):
        self.drive([3.0, 3.0, 3.0, 3.0], 1.0)
        trips = self.sim.board.watchdog.trips
        self.commander.speeds = None
        time.sleep(1.0)
        t0 = time.monotonic()
        time.sleep(0.5)
        self.assert_wheel_states_near(t0, time.monotonic(), [0.0] * 4, tolerance=0.02)
        # the driver's zeros kept the board's watchdog fed: a stop by command, not by timeout
        self.assertEqual(self.sim.board.watchdog.trips, trips)
        self.assertEqual(self.sim.board.flags, 0)

    def test_d_board_watchdog_brakes_when_the_host_goes_silent(self):
        self.drive([3.0, 3.0, 3.0, 3.0], 1.5)
        trips = self.sim.board.watchdog.trips
        muted = time.monotonic()
        self.sim.link.muted_input = True    # a broken RX wire: the driver still sends, nothing arrives
        self.assertTrue(self.wait_for(lambda: self.sim.board.flags & FLAG_HEARTBEAT_STOP, 2.0,
                                      step_s=0.002))
        stop_delay = time.monotonic() - muted
        # the last frame arrived up to one send period (50 ms) before the mute
        self.assertGreater(stop_delay, config.HEARTBEAT_TIMEOUT_MS / 1000.0 - 0.06)
        self.assertLess(stop_delay, config.HEARTBEAT_TIMEOUT_MS / 1000.0 + 0.15)
        self.assertEqual(self.sim.board.watchdog.trips, trips + 1)
        time.sleep(0.6)
        t0 = time.monotonic()
        time.sleep(0.4)
        self.assert_wheel_states_near(t0, time.monotonic(), [0.0] * 4, tolerance=0.02)
        self.assertTrue(self.logs_since(muted, 'motor board reports: heartbeat timeout stop'))
        status, _ = self.last_diagnostic_values(time.monotonic())
        self.assertIn('heartbeat timeout stop', status.message)

        resumed = time.monotonic()
        self.sim.link.muted_input = False
        time.sleep(1.5)
        t0 = time.monotonic()
        time.sleep(0.5)
        self.assert_wheel_states_near(t0, time.monotonic(), [3.0] * 4)
        self.assertTrue(self.logs_since(resumed, 'motor board status back to ok'))
        self.assertTrue(self.logs_since(resumed, 'motor board: mecanum_board firmware'))

    def test_e_bad_checksums_are_reported_and_change_nothing(self):
        commanded = [2.0, 2.0, 2.0, 2.0]
        self.drive(commanded, 1.5)
        bad_before = self.sim.board.bad_frames
        _, values = self.last_diagnostic_values(time.monotonic())
        corrupt_before = int(values['corrupt_frames'])
        t0 = time.monotonic()
        peak = 0.0
        for seq in range(10):
            # host -> board: fast speeds with a wrong checksum; board -> host: a wild E frame
            self.sim.link.inject_to_board(b'$V,%d,20.000,20.000,20.000,20.000*00\n' % seq)
            self.sim.link.inject_to_host(b'$E,1,999999,999999,999999,999999,0*00\n')
            time.sleep(0.15)
            peak = max([peak] + [abs(s) for s in self.physical_speeds()])
        t1 = time.monotonic()
        self.assertEqual(self.sim.board.bad_frames - bad_before, 10)
        self.assertLess(peak, 2.3, 'a corrupt V frame reached the motors')
        self.assert_wheel_states_near(t0, t1, commanded)
        with self.lock:
            during = [m for t, m in self.states if t0 <= t <= t1]
        self.assertTrue(all(abs(v - 2.0) < 1.0 for m in during for v in m.velocity),
                        'a corrupt E frame reached /wheel_states')
        reports = self.logs_since(t0, 'motor board: error: bad checksum (got 00')
        self.assertGreaterEqual(len(reports), 5)           # rate-limited to one per 100 ms
        _, values = self.last_diagnostic_values(time.monotonic() + 0.1)
        self.assertGreaterEqual(int(values['corrupt_frames']) - corrupt_before, 10)

    def test_f_unplug_and_replug_reconnects(self):
        self.drive([1.0, 1.0, 1.0, 1.0], 1.0)
        connects_before = len(self.logs_since(0, 'connected to the motor board'))
        unplugged = time.monotonic()
        self.sim.unplug()
        self.assertTrue(self.wait_for(lambda: self.logs_since(unplugged, 'lost the motor board'),
                                      2.0))
        status, _ = self.last_diagnostic_values(time.monotonic())
        self.assertEqual(status.message, 'disconnected')
        time.sleep(0.5)
        self.assertTrue(self.sim.board.flags & FLAG_HEARTBEAT_STOP)   # no commands: braked
        self.assertTrue(all(abs(s) < 0.05 for s in self.physical_speeds()))

        replugged = time.monotonic()
        self.sim.plug()
        self.assertTrue(self.wait_for(
            lambda: len(self.logs_since(0, 'connected to the motor board')) > connects_before, 5.0))
        time.sleep(2.0)
        t0 = time.monotonic()
        time.sleep(0.5)
        self.assert_wheel_states_near(t0, time.monotonic(), [1.0] * 4)
        after = self.states_since(replugged)
        peak = max((abs(v) for m in after for v in m.velocity), default=0.0)
        # 1 rad/s commanded; a reconnect glitch (stale counts over the outage) would read far
        # above 2 rad/s, while PID overshoot of the simulated motor when this 2-core machine
        # starves the board thread stays below it.
        self.assertLess(peak, 2.0, 'speed spike after the reconnect: %.2f rad/s' % peak)
        self.assertEqual(self.sim.board.flags, 0)


if __name__ == '__main__':
    rostest.rosrun('mecanum_workspace', 'firmware_motor_driver', FirmwareMotorDriverTest)
