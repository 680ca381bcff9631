"""The firmware in CPython behind a pseudo-terminal: a motor board the real host driver can open.

``PtyBoard`` runs board.MotorBoard on hal_sim's motors in a thread and exposes it as a serial
device: the pty's slave side is reachable through a symlink (the driver's ``port``). It can be
unplugged (pty closed, symlink removed) and plugged again (a new pty behind the same symlink),
the host->board direction can be muted (a broken RX wire: the board's watchdog must trip), and
bytes can be injected in either direction (line noise). Run it by hand with
``python3 sim_board.py /tmp/mecanum_board`` and point motor_driver's ``port`` at that path.
"""
import os
import sys
import threading
import time
import tty

import board
import config as default_config
from hal_sim import SimHal

TICK_PERIOD_S = 0.001


class PtyLink:
    """The board's serial port: the master side of a pty; reads and writes never block."""

    def __init__(self):
        self._lock = threading.Lock()
        self._master = None
        self._slave = None
        self.muted_input = False
        self._to_board = bytearray()
        self._to_host = bytearray()

    def open(self):
        master, slave = os.openpty()
        # Raw mode: without it the slave's line discipline echoes what the board writes
        # before the host opens it (the board would read its own frames back).
        tty.setraw(slave)
        os.set_blocking(master, False)
        with self._lock:
            self._master, self._slave = master, slave
        return os.ttyname(slave)

    def close(self):
        with self._lock:
            master, slave, self._master, self._slave = self._master, self._slave, None, None
        for fd in (master, slave):
            if fd is not None:
                os.close(fd)

    @property
    def plugged(self):
        return self._master is not None

    def inject_to_board(self, data):
        with self._lock:
            self._to_board += data

    def inject_to_host(self, data):
        with self._lock:
            self._to_host += data

    def read(self):
        with self._lock:
            injected, self._to_board = bytes(self._to_board), bytearray()
            master = self._master
            if master is None:
                return injected
            try:
                data = os.read(master, 4096)
            except (BlockingIOError, OSError):
                data = b''
        if self.muted_input:
            return injected
        return data + injected

    def write(self, data):
        with self._lock:
            master = self._master
            if master is None:
                return
            if self._to_host:
                # Injected noise goes out ahead of the board's next frame, as noise would.
                data, self._to_host = bytes(self._to_host) + data, bytearray()
            try:
                os.write(master, data)
            except (BlockingIOError, OSError):
                pass   # nobody reading and the pty buffer full: drop, as a UART would


class PtyBoard:
    """MotorBoard + SimHal + PtyLink, ticking in a daemon thread; plug() first."""

    def __init__(self, link_path, config=default_config, **sim_options):
        self.link_path = link_path
        self.link = PtyLink()
        self.hal = SimHal(config, link=self.link, **sim_options)
        self.board = board.MotorBoard(self.hal, config)
        self.lock = threading.Lock()
        self._running = True
        self._thread = threading.Thread(target=self._run, name='sim_board', daemon=True)

    def start(self):
        self.plug()
        self._thread.start()
        return self

    def plug(self):
        slave_path = self.link.open()
        if os.path.lexists(self.link_path):
            os.unlink(self.link_path)
        os.symlink(slave_path, self.link_path)

    def unplug(self):
        if os.path.lexists(self.link_path):
            os.unlink(self.link_path)
        self.link.close()

    def stop(self):
        self._running = False
        if self._thread.is_alive():
            self._thread.join(2.0)
        self.unplug()

    def _run(self):
        while self._running:
            with self.lock:
                self.board.tick()
            time.sleep(TICK_PERIOD_S)


def main(argv):
    if len(argv) != 2:
        print('usage: python3 sim_board.py <symlink path for the host, e.g. /tmp/mecanum_board>')
        return 2
    sim = PtyBoard(argv[1]).start()
    print('simulated mecanum_board on %s (Ctrl-C to stop)' % argv[1])
    try:
        while True:
            time.sleep(1.0)
            with sim.lock:
                speeds = sim.hal.wheel_speeds()
                state = (sim.board.flags, sim.board.commands_received, sim.board.bad_frames)
            print('wheels %s rad/s, flags %d, commands %d, bad frames %d'
                  % (' '.join('%+6.2f' % s for s in speeds),) + state)
    except KeyboardInterrupt:
        pass
    finally:
        sim.stop()
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv))
