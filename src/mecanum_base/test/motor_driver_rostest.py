#!/usr/bin/env python3
"""rostest: motor_driver against a real pty playing the motor board, corrupt frames and unplug included."""
import math
import os
import threading
import time
import unittest

import rosnode
import rospy
import rostest
from sensor_msgs.msg import JointState

from mecanum_common.ros.testing import MotorDriverOutputs
from mecanum_base.driver.motor_protocol import (ProtocolError, encode_encoder_frame, frame,
                                         parse_host_line)

NAMES = ['front_left_wheel', 'front_right_wheel', 'rear_left_wheel', 'rear_right_wheel']
CORRUPT_LINES = [
    b'$E,1,999999,999999,999999,999999,0*00\n',      # bad checksum
    b'garbage without any framing\n',
    b'$E,12,34\n',                                     # truncated, no checksum
    frame('E,1,2,3') ,                                 # valid checksum, wrong field count
    b'\x00\xff\xfe$E\n',
]


class BoardOnPty:
    """Plays the motor board: reads V frames, sends E frames at 50 Hz from its motor speeds."""

    def __init__(self, port, ticks_per_rev):
        self.port = port
        self.ticks_per_rad = ticks_per_rev / (2.0 * math.pi)
        self.lock = threading.Lock()
        self.received = []                 # (monotonic time, seq, speeds)
        self.motor_speeds = [0.0] * 4      # rad/s, what the encoders measure
        self.inject_corrupt = False
        self.counts = [0.0] * 4
        self.board_ms = 0
        self.master = self.slave = None
        self.running = True
        if os.path.lexists(port):
            os.unlink(port)
        self.plug()
        self.thread = threading.Thread(target=self.run, daemon=True)
        self.thread.start()

    def plug(self):
        master, slave = os.openpty()
        os.set_blocking(master, False)
        os.symlink(os.ttyname(slave), self.port)
        with self.lock:
            self.master, self.slave = master, slave

    def unplug(self):
        with self.lock:
            master, slave, self.master, self.slave = self.master, self.slave, None, None
        os.unlink(self.port)
        os.close(master)
        os.close(slave)

    def run(self):
        buffer = b''
        corrupt_index = 0
        while self.running:
            time.sleep(0.02)
            with self.lock:
                master = self.master
                if master is None:
                    continue
                try:
                    buffer += os.read(master, 4096)
                except (BlockingIOError, OSError):
                    pass
                *lines, buffer = buffer.split(b'\n')
                for line in lines:
                    try:
                        seq, speeds = parse_host_line(line)
                    except ProtocolError:
                        continue
                    self.received.append((time.monotonic(), seq, speeds))
                self.board_ms += 20
                for i in range(4):
                    self.counts[i] += self.motor_speeds[i] * self.ticks_per_rad * 0.02
                out = encode_encoder_frame(self.board_ms, [int(round(c)) for c in self.counts])
                if self.inject_corrupt:
                    out = CORRUPT_LINES[corrupt_index % len(CORRUPT_LINES)] + out
                    corrupt_index += 1
                try:
                    os.write(master, out)
                except OSError:
                    pass

    def frames_since(self, t0):
        with self.lock:
            return [r for r in self.received if r[0] >= t0]


class MotorDriverTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node('motor_driver_rostest')
        cls.board = BoardOnPty(rospy.get_param('~port'), rospy.get_param('~encoder_ticks_per_rev'))
        outputs = MotorDriverOutputs()
        cls.lock, cls.states = outputs.lock, outputs.states
        cls.diagnostics, cls.logs = outputs.diagnostics, outputs.logs
        cls.cmd_pub = rospy.Publisher('/wheel_cmd', JointState, queue_size=10)
        deadline = time.monotonic() + 15.0
        while time.monotonic() < deadline and not (cls.states and cls.board.received
                                                    and cls.cmd_pub.get_num_connections()):
            time.sleep(0.05)


    def states_since(self, t0):
        with self.lock:
            return [m for t, m in self.states if t >= t0]

    def command(self, speeds, duration_s):
        msg = JointState(name=NAMES, velocity=speeds)
        end = time.monotonic() + duration_s
        while time.monotonic() < end:
            self.cmd_pub.publish(msg)
            time.sleep(0.05)

    def test_a_commands_reach_board_with_polarity_at_fixed_rate(self):
        self.assertTrue(self.board.received, 'the driver never sent a frame to the pty')
        t0 = time.monotonic()
        self.command([1.0, 2.0, 3.0, 4.0], 1.0)
        frames = self.board.frames_since(t0 + 0.2)
        self.assertEqual(frames[-1][2], [1.0, -2.0, 3.0, -4.0])
        self.assertGreaterEqual(len(frames), 12)   # 20 Hz over 0.8 s = 16
        self.assertLessEqual(len(frames), 20)
        seqs = [f[1] for f in frames]
        self.assertTrue(all((b - a) % 65536 == 1 for a, b in zip(seqs, seqs[1:])))

    def test_b_encoder_frames_become_wheel_states_with_polarity(self):
        self.board.motor_speeds = [2.0, -2.0, 1.0, 0.0]
        time.sleep(0.3)
        t0 = time.monotonic()
        time.sleep(0.5)
        states = self.states_since(t0)
        self.assertGreater(len(states), 15)   # 50 Hz
        for msg in states:
            self.assertEqual(list(msg.name), NAMES)
            for got, want in zip(msg.velocity, [2.0, 2.0, 1.0, 0.0]):
                self.assertAlmostEqual(got, want, delta=0.01)
        self.assertGreater(states[-1].position[0], states[0].position[0])
        self.assertGreater(states[-1].position[1], states[0].position[1])

    def test_c_corrupt_frames_are_rejected_not_used(self):
        self.board.motor_speeds = [1.0, 1.0, 1.0, 1.0]
        time.sleep(0.2)
        t0 = time.monotonic()
        self.board.inject_corrupt = True
        time.sleep(1.2)
        self.board.inject_corrupt = False
        states = self.states_since(t0)
        self.assertGreater(len(states), 20)   # the good frames still come through
        for msg in states:
            for got, want in zip(msg.velocity, [1.0, -1.0, 1.0, -1.0]):
                self.assertAlmostEqual(got, want, delta=0.01)
        time.sleep(1.1)
        with self.lock:
            status = self.diagnostics[-1][1]
        values = {kv.key: kv.value for kv in status.values}
        self.assertGreaterEqual(int(values['corrupt_frames']), 10)
        with self.lock:
            self.assertTrue(any('rejected frame' in l.msg for _, l in self.logs))

    def test_d_stale_wheel_cmd_keeps_heartbeat_with_zeros(self):
        self.command([1.0, 1.0, 1.0, 1.0], 0.3)
        time.sleep(0.6)
        t0 = time.monotonic()
        time.sleep(0.5)
        frames = self.board.frames_since(t0)
        self.assertGreaterEqual(len(frames), 7)
        self.assertTrue(all(f[2] == [0.0, 0.0, 0.0, 0.0] for f in frames))

    def test_e_survives_unplug_and_replug(self):
        self.board.unplug()
        time.sleep(1.5)
        with self.lock:
            status = self.diagnostics[-1][1]
            warned = any('lost the motor board' in l.msg for _, l in self.logs)
        self.assertEqual(status.message, 'disconnected')
        self.assertTrue(warned)
        self.board.plug()
        t0 = time.monotonic()
        deadline = t0 + 5.0
        while time.monotonic() < deadline and not (self.board.frames_since(t0)
                                                   and self.states_since(t0)):
            time.sleep(0.05)
        self.assertTrue(self.board.frames_since(t0), 'no frames after replug')
        self.assertTrue(self.states_since(t0), 'no /wheel_states after replug')
        self.command([0.5, 0.5, 0.5, 0.5], 0.5)
        self.assertEqual(self.board.frames_since(t0)[-1][2], [0.5, -0.5, 0.5, -0.5])

    def test_z_shutdown_sends_zero_speeds(self):
        msg = JointState(name=NAMES, velocity=[2.0, 2.0, 2.0, 2.0])
        stop = threading.Event()

        def keep_commanding():
            while not stop.is_set():
                self.cmd_pub.publish(msg)
                time.sleep(0.05)
        thread = threading.Thread(target=keep_commanding, daemon=True)
        thread.start()
        time.sleep(0.5)
        self.assertEqual(self.board.received[-1][2], [2.0, -2.0, 2.0, -2.0])
        rosnode.kill_nodes(['/motor_driver'])
        time.sleep(1.5)
        stop.set()
        last = self.board.received[-3:]
        self.assertEqual([f[2] for f in last], [[0.0] * 4] * 3)


if __name__ == '__main__':
    rostest.rosrun('mecanum_base', 'motor_driver_rostest', MotorDriverTest)
