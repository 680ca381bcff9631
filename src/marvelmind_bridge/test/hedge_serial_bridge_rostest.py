#!/usr/bin/env python3
"""rostest: hedge_serial on a real pty feeds hedge_bridge; /robot/odometry follows the frames.

The test plays the robot's hedgehog (address 5): it streams 0x0081 position frames at 16 Hz into
a pty linked at ``~port`` (with garbage, a bad-CRC frame and flags=0x03 frames at a far-away
position mixed in), first standing still, then driving along +x at 0.1 m/s, and checks that
hedge_bridge's /robot/odometry stays near the emitted positions throughout.
"""
import math
import threading
import time
import unittest

import rospy
import rostest
from nav_msgs.msg import Odometry

from marvelmind_bridge.driver import protocol as p
from marvelmind_bridge.sim.pty_hedgehog import PtyHedgehog

ADDRESS = 5
RATE_HZ = 16.0
START_M = (1.0, 0.5)
SPEED_M_S = 0.1
LATENCY_MS = 50


class SerialFeedsBridge(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node('hedge_serial_bridge_rostest')
        cls.lock = threading.Lock()
        cls.odometry = []
        cls.hedgehog = PtyHedgehog(rospy.get_param('~port'))
        cls.sub = rospy.Subscriber('/robot/odometry', Odometry, cls._store, queue_size=100)
        cls.unix_ms = 1700000000000
        cls.tick = 0

    @classmethod
    def tearDownClass(cls):
        cls.hedgehog.close()

    @classmethod
    def _store(cls, msg):
        with cls.lock:
            cls.odometry.append((time.monotonic(), msg))

    def emit(self, x_m, y_m, extra_before=b''):
        self.unix_ms += int(1000 / RATE_HZ)
        frame = p.encode_position(ADDRESS, int(round(x_m * 1000)), int(round(y_m * 1000)), 0,
                                  self.unix_ms, time_since_emission_ms=LATENCY_MS)
        self.hedgehog.write_all(extra_before + frame)

    def stream(self, duration_s, position_at, disturb=True):
        """Emit frames for ``duration_s``; returns [(monotonic time, x, y)] of the valid ones."""
        emitted = []
        t0 = time.monotonic()
        n = int(duration_s * RATE_HZ)
        for i in range(n):
            t = i / RATE_HZ
            x, y = position_at(t)
            extra = b''
            if disturb and i % 7 == 3:
                extra = b'\x00\xff\x47\x81garbage'
            if disturb and i % 11 == 5:
                bad = bytearray(p.encode_position(ADDRESS, 0, 0, 0, self.unix_ms + 1))
                bad[-2] ^= 0x01
                extra += bytes(bad)
            if disturb and i % 13 == 6:
                # coordinates unavailable, far away: the bridge must drop it
                self.unix_ms += 1
                extra += p.encode_position(ADDRESS, -400, 2400, 0, self.unix_ms,
                                           flags=p.FLAG_TIMESTAMP_MS
                                           | p.FLAG_COORDINATES_UNAVAILABLE)
            self.emit(x, y, extra)
            emitted.append((time.monotonic(), x, y))
            time.sleep(max(0.0, t0 + (i + 1) / RATE_HZ - time.monotonic()))
        return emitted

    def odometry_since(self, t_start):
        with self.lock:
            return [(t, m) for t, m in self.odometry if t >= t_start]

    def test_odometry_follows_serial_positions(self):
        # stand still: the estimate settles on the emitted point
        still = self.stream(3.0, lambda t: START_M)
        settled = self.odometry_since(still[-1][0] - 1.0)
        self.assertGreater(len(settled), 10, 'no /robot/odometry while the serial driver streamed')
        still_errors = [math.hypot(m.pose.pose.position.x - START_M[0],
                                   m.pose.pose.position.y - START_M[1]) for _, m in settled]
        rospy.loginfo('standing still: worst %.4f m over %d estimates', max(still_errors),
                      len(still_errors))
        for _, msg in settled:
            self.assertEqual(msg.header.frame_id, 'map')
            error = math.hypot(msg.pose.pose.position.x - START_M[0],
                               msg.pose.pose.position.y - START_M[1])
            self.assertLess(error, 0.03, 'standing still: %.3f m off' % error)

        # drive along +x: compare each estimate with the position emitted closest in time
        moving = self.stream(4.0, lambda t: (START_M[0] + SPEED_M_S * t, START_M[1]))
        t_check = moving[0][0] + 1.5  # let the filter pick up the velocity
        samples = self.odometry_since(t_check)
        self.assertGreater(len(samples), 20)
        worst = 0.0
        for t, msg in samples:
            if t > moving[-1][0]:
                break
            _, x_ref, y_ref = min(moving, key=lambda e: abs(e[0] - t))
            worst = max(worst, math.hypot(msg.pose.pose.position.x - x_ref,
                                          msg.pose.pose.position.y - y_ref))
        rospy.loginfo('moving: worst %.4f m over %d estimates', worst, len(samples))
        self.assertLess(worst, 0.05, 'moving: worst %.3f m from the emitted positions' % worst)
        # the flags=0x03 frames at (-0.4, 2.4) never pulled the estimate anywhere near them
        with self.lock:
            far = min(math.hypot(m.pose.pose.position.x + 0.4, m.pose.pose.position.y - 2.4)
                      for _, m in self.odometry)
        self.assertGreater(far, 1.5)


if __name__ == '__main__':
    rostest.rosrun('marvelmind_bridge', 'hedge_serial_bridge', SerialFeedsBridge)
