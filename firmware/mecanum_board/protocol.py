"""The board's side of the host line protocol: line assembly, V-frame parsing, E/I-frame formatting.

Frames are ASCII lines ``$<body>*<CS>\\n`` with CS the XOR of the body's bytes as two hex digits
(src/mecanum_base/README.md, "Motor-board line protocol"). Written for MicroPython as well as
CPython: only str/bytes methods, int(), float() and the % operator.
"""
import math

MAX_LINE_BYTES = 120
UINT32_MODULUS = 1 << 32
SEQ_MODULUS = 65536

FLAG_HEARTBEAT_STOP = 0x01
FLAG_DRIVER_FAULT = 0x02
FLAG_UNDERVOLTAGE = 0x04

_NEWLINE = 10
_CARRIAGE_RETURN = 13


class FrameError(Exception):
    """A line that is not a valid host frame; the message says why (it goes into the error report)."""


def checksum(body):
    """XOR of the bytes of ``body`` (str) as two upper-case hex digits."""
    value = 0
    for char in body:
        value ^= ord(char)
    return '%02X' % value


def frame(body):
    """A complete line (bytes) with checksum and newline."""
    return ('$%s*%s\n' % (body, checksum(body))).encode()


def encoder_frame(uptime_ms, counts, flags):
    """``$E,<t_ms>,<c_fl>,<c_fr>,<c_rl>,<c_rr>,<flags>*CS``; counts must already be int32."""
    return frame('E,%d,%d,%d,%d,%d,%d' % (uptime_ms % UINT32_MODULUS, counts[0], counts[1],
                                          counts[2], counts[3], flags & 0xFF))


def info_frame(text):
    """``$I,<text>*CS``, cut so that the whole line stays within the host's 120-byte limit."""
    # '$I,' + '*CS' + '\n' = 7 bytes around the text; a '*' in the text would look like the
    # start of the checksum to a receiver that searches from the left.
    text = text.replace('*', '.').replace('\n', ' ')
    return frame('I,' + text[:MAX_LINE_BYTES - 7])


def _body_of(line):
    """The body of a framed line (bytes without the newline) after all framing checks."""
    if len(line) > MAX_LINE_BYTES:
        raise FrameError('line of %d bytes longer than %d' % (len(line), MAX_LINE_BYTES))
    for byte in line:
        if byte < 32 or byte > 126:
            raise FrameError('non-printable byte 0x%02X' % byte)
    text = line.decode()
    if not text or text[0] != '$':
        raise FrameError('line does not start with $')
    star = text.rfind('*')
    if star < 0 or len(text) - star != 3:
        raise FrameError('no *CS checksum at the end')
    body = text[1:star]
    received = text[star + 1:].upper()
    expected = checksum(body)
    if received != expected:
        raise FrameError('bad checksum (got %s, expected %s)' % (received, expected))
    return body


def parse_speed_command(line):
    """Parse one line (bytes, no newline, trailing CR allowed) as a V frame.

    Returns (seq, [fl, fr, rl, rr]) in rad/s; raises FrameError for anything else.
    """
    if line and line[-1] == _CARRIAGE_RETURN:
        line = line[:-1]
    body = _body_of(line)
    fields = body.split(',')
    if fields[0] != 'V':
        raise FrameError('unknown frame type %s' % fields[0][:8])
    if len(fields) != 6:
        raise FrameError('V frame with %d fields instead of 5' % (len(fields) - 1))
    try:
        seq = int(fields[1])
        speeds = [float(field) for field in fields[2:]]
    except ValueError:
        raise FrameError('V frame with a non-numeric field')
    if seq < 0 or seq >= SEQ_MODULUS:
        raise FrameError('seq %d outside 0..65535' % seq)
    for speed in speeds:
        if not math.isfinite(speed):
            raise FrameError('non-finite speed')
    return seq, speeds


class LineAssembler:
    """Collects received bytes into lines; a line over the limit is dropped up to its newline.

    ``feed`` returns the complete lines (without the newline) and the number of over-long lines
    it dropped, so the caller can report them.
    """

    def __init__(self, max_line_bytes=MAX_LINE_BYTES):
        self.max_line_bytes = max_line_bytes
        self._pending = bytearray()
        self._discarding = False

    def feed(self, data):
        lines = []
        overlong = 0
        for byte in data:
            if byte == _NEWLINE:
                if self._discarding:
                    self._discarding = False
                else:
                    lines.append(bytes(self._pending))
                self._pending = bytearray()
            elif not self._discarding:
                self._pending.append(byte)
                if len(self._pending) > self.max_line_bytes:
                    # Dropped now, not at its newline: the buffer never grows past the limit.
                    overlong += 1
                    self._pending = bytearray()
                    self._discarding = True
        return lines, overlong


def seq_gap(previous_seq, seq):
    """Number of V frames lost between two received sequence numbers (wraps at 65536)."""
    return (seq - previous_seq - 1) % SEQ_MODULUS
