#!/usr/bin/env python3
"""rostest: hedge_serial on a real pty publishes the upstream topics, resyncs and reconnects.

The test plays the hedgehog: it owns a pty whose slave is linked at ``~port`` (the path the
driver opens), writes frames (the NOTES.md 5.11 vectors, split across writes, garbage and bad-CRC
frames between them, a flags=0x03 frame), reads the driver's waypoint acknowledgement, and unplugs
(closes the pty, removes the link) and replugs to check the reconnect.
"""
import threading
import time
import unittest

import rospy
import rostest
from diagnostic_msgs.msg import DiagnosticArray
from std_msgs.msg import Float64MultiArray

from marvelmind_nav.msg import (beacon_distance, beacon_pos_a, hedge_imu_fusion, hedge_imu_raw,
                                hedge_pos, hedge_pos_a, hedge_pos_ang, hedge_quality,
                                hedge_telemetry, marvelmind_waypoint)

from marvelmind_bridge.driver import protocol as p
from marvelmind_bridge.sim.pty_hedgehog import PtyHedgehog

from marvelmind_vectors import FRAME_0001, FRAME_0011, FRAME_0012, FRAME_0081
NS = '/mm/'
TOPICS = {
    'hedge_pos_ang': hedge_pos_ang, 'hedge_pos_a': hedge_pos_a, 'hedge_pos': hedge_pos,
    'beacons_pos_a': beacon_pos_a, 'hedge_imu_raw': hedge_imu_raw,
    'hedge_imu_fusion': hedge_imu_fusion, 'beacon_raw_distance': beacon_distance,
    'hedge_telemetry': hedge_telemetry, 'hedge_quality': hedge_quality,
    'marvelmind_waypoint': marvelmind_waypoint, 'hedge_latency': Float64MultiArray,
}


class HedgeSerialOnPty(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node('hedge_serial_rostest')
        cls.lock = threading.Lock()
        cls.received = {name: [] for name in TOPICS}
        cls.diagnostics = []
        cls.hedgehog = PtyHedgehog(rospy.get_param('~port'))
        cls.subscribers = [
            rospy.Subscriber(NS + name, msg_type, cls._store, callback_args=name, queue_size=200)
            for name, msg_type in TOPICS.items()]
        cls.subscribers.append(rospy.Subscriber('/diagnostics', DiagnosticArray,
                                                cls._store_diagnostics, queue_size=50))
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline and not all(
                s.get_num_connections() > 0 for s in cls.subscribers):
            time.sleep(0.05)
        cls.connected = all(s.get_num_connections() > 0 for s in cls.subscribers)

    @classmethod
    def tearDownClass(cls):
        cls.hedgehog.close()

    @classmethod
    def _store(cls, msg, name):
        with cls.lock:
            cls.received[name].append(msg)

    @classmethod
    def _store_diagnostics(cls, msg):
        for status in msg.status:
            # diagnostic_updater names it '<node name without the leading slash>: serial port'.
            if status.name.endswith('hedge_serial: serial port'):
                with cls.lock:
                    cls.diagnostics.append(status)

    def wait_for(self, predicate, timeout_s=10.0):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            with self.lock:
                if predicate():
                    return True
            time.sleep(0.02)
        with self.lock:
            return predicate()

    def latest_diagnostics(self):
        with self.lock:
            status = self.diagnostics[-1] if self.diagnostics else None
        return status, {kv.key: kv.value for kv in status.values} if status else {}

    def count(self, name):
        return len(self.received[name])

    def test_1_vectors_on_split_garbled_stream(self):
        self.assertTrue(self.connected, 'driver topics never connected')
        bad_crc = bytearray(FRAME_0011)
        bad_crc[10] ^= 0x40
        old_firmware = p.encode_position(5, 100, 200, 300, 64, flags=0x00,
                                         orientation_word=0x1000 | 1234,
                                         time_since_emission_ms=250, code=p.CODE_POSITION_MM)
        unavailable = p.encode_position(5, 0, 0, 0, 2000, flags=0x03, time_since_emission_ms=7,
                                        code=p.CODE_POSITION_MM)
        writes = [b'\x00\x13garbage\xff', FRAME_0011[:4], FRAME_0011[4:17], FRAME_0011[17:],
                  bytes(bad_crc), b'\xff\x47\x11', FRAME_0081, b'\xff\xff\x4a\x01', FRAME_0001,
                  old_firmware[:1], old_firmware[1:], unavailable + FRAME_0012]
        for chunk in writes:
            self.hedgehog.write_all(chunk)
            time.sleep(0.03)
        self.assertTrue(self.wait_for(lambda: self.count('hedge_pos_ang') >= 5
                                      and self.count('beacons_pos_a') >= 2),
                        'positions: %d' % self.count('hedge_pos_ang'))
        time.sleep(0.3)  # anything extra (e.g. the bad-CRC frame) would have arrived by now
        with self.lock:
            ang = list(self.received['hedge_pos_ang'])
            pos_a = list(self.received['hedge_pos_a'])
            pos = list(self.received['hedge_pos'])
            beacons = list(self.received['beacons_pos_a'])
            latency = list(self.received['hedge_latency'])
        self.assertEqual(len(ang), 5)
        self.assertEqual(len(pos_a), 5)
        self.assertEqual(len(pos), 5)
        expected = [  # address, timestamp_ms (pos_a), x, y, z, flags, angle, timestamp (pos_ang)
            (5, 1000, 1.234, -0.567, 0.890, 2, 0.0, 1000),
            (5, 1700000000123, 1.234, -0.567, 0.890, 2, 0.0, 1700000000123),
            (5, 1000, 1.230, -0.570, 0.890, 2, 0.0, 1000),
            (5, 1000, 0.100, 0.200, 0.300, 0, 123.4, 64),
            (5, 2000, 0.0, 0.0, 0.0, 3, 0.0, 2000),
        ]
        for i, (addr, ts, x, y, z, flags, angle, ts_ang) in enumerate(expected):
            self.assertEqual((ang[i].address, pos_a[i].address), (addr, addr), i)
            self.assertEqual((pos_a[i].timestamp_ms, pos[i].timestamp_ms), (ts, ts), i)
            self.assertEqual(ang[i].timestamp_ms, ts_ang, i)
            self.assertEqual((ang[i].flags, pos_a[i].flags, pos[i].flags), (flags,) * 3, i)
            for msg in (ang[i], pos_a[i], pos[i]):
                self.assertAlmostEqual(msg.x_m, x, places=9)
                self.assertAlmostEqual(msg.y_m, y, places=9)
                self.assertAlmostEqual(msg.z_m, z, places=9)
            self.assertAlmostEqual(ang[i].angle, angle, places=9)
        self.assertEqual([(b.address, b.x_m, b.y_m, b.z_m) for b in beacons],
                         [(1, 0.0, 0.0, 2.0), (2, 5.0, 0.0, 2.0)])
        self.assertEqual([list(m.data) for m in latency],
                         [[5.0, 0.012], [5.0, 0.012], [5.0, 0.012], [5.0, 0.25], [5.0, 0.007]])
        self.assertEqual(latency[0].layout.dim[0].label, 'address,latency_s')

    def test_2_other_packets_and_waypoint_ack(self):
        self.hedgehog.read_replies()
        self.hedgehog.write_all(
            p.encode_imu_raw((10, -20, 1000), (1, 2, -3), (100, 200, -300), 5, 1700000000500)
            + b'\x55' + p.encode_imu_fusion((1500, -250, 100), (7071, 0, 0, 7071), (120, -30, 0),
                                            (5, 6, -9810), 5, 4242, code=p.CODE_IMU_FUSION)
            + p.encode_distances(5, [(1, 2500), (0, 0), (3, 3100, 1)], 1700000000400, 33)
            + p.encode_telemetry(3700, -60, 5) + p.encode_quality(5, 93, 1)
            + p.encode_waypoint(6, 1, 3, 150, -40, 0))
        self.assertTrue(self.wait_for(lambda: self.count('marvelmind_waypoint') >= 1
                                      and self.count('beacon_raw_distance') >= 2
                                      and self.count('hedge_quality') >= 1),
                        {name: self.count(name) for name in TOPICS})
        ack = self.hedgehog.read_replies(timeout_s=2.0)
        self.assertEqual(ack, bytes.fromhex('05 4a 01 02 a1 6f'))
        with self.lock:
            imu = self.received['hedge_imu_raw'][-1]
            fusion = self.received['hedge_imu_fusion'][-1]
            dist = list(self.received['beacon_raw_distance'])
            telemetry = self.received['hedge_telemetry'][-1]
            quality = self.received['hedge_quality'][-1]
            waypoint = self.received['marvelmind_waypoint'][-1]
        self.assertEqual((imu.timestamp_ms, imu.acc_x, imu.acc_y, imu.acc_z, imu.gyro_z,
                          imu.compass_x, imu.compass_z), (1700000000500, 10, -20, 1000, -3, 100,
                                                          -300))
        self.assertEqual(fusion.timestamp_ms, 4242)
        for field, value in (('x_m', 1.5), ('y_m', -0.25), ('z_m', 0.1), ('qw', 0.7071),
                             ('qz', 0.7071), ('qx', 0.0), ('vx', 0.12), ('vy', -0.03),
                             ('az', -9.81), ('ax', 0.005)):
            self.assertAlmostEqual(getattr(fusion, field), value, places=9, msg=field)
        self.assertEqual([(d.address_hedge, d.address_beacon) for d in dist], [(5, 1), (5, 3)])
        self.assertAlmostEqual(dist[0].distance_m, 2.5, places=9)
        self.assertAlmostEqual(dist[1].distance_m, 3.1, places=9)
        self.assertAlmostEqual(telemetry.battery_voltage, 3.7, places=9)
        self.assertEqual(telemetry.rssi_dbm, -60)
        self.assertEqual((quality.address, quality.quality_percents), (5, 93))
        self.assertEqual((waypoint.total_items, waypoint.item_index, waypoint.movement_type,
                          waypoint.param1, waypoint.param2, waypoint.param3),
                         (3, 1, 6, 150, -40, 0))

    def test_3_diagnostics_count_frames_and_errors(self):
        # good frames so far: 5 positions + beacons + 6 packets of test 2 = 12
        self.assertTrue(self.wait_for(
            lambda: self.diagnostics and {kv.key: kv.value for kv in self.diagnostics[-1].values}
            .get('frames_ok') == '12', timeout_s=5.0), self.latest_diagnostics())
        status, values = self.latest_diagnostics()
        self.assertEqual(status.level, 0, status.message)
        self.assertEqual(values['port_open'], 'True')
        # the bad-CRC frame, and the two false headers (FF 47 11 .., FF 4A 01 ..) whose unknown
        # codes claim a length that swallows the next real frame, which resync then recovers
        self.assertEqual(values['crc_errors'], '3')
        self.assertGreaterEqual(int(values['resyncs']), 4)
        self.assertGreaterEqual(int(values['bytes_discarded']), 10)
        self.assertEqual(values['reconnects'], '0')
        self.assertEqual(values['positions_published'], '5')

    def test_4_unplug_and_replug(self):
        self.hedgehog.unplug()
        self.assertTrue(self.wait_for(
            lambda: self.diagnostics and self.diagnostics[-1].level == 2, timeout_s=5.0),
            'diagnostics never reported the lost port: %s' % (self.latest_diagnostics(),))
        time.sleep(0.5)  # a few failed reopen attempts while the link is gone
        self.hedgehog.replug()
        before = self.count('hedge_pos_a')
        # the partial frame must not stick: start with half a frame as a cable pull would leave
        self.hedgehog.write_all(FRAME_0011[:12])
        for tick in range(100):
            self.hedgehog.write_all(p.encode_position(5, 2000 + tick, 1000, 0, 50000 + tick))
            if self.wait_for(lambda: self.count('hedge_pos_a') > before + 2, timeout_s=0.1):
                break
        self.assertGreater(self.count('hedge_pos_a'), before + 2, 'no data after replug')
        with self.lock:
            last = self.received['hedge_pos_a'][-1]
        self.assertGreaterEqual(last.x_m, 2.0)
        self.assertAlmostEqual(last.y_m, 1.0, places=9)
        self.assertTrue(self.wait_for(
            lambda: {kv.key: kv.value for kv in self.diagnostics[-1].values}['reconnects'] == '1'
            and self.diagnostics[-1].level == 0, timeout_s=5.0), self.latest_diagnostics())


if __name__ == '__main__':
    rostest.rosrun('marvelmind_bridge', 'hedge_serial_pty', HedgeSerialOnPty)
