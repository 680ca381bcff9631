"""Serial link to the motor board (ROS-free): open, reconnect after unplug, split lines, count errors.

A USB-serial board that is unplugged makes reads and writes raise (the device node vanishes); the
link then closes the port, reports itself disconnected and tries to reopen it every
``reconnect_period_s`` until the board is back. Nothing here raises to the caller: methods
return what happened and keep the last error text for the log.
"""
import logging
import threading
import time
from typing import List, Optional

import serial

from mecanum_base.driver.motor_protocol import MAX_LINE_BYTES

log = logging.getLogger('rosout')


class MotorBoardLink:
    """Line-oriented serial port with automatic reconnection."""

    def __init__(self, port: str, baud: int = 115200, reconnect_period_s: float = 1.0,
                 read_timeout_s: float = 0.05):
        self.port = port
        self.baud = baud
        self.reconnect_period_s = reconnect_period_s
        self.read_timeout_s = read_timeout_s
        self.last_error = ''
        self.connect_count = 0
        self.disconnect_count = 0
        self.overlong_lines = 0
        self._serial: Optional[serial.Serial] = None
        self._buffer = b''
        self._discarding = False
        self._next_attempt = 0.0
        self._shut_down = False
        self._lock = threading.Lock()

    @property
    def connected(self) -> bool:
        return self._serial is not None

    def ensure_open(self) -> bool:
        """Open the port if closed and the reconnect period has passed; True when open."""
        if self._serial is not None:
            return True
        if self._shut_down:
            return False
        now = time.monotonic()
        if now < self._next_attempt:
            return False
        self._next_attempt = now + self.reconnect_period_s
        try:
            port = serial.Serial(self.port, self.baud, timeout=self.read_timeout_s,
                                 write_timeout=0.2)
        except (serial.SerialException, OSError, ValueError) as exc:
            self.last_error = 'cannot open %s: %s' % (self.port, exc)
            return False
        with self._lock:
            if self._shut_down:
                port.close()
                return False
            self._serial = port
            self._buffer = b''
            self._discarding = False
        self.connect_count += 1
        return True

    def shutdown(self):
        """Close for good: no reconnection after this (node shutdown)."""
        with self._lock:
            self._shut_down = True
        self.close()

    def close(self, reason: str = ''):
        with self._lock:
            port, self._serial = self._serial, None
        if port is None:
            return
        if reason:
            self.last_error = reason
        self.disconnect_count += 1
        try:
            port.close()
        except (serial.SerialException, OSError):
            pass

    def write(self, data: bytes) -> bool:
        port = self._serial
        if port is None:
            return False
        try:
            port.write(data)
            return True
        except (serial.SerialException, OSError) as exc:
            self.close('write to %s failed: %s' % (self.port, exc))
            return False

    def read_lines(self) -> List[bytes]:
        """Block up to the read timeout; return the complete lines received (without newline)."""
        port = self._serial
        if port is None:
            time.sleep(self.read_timeout_s)
            return []
        try:
            chunk = port.read(max(1, port.in_waiting))
        except (serial.SerialException, OSError, TypeError) as exc:
            # TypeError: pyserial reading from a port closed under it by another thread.
            self.close('read from %s failed: %s' % (self.port, exc))
            return []
        return self._split(chunk)

    def _split(self, chunk: bytes) -> List[bytes]:
        lines = []
        data = self._buffer + chunk
        parts = data.split(b'\n')
        self._buffer = parts.pop()
        for part in parts:
            if self._discarding:
                # The tail of an over-long line: drop it, resynchronise on the next newline.
                self._discarding = False
                continue
            lines.append(part)
        if len(self._buffer) > MAX_LINE_BYTES:
            self.overlong_lines += 1
            self._buffer = b''
            self._discarding = True
        return lines
