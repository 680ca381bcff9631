"""fake_hedgehog: stream Marvelmind frames of a hedgehog driving a circle into a pty (bring-up).

ROS-free command-line tool. Creates a pty, links it at ``--link`` (default /tmp/marvelmind) and
writes 0x0081 position frames at ``--rate-hz``, optionally mixed with garbage bytes, bad-CRC
frames and "coordinates unavailable" (flags 0x03) frames, so a driver (hedge_serial with
``_port:=/tmp/marvelmind``, or upstream hedge_rcv_bin with that path as argument) can be brought up
without hardware. Stop with Ctrl-C or SIGTERM (the link is removed).
"""
import argparse
import random
import signal
import sys
import time

from marvelmind_bridge.driver import protocol
from marvelmind_bridge.sim.pty_hedgehog import PtyHedgehog, circle_position_frame


def _probability(text):
    value = float(text)
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError('%r is not a probability in [0, 1]' % text)
    return value


def _positive(text):
    value = float(text)
    if value <= 0.0:
        raise argparse.ArgumentTypeError('%r must be > 0' % text)
    return value


def parse_args(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--link', default='/tmp/marvelmind', help='symlink path for the pty')
    parser.add_argument('--address', type=int, default=5, help='hedgehog address (1..254)')
    parser.add_argument('--rate-hz', type=_positive, default=8.0, help='position frames per s')
    parser.add_argument('--centre-m', type=float, nargs=2, default=(1.0, 1.0))
    parser.add_argument('--radius-m', type=_positive, default=0.5)
    parser.add_argument('--speed-m-s', type=float, default=0.2)
    parser.add_argument('--latency-ms', type=int, default=40,
                        help='"time since emission" field of every frame, ms')
    parser.add_argument('--garbage', type=_probability, default=0.0,
                        help='probability of random bytes before a frame')
    parser.add_argument('--bad-crc', type=_probability, default=0.0,
                        help='probability of a frame with a corrupted CRC')
    parser.add_argument('--unavailable', type=_probability, default=0.0,
                        help='probability of a flags=0x03 (coordinates unavailable) frame')
    parser.add_argument('--seed', type=int, default=0)
    args = parser.parse_args(argv)
    if not 0 < args.address < 255:
        parser.error('--address %d is outside 1..254' % args.address)
    return args


def main(argv=None):
    args = parse_args(argv)
    # SIGTERM (roslaunch, timeout) must also remove the link, like Ctrl-C does.
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    rng = random.Random(args.seed)
    hedgehog = PtyHedgehog(args.link)
    print('fake_hedgehog: streaming on %s -> %s at %.1f Hz (Ctrl-C stops)'
          % (args.link, hedgehog.slave_path, args.rate_hz))
    sys.stdout.flush()
    t0 = time.monotonic()
    period_s = 1.0 / args.rate_hz
    tick = 0
    try:
        while True:
            t_s = tick * period_s
            frame = bytearray(circle_position_frame(
                t_s, args.address, args.centre_m, args.radius_m, args.speed_m_s,
                args.latency_ms))
            if rng.random() < args.unavailable:
                frame = bytearray(protocol.encode_position(
                    args.address, 0, 0, 0, 1700000000000 + int(1000 * t_s),
                    flags=protocol.FLAG_TIMESTAMP_MS | protocol.FLAG_COORDINATES_UNAVAILABLE,
                    time_since_emission_ms=args.latency_ms))
            if rng.random() < args.bad_crc:
                frame[-1] ^= 0x5A
            if rng.random() < args.garbage:
                frame[:0] = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 20)))
            hedgehog.write(bytes(frame))
            replies = hedgehog.read_replies()
            if replies:
                print('fake_hedgehog: driver replied %s' % replies.hex(' '))
            tick += 1
            time.sleep(max(0.0, t0 + tick * period_s - time.monotonic()))
    except KeyboardInterrupt:
        pass
    finally:
        hedgehog.close()
