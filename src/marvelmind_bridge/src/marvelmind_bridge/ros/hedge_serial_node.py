"""hedge_serial: a Python Marvelmind serial driver, topic-for-topic compatible with hedge_rcv_bin.

Reads the binary streaming protocol from a hedgehog or modem (USB CDC ``/dev/ttyACM*`` or the
hardware UART) and publishes the same relative topics, types and units as upstream
``marvelmind_nav/hedge_rcv_bin`` 1.0.13. In addition it can publish the "time passed since
ultrasound emission" field that upstream drops (``hedge_latency``), reports parser counters on
``/diagnostics``, and keeps reopening the port after an unplug. Parsing and unit conversion live
in the ROS-free ``marvelmind_bridge.driver.protocol``.
"""
import os
import time

import rospy
import serial
from diagnostic_msgs.msg import DiagnosticStatus
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from marvelmind_nav.msg import (beacon_distance, beacon_pos_a, hedge_imu_fusion, hedge_imu_raw,
                                hedge_pos, hedge_pos_a, hedge_pos_ang, hedge_quality,
                                hedge_telemetry, marvelmind_waypoint)

from mecanum_common.ros.node import guarded_timer, make_updater, read_settings

from marvelmind_bridge.driver import protocol
from marvelmind_bridge.settings import HedgeSerialSettings

READ_TIMEOUT_S = 0.05
PUBLISHER_QUEUE_SIZE = 100
WARN_THROTTLE_S = 10.0
DIAGNOSTIC_NAME = 'serial port'


class HedgeSerialDriver:
    def __init__(self, settings: HedgeSerialSettings):
        self.settings = settings
        self.parser = protocol.StreamParser()
        self.port = None
        self.opens = 0
        self.disconnects = 0
        self.positions_published = 0
        self.own_address = None  # learned from position packets without the "other hedgehog" bit
        self.last_frame_wall_s = None
        self._last_reported_errors = 0

        def advertise(topic, msg_type):
            return rospy.Publisher(topic, msg_type, queue_size=PUBLISHER_QUEUE_SIZE)

        self.pub_pos_ang = advertise('hedge_pos_ang', hedge_pos_ang)
        self.pub_pos_a = advertise('hedge_pos_a', hedge_pos_a)
        self.pub_pos = advertise('hedge_pos', hedge_pos)
        self.pub_beacons = advertise('beacons_pos_a', beacon_pos_a)
        self.pub_imu_raw = advertise('hedge_imu_raw', hedge_imu_raw)
        self.pub_imu_fusion = advertise('hedge_imu_fusion', hedge_imu_fusion)
        self.pub_distance = advertise('beacon_raw_distance', beacon_distance)
        self.pub_telemetry = advertise('hedge_telemetry', hedge_telemetry)
        self.pub_quality = advertise('hedge_quality', hedge_quality)
        self.pub_waypoint = advertise('marvelmind_waypoint', marvelmind_waypoint)
        self.pub_latency = (advertise('hedge_latency', Float64MultiArray)
                            if settings.publish_latency else None)
        self.updater = make_updater(settings.port, settings.diagnostics_period_s)
        self.updater.add(DIAGNOSTIC_NAME, self._diagnose)
        self._handlers = {
            protocol.HedgePosition: self._on_position,
            protocol.StationaryBeacons: self._on_beacons,
            protocol.ImuRaw: self._on_imu_raw,
            protocol.ImuFusion: self._on_imu_fusion,
            protocol.RawDistances: self._on_distances,
            protocol.Telemetry: self._on_telemetry,
            protocol.Quality: self._on_quality,
            protocol.WaypointItem: self._on_waypoint,
        }

    # --- port handling ---------------------------------------------------------------------

    def _open(self) -> bool:
        try:
            self.port = serial.Serial(self.settings.port, self.settings.baud,
                                      timeout=READ_TIMEOUT_S, exclusive=True)
        except (serial.SerialException, OSError, ValueError) as exc:
            self.port = None
            rospy.logwarn_throttle(
                WARN_THROTTLE_S, 'hedge_serial: cannot open %s (%s); retrying every %.2f s'
                % (self.settings.port, exc, self.settings.reconnect_interval_s))
            return False
        self.opens += 1
        self.parser.reset()
        rospy.loginfo('hedge_serial: opened %s at %d baud%s', self.settings.port,
                      self.settings.baud, ' (reconnect %d)' % (self.opens - 1)
                      if self.opens > 1 else '')
        return True

    def _close(self, reason):
        self.disconnects += 1
        rospy.logwarn_throttle(WARN_THROTTLE_S, 'hedge_serial: lost %s (%s); reconnecting'
                               % (self.settings.port, reason))
        try:
            self.port.close()
        except (serial.SerialException, OSError):
            pass
        self.port = None

    def spin(self):
        while not rospy.is_shutdown():
            if self.port is None and not self._open():
                time.sleep(self.settings.reconnect_interval_s)
                continue
            try:
                data = self.port.read(max(1, self.port.in_waiting))
            except (serial.SerialException, OSError) as exc:
                self._close(exc)
                continue
            if data:
                self.handle_bytes(data)
        if self.port is not None:
            self.port.close()

    # --- decoding and publishing -----------------------------------------------------------

    def handle_bytes(self, data: bytes):
        for packet in self.parser.feed(data):
            self.last_frame_wall_s = time.monotonic()
            try:
                self._handlers[type(packet)](packet)
            except (rospy.ROSException, serial.SerialException, OSError) as exc:
                rospy.logwarn_throttle(WARN_THROTTLE_S, 'hedge_serial: could not handle %s: %s'
                                       % (type(packet).__name__, exc))

    def _on_position(self, pos: protocol.HedgePosition):
        if not pos.is_for_other_hedgehog:
            self.own_address = pos.address
        self.pub_pos_ang.publish(hedge_pos_ang(
            address=pos.address, timestamp_ms=pos.timestamp, x_m=pos.x_m, y_m=pos.y_m,
            z_m=pos.z_m, flags=pos.flags, angle=pos.angle_deg))
        self.pub_pos_a.publish(hedge_pos_a(
            address=pos.address, timestamp_ms=pos.upstream_timestamp_ms, x_m=pos.x_m,
            y_m=pos.y_m, z_m=pos.z_m, flags=pos.flags))
        self.pub_pos.publish(hedge_pos(
            timestamp_ms=pos.upstream_timestamp_ms, x_m=pos.x_m, y_m=pos.y_m, z_m=pos.z_m,
            flags=pos.flags))
        if self.pub_latency is not None:
            msg = Float64MultiArray(data=[float(pos.address), pos.latency_s])
            msg.layout.dim = [MultiArrayDimension(label='address,latency_s', size=2, stride=2)]
            self.pub_latency.publish(msg)
        self.positions_published += 1

    def _on_beacons(self, packet: protocol.StationaryBeacons):
        for beacon in packet.beacons:
            self.pub_beacons.publish(beacon_pos_a(
                address=beacon.address, x_m=beacon.x_m, y_m=beacon.y_m, z_m=beacon.z_m))

    def _on_imu_raw(self, imu: protocol.ImuRaw):
        self.pub_imu_raw.publish(hedge_imu_raw(
            timestamp_ms=imu.timestamp, acc_x=imu.acc_x, acc_y=imu.acc_y, acc_z=imu.acc_z,
            gyro_x=imu.gyro_x, gyro_y=imu.gyro_y, gyro_z=imu.gyro_z, compass_x=imu.compass_x,
            compass_y=imu.compass_y, compass_z=imu.compass_z))

    def _on_imu_fusion(self, f: protocol.ImuFusion):
        self.pub_imu_fusion.publish(hedge_imu_fusion(
            timestamp_ms=f.timestamp, x_m=f.x_mm / 1000.0, y_m=f.y_mm / 1000.0,
            z_m=f.z_mm / 1000.0, qw=f.qw / 10000.0, qx=f.qx / 10000.0, qy=f.qy / 10000.0,
            qz=f.qz / 10000.0, vx=f.vx_mm_s / 1000.0, vy=f.vy_mm_s / 1000.0,
            vz=f.vz_mm_s / 1000.0, ax=f.ax_mm_s2 / 1000.0, ay=f.ay_mm_s2 / 1000.0,
            az=f.az_mm_s2 / 1000.0))

    def _on_distances(self, packet: protocol.RawDistances):
        for item in packet.filled_items:
            self.pub_distance.publish(beacon_distance(
                address_hedge=packet.address_hedge, address_beacon=item.address_beacon,
                distance_m=item.distance_m))

    def _on_telemetry(self, t: protocol.Telemetry):
        self.pub_telemetry.publish(hedge_telemetry(battery_voltage=t.battery_voltage_v,
                                                   rssi_dbm=t.rssi_dbm))

    def _on_quality(self, q: protocol.Quality):
        self.pub_quality.publish(hedge_quality(address=q.address,
                                               quality_percents=q.quality_percent))

    def _on_waypoint(self, w: protocol.WaypointItem):
        self.pub_waypoint.publish(marvelmind_waypoint(
            total_items=w.total_items, item_index=w.item_index, movement_type=w.movement_type,
            param1=w.param1, param2=w.param2, param3=w.param3))
        if self.settings.ack_waypoints and self.port is not None:
            # The device retries the item until acknowledged; the protocol names the hedgehog's
            # address as destination (upstream sends 0, used here only until a position arrived).
            self.port.write(protocol.waypoint_ack(self.own_address or 0))

    # --- diagnostics -----------------------------------------------------------------------

    def publish_diagnostics(self, _event=None):
        self.updater.force_update()

    def _diagnose(self, status):
        c = self.parser.counters
        errors = c.crc_errors + c.length_errors + c.decode_errors
        if errors > self._last_reported_errors:
            rospy.logwarn_throttle(
                WARN_THROTTLE_S, 'hedge_serial: %d corrupted frames so far (CRC %d, length %d, '
                'decode %d), %d resyncs' % (errors, c.crc_errors, c.length_errors,
                                            c.decode_errors, c.resyncs))
            self._last_reported_errors = errors
        age_s = (None if self.last_frame_wall_s is None
                 else time.monotonic() - self.last_frame_wall_s)
        if self.port is None:
            status.summary(DiagnosticStatus.ERROR, 'port not open, reconnecting')
        elif age_s is None or age_s > self.settings.stale_timeout_s:
            status.summary(DiagnosticStatus.WARN, 'port open, no valid frame for %.1f s'
                           % self.settings.stale_timeout_s)
        else:
            status.summary(DiagnosticStatus.OK, 'streaming')
        for key, value in (
                ('port', self.settings.port),
                ('port_open', str(self.port is not None)),
                ('frames_ok', c.frames_ok),
                ('crc_errors', c.crc_errors),
                ('length_errors', c.length_errors),
                ('decode_errors', c.decode_errors),
                ('unknown_packets', c.unknown_packets),
                ('resyncs', c.resyncs),
                ('bytes_discarded', c.bytes_discarded),
                ('reconnects', max(0, self.opens - 1)),
                ('disconnects', self.disconnects),
                ('positions_published', self.positions_published),
                ('last_frame_age_s', 'never' if age_s is None else '%.3f' % age_s)):
            status.add(key, value)
        return status


def main():
    rospy.init_node('hedge_serial')
    settings = read_settings(HedgeSerialSettings)
    if not os.path.exists(settings.port):
        rospy.logwarn('hedge_serial: %s does not exist yet; waiting for it', settings.port)
    driver = HedgeSerialDriver(settings)
    guarded_timer(settings.diagnostics_period_s, driver.publish_diagnostics, 'hedge_serial')
    driver.spin()
