"""Marvelmind binary streaming protocol: CRC-16/MODBUS, frame encoders, resynchronising parser.

ROS-free. Frames are ``FF 47 <code u16 LE> <N> <N payload bytes> <CRC16 LE>`` (type 0x4A for the
device-to-user-device requests such as waypoints); all fields little-endian. The decoded packets
keep the device's integer units (mm, cm, raw counts) in their field names; the ``*_m``,
``angle_deg`` and ``upstream_*`` helpers apply exactly the conversions of upstream
``hedge_rcv_bin`` 1.0.13, so the ROS adapter (``hedge_serial_node``) only copies values into
messages.

``StreamParser.feed(data)`` accepts any chunking of the byte stream (frames split across reads,
garbage between frames, corrupted frames) and returns the packets it completed. After a bad CRC or
an impossible header it restarts the search at the next 0xFF *inside* the rejected bytes, so a
good frame that starts within a broken one is not lost.
"""
import logging
import struct
from dataclasses import dataclass
from typing import List, Optional, Tuple

LOGGER = logging.getLogger('rosout')

DESTINATION_STREAM = 0xFF
TYPE_STREAM = 0x47
TYPE_REQUEST = 0x4A
TYPE_ERROR_REPLY = 0xCA

CODE_POSITION_CM = 0x0001
CODE_POSITION_MM = 0x0011
CODE_POSITION_MM_REALTIME = 0x0081
CODE_BEACONS_CM = 0x0002
CODE_BEACONS_MM = 0x0012
CODE_IMU_RAW = 0x0003
CODE_IMU_RAW_REALTIME = 0x0083
CODE_DISTANCES = 0x0004
CODE_DISTANCES_REALTIME = 0x0084
CODE_IMU_FUSION = 0x0005
CODE_IMU_FUSION_REALTIME = 0x0085
CODE_TELEMETRY = 0x0006
CODE_QUALITY = 0x0007
CODE_WAYPOINT = 0x0201

FLAG_COORDINATES_UNAVAILABLE = 0x01
FLAG_TIMESTAMP_MS = 0x02
FLAG_OTHER_HEDGEHOG = 0x40

ORIENTATION_ANGLE_MASK = 0x0FFF
ORIENTATION_CENTRE_OF_PAIR = 0x1000
ORIENTATION_NOT_APPLICABLE = 0x2000

HEADER_LENGTH = 5
CRC_LENGTH = 2
MAX_FRAME_LENGTH = HEADER_LENGTH + 255 + CRC_LENGTH

# Old firmware counts timestamps in 1/64 s; upstream multiplies by this to get ms.
ALPHA_CYCLE_MS = 15.625

_POSITION_CM = struct.Struct('<IhhhBBHH')
_POSITION_MM = struct.Struct('<IiiiBBHH')
_POSITION_MM_REALTIME = struct.Struct('<qiiiBBHH')
_BEACON_CM_ITEM = struct.Struct('<BhhhB')
_BEACON_MM_ITEM = struct.Struct('<BiiiB')
_IMU_RAW = struct.Struct('<9hB5xIB3x')
_IMU_RAW_REALTIME = struct.Struct('<9hB5xqB3x')
_DISTANCES = struct.Struct('<B' + 'BIB' * 4 + 'IHx')
_DISTANCES_REALTIME = struct.Struct('<B' + 'BIB' * 4 + 'qHx')
_IMU_FUSION = struct.Struct('<3i4h3h3hBxIB3x')
_IMU_FUSION_REALTIME = struct.Struct('<3i4h3h3hBxqB3x')
_TELEMETRY = struct.Struct('<HbB12x')
_QUALITY = struct.Struct('<BBB13x')
_WAYPOINT = struct.Struct('<BBBhhh3x')

# Payload length per (type, code). Real-time (0x008x) packets may be longer on future firmware,
# as upstream accepts any N for them: the documented prefix is decoded, the rest ignored.
_FIXED_LENGTH = {
    (TYPE_STREAM, CODE_POSITION_CM): _POSITION_CM.size,
    (TYPE_STREAM, CODE_POSITION_MM): _POSITION_MM.size,
    (TYPE_STREAM, CODE_IMU_RAW): _IMU_RAW.size,
    (TYPE_STREAM, CODE_DISTANCES): _DISTANCES.size,
    (TYPE_STREAM, CODE_IMU_FUSION): _IMU_FUSION.size,
    (TYPE_STREAM, CODE_TELEMETRY): _TELEMETRY.size,
    (TYPE_STREAM, CODE_QUALITY): _QUALITY.size,
    (TYPE_REQUEST, CODE_WAYPOINT): _WAYPOINT.size,
}
_MIN_LENGTH = {
    (TYPE_STREAM, CODE_POSITION_MM_REALTIME): _POSITION_MM_REALTIME.size,
    (TYPE_STREAM, CODE_IMU_RAW_REALTIME): _IMU_RAW_REALTIME.size,
    (TYPE_STREAM, CODE_DISTANCES_REALTIME): _DISTANCES_REALTIME.size,
    (TYPE_STREAM, CODE_IMU_FUSION_REALTIME): _IMU_FUSION_REALTIME.size,
}
_BEACON_ITEM_LENGTH = {
    (TYPE_STREAM, CODE_BEACONS_CM): _BEACON_CM_ITEM.size,
    (TYPE_STREAM, CODE_BEACONS_MM): _BEACON_MM_ITEM.size,
}

SUPPORTED_PACKETS = tuple(sorted(
    list(_FIXED_LENGTH) + list(_MIN_LENGTH) + list(_BEACON_ITEM_LENGTH)))


def crc16_modbus(data) -> int:
    """CRC-16/MODBUS (reflected poly 0xA001, init 0xFFFF, no final XOR); 0 over a whole frame."""
    crc = 0xFFFF
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = (crc >> 1) ^ 0xA001 if crc & 1 else crc >> 1
    return crc


# ---------------------------------------------------------------------------------------------
# Decoded packets (device units in the field names; conversions as upstream hedge_rcv_bin)
# ---------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class HedgePosition:
    """Position packet 0x0001 (cm, converted to mm here like upstream), 0x0011 or 0x0081."""
    code: int
    timestamp: int  # ms since wake-up, 1/64 s on firmware < V5.20 (flags bit 1 clear), or Unix ms
    x_mm: int
    y_mm: int
    z_mm: int
    flags: int
    address: int
    orientation_word: int
    time_since_emission_ms: int  # the latency field upstream drops

    @property
    def x_m(self) -> float:
        return self.x_mm / 1000.0

    @property
    def y_m(self) -> float:
        return self.y_mm / 1000.0

    @property
    def z_m(self) -> float:
        return self.z_mm / 1000.0

    @property
    def upstream_timestamp_ms(self) -> int:
        """hedge_pos / hedge_pos_a timestamp: as is when flags bit 1 is set, else x 15.625."""
        if self.flags & FLAG_TIMESTAMP_MS:
            return self.timestamp
        return int(self.timestamp * ALPHA_CYCLE_MS)  # C double -> int64 truncates

    @property
    def angle_deg(self) -> float:
        """hedge_pos_ang.angle: decidegrees of bits 0-11, flag bits 12-13 dropped (upstream)."""
        return (self.orientation_word & ORIENTATION_ANGLE_MASK) / 10.0

    @property
    def latency_s(self) -> float:
        return self.time_since_emission_ms / 1000.0

    @property
    def coordinates_available(self) -> bool:
        return not self.flags & FLAG_COORDINATES_UNAVAILABLE

    @property
    def is_for_other_hedgehog(self) -> bool:
        return bool(self.flags & FLAG_OTHER_HEDGEHOG)


@dataclass(frozen=True)
class StationaryBeacon:
    address: int
    x_mm: int
    y_mm: int
    z_mm: int
    flags: int  # 0x0012 only: bit 0 = location not applicable; 0 for 0x0002

    @property
    def x_m(self) -> float:
        return self.x_mm / 1000.0

    @property
    def y_m(self) -> float:
        return self.y_mm / 1000.0

    @property
    def z_m(self) -> float:
        return self.z_mm / 1000.0


@dataclass(frozen=True)
class StationaryBeacons:
    """Packet 0x0002 (cm) or 0x0012 (mm): every stationary beacon of the frozen map."""
    code: int
    beacons: Tuple[StationaryBeacon, ...]


@dataclass(frozen=True)
class ImuRaw:
    """Packet 0x0003 / 0x0083: raw counts (acc 1 mg/LSB, gyro 0.0175 deg/s/LSB, compass LSB/G)."""
    code: int
    acc_x: int
    acc_y: int
    acc_z: int
    gyro_x: int
    gyro_y: int
    gyro_z: int
    compass_x: int
    compass_y: int
    compass_z: int
    address: int
    timestamp: int
    flags: int


@dataclass(frozen=True)
class BeaconDistance:
    address_beacon: int
    distance_mm: int
    flags: int

    @property
    def distance_m(self) -> float:
        return self.distance_mm / 1000.0


@dataclass(frozen=True)
class RawDistances:
    """Packet 0x0004 / 0x0084: distances from one hedgehog to up to 4 beacons."""
    code: int
    address_hedge: int
    items: Tuple[BeaconDistance, ...]  # always 4; address_beacon 0 = item not filled
    timestamp: int
    time_since_emission_ms: int

    @property
    def filled_items(self) -> Tuple[BeaconDistance, ...]:
        return tuple(item for item in self.items if item.address_beacon != 0)


@dataclass(frozen=True)
class ImuFusion:
    """Packet 0x0005 / 0x0085: fused position (mm), quaternion (x 10000), velocity, acceleration."""
    code: int
    x_mm: int
    y_mm: int
    z_mm: int
    qw: int
    qx: int
    qy: int
    qz: int
    vx_mm_s: int
    vy_mm_s: int
    vz_mm_s: int
    ax_mm_s2: int
    ay_mm_s2: int
    az_mm_s2: int
    address: int
    timestamp: int
    flags: int


@dataclass(frozen=True)
class Telemetry:
    """Packet 0x0006."""
    battery_mv: int
    rssi_dbm: int
    address: int

    @property
    def battery_voltage_v(self) -> float:
        return self.battery_mv / 1000.0


@dataclass(frozen=True)
class Quality:
    """Packet 0x0007."""
    address: int
    quality_percent: int
    geofencing_zone: int


@dataclass(frozen=True)
class WaypointItem:
    """Request 0x4A / 0x0201: one movement-path item; the device waits for an acknowledgement."""
    movement_type: int
    item_index: int
    total_items: int
    param1: int
    param2: int
    param3: int


# ---------------------------------------------------------------------------------------------
# Frame building (replies to the device; frames for tests and fake emitters)
# ---------------------------------------------------------------------------------------------

def build_frame(code: int, payload: bytes, packet_type: int = TYPE_STREAM,
                destination: int = DESTINATION_STREAM) -> bytes:
    if len(payload) > 255:
        raise ValueError('payload length %d exceeds 255 bytes' % len(payload))
    body = struct.pack('<BBHB', destination, packet_type, code, len(payload)) + bytes(payload)
    return body + struct.pack('<H', crc16_modbus(body))


def waypoint_ack(hedgehog_address: int, code: int = CODE_WAYPOINT) -> bytes:
    """Success reply to a 0x4A request: ``<address> 4A <code LE> <CRC>`` (6 bytes, no length)."""
    body = struct.pack('<BBH', hedgehog_address, TYPE_REQUEST, code)
    return body + struct.pack('<H', crc16_modbus(body))


def encode_position(address: int, x_mm: int, y_mm: int, z_mm: int, timestamp: int,
                    flags: int = FLAG_TIMESTAMP_MS,
                    orientation_word: int = ORIENTATION_NOT_APPLICABLE,
                    time_since_emission_ms: int = 0,
                    code: int = CODE_POSITION_MM_REALTIME) -> bytes:
    """Position frame; for 0x0001 the mm values must be whole cm (the wire carries cm)."""
    if code == CODE_POSITION_CM:
        if x_mm % 10 or y_mm % 10 or z_mm % 10:
            raise ValueError('0x0001 carries whole cm; got (%d, %d, %d) mm' % (x_mm, y_mm, z_mm))
        payload = _POSITION_CM.pack(timestamp, x_mm // 10, y_mm // 10, z_mm // 10, flags, address,
                                    orientation_word, time_since_emission_ms)
    elif code == CODE_POSITION_MM:
        payload = _POSITION_MM.pack(timestamp, x_mm, y_mm, z_mm, flags, address,
                                    orientation_word, time_since_emission_ms)
    elif code == CODE_POSITION_MM_REALTIME:
        payload = _POSITION_MM_REALTIME.pack(timestamp, x_mm, y_mm, z_mm, flags, address,
                                             orientation_word, time_since_emission_ms)
    else:
        raise ValueError('0x%04X is not a position code' % code)
    return build_frame(code, payload)


def encode_beacons(beacons, code: int = CODE_BEACONS_MM) -> bytes:
    """``beacons``: iterable of (address, x_mm, y_mm, z_mm[, flags])."""
    items = [tuple(b) + (0,) * (5 - len(b)) for b in beacons]
    if code == CODE_BEACONS_MM:
        body = b''.join(_BEACON_MM_ITEM.pack(*item) for item in items)
    elif code == CODE_BEACONS_CM:
        body = b''.join(_BEACON_CM_ITEM.pack(a, x // 10, y // 10, z // 10, 0)
                        for a, x, y, z, _ in items)
    else:
        raise ValueError('0x%04X is not a beacons code' % code)
    return build_frame(code, bytes([len(items)]) + body)


def encode_imu_raw(acc, gyro, compass, address: int, timestamp: int, flags: int = 0,
                   code: int = CODE_IMU_RAW_REALTIME) -> bytes:
    layout = _IMU_RAW_REALTIME if code == CODE_IMU_RAW_REALTIME else _IMU_RAW
    if code not in (CODE_IMU_RAW, CODE_IMU_RAW_REALTIME):
        raise ValueError('0x%04X is not a raw IMU code' % code)
    return build_frame(code, layout.pack(*acc, *gyro, *compass, address, timestamp, flags))


def encode_distances(address_hedge: int, items, timestamp: int, time_since_emission_ms: int = 0,
                     code: int = CODE_DISTANCES_REALTIME) -> bytes:
    """``items``: up to 4 of (address_beacon, distance_mm[, flags]); missing items are zeros."""
    if code not in (CODE_DISTANCES, CODE_DISTANCES_REALTIME):
        raise ValueError('0x%04X is not a distances code' % code)
    filled = [tuple(i) + (0,) * (3 - len(i)) for i in items][:4]
    filled += [(0, 0, 0)] * (4 - len(filled))
    fields = [address_hedge] + [v for item in filled for v in item]
    layout = _DISTANCES_REALTIME if code == CODE_DISTANCES_REALTIME else _DISTANCES
    return build_frame(code, layout.pack(*fields, timestamp, time_since_emission_ms))


def encode_imu_fusion(position_mm, quaternion_e4, velocity_mm_s, acceleration_mm_s2,
                      address: int, timestamp: int, flags: int = 0,
                      code: int = CODE_IMU_FUSION_REALTIME) -> bytes:
    if code not in (CODE_IMU_FUSION, CODE_IMU_FUSION_REALTIME):
        raise ValueError('0x%04X is not a fusion code' % code)
    layout = _IMU_FUSION_REALTIME if code == CODE_IMU_FUSION_REALTIME else _IMU_FUSION
    return build_frame(code, layout.pack(*position_mm, *quaternion_e4, *velocity_mm_s,
                                         *acceleration_mm_s2, address, timestamp, flags))


def encode_telemetry(battery_mv: int, rssi_dbm: int, address: int) -> bytes:
    return build_frame(CODE_TELEMETRY, _TELEMETRY.pack(battery_mv, rssi_dbm, address))


def encode_quality(address: int, quality_percent: int, geofencing_zone: int = 0) -> bytes:
    return build_frame(CODE_QUALITY, _QUALITY.pack(address, quality_percent, geofencing_zone))


def encode_waypoint(movement_type: int, item_index: int, total_items: int,
                    param1: int = 0, param2: int = 0, param3: int = 0) -> bytes:
    return build_frame(CODE_WAYPOINT, _WAYPOINT.pack(movement_type, item_index, total_items,
                                                     param1, param2, param3),
                       packet_type=TYPE_REQUEST)


# ---------------------------------------------------------------------------------------------
# Decoding
# ---------------------------------------------------------------------------------------------

def decode_payload(packet_type: int, code: int, payload: bytes):
    """Decoded packet object for a CRC-checked payload; ValueError on a length mismatch."""
    key = (packet_type, code)
    if key in _FIXED_LENGTH and len(payload) != _FIXED_LENGTH[key]:
        raise ValueError('packet 0x%02X/0x%04X: N=%d, expected %d'
                         % (packet_type, code, len(payload), _FIXED_LENGTH[key]))
    if key in _MIN_LENGTH and len(payload) < _MIN_LENGTH[key]:
        raise ValueError('packet 0x%02X/0x%04X: N=%d, expected at least %d'
                         % (packet_type, code, len(payload), _MIN_LENGTH[key]))
    if packet_type == TYPE_REQUEST and code == CODE_WAYPOINT:
        return WaypointItem(*_WAYPOINT.unpack_from(payload))
    if packet_type != TYPE_STREAM:
        raise ValueError('unsupported packet 0x%02X/0x%04X' % (packet_type, code))
    if code == CODE_POSITION_CM:
        ts, x, y, z, flags, addr, orient, dt = _POSITION_CM.unpack_from(payload)
        return HedgePosition(code, ts, x * 10, y * 10, z * 10, flags, addr, orient, dt)
    if code in (CODE_POSITION_MM, CODE_POSITION_MM_REALTIME):
        layout = _POSITION_MM if code == CODE_POSITION_MM else _POSITION_MM_REALTIME
        return HedgePosition(code, *layout.unpack_from(payload))
    if code in (CODE_BEACONS_CM, CODE_BEACONS_MM):
        return _decode_beacons(code, payload)
    if code in (CODE_IMU_RAW, CODE_IMU_RAW_REALTIME):
        layout = _IMU_RAW if code == CODE_IMU_RAW else _IMU_RAW_REALTIME
        return ImuRaw(code, *layout.unpack_from(payload))
    if code in (CODE_DISTANCES, CODE_DISTANCES_REALTIME):
        layout = _DISTANCES if code == CODE_DISTANCES else _DISTANCES_REALTIME
        values = layout.unpack_from(payload)
        items = tuple(BeaconDistance(*values[1 + 3 * i:4 + 3 * i]) for i in range(4))
        return RawDistances(code, values[0], items, values[13], values[14])
    if code in (CODE_IMU_FUSION, CODE_IMU_FUSION_REALTIME):
        layout = _IMU_FUSION if code == CODE_IMU_FUSION else _IMU_FUSION_REALTIME
        return ImuFusion(code, *layout.unpack_from(payload))
    if code == CODE_TELEMETRY:
        return Telemetry(*_TELEMETRY.unpack_from(payload))
    if code == CODE_QUALITY:
        return Quality(*_QUALITY.unpack_from(payload))
    raise ValueError('unsupported packet 0x%02X/0x%04X' % (packet_type, code))


def _decode_beacons(code: int, payload: bytes) -> StationaryBeacons:
    item = _BEACON_CM_ITEM if code == CODE_BEACONS_CM else _BEACON_MM_ITEM
    count = payload[0] if payload else 0
    if len(payload) != 1 + item.size * count:
        raise ValueError('packet 0x%04X: N=%d does not fit %d beacons (expected %d)'
                         % (code, len(payload), count, 1 + item.size * count))
    beacons = []
    for i in range(count):
        addr, x, y, z, flags = item.unpack_from(payload, 1 + i * item.size)
        if code == CODE_BEACONS_CM:
            beacons.append(StationaryBeacon(addr, x * 10, y * 10, z * 10, 0))
        else:
            beacons.append(StationaryBeacon(addr, x, y, z, flags))
    return StationaryBeacons(code, tuple(beacons))


def _is_known_length(packet_type: int, code: int, length: int) -> Optional[bool]:
    """True/False for a supported packet's N; None when the packet is not one we decode."""
    key = (packet_type, code)
    if key in _FIXED_LENGTH:
        return length == _FIXED_LENGTH[key]
    if key in _MIN_LENGTH:
        return length >= _MIN_LENGTH[key]
    if key in _BEACON_ITEM_LENGTH:
        return length >= 1 and (length - 1) % _BEACON_ITEM_LENGTH[key] == 0
    return None


@dataclass
class ParserCounters:
    """Running totals since the parser was created (reported on /diagnostics)."""
    frames_ok: int = 0          # CRC-valid frames of supported packets, decoded
    crc_errors: int = 0         # complete frames whose CRC check failed
    length_errors: int = 0      # headers of supported packets with an impossible N
    unknown_packets: int = 0    # CRC-valid frames of packets we do not decode (skipped)
    decode_errors: int = 0      # CRC-valid frames whose payload did not decode
    resyncs: int = 0            # times the parser had to search for the next frame start
    bytes_discarded: int = 0    # bytes thrown away while searching


class StreamParser:
    """Byte-wise resynchronising parser; ``feed`` returns the packets completed by the data."""

    def __init__(self):
        self.counters = ParserCounters()
        self._buffer = bytearray()

    @property
    def pending_bytes(self) -> int:
        return len(self._buffer)

    def reset(self):
        """Forget a partial frame (e.g. after the port was reopened)."""
        self._buffer.clear()

    def feed(self, data: bytes) -> List[object]:
        self._buffer.extend(data)
        packets = []
        while True:
            result = self._next_frame()
            if result is None:
                break
            if result is not _SKIPPED:
                packets.append(result)
        return packets

    def _discard(self, count: int):
        del self._buffer[:count]
        self.counters.bytes_discarded += count

    def _resync(self, skip: int):
        """Drop ``skip`` bytes, then everything up to the next 0xFF (one resync event)."""
        self.counters.resyncs += 1
        self._discard(skip)
        start = self._buffer.find(DESTINATION_STREAM)
        self._discard(len(self._buffer) if start < 0 else start)

    def _next_frame(self):
        """A decoded packet, _SKIPPED after consuming/dropping bytes, None when more is needed."""
        buf = self._buffer
        if not buf:
            return None
        if buf[0] != DESTINATION_STREAM:
            self._resync(0)
            return _SKIPPED
        if len(buf) < 2:
            return None
        packet_type = buf[1]
        if packet_type not in (TYPE_STREAM, TYPE_REQUEST):
            self._resync(1)
            return _SKIPPED
        if len(buf) < HEADER_LENGTH:
            return None
        code = buf[2] | (buf[3] << 8)
        length = buf[4]
        known = _is_known_length(packet_type, code, length)
        if known is False:
            self.counters.length_errors += 1
            self._resync(1)
            return _SKIPPED
        frame_length = HEADER_LENGTH + length + CRC_LENGTH
        if len(buf) < frame_length:
            return None
        frame = bytes(buf[:frame_length])
        if crc16_modbus(frame) != 0:
            self.counters.crc_errors += 1
            self._resync(1)
            return _SKIPPED
        del buf[:frame_length]
        if known is None:
            self.counters.unknown_packets += 1
            return _SKIPPED
        try:
            packet = decode_payload(packet_type, code, frame[HEADER_LENGTH:-CRC_LENGTH])
        except (ValueError, struct.error) as exc:
            self.counters.decode_errors += 1
            LOGGER.debug('dropped a CRC-valid frame: %s', exc)
            return _SKIPPED
        self.counters.frames_ok += 1
        return packet


_SKIPPED = object()
