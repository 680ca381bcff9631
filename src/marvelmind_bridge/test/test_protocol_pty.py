"""The parser behind a real pty opened with pyserial: raw bytes pass, unplug is seen, replug OK."""
import os
import threading
import time

import pytest
import serial

from marvelmind_bridge.driver import protocol as p
from marvelmind_bridge.sim.pty_hedgehog import PtyHedgehog, circle_position_frame


def read_for(port, parser, duration_s=0.3):
    packets, deadline = [], time.monotonic() + duration_s
    while time.monotonic() < deadline:
        packets += parser.feed(port.read(max(1, port.in_waiting)))
    return packets


@pytest.fixture
def hedgehog(tmp_path):
    device = PtyHedgehog(str(tmp_path / 'ttyMarvelmind'))
    yield device
    device.close()


def test_frames_with_control_bytes_pass_the_pty_unchanged(hedgehog):
    # 0x0D, 0x0A, 0x11, 0x13, 0x03 would be mangled by a cooked tty (CR/LF, XON/XOFF, ^C)
    frame = p.encode_position(5, 0x0D0A, 0x1113, 0x03, 0x0D0D0A0A, flags=0x03,
                              code=p.CODE_POSITION_MM)
    with serial.Serial(hedgehog.link_path, 500000, timeout=0.05) as port:
        hedgehog.write(b'\x0d\x0a' + frame[:7])
        time.sleep(0.05)
        hedgehog.write(frame[7:] + p.encode_telemetry(3700, -60, 5))
        packets = read_for(port, p.StreamParser())
        assert [type(x).__name__ for x in packets] == ['HedgePosition', 'Telemetry']
        assert (packets[0].x_mm, packets[0].y_mm, packets[0].z_mm) == (0x0D0A, 0x1113, 3)
        port.write(p.waypoint_ack(5))
        assert hedgehog.read_replies(timeout_s=1.0) == bytes.fromhex('05 4a 01 02 a1 6f')


def test_unplug_fails_the_read_and_replug_reopens(hedgehog):
    port = serial.Serial(hedgehog.link_path, 500000, timeout=0.05)
    hedgehog.unplug()
    assert not os.path.lexists(hedgehog.link_path)
    with pytest.raises(serial.SerialException):
        for _ in range(20):
            port.read(1)
    port.close()
    with pytest.raises(serial.SerialException):
        serial.Serial(hedgehog.link_path, 500000)
    hedgehog.replug()
    with serial.Serial(hedgehog.link_path, 500000, timeout=0.05) as port:
        hedgehog.write(circle_position_frame(0.0))
        packets = read_for(port, p.StreamParser())
        assert len(packets) == 1 and packets[0].x_mm == 1500 and packets[0].y_mm == 1000


def test_write_without_reader_never_blocks(hedgehog):
    start = time.monotonic()
    for _ in range(2000):
        hedgehog.write(bytes(100))
    assert time.monotonic() - start < 2.0
    assert hedgehog.bytes_dropped > 0


def test_write_all_waits_for_a_slow_reader(hedgehog):
    frames = b''.join(circle_position_frame(0.01 * i) for i in range(3000))  # ~99 kB
    assert len(frames) > 65536
    with serial.Serial(hedgehog.link_path, 500000, timeout=0.05) as port:
        received = bytearray()

        def reader():
            deadline = time.monotonic() + 10.0
            while len(received) < len(frames) and time.monotonic() < deadline:
                received.extend(port.read(4096))
                time.sleep(0.001)

        thread = threading.Thread(target=reader)
        thread.start()
        assert hedgehog.write_all(frames, timeout_s=10.0)
        thread.join()
    assert bytes(received) == frames and hedgehog.bytes_dropped == 0
