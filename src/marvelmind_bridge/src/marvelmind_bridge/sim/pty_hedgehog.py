"""A pseudo-terminal that plays a Marvelmind hedgehog on USB, for tests and bench bring-up.

ROS-free. ``PtyHedgehog`` opens a pty pair, puts it in raw mode (so 0x0D/0x0A and 0x11/0x13 pass
untouched, as on the real CDC port), and points a symlink (the "device path" a driver opens) at the
slave side. The test writes frames to the master side and reads the driver's replies (waypoint
acknowledgements) from it. ``unplug()`` closes the master and removes the symlink, which is what a
driver sees when the USB cable is pulled (reads fail with EIO, the path disappears); ``replug()``
makes a fresh pty behind the same path.
"""
import errno
import math
import os
import select
import time
import tty

from marvelmind_bridge.driver import protocol


class PtyHedgehog:
    def __init__(self, link_path: str):
        self.link_path = link_path
        self._master = None
        self._slave = None
        self.bytes_dropped = 0  # writes refused because nobody was reading
        self.replug()

    @property
    def plugged(self) -> bool:
        return self._master is not None

    @property
    def slave_path(self) -> str:
        return os.ttyname(self._slave)

    def replug(self):
        if self.plugged:
            return
        master, slave = os.openpty()
        tty.setraw(slave)
        os.set_blocking(master, False)
        self._master, self._slave = master, slave
        tmp = '%s.tmp%d' % (self.link_path, os.getpid())
        if os.path.lexists(tmp):
            os.unlink(tmp)
        os.symlink(os.ttyname(slave), tmp)
        os.replace(tmp, self.link_path)

    def unplug(self):
        if os.path.lexists(self.link_path):
            os.unlink(self.link_path)
        if self._master is not None:
            os.close(self._master)
            os.close(self._slave)
            self._master = self._slave = None

    def close(self):
        self.unplug()

    def write(self, data: bytes) -> int:
        """Bytes accepted; a full buffer (driver not reading) drops the rest, like a real device."""
        if not self.plugged:
            self.bytes_dropped += len(data)
            return 0
        try:
            written = os.write(self._master, data)
        except OSError as exc:
            if exc.errno not in (errno.EAGAIN, errno.EIO):
                raise
            written = 0
        self.bytes_dropped += len(data) - written
        return written

    def write_all(self, data: bytes, timeout_s: float = 2.0) -> bool:
        """Write every byte, waiting for room (tests must not lose frames to a busy reader)."""
        deadline = time.monotonic() + timeout_s
        view = memoryview(data)
        while view:
            if not self.plugged:
                return False
            written = self.write(bytes(view))
            self.bytes_dropped -= len(view) - written  # not dropped: retried below
            view = view[written:]
            if view:
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    self.bytes_dropped += len(view)
                    return False
                select.select([], [self._master], [], min(remaining, 0.05))
        return True

    def read_replies(self, timeout_s: float = 0.0) -> bytes:
        """Whatever the driver wrote to the port so far (waiting up to ``timeout_s`` for a byte)."""
        if not self.plugged:
            return b''
        chunks = []
        ready, _, _ = select.select([self._master], [], [], timeout_s)
        while ready:
            try:
                chunk = os.read(self._master, 4096)
            except OSError:
                break
            if not chunk:
                break
            chunks.append(chunk)
            ready, _, _ = select.select([self._master], [], [], 0.0)
        return b''.join(chunks)


def circle_position_frame(t_s: float, address: int = 5, centre_m=(1.0, 1.0), radius_m: float = 0.5,
                          speed_m_s: float = 0.2, time_since_emission_ms: int = 40,
                          unix_ms_at_zero: int = 1700000000000) -> bytes:
    """0x0081 frame of a hedgehog on a circle at time ``t_s`` (for the fake_hedgehog tool)."""
    phase = speed_m_s / radius_m * t_s
    x_mm = int(round(1000.0 * (centre_m[0] + radius_m * math.cos(phase))))
    y_mm = int(round(1000.0 * (centre_m[1] + radius_m * math.sin(phase))))
    return protocol.encode_position(
        address, x_mm, y_mm, 0, unix_ms_at_zero + int(round(1000.0 * t_s)),
        time_since_emission_ms=time_since_emission_ms)
