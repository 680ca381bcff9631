"""motor_driver: /wheel_cmd -> motor board over serial (V frames); E frames -> /wheel_states.

A reader thread owns the port: it reconnects after an unplug, parses the board's lines and
publishes the wheel angles and speeds. A ROS-time timer sends the speed command at a fixed rate;
that stream is the board's heartbeat, so it keeps flowing (zeros) when /wheel_cmd goes stale.
On shutdown the driver sends zero speeds before closing the port.
"""
import threading
import time

import numpy as np
import rospy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from sensor_msgs.msg import JointState

from mecanum_base.ros import ros_params
from mecanum_base.ros.base_node import wheel_vector
from mecanum_base.kinematics import WHEEL_NAMES, MecanumGeometry, from_motor, to_motor
from mecanum_base.driver.motor_link import MotorBoardLink
from mecanum_base.driver.motor_protocol import (EncoderFrame, EncoderTracker, InfoFrame, ProtocolError,
                                         describe_flags, encode_speed_command, parse_board_line)

ZERO_FRAMES_ON_SHUTDOWN = 3


class MotorDriverNode:
    def __init__(self, geometry: MecanumGeometry, link: MotorBoardLink, tracker: EncoderTracker,
                 send_rate_hz: float, wheel_cmd_timeout_s: float):
        self.geometry = geometry
        self.link = link
        self.tracker = tracker
        self.wheel_cmd_timeout_s = wheel_cmd_timeout_s
        self._lock = threading.Lock()
        self._command = np.zeros(4)
        self._command_time = None
        self._seq = 0
        self._send_lock = threading.Lock()
        self._stopping = False
        self._was_connected = False
        self._board_flags = 0
        self.frames_received = 0
        self.corrupt_frames = 0
        self.rejected_commands = 0
        self.frames_sent = 0

        self.wheel_states_pub = rospy.Publisher('/wheel_states', JointState, queue_size=20)
        self.diag_pub = rospy.Publisher('/diagnostics', DiagnosticArray, queue_size=5)
        rospy.Subscriber('/wheel_cmd', JointState, self.on_wheel_cmd, queue_size=10)
        self._reader = threading.Thread(target=self.read_loop, name='motor_board_reader',
                                        daemon=True)
        self._reader.start()
        self._send_timer = rospy.Timer(rospy.Duration(1.0 / send_rate_hz), self.on_send)
        self._diag_timer = rospy.Timer(rospy.Duration(1.0), self.on_diagnostics)
        rospy.on_shutdown(self.shutdown)

    def on_wheel_cmd(self, msg: JointState):
        speeds = wheel_vector(msg, 'velocity')
        if speeds is None:
            self.rejected_commands += 1
            rospy.logwarn_throttle(
                2.0, 'motor_driver: rejected /wheel_cmd (needs finite velocities for %s); '
                'sending zeros (%d rejected).' % (', '.join(WHEEL_NAMES), self.rejected_commands))
            speeds = np.zeros(4)
        limit = self.geometry.max_wheel_speed_rad_s
        if np.max(np.abs(speeds)) > limit:
            # base_node already saturates; this guards against other publishers.
            speeds = speeds * (limit / np.max(np.abs(speeds)))
        with self._lock:
            self._command = speeds
            self._command_time = rospy.Time.now()

    def current_command(self):
        with self._lock:
            cmd, stamp = self._command, self._command_time
        if stamp is None or (rospy.Time.now() - stamp).to_sec() > self.wheel_cmd_timeout_s:
            return np.zeros(4)
        return cmd

    def send(self, wheel_speeds) -> bool:
        line = encode_speed_command(self._seq, to_motor(self.geometry, wheel_speeds))
        self._seq = (self._seq + 1) % 65536
        ok = self.link.write(line)
        if ok:
            self.frames_sent += 1
        return ok

    def on_send(self, event):
        with self._send_lock:
            # After shutdown() sent its zeros, a late timer tick must not restart the motors.
            if self.link.connected and not self._stopping:
                self.send(self.current_command())

    def read_loop(self):
        while not rospy.is_shutdown() and not self._stopping:
            if not self.link.connected:
                if self._stopping:
                    break
                if self._was_connected:
                    rospy.logwarn('motor_driver: lost the motor board (%s); reconnecting every '
                                  '%.1f s.', self.link.last_error, self.link.reconnect_period_s)
                    self._was_connected = False
                if not self.link.ensure_open():
                    rospy.logwarn_throttle(10.0, 'motor_driver: waiting for the motor board: %s'
                                           % self.link.last_error)
                    time.sleep(0.05)  # wall time: the port has nothing to do with /clock
                    continue
                rospy.loginfo('motor_driver: connected to the motor board on %s.', self.link.port)
                self._was_connected = True
                # Counts restart when the board reboots: never difference across a reconnect.
                self.tracker.reset()
            for line in self.link.read_lines():
                self.handle_line(line)

    def handle_line(self, line: bytes):
        if not line.strip():
            return
        try:
            parsed = parse_board_line(line)
        except ProtocolError as exc:
            self.corrupt_frames += 1
            rospy.logwarn_throttle(2.0, 'motor_driver: rejected frame from the board: %s '
                                   '(%d rejected so far).' % (exc, self.corrupt_frames))
            return
        self.frames_received += 1
        if isinstance(parsed, InfoFrame):
            rospy.loginfo('motor board: %s', parsed.text)
            return
        self.handle_encoder(parsed)

    def handle_encoder(self, enc: EncoderFrame):
        if enc.flags != self._board_flags:
            if enc.flags:
                rospy.logwarn('motor board reports: %s', describe_flags(enc.flags))
            else:
                rospy.loginfo('motor board status back to ok.')
            self._board_flags = enc.flags
        if not self.tracker.update(enc):
            return
        msg = JointState()
        msg.header.stamp = rospy.Time.now()
        msg.name = list(WHEEL_NAMES)
        msg.position = [float(a) for a in from_motor(self.geometry, self.tracker.angles)]
        msg.velocity = [float(v) for v in from_motor(self.geometry, self.tracker.speeds)]
        self.wheel_states_pub.publish(msg)

    def on_diagnostics(self, event):
        status = DiagnosticStatus()
        status.name = '%s: motor board link' % rospy.get_name().lstrip('/')
        status.hardware_id = self.link.port
        if not self.link.connected:
            status.level, status.message = DiagnosticStatus.ERROR, 'disconnected'
        elif self._board_flags:
            status.level, status.message = DiagnosticStatus.WARN, describe_flags(self._board_flags)
        else:
            status.level, status.message = DiagnosticStatus.OK, 'connected'
        values = [('port', self.link.port), ('connects', str(self.link.connect_count)),
                  ('disconnects', str(self.link.disconnect_count)),
                  ('last_error', self.link.last_error),
                  ('frames_received', str(self.frames_received)),
                  ('corrupt_frames', str(self.corrupt_frames)),
                  ('overlong_lines', str(self.link.overlong_lines)),
                  ('frames_sent', str(self.frames_sent)),
                  ('rejected_wheel_cmd', str(self.rejected_commands))]
        status.values = [KeyValue(key=k, value=v) for k, v in values]
        array = DiagnosticArray()
        array.header.stamp = rospy.Time.now()
        array.status = [status]
        self.diag_pub.publish(array)

    def shutdown(self):
        self._send_timer.shutdown()
        with self._send_lock:
            self._stopping = True
            if self.link.connected:
                for _ in range(ZERO_FRAMES_ON_SHUTDOWN):
                    self.send(np.zeros(4))
                rospy.loginfo('motor_driver: sent zero speeds to the motor board, closing %s.',
                              self.link.port)
        self.link.shutdown()


def main():
    rospy.init_node('motor_driver')
    try:
        geometry = ros_params.get_geometry(with_directions=True)
        port = ros_params.get_str('port', '/dev/mecanum_motor_board')
        baud = ros_params.get_int('baud', 115200, 1200, 4000000)
        ticks_per_rev = ros_params.get_float('encoder_ticks_per_rev', 1320.0, 0.0,
                                             low_inclusive=False)
        send_rate_hz = ros_params.get_float('send_rate_hz', 20.0, 5.0, 500.0)
        timeout = ros_params.get_float('wheel_cmd_timeout_s', 0.3, 0.0, 10.0,
                                       low_inclusive=False)
        reconnect = ros_params.get_float('reconnect_period_s', 1.0, 0.01, 60.0)
    except ros_params.ParameterError as exc:
        ros_params.fail(exc)
    link = MotorBoardLink(port, baud, reconnect)
    MotorDriverNode(geometry, link, EncoderTracker(ticks_per_rev), send_rate_hz, timeout)
    rospy.loginfo('motor_driver: port %s at %d baud, %.0f ticks/rev, wheel directions %s, '
                  'commands at %.0f Hz.', port, baud, ticks_per_rev,
                  list(geometry.wheel_directions), send_rate_hz)
    rospy.spin()
