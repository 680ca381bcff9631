"""motor_driver: /wheel_cmd -> motor board over serial (V frames); E frames -> /wheel_states.

A reader thread owns the port: it reconnects after an unplug, parses the board's lines and
publishes the wheel angles and speeds. A ROS-time timer sends the speed command at a fixed rate;
that stream is the board's heartbeat, so it keeps flowing (zeros) when /wheel_cmd goes stale.
On shutdown the driver sends zero speeds before closing the port.
"""
import threading
import time

import diagnostic_updater
import numpy as np
import rospy
from diagnostic_msgs.msg import DiagnosticStatus
from sensor_msgs.msg import JointState

from mecanum_base.driver.motor_link import MotorBoardLink
from mecanum_base.driver.motor_protocol import (EncoderFrame, EncoderTracker, InfoFrame,
                                                ProtocolError, describe_flags,
                                                encode_speed_command, parse_board_line)
from mecanum_base.kinematics import WHEEL_NAMES, MecanumGeometry, from_motor, to_motor
from mecanum_base.ros.base_node import RATE_TOLERANCE, wheel_vector
from mecanum_base.settings import MotorDriverSettings
from mecanum_common.ros.node import make_updater, read_settings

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
        self.board_info = ''   # the board's last info line (its boot banner: firmware, protocol)
        self.rejected_commands = 0
        self.frames_sent = 0

        self.wheel_states_pub = rospy.Publisher('wheel_states', JointState, queue_size=20)
        self.updater = make_updater(link.port)
        self.updater.add('motor board link', self.diagnose_link)
        # The V frames are the board's heartbeat: too few and the board stops the motors.
        self.sent_frames_diagnostic = diagnostic_updater.FrequencyStatus(
            diagnostic_updater.FrequencyStatusParam({'min': send_rate_hz, 'max': send_rate_hz},
                                                    RATE_TOLERANCE, 10), 'V frames to the board')
        self.updater.add(self.sent_frames_diagnostic)
        rospy.Subscriber('wheel_cmd', JointState, self.on_wheel_cmd, queue_size=10)
        self._reader = threading.Thread(target=self.read_loop, name='motor_board_reader',
                                        daemon=True)
        self._reader.start()
        self._send_timer = rospy.Timer(rospy.Duration(1.0 / send_rate_hz), self.on_send)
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
            self.sent_frames_diagnostic.tick()
        return ok

    def on_send(self, event):
        with self._send_lock:
            # After shutdown() sent its zeros, a late timer tick must not restart the motors.
            if self.link.connected and not self._stopping:
                self.send(self.current_command())
        # The send loop drives the updater, which publishes every ~diagnostic_period.
        self.updater.update()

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
            self.board_info = parsed.text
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

    def diagnose_link(self, stat: diagnostic_updater.DiagnosticStatusWrapper):
        if not self.link.connected:
            stat.summary(DiagnosticStatus.ERROR, 'disconnected')
        elif self._board_flags:
            stat.summary(DiagnosticStatus.WARN, describe_flags(self._board_flags))
        else:
            stat.summary(DiagnosticStatus.OK, 'connected')
        stat.add('port', self.link.port)
        stat.add('connects', str(self.link.connect_count))
        stat.add('disconnects', str(self.link.disconnect_count))
        stat.add('last_error', self.link.last_error)
        stat.add('frames_received', str(self.frames_received))
        stat.add('corrupt_frames', str(self.corrupt_frames))
        stat.add('overlong_lines', str(self.link.overlong_lines))
        stat.add('frames_sent', str(self.frames_sent))
        stat.add('rejected_wheel_cmd', str(self.rejected_commands))
        stat.add('board_info', self.board_info)
        return stat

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
    settings = read_settings(MotorDriverSettings)
    geometry = settings.geometry()
    link = MotorBoardLink(settings.port, settings.baud, settings.reconnect_period_s)
    MotorDriverNode(geometry, link, EncoderTracker(settings.encoder_ticks_per_rev),
                    settings.send_rate_hz, settings.wheel_cmd_timeout_s)
    rospy.loginfo('motor_driver: port %s at %d baud, %.0f ticks/rev, wheel directions %s, '
                  'commands at %.0f Hz.', settings.port, settings.baud,
                  settings.encoder_ticks_per_rev, list(geometry.wheel_directions),
                  settings.send_rate_hz)
    rospy.spin()
